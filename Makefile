# holiscene — top-level entry points. Wraps CMake (build in build/, Release by default).
#   make deps    install the Debian packages the project needs (no-op when present)
#   make         build everything
#   make test    build, then run every test (output shown on failure)
#   make bench   build, then run the benchmarks (store, hashing, whole-stage timings)
#   make demo    run the main job on the built-in data (see README)
#   make clean   remove build/ (the cache and out/ are kept)

BUILD_DIR  ?= build
BUILD_TYPE ?= Release
JOBS       ?= $(shell nproc)
CACHE      ?= $(CURDIR)/cache

# Debian packages, one per line of need. Add here, and name why in the change that adds one.
DEB_PACKAGES := \
  build-essential cmake pkg-config \
  liblmdb-dev \
  libprotobuf-dev protobuf-compiler \
  libxxhash-dev \
  libcli11-dev \
  libspdlog-dev libfmt-dev \
  libopencv-dev \
  libeigen3-dev \
  libsvm-dev \
  liblinear-dev \
  libceres-dev \
  libmatio-dev libhdf5-dev \
  nlohmann-json3-dev \
  libgtest-dev libgmock-dev libbenchmark-dev \

.PHONY: all deps build test bench demo nyu-like real-frames real-sunrgbd clean configure

all: build

deps:
	@missing=$$(for p in $(DEB_PACKAGES); do \
	    dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed' || echo $$p; \
	  done); \
	if [ -n "$$missing" ]; then \
	  echo "make deps: installing:" $$missing; \
	  SUDO=$$( [ "$$(id -u)" -eq 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(BUILD_DIR)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE)

configure: deps $(BUILD_DIR)/CMakeCache.txt

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

bench: build
	bench/run.sh $(BUILD_DIR)

demo: build
	HS_CACHE=$(CACHE) experiments/demo/run.sh $(BUILD_DIR)

# One target per experiment under experiments/ (experiments/run.sh runs its stages in order).
nyu-like: build
	HS_CACHE=$(CACHE) SYNTH=configs/synth/nyu-like.pbtxt experiments/run.sh $@ $(BUILD_DIR)
real-frames: build
	HS_CACHE=$(CACHE) SHOW="nyu0001 nyu0002 nyu0009" experiments/run.sh $@ $(BUILD_DIR)
real-sunrgbd: build
	HS_CACHE=$(CACHE) SHOW="000001 000002" experiments/run.sh $@ $(BUILD_DIR)

clean:
	rm -rf $(BUILD_DIR)
