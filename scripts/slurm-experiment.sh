#!/usr/bin/env bash
# Run a preset of the paper's experiments as two Slurm job arrays, one shard per array task:
# the tuning stage (tuning seeds × the rate grid), then the evaluation stage (evaluation seeds
# at the rates chosen on every shard's tuning agents).
#
#   cargo build --release -p rs-train                  # once, before submitting
#   tune=$(sbatch --parsable --array=1-8 scripts/slurm-experiment.sh all tune)
#   sbatch --array=1-8 --dependency=afterok:$tune scripts/slurm-experiment.sh all eval
#
# (from the repository's root). Every task trains its deterministic slice of the stage's job
# list (`--shard I/N`) into its own directory, runs/PRESET/shard-I-of-N; an evaluation task
# reads every shard's tuning (`--tuned runs/PRESET/shard-*-of-N`). The tasks do not build: eight tasks compiling Burn at
# once would each take a quarter of an hour; the script uses $EXPTD_BIN, else the release
# binary under ${CARGO_TARGET_DIR:-target}, and stops with a message if there is none.
#
# Preemption and time limits: Slurm sends SIGTERM two minutes before the limit (--signal) and
# on preemption; the script forwards it to rs-train, which writes a checkpoint and exits 143,
# and the task puts itself back in the queue (--requeue). A requeued task runs the same
# command, which skips finished populations and resumes the others from their checkpoints.
# Any task can also simply be submitted again.
#
# The log goes to the submission directory (Slurm opens it before the script runs, so it
# cannot be in a directory the script would make).
#SBATCH --job-name=exptd
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=exptd-%A_%a.out
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
set -euo pipefail
preset="${1:-all}"
stage="${2:?give the stage: tune, then eval}"
case "$stage" in
    tune|eval) ;;
    *) echo "stage must be tune or eval, not '$stage'" >&2; exit 2 ;;
esac
seeds="${EXPTD_SEEDS:-10}"
eval_seeds="${EXPTD_EVAL_SEEDS:-30,cartpole=120}"
shards="${SLURM_ARRAY_TASK_COUNT:?submit with --array=1-N}"
shard="${SLURM_ARRAY_TASK_ID:?submit with --array=1-N}"
bin="${EXPTD_BIN:-${CARGO_TARGET_DIR:-target}/release/rs-train}"
if [ ! -x "$bin" ]; then
    echo "no rs-train binary at $bin: run 'cargo build --release -p rs-train' before sbatch, or set EXPTD_BIN" >&2
    exit 2
fi
out="runs/${preset}/shard-${shard}-of-${shards}"
tuned=()
if [ "$stage" = eval ]; then
    for i in $(seq 1 "$shards"); do
        tuned+=("runs/${preset}/shard-${i}-of-${shards}")
    done
    tuned=(--tuned "${tuned[@]}")
fi
# shellcheck disable=SC2086 # EXPTD_ARGS holds extra flags, split on purpose
"$bin" experiment "$preset" --seeds "$seeds" --eval-seeds "$eval_seeds" \
    --workers "${SLURM_CPUS_PER_TASK:-1}" --shard "${shard}/${shards}" --stage "$stage" \
    "${tuned[@]}" --out "$out" --quiet ${EXPTD_ARGS:-} &
pid=$!
# bash runs a trap only once `wait` returns, so the trap forwards the signal and the script
# waits again for rs-train to finish its checkpoint (a zombie still answers kill -0).
trap 'kill -TERM "$pid" 2>/dev/null || true' TERM HUP
set +e
wait "$pid"
status=$?
if [ "$status" -gt 128 ] && kill -0 "$pid" 2>/dev/null; then
    wait "$pid"
    status=$?
fi
set -e
if [ "$status" -eq 143 ] || [ "$status" -eq 129 ]; then
    echo "shard ${shard}/${shards} ($stage): stopped by a signal, checkpoint written; requeueing" >&2
    scontrol requeue "${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}_${shard}" || true
fi
exit "$status"
# When every task of both stages has finished, merge the shards (a missing or unfinished one
# is refused):
#
#   target/release/rs-train report runs/all/shard-*-of-8 --out runs/all/report
