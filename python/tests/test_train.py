"""Training from Python: the command line's bits, saving and loading, Python environments,
errors and Ctrl-C."""

import csv
import json
import os
import signal
import subprocess
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import exptd


def test_same_bits_as_the_command_line(tmp_path, rs_train):
    flags = ["--env", "acrobot", "--beta=-0.1,0.1", "--seeds", "0,5", "--episodes", "6", "--eval-episodes", "5", "--quiet"]
    subprocess.run([rs_train, "train", *flags, "--out", str(tmp_path / "cli")], check=True)
    run = exptd.train(
        env="acrobot", beta=[-0.1, 0.1], seeds=[0, 5], episodes=6, eval_episodes=5, out=tmp_path / "py", progress=False
    )
    cli_metrics = (tmp_path / "cli" / "metrics.csv").read_bytes()
    assert cli_metrics == (tmp_path / "py" / "metrics.csv").read_bytes()
    cli_config = json.loads((tmp_path / "cli" / "config.json").read_text())
    assert cli_config == run.config
    # Agents in the command line's order: seed-major, then beta.
    assert list(run.seeds) == [0, 0, 5, 5] and list(run.betas) == [-0.1, 0.1, -0.1, 0.1]
    rows = list(csv.DictReader(open(tmp_path / "cli" / "metrics.csv")))
    for r in rows:
        assert run.returns[int(r["agent"]), int(r["episode"])] == float(r["return"])
    assert run.returns.shape == (4, 6)
    # The final test both wrote: the same numbers.
    cli_eval = json.loads((tmp_path / "cli" / "eval.json").read_text())
    py_eval = json.loads((tmp_path / "py" / "eval.json").read_text())
    assert cli_eval["pooled"] == py_eval["pooled"]
    # A run the command line made loads as one exptd made.
    cli_run = exptd.load(tmp_path / "cli")
    assert np.array_equal(cli_run.returns, run.returns) and cli_run.config == run.config


def test_train_save_load_evaluate(tmp_path, rs_train):
    out = tmp_path / "run"
    run = exptd.train(env="cartpole", beta=0.01, seeds=range(2), episodes=8, out=out, progress=False, eval_episodes=5)
    again = exptd.load(out)
    assert again.config == run.config and np.array_equal(again.returns, run.returns)
    ev = again.evaluate(episodes=20, seed=3)
    assert ev == run.evaluate(episodes=20, seed=3)
    assert set(ev["pooled"]) >= {"mean", "ci90_low", "ci90_high", "cvar10", "var10"}
    assert ev["pooled"]["n"] == 40 and len(ev["agents"]) == 2
    # rs-train eval prints the same statistics.
    cli = subprocess.run(
        [rs_train, "eval", str(out), "--episodes", "20", "--seed", "3", "--json"], check=True, capture_output=True
    )
    assert json.loads(cli.stdout)["pooled"] == ev["pooled"]
    # Changed physics.
    longer = again.evaluate(episodes=20, seed=3, length=2.0)
    assert longer["env"]["length"] == 2.0 and longer["pooled"] != ev["pooled"]
    # predict: one action per agent, or one agent's.
    obs = np.zeros((2, 4), dtype=np.float32)
    acts = again.predict(obs)
    assert acts.shape == (2,) and set(acts) <= {0, 1}
    assert again.predict(np.zeros(4), agent=1) == acts[1]
    again.seed(0)
    drawn = [int(again.predict(obs, deterministic=False)[0]) for _ in range(50)]
    again.seed(0)
    assert drawn == [int(again.predict(obs, deterministic=False)[0]) for _ in range(50)]


class Gamble(gym.Env):
    """One step: action 0 pays 1 for sure, action 1 pays 0 or 2 on a fair coin (the same mean).
    The certainty equivalent (1/beta) ln E exp(beta R) prefers the sure reward for beta < 0 and
    the lottery for beta > 0."""

    observation_space = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action):
        reward = 1.0 if action == 0 else float(2 * self.np_random.integers(2))
        return np.ones(1, dtype=np.float32), reward, True, False, {}


