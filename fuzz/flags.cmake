# Compiler flags of the fuzz build (HS_FUZZ=ON, see the top-level CMakeLists.txt): every library
# the targets link is built with libFuzzer's coverage instrumentation and AddressSanitizer +
# UndefinedBehaviorSanitizer; the targets themselves add -fsanitize=fuzzer (fuzz/CMakeLists.txt).
# A UBSan report is fatal, so libFuzzer keeps it as a crash like any other.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HS_FUZZ=ON needs clang with libFuzzer (Debian: clang, libclang-rt-14-dev, "
                      "which make fuzz-deps installs): configure with CC=clang CXX=clang++ "
                      "(make fuzz does)")
endif()
set(HS_FUZZ_SANITIZERS "address,undefined" CACHE STRING "-fsanitize= list of the fuzz build")
add_compile_options(-fsanitize=fuzzer-no-link,${HS_FUZZ_SANITIZERS}
                    -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
add_link_options(-fsanitize=${HS_FUZZ_SANITIZERS})
