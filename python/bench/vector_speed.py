"""Environment steps per second: exptd's vector Cart-Pole and Acrobot against Gymnasium's
SyncVectorEnv of its own environment (and Gymnasium's numpy CartPoleVectorEnv), side by side
in one process, with the same pre-drawn random actions.

    python python/bench/vector_speed.py [--steps 20000] [--repeats 3]

Prints two Markdown tables (the median of --repeats timings of each row): vector
environments, and single environments through ``gym.make`` (one Python call per step).
"""

import argparse
import os
import platform
import statistics
import time

import gymnasium as gym
import numpy as np

import exptd


def rate(env, n, steps, actions, repeats):
    times = []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for t in range(steps // n):
            env.step(actions[t % len(actions)])
        times.append(time.perf_counter() - t0)
    return (steps // n) * n / statistics.median(times)


def cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def single_rate(env_id, steps, repeats):
    times = []
    for _ in range(repeats):
        env = gym.make(env_id)
        env.reset(seed=0)
        k = env.action_space.n
        t0 = time.perf_counter()
        for t in range(steps):
            _, _, terminated, truncated, _ = env.step(t % k)
            if terminated or truncated:
                env.reset()
        times.append(time.perf_counter() - t0)
    return steps / statistics.median(times)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000, help="environment steps per timing")
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args()
    print(f"{cpu()} ({os.cpu_count()} CPUs), Python {platform.python_version()}, "
          f"gymnasium {gym.__version__}, numpy {np.__version__}, exptd {exptd.__version__}")
    print()
    print("| environment | N | gymnasium SyncVectorEnv (steps/s) | gymnasium vector entry point (steps/s) | exptd (steps/s) | exptd / Sync |")
    print("|---|---:|---:|---:|---:|---:|")
    for env_id, k in [("CartPole-v1", 2), ("Acrobot-v1", 3)]:
        for n in (1, 16, 256):
            rng = np.random.default_rng(0)
            actions = [rng.integers(k, size=n) for _ in range(64)]
            sync = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(n)])
            r_sync = rate(sync, n, a.steps, actions, a.repeats)
            spec = gym.spec(env_id)
            if spec.vector_entry_point is not None:
                native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
                r_native = f"{rate(native, n, a.steps, actions, a.repeats):,.0f}"
            else:
                r_native = "(none)"
            ours = gym.make_vec("exptd/" + env_id, num_envs=n)
            r_ours = rate(ours, n, a.steps, actions, a.repeats)
            print(f"| {env_id} | {n} | {r_sync:,.0f} | {r_native} | {r_ours:,.0f} | {r_ours / r_sync:.1f}x |")


    print()
    print("| environment (gym.make, one step per call) | gymnasium (steps/s) | exptd (steps/s) | exptd / gymnasium |")
    print("|---|---:|---:|---:|")
    for env_id in ("CartPole-v1", "Acrobot-v1"):
        theirs = single_rate(env_id, a.steps, a.repeats)
        ours = single_rate("exptd/" + env_id, a.steps, a.repeats)
        print(f"| {env_id} | {theirs:,.0f} | {ours:,.0f} | {ours / theirs:.1f}x |")


if __name__ == "__main__":
    main()
