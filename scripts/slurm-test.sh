#!/usr/bin/env bash
# Run scripts/slurm-experiment.sh under a real, single-node Slurm on this machine and check that
# the sharded run merges to the same report as an unsharded one.
#
#   sudo bash scripts/slurm-test.sh            # as root on a Debian machine; a few minutes
#
# What it does: installs Debian's slurm-wlm and munge if they are missing, starts munged,
# slurmctld and slurmd with a minimal configuration in a temporary directory (one node: this
# machine, no cgroups, no accounting), builds rs-train, submits the tiny fig1 preset's tuning
# stage as a 2-task array from a copy of the repository (`sbatch --wait`) and then its
# evaluation stage as a second 2-task array, merges the two shards with
# `rs-train report`, trains the same preset unsharded, and compares the two report.json
# files byte for byte. Then it preempts a running task with SIGTERM (`scancel --signal`) and
# checks that the task checkpointed and put itself back in the queue. The daemons are stopped at
# the end. Exit 0 means every check passed.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
if [ "$(id -u)" -ne 0 ]; then
    echo "run as root: it installs and starts Slurm" >&2
    exit 2
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
work="$(mktemp -d /tmp/exptd-slurm.XXXXXX)"
host="$(hostname -s)"
export SLURM_CONF="$work/slurm.conf"
mkdir -p "$work/state" "$work/spool" "$work/log"
cat > "$SLURM_CONF" <<CONF
ClusterName=exptd-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
NodeName=$host CPUs=$(nproc) RealMemory=4096 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
cleanup() {
    scancel --user=root >/dev/null 2>&1 || true
    [ -f "$work/slurmd.pid" ] && kill "$(cat "$work/slurmd.pid")" 2>/dev/null || true
    [ -f "$work/slurmctld.pid" ] && kill "$(cat "$work/slurmctld.pid")" 2>/dev/null || true
    [ -n "${munge_pid:-}" ] && kill "$munge_pid" 2>/dev/null || true
}
trap cleanup EXIT
if ! pgrep -x munged >/dev/null; then
    [ -s /etc/munge/munge.key ] || mungekey --create --force >/dev/null
    mkdir -p /run/munge && chown munge:munge /run/munge
    runuser -u munge -- /usr/sbin/munged --force
    munge_pid="$(pgrep -x munged)"
fi
slurmctld -c -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
    sinfo -h -o %T 2>/dev/null | grep -q idle && break
    sleep 1
done
sinfo -h -o %T | grep -q idle || { echo "slurm did not come up; logs in $work/log" >&2; exit 1; }

# A built binary (EXPTD_BIN, as .ci/run passes the one its tests built), else build one.
if [ -n "${EXPTD_BIN:-}" ] && [ -x "$EXPTD_BIN" ]; then
    bin="$EXPTD_BIN"
else
    cargo build --release -p rs-train --manifest-path "$repo/Cargo.toml" -q
    bin="${CARGO_TARGET_DIR:-$repo/target}/release/rs-train"
fi
export EXPTD_BIN="$bin" EXPTD_SEEDS=2 EXPTD_EVAL_SEEDS=2
export EXPTD_ARGS="--lrs 3e-4,7e-4 --episodes 5 --eval-episodes 3 --perturb-episodes 3"
# A copy of the script's directory layout: the array writes runs/ where it is submitted.
sub="$work/submit"
mkdir -p "$sub/scripts"
cp "$repo/scripts/slurm-experiment.sh" "$sub/scripts/"
cd "$sub"

echo "== the tiny fig1 preset: a 2-task array per stage"
sbatch --wait --array=1-2 --cpus-per-task=1 --mem=100M scripts/slurm-experiment.sh fig1 tune
for i in 1 2; do
    grep -q . "runs/fig1/shard-$i-of-2/jobs.json"
done
sbatch --wait --array=1-2 --cpus-per-task=1 --mem=100M scripts/slurm-experiment.sh fig1 eval
for i in 1 2; do
    grep -q . "runs/fig1/shard-$i-of-2/jobs-eval.json"
done
"$bin" report runs/fig1/shard-1-of-2 runs/fig1/shard-2-of-2 --out "$work/sharded" --quiet
# shellcheck disable=SC2086
"$bin" experiment fig1 --seeds 2 --eval-seeds 2 $EXPTD_ARGS --out "$work/whole" --quiet
"$bin" report "$work/whole" --out "$work/whole-report" --quiet
cmp "$work/sharded/report.json" "$work/whole-report/report.json"
echo "sharded report.json == unsharded report.json"

echo "== preemption: SIGTERM to a running task, which checkpoints and requeues itself"
export EXPTD_ARGS="--lrs 7e-4 --episodes 100000 --eval-episodes 3"
export EXPTD_SEEDS=1
job="$(sbatch --parsable --array=1-1 --cpus-per-task=1 --mem=100M scripts/slurm-experiment.sh fig3 tune)"
pop=""
for _ in $(seq 120); do
    pop="$(find runs/fig3/shard-1-of-1 -maxdepth 1 -name 'pop-*' 2>/dev/null | head -1 || true)"
    [ -n "$pop" ] && [ -s "$pop/metrics.csv" ] && [ "$(wc -l < "$pop/metrics.csv")" -gt 20 ] && break
    sleep 1
done
[ -n "$pop" ] || { echo "the task did not start" >&2; exit 1; }
scancel --batch --signal=TERM "${job}_1"
for _ in $(seq 120); do
    [ -f "$pop/checkpoints/latest" ] && grep -q "requeueing" "exptd-${job}_1.out" 2>/dev/null && break
    sleep 1
done
grep -q "requeueing" "exptd-${job}_1.out" || { echo "no requeue; log:" >&2; cat "exptd-${job}_1.out" >&2; exit 1; }
[ -f "$pop/checkpoints/latest" ] || { echo "no checkpoint" >&2; exit 1; }
echo "the task wrote $(cat "$pop/checkpoints/latest") and requeued itself"
# Back in the queue (Slurm holds a requeued job back for a while before it may start again).
state="$(squeue -h -j "$job" -o '%T %r' | head -1 || true)"
case "$state" in
    PENDING*|RUNNING*|CONFIGURING*) echo "the task is back in the queue: $state" ;;
    *) echo "the requeued task is not in the queue (state: '$state')" >&2; exit 1 ;;
esac
scancel "$job"
echo "slurm test passed"
