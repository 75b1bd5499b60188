# libFuzzer targets of fuzz/ (the readers of untrusted bytes), built by clang with ASan + UBSan in
# their own build folder (HS_FUZZ=ON: only schemas, lib/core, lib/store, lib/io and fuzz/).
# Included by the top-level Makefile.
#   make fuzz-deps   the Debian packages of the fuzz build (no-op when present)
#   make fuzz        build, then run every target for FUZZ_SECONDS (default 300) one after the
#                    other; a crash, UBSan report, leak, timeout or OOM fails it (exit status 1)
#   make fuzz-ci     the same for FUZZ_CI_SECONDS (default 20) a target, for CI, with a fixed
#                    seed (FUZZ_CI_SEED, default 1): a commit's CI explores the same inputs
#                    each time, so its verdict repeats; `make fuzz` draws a new seed each run
#                    (FUZZ_SEED=N fixes it) and is the one that explores
#   make fuzz FUZZ_TARGETS="png envelope"    some targets only (names: fuzz/fuzz_NAME.cc)
# The corpus grows in $(FUZZ_BUILD_DIR)/fuzz/corpus/NAME across runs; a failing input is left in
# $(FUZZ_BUILD_DIR)/fuzz/crashes/NAME/ and each target's log in $(FUZZ_BUILD_DIR)/fuzz/logs/.
# A crash found becomes a regression input in fuzz/corpus/NAME/ (run first by every later run)
# and a test in tests/io/fuzz_regression_test.cc.
#   clang                the compiler (libFuzzer is clang's -fsanitize=fuzzer)
#   libclang-rt-14-dev   clang's runtimes: libclang_rt.fuzzer, .asan, .ubsan (bookworm's clang
#                        only recommends it, and deps install without recommends)
FUZZ_DEB_PACKAGES := \
  clang \
  libclang-rt-14-dev \

FUZZ_BUILD_DIR  ?= build-fuzz
FUZZ_SECONDS    ?= 300
FUZZ_CI_SECONDS ?= 20
FUZZ_CI_SEED    ?= 1
FUZZ_SEED       ?= 0
FUZZ_TARGETS    ?=

.PHONY: fuzz-deps fuzz-build fuzz fuzz-ci

fuzz-deps: deps
	$(call install-debs,fuzz-deps,$(FUZZ_DEB_PACKAGES))

$(FUZZ_BUILD_DIR)/CMakeCache.txt: | fuzz-deps
	CC=clang CXX=clang++ cmake -S . -B $(FUZZ_BUILD_DIR) -DHS_FUZZ=ON \
	  -DCMAKE_BUILD_TYPE=RelWithDebInfo

fuzz-build: fuzz-deps $(FUZZ_BUILD_DIR)/CMakeCache.txt
	cmake --build $(FUZZ_BUILD_DIR) -j $(JOBS)

fuzz: fuzz-build
	FUZZ_SEED=$(FUZZ_SEED) fuzz/run.sh $(FUZZ_BUILD_DIR) $(FUZZ_SECONDS) $(FUZZ_TARGETS)

fuzz-ci: fuzz-build
	FUZZ_SEED=$(FUZZ_CI_SEED) fuzz/run.sh $(FUZZ_BUILD_DIR) $(FUZZ_CI_SECONDS) $(FUZZ_TARGETS)
