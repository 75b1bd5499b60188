# hs_eval: summary statistics and the boundary benchmark.
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
set(HS_EVAL_SOURCES stats.cc recall.cc svg_plot.cc detection.cc)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/boundary_benchmark.cc)
  list(APPEND HS_EVAL_SOURCES boundary_benchmark.cc)
endif()
add_library(hs_eval STATIC ${HS_EVAL_SOURCES})
target_link_libraries(hs_eval PUBLIC hs_core hs_geometry ${OpenCV_LIBS})
target_include_directories(hs_eval SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
