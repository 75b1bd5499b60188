# make test-slurm: the demo sharded 4 ways through a real one-node Slurm cluster started on
# this machine (experiments/slurm/test-cluster.sh; needs root), compared with a local run.
# make slurm-deps: Debian's Slurm (slurmctld, slurmd, the clients) and munge, for that test.
SLURM_DEB_PACKAGES := slurm-wlm munge

.PHONY: slurm-deps test-slurm

slurm-deps:
	$(call install-debs,slurm-deps,$(SLURM_DEB_PACKAGES))

test-slurm: build slurm-deps
	experiments/slurm/test-cluster.sh $(BUILD_DIR)
