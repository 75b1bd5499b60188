add_library(hs_core STATIC
  status.cc
  logging.cc
  progress.cc
  thread_pool.cc
  hash.cc
  rng.cc
  proto_text.cc
)
target_link_libraries(hs_core PUBLIC hs_schemas spdlog::spdlog fmt::fmt PkgConfig::XXHASH Threads::Threads)
