find_package(GTest REQUIRED)
include(GoogleTest)
foreach(name kernel_descriptors scene_descriptors geometry_features)
  add_executable(${name}_test ${name}_test.cc)
  target_link_libraries(${name}_test PRIVATE hs_features GTest::gtest_main)
  target_compile_definitions(${name}_test PRIVATE HS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
                             HS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name}_test)
endforeach()
