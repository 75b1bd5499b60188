# hs_crf: the holistic CRF (Lin et al. 2013, Sec. 4): the scene graph as a log-linear model,
# MAP inference with a duality-gap certificate, primal-dual learning (Hazan & Urtasun 2010)
# with the weight step by Ceres, and the context potentials built from training cuboids.
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
add_library(hs_crf STATIC
  scene_graph.cc
  map_inference.cc
  potentials.cc
  learning.cc
)
target_link_libraries(hs_crf PUBLIC hs_core hs_geometry hs_schemas Eigen3::Eigen PRIVATE Ceres::ceres)
