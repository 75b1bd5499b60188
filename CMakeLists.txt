cmake_minimum_required(VERSION 3.25)
project(holiscene LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)

find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 QUIET)
pkg_check_modules(LMDB REQUIRED IMPORTED_TARGET lmdb)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)

# Every include is rooted at the repository ("lib/core/status.h") or, for generated code, at
# the build tree ("schemas/store.pb.h").
include_directories(${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})

# Fuzzing (mk/fuzz.mk: make fuzz, make fuzz-ci): only the libraries the fuzz/ targets read with,
# built by clang with libFuzzer coverage and sanitizers; tests, benchmarks and commands are left out.
option(HS_FUZZ "Build only the libFuzzer targets of fuzz/ (needs clang)" OFF)
if(HS_FUZZ)
  include(fuzz/flags.cmake)
  foreach(dir schemas lib/core lib/store lib/io fuzz)
    add_subdirectory(${dir})
  endforeach()
  return()
endif()

add_subdirectory(schemas)
add_subdirectory(lib/core)
add_subdirectory(lib/store)
add_subdirectory(lib/geometry)
add_subdirectory(lib/io)
add_subdirectory(lib/boundary)
add_subdirectory(lib/learn)
add_subdirectory(lib/segment)
add_subdirectory(lib/features)
add_subdirectory(lib/crf)
add_subdirectory(lib/eval)
add_subdirectory(lib/synth)
add_subdirectory(lib/pipeline)
add_subdirectory(lib/report)
add_subdirectory(cmd)

enable_testing()
# Listing a test binary's tests at build time may take a while for a sanitizer build on a busy
# machine (CMake's default is 5 s).
set(CMAKE_GTEST_DISCOVER_TESTS_DISCOVERY_TIMEOUT 60)
# The time limit of the tests that run many processes in one test (fault_test, report_test):
# 600 s; a sanitizer build, some ten times slower, raises it (mk/asan.mk).
set(HS_LONG_TEST_TIMEOUT 600 CACHE STRING "seconds allowed to the long multi-process tests")
add_subdirectory(tests)
add_subdirectory(bench)
