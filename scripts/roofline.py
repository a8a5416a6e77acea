#!/usr/bin/env python3
"""The roofline table of docs/performance.md, from the update bench's own output.

Reads criterion's estimates under $CARGO_TARGET_DIR/criterion (written by
`cargo bench -p exptd --bench update`): the triad bandwidths of group `roofline` and the
times of the cases of groups `update_flex`, `psweep` and `limit`. For each case it states the
bytes one agent-update moves and the flops it does (a model, below), the cache level its
population's state fits in, the time that level's bandwidth allows, and the measured time as a
ratio to it.

Model, per agent with n parameters (actor n_a, critic n_c):
  bytes = 28 n  (Adam: read θ, g, m, v; write θ, m, v; f32)
        + 4 (n_a + 2 n_c)  (forward: the actor once, the critic at s and s')
        + 8 n  (backward: read the weights, write the gradients)
  flops = 2 n_a + 4 n_c (forward) + 4 n (backward) + 12 n (Adam)
The population's state (θ, g, m, v: 16 n bytes an agent) decides the level: up to the L2
size, up to the L3 size (both read from this machine's /sys/devices/system/cpu/cpu0/cache;
2 MiB and 32 MiB where that is missing), beyond that DRAM. Activations (a few hundred bytes an agent) are left out, so
the roofline is a lower bound on the time: the ratio says how far a case is from it.

The triad's bytes per pass are read back from criterion's benchmark.json (the bench sizes its
arrays from the same sysfs files), and the script stops with an error where a triad's arrays
are not inside the level it stands for on this machine.

python3 scripts/roofline.py [CRITERION_DIR]
"""

import json
import os
import sys

ROOT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.environ.get("CARGO_TARGET_DIR", "target"), "criterion")


def mean_ns(*parts):
    path = os.path.join(ROOT, *parts, "new", "estimates.json")
    with open(path) as f:
        return json.load(f)["mean"]["point_estimate"]


def cache_bytes(index, default):
    """The size of cpu0's cache `index` (2: L2, 3: L3) from sysfs, e.g. "1024K"."""
    try:
        with open(f"/sys/devices/system/cpu/cpu0/cache/index{index}/size") as f:
            text = f.read().strip()
    except OSError:
        return default
    units = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}
    if text and text[-1] in units and text[:-1].isdigit():
        return int(text[:-1]) * units[text[-1]]
    return int(text) if text.isdigit() else default


L2_BYTES = cache_bytes(2, 2 << 20)
L3_BYTES = cache_bytes(3, 32 << 20)


def params(d, h, a):
    actor = d * h + h + h * a + a
    critic = d * h + h + h + 1
    return actor, critic


def triad_bytes(level):
    """The bytes one pass of the triad at `level` moves: the case's throughput, as the bench
    sized it for the machine it ran on."""
    path = os.path.join(ROOT, "roofline", f"triad-{level}", "new", "benchmark.json")
    with open(path) as f:
        return json.load(f)["throughput"]["Bytes"]


LEVELS = ["l2", "l3", "dram"]
TRIAD_BYTES = {level: triad_bytes(level) for level in LEVELS}
TRIAD = {level: TRIAD_BYTES[level] / mean_ns("roofline", f"triad-{level}") for level in LEVELS}  # GB/s

# Each triad must have run inside its level here: a bench run on another machine, or one of
# a build that sized the arrays for other caches, would give a level another's bandwidth.
# (The pass moves 12·n bytes over 3 arrays of 4·n.)
_spans = {"l2": (0, L2_BYTES), "l3": (L2_BYTES, L3_BYTES), "dram": (L3_BYTES, float("inf"))}
for level, (low, high) in _spans.items():
    arrays = TRIAD_BYTES[level]
    if not low < arrays <= high:
        span = f"more than {low / (1 << 20):.2f} MiB" + (
            f" and at most {high / (1 << 20):.2f} MiB" if high != float("inf") else "")
        sys.exit(f"roofline/triad-{level}: its arrays ({arrays / (1 << 20):.2f} MiB) are not "
                 f"in this machine's {level.upper()} ({span}); re-run "
                 "`cargo bench -p exptd --bench update -- roofline` here")

# (label, criterion path parts, P, obs, hidden, actions)
CASES = [
    ("update, Cart-Pole h16, P = 100", ("update_flex", "h16", "100"), 100, 4, 16, 2),
    ("update, Cart-Pole h64, P = 100", ("update_flex", "h64", "100"), 100, 4, 64, 2),
    ("update, Acrobot h64 mixed, P = 350", ("update_flex", "acrobot-h64-mixed_350"), 350, 6, 64, 3),
    ("limit, Cart-Pole h16, P = 100 (learning alone)", ("limit", "cartpole-h16_100_burn-flex"), 100, 4, 16, 2),
    ("limit, Acrobot h64, P = 350 (learning alone)", ("limit", "acrobot-h64_350_burn-flex"), 350, 6, 64, 3),
    ("reference, Cart-Pole h16, P = 100", ("limit", "cartpole-h16_100_reference"), 100, 4, 16, 2),
    ("reference, Acrobot h64, P = 350", ("limit", "acrobot-h64_350_reference"), 350, 6, 64, 3),
]
for p in [25, 50, 100, 200, 350, 850]:
    CASES.append((f"psweep, Cart-Pole h16, P = {p}", ("psweep", "cartpole-h16_flex", str(p)), p, 4, 16, 2))
for p in [25, 50, 100, 200, 350, 850]:
    CASES.append((f"psweep, Acrobot h64 mixed, P = {p}", ("psweep", "acrobot-h64-mixed_flex", str(p)), p, 6, 64, 3))

print(f"caches: L2 {L2_BYTES >> 10} KiB, L3 {L3_BYTES >> 20} MiB")
print(f"triad bandwidth (one thread): L2 {TRIAD['l2']:.1f} GB/s, L3 {TRIAD['l3']:.1f} GB/s, "
      f"DRAM {TRIAD['dram']:.1f} GB/s")
print()
print("| case | bytes / agent-update | flops / agent-update | state fits | roofline | measured | ratio |")
print("|---|---|---|---|---|---|---|")
for label, parts, p, d, h, a in CASES:
    try:
        t = mean_ns(*parts) / p
    except FileNotFoundError:
        continue
    na, nc = params(d, h, a)
    n = na + nc
    bytes_ = 28 * n + 4 * (na + 2 * nc) + 8 * n
    flops = 2 * na + 4 * nc + 4 * n + 12 * n
    state = 16 * n * p
    level = "l2" if state <= L2_BYTES else "l3" if state <= L3_BYTES else "dram"
    roof = bytes_ / TRIAD[level]
    print(f"| {label} | {bytes_ / 1e3:.1f} kB | {flops / 1e3:.1f} k | {level.upper()} "
          f"({state / (1 << 20):.2f} MiB) | {roof * 1e-3:.3f} µs | {t * 1e-3:.3f} µs | {t / roof:.1f}× |")
