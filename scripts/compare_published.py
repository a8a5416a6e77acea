#!/usr/bin/env python3
"""The `authors` variant beside the published code: one row per configuration.

    python3 scripts/compare_published.py RUNS.jsonl VARIANT_RUN_DIR... > comparison.md

RUNS.jsonl holds the published code's runs (scripts/published-code.sh); each VARIANT_RUN_DIR is
an rs-train run of `--variant authors` (its config.json, metrics.csv and eval.json). Per
configuration (game, beta, lr) and side: the number of runs, the mean and a 90% Student-t
interval over runs of each statistic (mean training return over all episodes and over the last
10%, test mean and per-run CVaR10 of the 1,000 test returns), the fraction of collapsed runs
(Cart-Pole: last-10% training return below 20; Acrobot: no ten-episode loop mean ever at -100 or
above), and a two-sided permutation test of the difference in means (20,000 random relabellings,
seed 0; exact when there are fewer relabellings than that). Only the Python standard library.
"""

import csv
import json
import math
import os
import random
import sys
from collections import defaultdict

STATS = ["train_mean", "train_last10_mean", "test_mean", "test_cvar10"]
T90 = {  # two-sided 90% Student-t quantiles by degrees of freedom
    1: 6.314, 2: 2.920, 3: 2.353, 4: 2.132, 5: 2.015, 6: 1.943, 7: 1.895, 8: 1.860,
    9: 1.833, 10: 1.812, 11: 1.796, 12: 1.782, 13: 1.771, 14: 1.761, 15: 1.753,
    19: 1.729, 20: 1.725, 29: 1.699, 30: 1.697,
}


def t90(df):
    if df in T90:
        return T90[df]
    below = max(k for k in T90 if k <= df)
    return T90[below]


def mean_ci(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, float("nan"), float("nan")
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    h = t90(n - 1) * sd / math.sqrt(n)
    return m, m - h, m + h


def permutation_p(a, b, resamples=20000, seed=0):
    """Two-sided p-value of mean(a) - mean(b) under random relabelling."""
    observed = abs(sum(a) / len(a) - sum(b) / len(b))
    pooled = a + b
    n = len(a)
    rng = random.Random(seed)
    hits = 0
    for _ in range(resamples):
        rng.shuffle(pooled)
        d = abs(sum(pooled[:n]) / n - sum(pooled[n:]) / (len(pooled) - n))
        hits += d >= observed - 1e-12
    return (hits + 1) / (resamples + 1)


def cvar(x, p=0.1):
    s = sorted(x)
    pn = p * len(s)
    k = int(pn)
    total = sum(s[:k]) + ((pn - k) * s[k] if pn > k else 0.0)
    return total / pn


def loop_means(returns, loop=10):
    out = []
    for k in range(len(returns) // loop):
        avg = 0.0
        for i in range(loop):
            avg = avg + 1 / (i + 1) * (returns[k * loop + i] - avg)
        out.append(avg)
    return out


def collapsed(game, last10, loops):
    if game == "cartpole":
        return last10 < 20
    return not any(m >= -100 for m in loops)


def published(path):
    rows = defaultdict(list)
    for line in open(path):
        d = json.loads(line)
        d["collapsed"] = collapsed(d["game"], d["train_last10_mean"], d["loop_means"])
        rows[(d["game"], d["beta"], d["lr"])].append(d)
    return rows


def variant(run_dir):
    config = json.load(open(os.path.join(run_dir, "config.json")))
    game = config["env"]["name"]
    ev = json.load(open(os.path.join(run_dir, "eval.json")))
    returns = defaultdict(list)
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        for r in csv.DictReader(f):
            returns[int(r["agent"])].append((int(r["episode"]), float(r["return"])))
    rows = defaultdict(list)
    for k, a in enumerate(config["agents"]):
        train = [r for _, r in sorted(returns[k])]
        n = len(train)
        test = ev["agents"][k]["returns"]
        d = {
            "seed": a["seed"],
            "train_mean": sum(train) / n,
            "train_last10_mean": sum(train[n - n // 10:]) / (n // 10),
            "test_mean": sum(test) / len(test),
            "test_cvar10": cvar(test),
        }
        d["collapsed"] = collapsed(game, d["train_last10_mean"], loop_means(train))
        rows[(game, a["beta"], a["lr_actor"])].append(d)
    return rows


def fmt(m, lo, hi):
    return f"{m:.1f} [{lo:.1f}, {hi:.1f}]"


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    pub = published(sys.argv[1])
    var = defaultdict(list)
    for d in sys.argv[2:]:
        for k, v in variant(d).items():
            var[k].extend(v)
    print("| configuration | side | runs | " + " | ".join(STATS) + " | collapsed |")
    print("|---|---|---|" + "---|" * len(STATS) + "---|")
    for key in sorted(set(pub) | set(var)):
        game, beta, lr = key
        name = f"{game} β={beta:g} lr={lr:g}"
        sides = [("published", pub.get(key, [])), ("`authors`", var.get(key, []))]
        for side, rows in sides:
            if not rows:
                print(f"| {name} | {side} | 0 |" + " |" * (len(STATS) + 1))
                continue
            cells = [fmt(*mean_ci([r[s] for r in rows])) for s in STATS]
            c = sum(r["collapsed"] for r in rows)
            print(f"| {name} | {side} | {len(rows)} | " + " | ".join(cells) + f" | {c}/{len(rows)} |")
        a, b = pub.get(key, []), var.get(key, [])
        if len(a) >= 2 and len(b) >= 2:
            ps = [permutation_p([r[s] for r in a], [r[s] for r in b]) for s in STATS]
            print(f"| {name} | p (two-sided) | | " + " | ".join(f"{p:.3f}" for p in ps) + " | |")


if __name__ == "__main__":
    main()
