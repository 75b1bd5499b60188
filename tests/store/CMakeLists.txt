add_library(hs_test_util STATIC test_util.cc)
target_link_libraries(hs_test_util PUBLIC GTest::gtest)

add_executable(store_test lmdb_env_test.cc artifact_store_test.cc stage_key_test.cc
               stage_runner_test.cc process_test.cc merge_test.cc)
target_link_libraries(store_test PRIVATE hs_store hs_pipeline hs_test_fixture_stage hs_test_util
                      GTest::gtest_main)
target_compile_definitions(store_test PRIVATE
  HS_CACHE_BIN="$<TARGET_FILE:hs-cache>"
  HS_STAGE_CHILD_BIN="$<TARGET_FILE:hs_test_stage_child>")
add_dependencies(store_test hs-cache hs_test_stage_child)
gtest_discover_tests(store_test DISCOVERY_TIMEOUT 30)
