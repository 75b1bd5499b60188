find_package(GTest REQUIRED)
include(GoogleTest)
add_executable(learn_test logistic_regression_test.cc svm_test.cc)
# svm_test compares against libsvm's own svm_predict, so it calls libsvm directly too.
target_link_libraries(learn_test PRIVATE hs_learn ${LIBSVM_LIBRARY} GTest::gtest_main)
target_include_directories(learn_test SYSTEM PRIVATE ${LIBSVM_INCLUDE_DIR})
gtest_discover_tests(learn_test)
