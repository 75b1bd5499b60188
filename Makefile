# holiscene — top-level entry points. Wraps CMake (build in build/, Release by default).
#   make deps    install the Debian packages the project needs (no-op when present)
#   make         build everything
#   make tools   build the executables only (what the experiments need)
#   make test    build, then run every test (output shown on failure)
#   make bench   build, then run the benchmarks (store, hashing, whole-stage timings)
#   make demo    run the main job on the built-in data, through the report (see README)
#   make paper   the paper's experiments on the NYU-sized synthetic data (nyu-like)
#   make real-frames / real-sunrgbd   the small real sets, with the models of paper
#   make nyuv2 NYU_MAT=... NYU_SPLITS=...   the real NYU Depth v2 labeled set
#   make sunrgbd SUNRGBD_DIR=...            a SUN RGB-D folder, with the models of paper
#   make status EXP=NAME                    what an experiment's make would run
#   make clean   remove build/ (the cache and out/ are kept)
# The experiments' stages are make rules (experiments/experiment.mk): `make -j2 paper` runs
# independent stages at once; the store decides what is done, so a rerun does only what changed.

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
  libmatio-dev libhdf5-dev zlib1g-dev \
  nlohmann-json3-dev \
  libgtest-dev libgmock-dev libbenchmark-dev \
  chromium fonts-dejavu-core \
# chromium + a font: the report's test renders report.html in a real (headless) browser.

.PHONY: all deps build tools test bench demo paper nyu-like real-frames real-sunrgbd nyuv2 sunrgbd \
        status clean configure

all: build

# $(call install-debs,RULE,PACKAGES): installs the Debian packages not installed yet (apt-get as
# root, else through sudo). The deps rules of mk/*.mk use it too.
define install-debs
	@missing=$$(for p in $(2); do \
	    dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed' || echo $$p; \
	  done); \
	if [ -n "$$missing" ]; then \
	  echo "make $(1): installing:" $$missing; \
	  SUDO=$$( [ "$$(id -u)" -eq 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi
endef

deps:
	$(call install-debs,deps,$(DEB_PACKAGES))

$(BUILD_DIR)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE)

configure: deps $(BUILD_DIR)/CMakeCache.txt

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

# The executables alone (what an experiment runs): the tests and benchmarks wait for make test /
# make bench.
tools: configure
	cmake --build $(BUILD_DIR) -j $(JOBS) --target hs_tools

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

bench: build bench-deps
	bench/run.sh $(BUILD_DIR)

# An experiment's rules, run by a sub-make (two stages at once unless -j says otherwise).
EXPERIMENT = $(MAKE) --no-print-directory $(if $(filter -j%,$(MAKEFLAGS)),,-j$(JOBS)) \
  -f experiments/experiment.mk BIN=$(BUILD_DIR)/bin CACHE=$(CACHE)
PAPER_MODELS = $(EXPERIMENT) EXP=nyu-like SYNTH=configs/synth/nyu-like.pbtxt models

demo: tools
	@$(EXPERIMENT) EXP=demo SYNTH=configs/synth/demo.pbtxt SHOW="000001 000040 000100" all
	@experiments/demo/done.sh

paper nyu-like: tools
	@$(EXPERIMENT) EXP=nyu-like SYNTH=configs/synth/nyu-like.pbtxt all

real-frames: tools
	@$(PAPER_MODELS)
	@$(EXPERIMENT) EXP=real-frames SHOW="nyu0001 nyu0002 nyu0009" all
real-sunrgbd: tools
	@$(PAPER_MODELS)
	@$(EXPERIMENT) EXP=real-sunrgbd SHOW="000001 000002" all

# The real NYU Depth v2 labeled set: the files are linked under data/nyuv2, where
# experiments/nyuv2 reads them. NYU_ROTATIONS: camera_rotations_NYU.txt (the layout's truth).
NYU_ROTATIONS ?= ../shared/data/real/nyuv2-meta/camera_rotations_NYU.txt
ifneq ($(filter nyuv2,$(MAKECMDGOALS)),)
  $(foreach v,NYU_MAT NYU_SPLITS NYU_ROTATIONS,\
    $(if $($(v)),,$(error make nyuv2: set $(v) (make nyuv2 NYU_MAT=nyu_depth_v2_labeled.mat NYU_SPLITS=splits.mat)))\
    $(if $(wildcard $($(v))),,$(error make nyuv2: $(v)=$($(v)): no such file)))
endif
nyuv2: tools
	@mkdir -p data/nyuv2
	@ln -sf "$$(realpath "$(NYU_MAT)")" data/nyuv2/nyu_depth_v2_labeled.mat
	@ln -sf "$$(realpath "$(NYU_SPLITS)")" data/nyuv2/splits.mat
	@ln -sf "$$(realpath "$(NYU_ROTATIONS)")" data/nyuv2/camera_rotations_NYU.txt
	@$(EXPERIMENT) EXP=nyuv2 all

# A SUN RGB-D folder (image/, depth/, calib/, label/ as ../shared/data/real/sunrgbd-frames),
# linked as data/sunrgbd; every frame is a test frame, the models are paper's.
ifneq ($(filter sunrgbd,$(MAKECMDGOALS)),)
  $(if $(SUNRGBD_DIR),,$(error make sunrgbd: set SUNRGBD_DIR (a folder with image/ depth/ calib/ label/)))
  $(if $(wildcard $(SUNRGBD_DIR)/calib),,$(error make sunrgbd: SUNRGBD_DIR=$(SUNRGBD_DIR): no calib/ folder there (not the SUN RGB-D layout)))
endif
sunrgbd: tools
	@mkdir -p data && ln -sfn "$$(realpath "$(SUNRGBD_DIR)")" data/sunrgbd
	@$(PAPER_MODELS)
	@$(EXPERIMENT) EXP=sunrgbd SHOW= all

# The pieces of their own: bench-deps (mk/bench.mk), fuzz (mk/fuzz.mk), test-asan (mk/asan.mk),
# test-slurm (mk/slurm.mk).
include $(wildcard mk/*.mk)

EXP ?= demo
status: tools
	@$(EXPERIMENT) EXP=$(EXP) status

clean:
	rm -rf $(BUILD_DIR)
