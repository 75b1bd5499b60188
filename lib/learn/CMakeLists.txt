# hs_learn: the learners (logistic regression; RBF support vector machines over libsvm; linear
# support vector machines over liblinear).
find_package(Eigen3 REQUIRED NO_MODULE)
# libsvm ships no CMake or pkg-config file (Debian's libsvm-dev: <libsvm/svm.h>, -lsvm).
find_path(LIBSVM_INCLUDE_DIR libsvm/svm.h)
find_library(LIBSVM_LIBRARY NAMES svm)
if(NOT LIBSVM_INCLUDE_DIR OR NOT LIBSVM_LIBRARY)
  message(FATAL_ERROR "libsvm not found (<libsvm/svm.h>, -lsvm): install libsvm-dev (make deps)")
endif()
# Nor does liblinear (Debian's liblinear-dev: <linear.h>, -llinear).
find_path(LIBLINEAR_INCLUDE_DIR linear.h PATH_SUFFIXES liblinear)
find_library(LIBLINEAR_LIBRARY NAMES linear)
if(NOT LIBLINEAR_INCLUDE_DIR OR NOT LIBLINEAR_LIBRARY)
  message(FATAL_ERROR "liblinear not found (<linear.h>, -llinear): install liblinear-dev (make deps)")
endif()
add_library(hs_linear STATIC linear_svm.cc solver_log.cc)
target_link_libraries(hs_linear PUBLIC hs_core hs_schemas Eigen3::Eigen PRIVATE ${LIBLINEAR_LIBRARY})
target_include_directories(hs_linear SYSTEM PRIVATE ${LIBLINEAR_INCLUDE_DIR})
add_library(hs_learn STATIC logistic_regression.cc svm.cc)
target_link_libraries(hs_learn PUBLIC hs_core hs_schemas hs_linear Eigen3::Eigen PRIVATE ${LIBSVM_LIBRARY})
target_include_directories(hs_learn SYSTEM PRIVATE ${LIBSVM_INCLUDE_DIR})
