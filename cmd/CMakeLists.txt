# Executables are listed here explicitly, each a thin main over lib/pipeline.
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
add_library(hs_cmd_common STATIC common.cc)
target_include_directories(hs_cmd_common PUBLIC ${CLI11_INCLUDE_DIR})
target_link_libraries(hs_cmd_common PUBLIC hs_pipeline hs_core)

# `hs_tools` builds every executable and nothing else (no test, no benchmark): what the
# experiments need (`make demo`, `make paper` build it, not the whole tree).
add_custom_target(hs_tools)

# Tools that decode values by schema name link every schema, whole.
function(hs_executable name source)
  add_executable(${name} ${source} $<TARGET_OBJECTS:hs_schemas_obj>)
  add_dependencies(hs_tools ${name})
  target_link_libraries(${name} PRIVATE hs_cmd_common hs_pipeline)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endfunction()

hs_executable(hs-cache hs_cache.cc)
hs_executable(hs-import hs_import.cc)
hs_executable(hs-extract hs_extract.cc)
hs_executable(hs-eval hs_eval.cc)
hs_executable(hs-show hs_show.cc)
hs_executable(hs-synth hs_synth.cc)
hs_executable(hs-train-ranker hs_train_ranker.cc)
hs_executable(hs-train-svm hs_train_svm.cc)
hs_executable(hs-train-crf hs_train_crf.cc)
hs_executable(hs-score hs_score.cc)
hs_executable(hs-report hs_report.cc)
target_link_libraries(hs-report PRIVATE hs_report)
hs_executable(hs-proposal-lab hs_proposal_lab.cc)
