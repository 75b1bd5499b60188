add_library(hs_eval STATIC stats.cc)
target_link_libraries(hs_eval PUBLIC hs_core)
