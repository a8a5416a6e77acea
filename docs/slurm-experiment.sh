#!/usr/bin/env bash
# Run a preset of the paper's experiments as a Slurm job array: one shard per array task.
#
#   sbatch --array=1-8 docs/slurm-experiment.sh all
#
# Every task trains its deterministic slice of the job list (`--shard I/N`) into its own
# directory. A task that is killed (time limit, preemption) can simply be submitted again:
# finished populations are skipped and unfinished ones resume from their last checkpoint.
#SBATCH --job-name=exptd
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=runs/slurm/%x-%A_%a.out
set -euo pipefail
preset="${1:-all}"
shards="${SLURM_ARRAY_TASK_COUNT:?submit with --array=1-N}"
shard="${SLURM_ARRAY_TASK_ID:?submit with --array=1-N}"
mkdir -p runs/slurm
cargo build --release -p rs-train
"${CARGO_TARGET_DIR:-target}/release/rs-train" experiment "$preset" --seeds 10 --workers "${SLURM_CPUS_PER_TASK:-1}" \
    --shard "${shard}/${shards}" --out "runs/${preset}/shard-${shard}-of-${shards}" --quiet
# When every task has finished, merge the shards (a missing or unfinished one is refused):
#
#   target/release/rs-train report runs/all/shard-*-of-8 --out runs/all/report
