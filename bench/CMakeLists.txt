# `make bench` (bench/run.sh): Google Benchmark micro-benchmarks (hs_bench), the tools the
# whole-stage table uses (hs_bench_store_bytes, hs_bench_report), and comparisons against other
# libraries, built only when those libraries are installed (mk/bench.mk's bench-deps installs
# them; without them the targets are skipped with a message and the rest builds as before).
# Nothing here is a test: no add_test, so ctest never runs a benchmark.
find_package(benchmark REQUIRED)
add_executable(hs_bench store_bench.cc boundary_bench.cc kdes_bench.cc scene_bench.cc crf_bench.cc)
target_link_libraries(hs_bench PRIVATE hs_store hs_boundary hs_synth hs_features hs_crf benchmark::benchmark)
target_compile_definitions(hs_bench PRIVATE HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Exact per-stage sizes of a store, and the report (bench.md, bench.json) from run.sh's raw files.
add_executable(hs_bench_store_bytes store_bytes.cc $<TARGET_OBJECTS:hs_schemas_obj>)
target_link_libraries(hs_bench_store_bytes PRIVATE hs_pipeline)
add_executable(hs_bench_report report.cc)
target_link_libraries(hs_bench_report PRIVATE fmt::fmt)

# Our boundary maps beside the peer gPb's, scored by lib/eval's boundary benchmark.
add_executable(hs_bench_boundary_peer boundary_peer.cc $<TARGET_OBJECTS:hs_schemas_obj>)
target_link_libraries(hs_bench_boundary_peer PRIVATE hs_cmd_common hs_pipeline)

# Synthetic working frames shared by the comparisons.
add_library(hs_bench_frames STATIC bench_frames.cc)
target_link_libraries(hs_bench_frames PUBLIC hs_pipeline hs_boundary hs_synth)
target_compile_definitions(hs_bench_frames PRIVATE HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Our max-flow against Boost.Graph's Boykov-Kolmogorov (header-only: libboost-graph-dev).
find_package(Boost 1.74 QUIET)
if(Boost_FOUND AND EXISTS "${Boost_INCLUDE_DIRS}/boost/graph/boykov_kolmogorov_max_flow.hpp")
  add_executable(hs_bench_maxflow maxflow_compare.cc)
  target_link_libraries(hs_bench_maxflow PRIVATE hs_bench_frames hs_segment)
  target_include_directories(hs_bench_maxflow SYSTEM PRIVATE ${Boost_INCLUDE_DIRS})
else()
  message(STATUS "bench: Boost.Graph not found (libboost-graph-dev; make bench-deps): "
                 "hs_bench_maxflow is not built")
endif()

# CHOLMOD against Eigen's SimplicialLLT on the spectral cue's matrices (libsuitesparse-dev).
# Linked by this bench tool only; the pipeline does not link it.
find_path(HS_CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(HS_CHOLMOD_LIBRARY cholmod)
if(HS_CHOLMOD_INCLUDE_DIR AND HS_CHOLMOD_LIBRARY)
  add_executable(hs_bench_cholesky cholesky_compare.cc)
  target_link_libraries(hs_bench_cholesky PRIVATE hs_bench_frames hs_boundary ${HS_CHOLMOD_LIBRARY})
  target_include_directories(hs_bench_cholesky SYSTEM PRIVATE ${HS_CHOLMOD_INCLUDE_DIR})
else()
  message(STATUS "bench: CHOLMOD not found (libsuitesparse-dev; make bench-deps): "
                 "hs_bench_cholesky is not built")
endif()

# Frame reads at the start, middle and end of a 1449-frame NYUv2 labeled file (the reader's cost
# must not grow with the frame's index).
add_executable(hs_bench_nyu_read nyu_read.cc)
target_link_libraries(hs_bench_nyu_read PRIVATE hs_io)
