find_package(benchmark REQUIRED)
add_executable(hs_bench store_bench.cc boundary_bench.cc kdes_bench.cc scene_bench.cc crf_bench.cc)
target_link_libraries(hs_bench PRIVATE hs_store hs_boundary hs_synth hs_features hs_crf benchmark::benchmark)
target_compile_definitions(hs_bench PRIVATE HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
