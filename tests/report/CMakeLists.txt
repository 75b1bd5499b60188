# report_test runs a tiny experiment through every stage, stores its evaluations and checks the
# report; it also writes test-output/report/report.html with hs-report, which report_browser_test
# renders in headless Chromium (a CTest fixture: ctest runs report_test first). report_test's
# cases share one pipeline run, so it is one CTest test (one process), not one per case.
set(HS_REPORT_OUTPUT_DIR ${CMAKE_BINARY_DIR}/test-output/report)
add_executable(report_test report_test.cc)
target_link_libraries(report_test PRIVATE hs_report hs_stage_test_util hs_test_util GTest::gtest_main)
target_compile_definitions(report_test PRIVATE
  HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  HS_REPORT_BIN="$<TARGET_FILE:hs-report>"
  HS_REPORT_OUTPUT_DIR="${HS_REPORT_OUTPUT_DIR}")
add_dependencies(report_test hs-report)
add_test(NAME report_test COMMAND report_test)
set_tests_properties(report_test PROPERTIES FIXTURES_SETUP report_page TIMEOUT ${HS_LONG_TEST_TIMEOUT})

add_executable(report_browser_test report_browser_test.cc)
target_link_libraries(report_browser_test PRIVATE hs_test_util GTest::gtest_main)
target_compile_definitions(report_browser_test PRIVATE HS_REPORT_OUTPUT_DIR="${HS_REPORT_OUTPUT_DIR}")
add_test(NAME report_browser_test COMMAND report_browser_test)
set_tests_properties(report_browser_test PROPERTIES
  FIXTURES_REQUIRED report_page
  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]"
  TIMEOUT 300)
