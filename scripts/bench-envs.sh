#!/usr/bin/env bash
# Steps per second of rs-envs and of Gymnasium, side by side on this machine, and the ratio.
#
#   bash scripts/bench-envs.sh
#
# Runs `cargo bench -p rs-envs --bench envs` (random actions, reset inside the timed loop, one
# thread), then, where `python3` can import gymnasium, the same loop in Gymnasium on the
# unwrapped environments (no wrappers, as the Rust environments have none but the time limit)
# and prints both figures and their ratio. Not a test; a few tens of seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
log="$(mktemp)"
cargo bench -p rs-envs --bench envs -- --noplot 2>&1 | tee "$log" >/dev/null
# criterion's middle throughput estimate, in steps/s
rust_rate() {
    awk -v name="$1" '
        $0 ~ "env_step/" name { found = 1 }
        found && /thrpt:/ {
            v = $4; u = $5
            gsub(/\[/, "", v)
            m = (u ~ /^G/) ? 1e9 : (u ~ /^M/) ? 1e6 : (u ~ /^K/) ? 1e3 : 1
            printf "%.0f\n", v * m; exit
        }' "$log"
}
cp_rust="$(rust_rate cartpole_v1)"
ac_rust="$(rust_rate acrobot_v1)"
rm -f "$log"
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), $(nproc) logical CPUs"
echo "rs-envs    CartPole-v1 ${cp_rust} steps/s, Acrobot-v1 ${ac_rust} steps/s"
if ! python3 -c 'import gymnasium' 2>/dev/null; then
    echo "gymnasium not importable by python3: install it (pip install gymnasium==1.4.0) for the side-by-side figures"
    exit 0
fi
python3 - "$cp_rust" "$ac_rust" <<'PY'
import sys, time
import gymnasium as gym
import numpy as np

def rate(name, steps=200_000):
    env = gym.make(name).unwrapped
    rng = np.random.default_rng(0)
    actions = rng.integers(env.action_space.n, size=steps)
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)

cp, ac = rate("CartPole-v1"), rate("Acrobot-v1", 50_000)
cp_rust, ac_rust = float(sys.argv[1]), float(sys.argv[2])
print(f"gymnasium {gym.__version__} (numpy {np.__version__}) CartPole-v1 {cp:.0f} steps/s, Acrobot-v1 {ac:.0f} steps/s")
print(f"ratio      CartPole-v1 {cp_rust / cp:.0f}x, Acrobot-v1 {ac_rust / ac:.0f}x")
PY
