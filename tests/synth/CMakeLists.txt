add_executable(synth_test synth_test.cc)
target_link_libraries(synth_test PRIVATE hs_synth GTest::gtest_main)
# The tests read configs/synth/*.pbtxt from the source tree and the real NYU class list from the
# shared data next to the repository; the HS_SHARED_DIR environment variable overrides the
# latter at run time.
target_compile_definitions(synth_test PRIVATE HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                              HS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
gtest_discover_tests(synth_test)
