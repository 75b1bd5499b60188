# libFuzzer targets for the readers of untrusted bytes (HS_FUZZ=ON; run with `make fuzz`, see
# mk/fuzz.mk and fuzz/run.sh). Each target is fuzz_<name>.cc with its seed corpus in
# seeds/<name>/ of this build folder, written by hs_fuzz_seeds from shared/data/real, plus the
# committed inputs of fuzz/corpus/<name>/ (small regression inputs, if any).
set(HS_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "shared/ (data/real is read for seeds)")

set(HS_FUZZ_TARGETS nyu_mat73 nyu_mat5 sunrgbd_calib sunrgbd_labels sunrgbd_depth config_text
                    envelope png intrinsics)
set(HS_FUZZ_LIBS_nyu_mat73 hs_io)
set(HS_FUZZ_LIBS_nyu_mat5 hs_io)
set(HS_FUZZ_LIBS_sunrgbd_calib hs_io)
set(HS_FUZZ_LIBS_sunrgbd_labels hs_io)
set(HS_FUZZ_LIBS_sunrgbd_depth hs_io)
set(HS_FUZZ_LIBS_config_text hs_core)
set(HS_FUZZ_LIBS_envelope hs_store)
set(HS_FUZZ_LIBS_png hs_io)
set(HS_FUZZ_LIBS_intrinsics hs_io)

set(all_targets)
foreach(name ${HS_FUZZ_TARGETS})
  # The schema objects directly, so that every schema is registered (DecodeAnyEnvelope looks
  # them up by name), as hs-cache does.
  add_executable(fuzz_${name} fuzz_${name}.cc $<TARGET_OBJECTS:hs_schemas_obj>)
  target_link_libraries(fuzz_${name} PRIVATE ${HS_FUZZ_LIBS_${name}})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  list(APPEND all_targets fuzz_${name})
endforeach()

add_executable(hs_fuzz_seeds make_seeds.cc)
target_link_libraries(hs_fuzz_seeds PRIVATE hs_io hs_store)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/seeds.stamp
  COMMAND hs_fuzz_seeds ${HS_SHARED_DIR} ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/seeds
  COMMAND ${CMAKE_COMMAND} -E touch ${CMAKE_CURRENT_BINARY_DIR}/seeds.stamp
  DEPENDS hs_fuzz_seeds
  COMMENT "fuzz seed corpora from ${HS_SHARED_DIR}/data/real")
add_custom_target(hs_fuzz_corpus ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/seeds.stamp)
add_custom_target(hs_fuzz_all DEPENDS ${all_targets} hs_fuzz_corpus)
