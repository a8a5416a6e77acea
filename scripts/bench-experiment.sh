#!/usr/bin/env bash
# Time the paper's whole experimental section on this machine with the project's protocol:
# every preset, 10 tuning seeds × the 7-rate grid, then the evaluation seeds (30; Cart-Pole
# 120) at the chosen rates (and Figs 1 and 4 under perturbed physics), then the report (whose
# "Time and machine" section lists every population's training
# and test seconds). Prints the wall time of each part, the peak memory (maximum resident
# set size, from GNU time) of the experiment's largest process, and (for `all`) the peak of all
# its processes together, sampled.
#
#   bash scripts/bench-experiment.sh [OUT]                # default OUT: runs/bench-all
#   bash scripts/bench-experiment.sh OUT per-preset       # each preset on its own, in OUT/<preset>
#   bash scripts/bench-experiment.sh OUT all ARGS...      # ARGS passed to `experiment`, e.g. the
#       5-rate protocol: --lrs 0.0001,0.0003,0.0005,0.0007,0.001 --eval-seeds 30
#
# It times $EXPTD_BIN where that is set (e.g. the rs-train that `cargo test --workspace
# --release` built, as .ci/run passes it to slurm-test.sh), else it builds one with `cargo build
# --release -p rs-train` (whose feature set differs from the test build's, so that build
# compiles Burn once more).
#
# Not a test: `all` takes 40–55 minutes on a 2-vCPU machine (see results/README.md).
set -euo pipefail
out="${1:-runs/bench-all}"
mode="${2:-all}"
shift $(($# < 2 ? $# : 2))
extra=("$@")
if [ -n "${EXPTD_BIN:-}" ]; then
    bin="$EXPTD_BIN"
    if [ ! -x "$bin" ]; then
        echo "EXPTD_BIN=$bin is not an executable file" >&2
        exit 2
    fi
else
    cargo build --release -p rs-train
    bin="${CARGO_TARGET_DIR:-target}/release/rs-train"
fi
timed=()
if [ -x /usr/bin/time ]; then
    timed=(/usr/bin/time -f "peak memory (max RSS): %M KiB")
fi
if [ "$mode" = per-preset ]; then
    for preset in fig1 fig2 fig3 fig4 ablation; do
        start=$(date +%s)
        "${timed[@]}" "$bin" experiment "$preset" --out "$out/$preset" --quiet "${extra[@]}"
        echo "experiment $preset: $(($(date +%s) - start)) s"
    done
    exit 0
fi
# The largest sum of the resident set sizes (KiB) of process $1 and its descendants (with
# several workers, the experiment's child processes), sampled every half second until it exits.
tree_peak() {
    local max=0 sum state
    # (an exited process stays a zombie until this script waits for it)
    while state=$(ps -o stat= -p "$1") && [ "${state#Z}" = "$state" ]; do
        sum=$(ps -e -o pid=,ppid=,rss= | awk -v root="$1" '
            { parent[$1] = $2; rss[$1] = $3 }
            END { for (p in parent) { q = p; while (q > 1 && q != root) q = parent[q];
                                      if (q == root) total += rss[p] }
                  print total + 0 }')
        if [ "$sum" -gt "$max" ]; then max=$sum; fi
        sleep 0.5
    done
    echo "$max"
}
start=$(date +%s)
"${timed[@]}" "$bin" experiment all --out "$out" --quiet "${extra[@]}" &
experiment=$!
peak=$(tree_peak "$experiment")
wait "$experiment"
trained=$(date +%s)
echo "peak memory of all the experiment's processes together (RSS sampled every 0.5 s): $peak KiB"
"$bin" report "$out" --out "$out/report" --published results/published-code/runs.jsonl --quiet
done_at=$(date +%s)
echo "experiment all ${extra[*]:-(10 tuning seeds x 7 rates, 30 evaluation seeds, Cart-Pole 120)}: $((trained - start)) s; report: $((done_at - trained)) s"
echo "per population: $out/report/report.md (section 'Time and machine')"