def test_a_python_environment_with_a_known_risk_sensitive_optimum():
    run = exptd.train(env=Gamble, beta=[-1.0, 1.0], seeds=range(8), episodes=400, lr=0.01, progress=False)
    assert run.returns.shape == (16, 400)
    choice = run.predict(np.ones((16, 1), dtype=np.float32))
    averse = [int(c) for c, b in zip(choice, run.betas) if b < 0]
    seeking = [int(c) for c, b in zip(choice, run.betas) if b > 0]
    assert averse.count(0) >= 7, averse
    assert seeking.count(1) >= 7, seeking
    ev = run.evaluate(episodes=50)
    assert len(ev["per_agent"]) == 16 and ev["pooled"]["n"] == 800


class Broken(Gamble):
    def __init__(self, fault):
        self.fault = fault

    def step(self, action):
        if self.fault == "raise":
            raise RuntimeError("the simulator crashed")
        if self.fault == "nan":
            return np.ones(1, dtype=np.float32), float("nan"), True, False, {}
        if self.fault == "shape":
            return np.ones(3, dtype=np.float32), 1.0, True, False, {}
        return np.ones(1, dtype=np.float32), 1.0, True, False, {}


@pytest.mark.parametrize(
    "fault,error,match",
    [
        ("raise", RuntimeError, "the simulator crashed"),
        ("nan", ValueError, "reward NaN"),
        ("shape", ValueError, "3 values"),
    ],
)
def test_faults_of_a_python_environment_are_python_exceptions(fault, error, match):
    with pytest.raises(error, match=match):
        exptd.train(env=lambda: Broken(fault), seeds=range(2), episodes=3, progress=False)


def test_bad_arguments_are_value_errors(tmp_path):
    with pytest.raises(ValueError, match="Discrete"):
        exptd.train(env="MountainCarContinuous-v0", episodes=2, progress=False)
    with pytest.raises(ValueError, match="learner"):
        exptd.train(learner="ppo")
    with pytest.raises(ValueError, match="seeds"):
        exptd.train(seeds=["a"])
    with pytest.raises(ValueError, match="not .cartpole"):
        exptd.train(env="NoSuchEnv-v9")
    with pytest.raises(ValueError, match="callable"):
        exptd.train(env=Gamble())
    with pytest.raises(ValueError, match="episodes"):
        exptd.train(env="cartpole", episodes=-1, out=tmp_path / "x", progress=False)
    with pytest.raises(ValueError, match="unexpected argument|unknown|wasn't expected"):
        exptd.train(env="cartpole", no_such_flag=1, out=tmp_path / "y", progress=False)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "file").write_text("x")
    with pytest.raises(ValueError, match="refusing to overwrite"):
        exptd.train(env="cartpole", out=tmp_path / "busy", progress=False)
    with pytest.raises(RuntimeError):
        exptd.load(tmp_path / "nothing-here")


def test_a_gymnasium_id_trains(tmp_path):
    run = exptd.train(env="CartPole-v1", seeds=range(2), episodes=3, progress=False)
    assert run.returns.shape == (2, 3) and np.all(run.returns >= 1)


def test_seeds_and_betas_may_be_generators():
    # Read once: a generator of seeds gives as many agents (and environments) as a list.
    run = exptd.train(
        env="CartPole-v1", seeds=(s for s in [3, 4]), beta=(b for b in [0.0, 0.01]), episodes=2, progress=False
    )
    assert run.returns.shape == (4, 2) and list(run.seeds) == [3, 3, 4, 4]


def test_ctrl_c_checkpoints_raises_and_leaves_the_interpreter_usable(tmp_path):
    out = tmp_path / "long"
    # Python's own Ctrl-C handler, whatever this process inherited: a shell starts a background
    # job with SIGINT ignored, and Python then keeps ignoring it (the run would not stop).
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            exptd.train(env="cartpole", seeds=range(4), episodes=100000, out=out, progress=False, checkpoint_every=1000000)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, inherited)
    assert list((out / "checkpoints").glob("ep-*")), "a checkpoint is written on Ctrl-C"
    # The stop request is cleared: the next run trains to its end.
    run = exptd.train(env="cartpole", seeds=[0], episodes=3, out=tmp_path / "next", progress=False)
    assert run.returns.shape == (1, 3)


def test_the_readme_example_runs(tmp_path, monkeypatch):
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = readme.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    assert (tmp_path / "runs" / "py" / "metrics.csv").is_file()
    assert exptd.load(tmp_path / "runs" / "py").returns.shape == (4, 50)
