# Experiments, run from the repository root: make -C experiments real-frames
BIN   ?= ../build/bin
CACHE ?= ../cache

.PHONY: demo real-frames
demo real-frames:
	$(BIN)/hs-import --experiment $@/experiment.pbtxt --cache $(CACHE)
