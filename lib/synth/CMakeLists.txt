# Synthetic NYU-like scenes: procedural rooms (scene), z-buffer rendering with a Kinect model
# (render), and the per-frame generator with its split (generator).
find_package(Eigen3 REQUIRED NO_MODULE)
add_library(hs_synth STATIC scene.cc render.cc generator.cc)
target_link_libraries(hs_synth PUBLIC hs_core hs_schemas Eigen3::Eigen)
