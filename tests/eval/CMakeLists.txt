add_executable(eval_test stats_test.cc)
target_link_libraries(eval_test PRIVATE hs_eval GTest::gtest_main)
gtest_discover_tests(eval_test)
