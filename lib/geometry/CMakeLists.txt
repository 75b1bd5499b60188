# hs_geometry: room-frame cuboids, their IoU, and fitting them to point sets.
find_package(Eigen3 REQUIRED NO_MODULE)

add_library(hs_geometry STATIC
  cuboid.cc
  iou3d.cc
  cuboid_fit.cc
  point_cloud.cc
  layout.cc
)
target_link_libraries(hs_geometry PUBLIC hs_core Eigen3::Eigen)
