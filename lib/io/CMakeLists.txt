find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# nyu_mat.cc: NYU .mat files through matio, and v7.3 reads through HDF5 directly (see its header).
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5)
find_package(Eigen3 REQUIRED NO_MODULE)
# zlib: frame chunks are inflated here, so that their decoded size is checked (nyu_mat.cc).
find_package(ZLIB REQUIRED)
add_library(hs_io STATIC png.cc frame_folder.cc fingerprint.cc nyu_mat.cc sunrgbd.cc)
target_include_directories(hs_io PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(hs_io PUBLIC hs_core hs_schemas opencv_core opencv_imgproc opencv_imgcodecs
  PkgConfig::MATIO PkgConfig::HDF5 ZLIB::ZLIB Eigen3::Eigen)
