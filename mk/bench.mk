# Debian packages that only `make bench` needs: the libraries its comparison rows measure
# against. Linked by bench tools only (bench/CMakeLists.txt skips them when absent), never by the
# pipeline. Included by the top-level Makefile; `bench` depends on `bench-deps`.
#   libboost-graph-dev   boykov_kolmogorov_max_flow, against our max-flow on CPMC's graphs
#   libsuitesparse-dev   CHOLMOD, against Eigen's sparse Cholesky on the spectral cue's matrices
# (libsvm and liblinear, the superpixel classifier's comparison, are pipeline packages: make deps.)
BENCH_DEB_PACKAGES := \
  libboost-graph-dev \
  libsuitesparse-dev \

.PHONY: bench-deps

# `make bench` installs its packages before the build is configured, so that the bench tools
# that need them are built in the same run (the Makefile's bench: build bench-deps alone would
# configure first, or both at once under -j).
ifneq ($(filter bench,$(MAKECMDGOALS)),)
configure: | bench-deps
endif

# An existing build tree was configured without them, maybe: CMake looks again (cheap; nothing
# is rebuilt unless the configuration changed).
bench-deps:
	$(call install-debs,bench-deps,$(BENCH_DEB_PACKAGES))
	@if [ -f $(BUILD_DIR)/CMakeCache.txt ]; then cmake -S . -B $(BUILD_DIR) > /dev/null; fi
