add_library(hs_segment STATIC max_flow.cc)
target_link_libraries(hs_segment PUBLIC hs_core)
