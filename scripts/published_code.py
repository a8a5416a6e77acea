#!/usr/bin/env python3
"""Run the published code's `train()` unmodified for one (game, beta, lr, seed) and print one
JSON line of results.

The published code (MavridisChristos/RiskSensitiveRL, `rsrl.py` with its run scripts
`run-cartpole-ac.py` and `run-acrobot-ac.py`, commits ea1378e..ae02430) is imported from the
directory given with --code; nothing of it is copied here. `train()` is called with exactly the
arguments its run scripts pass (only risk_beta, lr and rs vary), in a scratch working directory
(it writes its plots and pickle to ../results/ relative to the working directory).

What is printed is computed from what `train()` returns: the 2,000 training returns, the
test returns per model variation, and the actor's loss per update (one per update, so its
length counts the updates). The episode at which learning stopped is recomputed from the
training returns with the rules exactly as `train()` applies them (the same running loop mean,
the same comparisons), and checked against the number of updates.
"""

import argparse
import importlib.metadata
import json
import os
import platform
import sys
import tempfile
import time

# The run scripts' arguments, per game (run-cartpole-ac.py, run-acrobot-ac.py).
SCRIPT_ARGS = {
    "cartpole": dict(nn=[16], cut_lr=0),
    "acrobot": dict(nn=[64], cut_lr=1),
}
MODEL_VAR = [-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3]
TRAIN_LOOPS, TEST_LOOPS, NEPOCHS, TIME_STEPS = 200, 100, 10, 200


def stop_episode(training_all, game, cut_lr):
    """Episodes trained before learning stopped for good (None if it never stopped).

    As train() reads: after loop k (10 episodes) its running mean is appended to
    training_avg; rule 1 (cut_lr >= 0): more than 3L loops and the last L means span less than
    the sensitivity; rule 2 (cut_lr == 1): more than L loops and the last L/2 means all at the
    goal. L = max(int(0.1 * train_loops), 20), sensitivity int(|goal_max - goal_min| * 0.02).
    """
    import numpy as np

    goal_min, goal_max = (0, TIME_STEPS) if game == "cartpole" else (-TIME_STEPS, 0)
    loops = max(int(TRAIN_LOOPS * 0.1), 20)
    sensitivity = int(np.abs(goal_max - goal_min) * 0.02)

    def goal(avg):
        return avg >= goal_max if game == "cartpole" else avg >= -100

    training_avg = []
    for k in range(TRAIN_LOOPS):
        avg = 0
        for i in range(NEPOCHS):
            score = training_all[k * NEPOCHS + i]
            avg = avg + 1 / (i + 1) * (score - avg)
        training_avg.append(avg)
        last = training_avg[-loops:]
        if cut_lr >= 0 and len(training_avg) > int(loops * 3) and np.abs(
            np.max(np.array(last) - np.min(last))
        ) < sensitivity:
            return (k + 1) * NEPOCHS, "flat", training_avg
        if cut_lr == 1 and len(training_avg) > int(loops) and np.all(
            [goal(aa) for aa in training_avg[-int(loops / 2):]]
        ):
            return (k + 1) * NEPOCHS, "goal", training_avg
    return None, None, training_avg


def cvar(x, p):
    """CVaR_p as the project's rs-train stats compute it: the mean of the lowest p*n values,
    the (k+1)-th weighted by the fraction p*n - k."""
    s = sorted(x)
    n = len(s)
    pn = p * n
    k = int(pn)
    total = sum(s[:k])
    if pn > k:
        total += (pn - k) * s[k]
    return total / pn


def cpu_model():
    """The CPU's model name as Linux reports it ("unknown" elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--code", required=True, help="directory holding rsrl.py")
    ap.add_argument("--game", required=True, choices=sorted(SCRIPT_ARGS))
    ap.add_argument("--beta", required=True, type=float)
    ap.add_argument("--lr", required=True, type=float)
    ap.add_argument("--seed", required=True, type=int)
    a = ap.parse_args()

    import numpy as np
    import torch
    import gym

    torch.set_num_threads(1)
    sys.path.insert(0, os.path.abspath(a.code))
    import rsrl

    s = SCRIPT_ARGS[a.game]
    scratch = tempfile.mkdtemp(prefix="published-code-")
    os.makedirs(os.path.join(scratch, "work"))
    os.chdir(os.path.join(scratch, "work"))
    start = time.perf_counter()
    training_all, testing_all, wa, wc = rsrl.train(
        "", a.game, 1, False, a.beta, "BETA", 0.99,
        TRAIN_LOOPS, TEST_LOOPS, NEPOCHS, TIME_STEPS,
        list(s["nn"]), list(s["nn"]), a.lr, 0.0, 0.0, s["cut_lr"],
        list(MODEL_VAR), 0, a.seed,
    )
    wall = time.perf_counter() - start

    stopped, rule, loop_means = stop_episode(training_all, a.game, s["cut_lr"])
    # Each step before the stop is one update (look_ahead = 1): check the recomputed stop.
    lengths = [
        int(r) if a.game == "cartpole" else (TIME_STEPS if r <= -TIME_STEPS else int(-r) + 1)
        for r in training_all
    ]
    expected_updates = sum(lengths[: stopped if stopped is not None else len(lengths)])
    nominal = testing_all[MODEL_VAR.index(0.0)]
    n = len(training_all)
    out = {
        "game": a.game,
        "beta": a.beta,
        "lr": a.lr,
        "seed": a.seed,
        "train_mean": float(np.mean(training_all)),
        "train_last10_mean": float(np.mean(training_all[n - n // 10:])),
        "stopped_after_episode": stopped,
        "stop_rule": rule,
        "updates": len(wa),
        "updates_expected": expected_updates,
        "test_mean": float(np.mean(nominal)),
        "test_cvar10": cvar([float(x) for x in nominal], 0.1),
        "test_episodes": len(nominal),
        "test_mean_by_model_var": {
            f"{v:+.1f}": float(np.mean(t)) for v, t in zip(MODEL_VAR, testing_all)
        },
        "loop_means": [float(x) for x in loop_means],
        "wall_s": round(wall, 2),
        "versions": {
            "python": platform.python_version(),
            "torch": torch.__version__,
            "gym": gym.__version__,
            "numpy": np.__version__,
            "matplotlib": importlib.metadata.version("matplotlib"),
        },
        "machine": {
            "cpu": cpu_model(),
            "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "threads": torch.get_num_threads(),
        },
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
