find_package(benchmark REQUIRED)
add_executable(hs_bench store_bench.cc)
target_link_libraries(hs_bench PRIVATE hs_store benchmark::benchmark)
