add_executable(io_test nyu_mat_test.cc frame_folder_test.cc sunrgbd_test.cc)
target_link_libraries(io_test PRIVATE hs_io GTest::gtest_main)
# The test reads the real NYU meta files from the shared data next to the repository; the
# HS_SHARED_DIR environment variable overrides this at run time.
target_compile_definitions(io_test PRIVATE HS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
gtest_discover_tests(io_test)
# Bad inputs the readers' own tests do not cover (see the file's first comment).
add_executable(io_bad_input_test bad_input_test.cc)
target_link_libraries(io_bad_input_test PRIVATE hs_io hs_test_util GTest::gtest_main)
gtest_discover_tests(io_bad_input_test)
# The inputs the fuzz targets found (fuzz/corpus/NAME/), each fed to the reader it broke.
add_executable(io_fuzz_regression_test fuzz_regression_test.cc)
target_link_libraries(io_fuzz_regression_test PRIVATE hs_io GTest::gtest_main)
target_compile_definitions(io_fuzz_regression_test PRIVATE
  HS_FUZZ_CORPUS_DIR="${CMAKE_SOURCE_DIR}/fuzz/corpus")
gtest_discover_tests(io_fuzz_regression_test)
