#!/usr/bin/env bash
# Time the paper's whole experimental section on this machine: every preset, 10 seeds, the
# 5-rate grid, then the report (whose "Time and machine" section lists every population's
# training and test seconds and the presets it serves).
#
#   bash docs/bench-experiment.sh [OUT]                # default OUT: runs/bench-all
#   bash docs/bench-experiment.sh OUT per-preset       # each preset on its own, in OUT/<preset>
#
# Not a test: `all` takes about 20 minutes on a 2-vCPU machine, the presets one by one about
# as long again (see README, Results).
set -euo pipefail
out="${1:-runs/bench-all}"
mode="${2:-all}"
cargo build --release -p rs-train
bin="${CARGO_TARGET_DIR:-target}/release/rs-train"
if [ "$mode" = per-preset ]; then
    for preset in fig1 fig2 fig3 fig4 ablation; do
        start=$(date +%s)
        "$bin" experiment "$preset" --seeds 10 --out "$out/$preset" --quiet
        echo "experiment $preset --seeds 10: $(($(date +%s) - start)) s"
    done
    exit 0
fi
start=$(date +%s)
"$bin" experiment all --seeds 10 --out "$out" --quiet
trained=$(date +%s)
"$bin" report "$out" --out "$out/report" --quiet
done_at=$(date +%s)
echo "experiment all --seeds 10: $((trained - start)) s; report: $((done_at - trained)) s"
echo "per population: $out/report/report.md (section 'Time and machine')"
