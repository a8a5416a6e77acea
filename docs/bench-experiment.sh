#!/usr/bin/env bash
# Time the paper's whole experimental section on this machine: every preset, 10 seeds, the
# 5-rate grid, then the report (whose "Time and machine" section lists every population's
# training and test seconds and the presets it serves).
#
#   bash docs/bench-experiment.sh [OUT]        # default OUT: runs/bench-all
#
# Not a test: it takes about an hour on a 2-vCPU machine (see README, Results).
set -euo pipefail
out="${1:-runs/bench-all}"
cargo build --release -p rs-train
start=$(date +%s)
target/release/rs-train experiment all --seeds 10 --out "$out" --quiet
trained=$(date +%s)
target/release/rs-train report "$out" --out "$out/report" --quiet
done_at=$(date +%s)
echo "experiment all --seeds 10: $((trained - start)) s; report: $((done_at - trained)) s"
echo "per population: $out/report/report.md (section 'Time and machine')"
