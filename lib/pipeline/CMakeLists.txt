add_library(hs_pipeline STATIC
  experiment.cc
  cache_admin.cc
  dataset_stage.cc
)
target_link_libraries(hs_pipeline PUBLIC hs_io hs_store hs_core)
