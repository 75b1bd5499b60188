find_package(OpenCV REQUIRED COMPONENTS core imgproc)

add_library(hs_segment STATIC max_flow.cc superpixels.cc nms.cc cpmc.cc cpmc_unary.cc segment_features.cc)
target_link_libraries(hs_segment PUBLIC hs_core hs_geometry ${OpenCV_LIBS})
target_include_directories(hs_segment SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
