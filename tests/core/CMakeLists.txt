add_executable(core_test core_test.cc proto_text_test.cc)
target_link_libraries(core_test PRIVATE hs_core hs_test_fixtures GTest::gtest_main)
gtest_discover_tests(core_test)
