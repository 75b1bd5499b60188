# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer, in its own build folder
# (every library, command and test built with -fsanitize=address,undefined; a UBSan report is
# fatal, so it fails its test). Included by the top-level Makefile.
#   make asan-deps    the Debian packages of the sanitizer build (no-op when present)
#   make test-asan    configure $(ASAN_BUILD_DIR), build everything, run the whole ctest suite
#   make test-asan ASAN_TESTS=REGEX ASAN_TARGETS="exe ..."
#                     build only those targets, run only the tests whose names match (ctest -R;
#                     gtest names are Suite.Test, as `ctest -N` lists them)
#   make test-asan-quick   the subset CI runs: the core, io and fuzz regression tests
# ASAN_CXX picks the compiler: g++ by default, the compiler of `make test` (gcc's libasan8 and
# libubsan1 come with build-essential); clang++ works for the libraries and most tests, but
# clang 14 refuses C++20 code the tests use (a lambda capturing a structured binding, in
# tests/boundary/channels_test.cc). A build folder keeps the compiler it was configured with:
# give another ASAN_BUILD_DIR to switch.
#   libasan8 libubsan1   gcc's sanitizer runtimes (named, though build-essential brings them)
#   clang                with ASAN_CXX=clang++ only: the compiler
#   libclang-rt-14-dev   with ASAN_CXX=clang++ only: clang's sanitizer runtimes (bookworm's
#                        clang only recommends it, and deps install without recommends)
ASAN_CXX        ?= g++
ASAN_DEB_PACKAGES := \
  libasan8 libubsan1 \
  $(if $(findstring clang,$(ASAN_CXX)),clang libclang-rt-14-dev) \

ASAN_BUILD_DIR  ?= build-asan
# fault_test (every executable killed and rerun, 50-100 s in `make test`) takes over 600 s here.
ASAN_LONG_TEST_TIMEOUT ?= 5400
ASAN_BUILD_TYPE ?= RelWithDebInfo
ASAN_TARGETS    ?= all
ASAN_TESTS      ?=
ASAN_SANITIZE   := -fsanitize=address,undefined -fno-sanitize-recover=undefined \
                   -fno-omit-frame-pointer

# Leaks are checked (less those of HDF5 and matio on their own error paths and OpenCV's own
# once-per-process tables, fuzz/lsan.supp); any sanitizer report ends the test process with an
# error. Allocations are unwound fully (fast_unwind_on_malloc=0): OpenCV is built without frame
# pointers, and the fast unwinder stops inside it, before the frames a suppression names.
ASAN_ENV := \
  ASAN_OPTIONS=halt_on_error=1:detect_leaks=1:strict_string_checks=1:fast_unwind_on_malloc=0 \
  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  LSAN_OPTIONS=suppressions=$(CURDIR)/fuzz/lsan.supp:print_suppressions=0

ASAN_QUICK_TARGETS := core_test io_test io_bad_input_test io_fuzz_regression_test
ASAN_QUICK_SUITES  := HashTest ProgressTest ProtoTextTest RngTest StatusTest ThreadPoolTest \
  BadFolderTest BadMatTest EdgeFrameTest FrameFolderTest NyuClassMappingTest NyuMatFailureTest \
  NyuMatFileTest NyuMatGenericTest NyuMatLayoutTest NyuMatReaderTest NyuMatWriterTest \
  NyuSplitsTest SunRgbdTest BrokenFolderTest FuzzRegressionTest
asan_space := $(subst ,, )
ASAN_QUICK_TESTS   := ^($(subst $(asan_space),|,$(strip $(ASAN_QUICK_SUITES))))\.

.PHONY: asan-deps asan-build test-asan test-asan-quick

asan-deps: deps
	$(call install-debs,asan-deps,$(ASAN_DEB_PACKAGES))

$(ASAN_BUILD_DIR)/CMakeCache.txt: | asan-deps
	CXX=$(ASAN_CXX) cmake -S . -B $(ASAN_BUILD_DIR) -DCMAKE_BUILD_TYPE=$(ASAN_BUILD_TYPE) \
	  -DCMAKE_CXX_FLAGS="$(ASAN_SANITIZE)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(ASAN_SANITIZE)" \
	  -DCMAKE_SHARED_LINKER_FLAGS="$(ASAN_SANITIZE)" \
	  -DHS_LONG_TEST_TIMEOUT=$(ASAN_LONG_TEST_TIMEOUT)

asan-build: asan-deps $(ASAN_BUILD_DIR)/CMakeCache.txt
	cmake --build $(ASAN_BUILD_DIR) -j $(JOBS) --target $(ASAN_TARGETS)

test-asan: asan-build
	cd $(ASAN_BUILD_DIR) && $(ASAN_ENV) \
	  ctest --output-on-failure -j $(JOBS) $(if $(ASAN_TESTS),-R '$(ASAN_TESTS)')

test-asan-quick:
	@$(MAKE) --no-print-directory test-asan ASAN_TARGETS="$(ASAN_QUICK_TARGETS)" \
	  ASAN_TESTS='$(ASAN_QUICK_TESTS)'
