#!/usr/bin/env bash
# Run the published code (MavridisChristos/RiskSensitiveRL: rsrl.py and its run scripts at
# ea1378e..ae02430) unmodified, one process per run, and append one JSON line per finished run.
#
#   bash scripts/published-code.sh CODE_DIR OUT.jsonl [--jobs N] [RUN ...]
#
# CODE_DIR is a checkout of the repository or a directory holding rsrl.py. RUN is
# game:beta:lr:seed; without any, the 60 runs of the comparison in results/published-code/:
# Cart-Pole beta in {0, 0.001, -0.001} and Acrobot beta in {0, -0.01, 0.1}, lr 7e-4, seeds 0-9.
# Runs already in OUT.jsonl are skipped, so an interrupted sweep continues where it stopped.
# The venv (every version pinned: torch 2.15.0, gym 0.26.2, numpy 1.26.4, matplotlib 3.9.4; a
# run reproduces only with the same torch build on the same kind of CPU) is made once under
# ${EXPTD_PUBLISHED_VENV:-$HOME/.cache/exptd-published/venv}, and made again where its
# versions are not these. Each JSON line records the versions, the CPU model, torch's CPU
# capability (the kernels it dispatches to) and its thread count.
set -euo pipefail
usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[ $# -ge 2 ] || usage
code=$1 out=$2
shift 2
jobs=2
runs=()
while [ $# -gt 0 ]; do
    case $1 in
        --jobs) [ $# -ge 2 ] || usage; jobs=$2; shift 2 ;;
        -h|--help) usage ;;
        *:*:*:*) runs+=("$1"); shift ;;
        *) echo "published-code.sh: not a run (game:beta:lr:seed): $1" >&2; exit 2 ;;
    esac
done
[ -f "$code/rsrl.py" ] || { echo "published-code.sh: no rsrl.py in $code" >&2; exit 2; }
case $jobs in ''|*[!0-9]*|0) echo "published-code.sh: --jobs wants a positive integer" >&2; exit 2 ;; esac
if [ ${#runs[@]} -eq 0 ]; then
    for s in 0 1 2 3 4 5 6 7 8 9; do
        for b in 0 0.001 -0.001; do runs+=("cartpole:$b:0.0007:$s"); done
        for b in 0 -0.01 0.1; do runs+=("acrobot:$b:0.0007:$s"); done
    done
fi

here=$(cd "$(dirname "$0")" && pwd)
venv=${EXPTD_PUBLISHED_VENV:-$HOME/.cache/exptd-published/venv}
pins=(torch==2.15.0 gym==0.26.2 numpy==1.26.4 matplotlib==3.9.4)
pinned() {
    "$venv/bin/python" - "${pins[@]}" <<'PY' 2>/dev/null
import sys
from importlib.metadata import version
sys.exit(0 if all(version(p.split("==")[0]) == p.split("==")[1] for p in sys.argv[1:]) else 1)
PY
}
if [ ! -x "$venv/bin/python" ] || ! pinned; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q "${pins[@]}"
fi
mkdir -p "$(dirname "$out")"
touch "$out"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 MPLBACKEND=Agg PYTHONWARNINGS=ignore

one() {
    IFS=: read -r game beta lr seed <<<"$1"
    local line
    line=$("$venv/bin/python" "$here/published_code.py" --code "$code" --game "$game" \
        --beta "$beta" --lr "$lr" --seed "$seed" 2>/dev/null | tail -n 1)
    case $line in
        '{'*) (flock 9; printf '%s\n' "$line" >&9) 9>>"$out"; echo "done $1" ;;
        *) echo "FAILED $1" >&2 ;;
    esac
}
export -f one
export here code out venv

todo=()
for r in "${runs[@]}"; do
    IFS=: read -r game beta lr seed <<<"$r"
    # already recorded? (the JSON's numbers as Python prints them)
    if "$venv/bin/python" - "$out" "$game" "$beta" "$lr" "$seed" <<'PY'
import json, sys
path, game, beta, lr, seed = sys.argv[1:]
for l in open(path):
    d = json.loads(l)
    if (d["game"], d["beta"], d["lr"], d["seed"]) == (game, float(beta), float(lr), int(seed)):
        sys.exit(0)
sys.exit(1)
PY
    then continue; fi
    todo+=("$r")
done
echo "${#todo[@]} of ${#runs[@]} runs to do, $jobs at a time"
[ ${#todo[@]} -eq 0 ] || printf '%s\n' "${todo[@]}" | xargs -P "$jobs" -I{} bash -c 'one "$1"' _ {}
