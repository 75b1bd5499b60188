# hs_learn: the learners (logistic regression; the libsvm wrapper joins it).
find_package(Eigen3 REQUIRED NO_MODULE)
add_library(hs_learn STATIC logistic_regression.cc)
target_link_libraries(hs_learn PUBLIC hs_core Eigen3::Eigen)
