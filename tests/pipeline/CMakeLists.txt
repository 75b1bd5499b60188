add_library(hs_stage_test_util STATIC stage_test_util.cc)
target_link_libraries(hs_stage_test_util PUBLIC hs_pipeline)
add_executable(pipeline_test hs_cache_test.cc experiment_test.cc dataset_stage_test.cc
               stages_test.cc synth_pipeline_test.cc boundary_stage_test.cc
               proposal_stage_test.cc real_layout_test.cc)
target_link_libraries(pipeline_test PRIVATE hs_pipeline hs_stage_test_util hs_test_util GTest::gtest_main)
target_compile_definitions(pipeline_test PRIVATE
  HS_CACHE_BIN="$<TARGET_FILE:hs-cache>"
  HS_STAGE_CHILD_BIN="$<TARGET_FILE:hs_test_stage_child>"
  HS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
  HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(pipeline_test hs-cache hs_test_stage_child)
gtest_discover_tests(pipeline_test DISCOVERY_TIMEOUT 30)
add_executable(unary_stages_test unary_stages_test.cc)
target_link_libraries(unary_stages_test PRIVATE hs_pipeline hs_stage_test_util hs_test_util GTest::gtest_main)
target_compile_definitions(unary_stages_test PRIVATE HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(unary_stages_test DISCOVERY_TIMEOUT 30)
# Faults through the real executables (killed stages, two makes on one store, a full map or
# disk): one ctest, so that the uninterrupted reference chain runs once.
add_executable(fault_test fault_test.cc)
target_link_libraries(fault_test PRIVATE hs_pipeline hs_stage_test_util hs_test_util GTest::gtest_main)
target_compile_definitions(fault_test PRIVATE
  HS_BIN_DIR="$<TARGET_FILE_DIR:hs-cache>"
  HS_STAGE_CHILD_BIN="$<TARGET_FILE:hs_test_stage_child>"
  HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(fault_test hs-import hs-extract hs-train-ranker hs-train-svm hs-train-crf hs-score
                 hs-cache hs-eval hs_test_stage_child)
add_test(NAME fault_test COMMAND fault_test)
set_tests_properties(fault_test PROPERTIES TIMEOUT ${HS_LONG_TEST_TIMEOUT})
# Bad inputs for the store and the experiment loader.
add_executable(bad_input_test bad_input_test.cc)
target_link_libraries(bad_input_test PRIVATE hs_pipeline hs_stage_test_util hs_test_util GTest::gtest_main)
target_compile_definitions(bad_input_test PRIVATE
  HS_BIN_DIR="$<TARGET_FILE_DIR:hs-cache>"
  HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(bad_input_test hs-cache hs-import hs-extract hs-train-ranker hs-train-svm)
gtest_discover_tests(bad_input_test DISCOVERY_TIMEOUT 30)
# A run split into shards through the executables (hs-import/hs-extract --shard, hs-cache
# export/import/diff/gc), as experiments/slurm does it.
add_executable(shard_cli_test shard_cli_test.cc)
target_link_libraries(shard_cli_test PRIVATE hs_pipeline hs_stage_test_util hs_test_util GTest::gtest_main)
target_compile_definitions(shard_cli_test PRIVATE
  HS_BIN_DIR="$<TARGET_FILE_DIR:hs-cache>"
  HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(shard_cli_test hs-cache hs-import hs-extract)
gtest_discover_tests(shard_cli_test DISCOVERY_TIMEOUT 30)
