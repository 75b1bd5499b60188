#!/usr/bin/env bash
# make test-slurm: a real one-node Slurm cluster on this machine, the demo run through it
# sharded 4 ways, and the merged store compared with a plain local run's, byte for byte.
#   experiments/slurm/test-cluster.sh BUILD_DIR
# Needs root (munged and slurmd run as root here) and Debian's slurm-wlm and munge (make
# slurm-deps). Everything lives in a fresh directory (TEST_SLURM_DIR, default /tmp/hs-slurm.XXXX):
# the munge key and socket, slurm.conf (ports 16817/16818, so a real Slurm on the machine is
# left alone), the daemons' state and logs, the two stores, the bundles; the daemons are stopped
# on exit. Steps:
#   1. munged, slurmctld and slurmd started; the node must come up idle;
#   2. experiments/slurm/submit.sh demo 4: 6 job arrays of 4 tasks and 6 merge jobs;
#   3. the same experiment run locally by experiments/experiment.mk into a store of its own;
#   4. every job COMPLETED, and `hs-cache diff` of the local store against the merged bundles
#      imported into an empty store: the same keys, every value byte-equal, every manifest
#      saying the same (stage, config, inputs, items, complete).
# Environment: TEST_SLURM_EXP (demo), TEST_SLURM_SHARDS (4), TEST_SLURM_TIMEOUT (seconds, 5400).
set -euo pipefail
build=${1:-build}
bin=$(cd "$build/bin" && pwd)
exp=${TEST_SLURM_EXP:-demo}
shards=${TEST_SLURM_SHARDS:-4}
timeout=${TEST_SLURM_TIMEOUT:-5400}
synth="configs/synth/$exp.pbtxt"
[ "$(id -u)" -eq 0 ] || { echo "test-slurm: needs root (it starts munged and slurmd)" >&2; exit 2; }
for t in munged slurmctld slurmd sbatch squeue scontrol sinfo; do
  command -v "$t" >/dev/null || { echo "test-slurm: $t not found: make slurm-deps" >&2; exit 2; }
done
root=${TEST_SLURM_DIR:-$(mktemp -d /tmp/hs-slurm.XXXXXX)}
mkdir -p "$root"/{state,spool,work,munge}
chmod 700 "$root" "$root/munge"
echo "test-slurm: in $root"
start=$(date +%s)

pids=()
cleanup() {
  [ -f "$root/slurmd.pid" ] && kill "$(cat "$root/slurmd.pid")" 2>/dev/null || true
  [ -f "$root/slurmctld.pid" ] && kill "$(cat "$root/slurmctld.pid")" 2>/dev/null || true
  [ -f "$root/munge/munged.pid" ] && kill "$(cat "$root/munge/munged.pid")" 2>/dev/null || true
}
trap cleanup EXIT

# 1. munge and slurm.
dd if=/dev/urandom of="$root/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$root/munge/munge.key"
munged --force --socket="$root/munge/munge.socket" --key-file="$root/munge/munge.key" \
  --pid-file="$root/munge/munged.pid" --log-file="$root/munge/munged.log" \
  --seed-file="$root/munge/munged.seed"
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
export SLURM_CONF="$root/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=hstest
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$root/munge/munge.socket
StateSaveLocation=$root/state
SlurmdSpoolDir=$root/spool
SlurmctldPidFile=$root/slurmctld.pid
SlurmdPidFile=$root/slurmd.pid
SlurmctldLogFile=$root/slurmctld.log
SlurmdLogFile=$root/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
DependencyParameters=kill_invalid_depend
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MinJobAge=86400
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
  state=$(sinfo -h -o %T 2>/dev/null | head -1 || true)
  [ "$state" = idle ] && break
  sleep 1
done
if [ "$state" != idle ]; then
  echo "test-slurm: the node did not come up idle (state '${state:-none}'):" >&2
  tail -n 20 "$root/slurmctld.log" "$root/slurmd.log" >&2 || true
  exit 1
fi
echo "test-slurm: one-node cluster up: $(sinfo -h -o '%P %D %c %T')"

# 2. The sharded run (its report into the test's own out/).
BIN="$bin" SYNTH="$synth" HS_OUT="$root/out-slurm" HS_LOCAL_DIR="$root" \
  experiments/slurm/submit.sh "$exp" "$shards" "$root/work"
last=$(cat "$root/work/last-job")

# 3. The plain local run meanwhile (the cluster's tasks share the cores with it).
local_start=$(date +%s)
make --no-print-directory -f experiments/experiment.mk EXP="$exp" BIN="$bin" \
  CACHE="$root/local" OUT="$root/out-local" SHOW= report > "$root/local.log" 2>&1 || {
  echo "test-slurm: the local run failed:" >&2; tail -n 30 "$root/local.log" >&2; exit 1; }
echo "test-slurm: local run done in $(( $(date +%s) - local_start )) s"

# 4. Wait for the chain, then compare.
while [ -n "$(squeue -h -o %i 2>/dev/null)" ]; do
  if [ $(( $(date +%s) - start )) -gt "$timeout" ]; then
    echo "test-slurm: still running after $timeout s:" >&2; squeue >&2; exit 1
  fi
  sleep 5
done
failed=0
while read -r name id; do
  states=$(scontrol show job "$id" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | sort | uniq -c | xargs)
  echo "test-slurm: $name job $id: $states"
  [[ "$states" =~ ^[0-9]+\ COMPLETED$ ]] || failed=1
done < "$root/work/jobs.txt"
if [ $failed -ne 0 ]; then
  echo "test-slurm: a job did not complete; its log:" >&2
  for f in "$root"/work/logs/*.out; do
    grep -q -i "error\|failed" "$f" && { echo "== $f" >&2; tail -n 15 "$f" >&2; }
  done
  exit 1
fi
"$bin/hs-cache" --cache "$root/merged" import "$root/work/merged" > /dev/null
"$bin/hs-cache" diff "$root/local" "$root/merged"
echo "test-slurm: passed in $(( $(date +%s) - start )) s (slurm chain: job $last)"
