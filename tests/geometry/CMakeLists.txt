# geometry_test: Cuboid, IoU3d and FitCuboid.
find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(geometry_test
  cuboid_test.cc
  iou3d_test.cc
  cuboid_fit_test.cc
  layout_test.cc
)
target_link_libraries(geometry_test PRIVATE hs_geometry GTest::gtest_main)
gtest_discover_tests(geometry_test)
