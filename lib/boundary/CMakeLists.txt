# hs_boundary: gPb-style RGB-D boundaries (oriented histogram gradients, the spectral cue,
# their combination) and the baseline detectors the boundary benchmark compares against.
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
find_package(Eigen3 REQUIRED NO_MODULE)

set(HS_BOUNDARY_SOURCES)
foreach(source channels.cc oriented_gradient.cc spectral.cc baselines.cc gpb.cc)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${source})
    list(APPEND HS_BOUNDARY_SOURCES ${source})
  endif()
endforeach()
if(HS_BOUNDARY_SOURCES)
  add_library(hs_boundary STATIC ${HS_BOUNDARY_SOURCES})
  target_link_libraries(hs_boundary PUBLIC hs_core Eigen3::Eigen ${OpenCV_LIBS})
  target_include_directories(hs_boundary SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
endif()
