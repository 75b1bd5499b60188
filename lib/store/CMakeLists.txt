add_library(hs_store STATIC
  lmdb_env.cc
  artifact_store.cc
  stage_key.cc
  stage_runner.cc
  merge.cc
)
target_link_libraries(hs_store PUBLIC hs_core hs_schemas PkgConfig::LMDB)
target_compile_definitions(hs_store PRIVATE HS_VERSION="${PROJECT_VERSION}")
