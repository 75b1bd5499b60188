add_executable(io_test nyu_mat_test.cc frame_folder_test.cc sunrgbd_test.cc)
target_link_libraries(io_test PRIVATE hs_io GTest::gtest_main)
# The test reads the real NYU meta files from the shared data next to the repository; the
# HS_SHARED_DIR environment variable overrides this at run time.
target_compile_definitions(io_test PRIVATE HS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
gtest_discover_tests(io_test)
