"""Training and loading populations of risk-sensitive agents.

``train`` runs ``rs-train train``'s own code: on ``"cartpole"`` and ``"acrobot"`` it writes the
same run directory (``config.json``, ``metrics.csv``, checkpoints, ``eval.json``) with the same
bits as the command line given the same flags; on any other Gymnasium environment it trains
the same learners, each agent stepping its own instance of the environment.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from . import _exptd

_NATIVE = {"cartpole": "cartpole", "acrobot": "acrobot"}

#: ``learner=`` names: (``--algo``, ``--variant``).
LEARNERS = {
    "default": ("ac", "default"),
    "authors": ("ac", "authors"),
    "reinforce": ("reinforce", "default"),
}


#: ``rs-train train`` flags that take no value: given when True, left out when False.
_SWITCHES = ("baseline", "quiet", "json")


def _as_list(value, scalar_types) -> list:
    """``value`` as a list: a scalar alone, any iterable (a generator too) read once."""
    return [value] if isinstance(value, scalar_types) else list(value)


def _flag_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple, range)):
        return ",".join(_flag_value(v) for v in value)
    return str(value)


def _flags(
    betas: list, seed_list: list, episodes, lrs: list | None, learner, backend, settings: dict[str, Any]
) -> list[str]:
    if learner not in LEARNERS:
        raise ValueError(f"learner={learner!r}: one of {', '.join(LEARNERS)}")
    algo, variant = LEARNERS[learner]
    if not betas:
        raise ValueError("beta: give a number or a non-empty list")
    if not seed_list or any(not isinstance(s, (int, np.integer)) or isinstance(s, bool) for s in seed_list):
        raise ValueError(f"seeds: give an integer or an iterable of integers, got {seed_list!r}")
    args = [
        f"--algo={algo}",
        f"--variant={variant}",
        "--beta=" + ",".join(repr(float(b)) for b in betas),
        "--seeds=" + ",".join(str(int(s)) for s in seed_list),
    ]
    if episodes is not None:
        args.append(f"--episodes={int(episodes)}")
    if lrs is not None:
        args.append("--lr=" + ",".join(repr(float(v)) for v in lrs))
    if backend is not None:
        args.append(f"--backend={backend}")
    for key, value in settings.items():
        if key == "set":
            for name, v in dict(value).items():
                args.append(f"--set={name}={_flag_value(float(v))}")
            continue
        flag = "--" + key.replace("_", "-")
        if key in _SWITCHES:
            if value:
                args.append(flag)
        else:
            args.append(f"{flag}={_flag_value(value)}")
    return args


def train(
    env: str | Callable[[], gym.Env] = "cartpole",
    beta: float | Iterable[float] = 0.0,
    seeds: int | Iterable[int] = (0,),
    episodes: int | None = None,
    lr: float | Iterable[float] | None = None,
    learner: str = "default",
    backend: str | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = True,
    **settings: Any,
) -> Run:
    """Train a population: one agent per (seed, beta, lr), in that order (as ``rs-train``).

    env: ``"cartpole"`` or ``"acrobot"`` (native, the paper's settings: 200-step episodes), a
        Gymnasium environment id, or a callable returning a ``gymnasium.Env`` with a
        ``Discrete`` action space and a ``Box`` observation space (one instance per agent).
    beta: the risk parameter(s): < 0 risk-averse, 0 risk-neutral, > 0 risk-seeking.
    seeds: an integer or any iterable of integers.
    episodes, lr: training episodes per agent and learning rate(s); the paper's by default.
    learner: ``"default"`` (exponential TD actor-critic, eq. 19; TD actor-critic at beta = 0),
        ``"authors"`` (the published code's variant), ``"reinforce"`` (eq. 14).
    backend: ``"ndarray"`` or ``"flex"`` (the command line's default: ``"ndarray"``).
    out: the run directory (native environments; default ``runs/<name>``).
    progress: show a progress bar on standard error.
    settings: any other ``rs-train train`` flag by its name with ``_`` for ``-``: ``gamma=``,
        ``hidden=[64]``, ``max_steps=``, ``critic_space="linear"``, ``set={"length": 0.8}``,
        ``checkpoint_every=``, ``eval_episodes=``...

    Ctrl-C stops the run cleanly (native environments: after writing a checkpoint, which
    ``rs-train resume`` continues) and raises ``KeyboardInterrupt``.
    """
    numbers = (int, float, np.number)
    betas = _as_list(beta, numbers)
    seed_list = _as_list(seeds, (int, np.integer))
    lrs = None if lr is None else _as_list(lr, numbers)
    args = _flags(betas, seed_list, episodes, lrs, learner, backend, settings)
    if isinstance(env, str) and env in _NATIVE:
        args.append(f"--env={_NATIVE[env]}")
        if out is not None:
            args.append(f"--out={os.fspath(out)}")
        if not progress:
            args.append("--quiet")
        return load(_exptd.train_cli(args))
    if out is not None:
        raise ValueError("out= saves native runs; a run on a Python environment is returned in memory")
    make = _maker(env)
    # one agent per (seed, beta, lr), as rs-train builds the population
    envs = [make() for _ in range(len(seed_list) * len(betas) * len(lrs or [None]))]
    observation_size, num_actions = _check_spaces(envs[0])
    for e in envs[1:]:
        if _check_spaces(e) != (observation_size, num_actions):
            raise ValueError("the environment factory made environments with different spaces")
    returns, policy = _exptd.train_python(args, envs, observation_size, num_actions, progress)
    return Run(policy, returns=returns, make_env=make)


def _maker(env) -> Callable[[], gym.Env]:
    if isinstance(env, str):
        if env not in gym.registry:
            raise ValueError(
                f"env={env!r}: not \"cartpole\", \"acrobot\" or a registered Gymnasium environment id"
            )
        return lambda: gym.make(env)
    if isinstance(env, gym.Env):
        raise ValueError(
            "env= takes a callable returning a new environment (each agent steps its own), not an environment instance"
        )
    if not callable(env):
        raise ValueError(f"env={env!r}: give \"cartpole\", \"acrobot\", a Gymnasium id or a callable")
    return env


def _check_spaces(env: gym.Env) -> tuple[int, int]:
    if not isinstance(env, gym.Env):
        raise ValueError(f"the environment factory returned {type(env).__name__}, not a gymnasium.Env")
    action, obs = env.action_space, env.observation_space
    if not isinstance(action, gym.spaces.Discrete):
        raise ValueError(f"the action space is {action}: exptd's learners take a Discrete action space")
    if action.start != 0:
        raise ValueError(f"the action space is {action}: exptd's learners take actions 0..n-1 (start=0)")
    if not isinstance(obs, gym.spaces.Box):
        raise ValueError(f"the observation space is {obs}: exptd's learners take a Box observation space")
    size = int(np.prod(obs.shape))
    if size == 0:
        raise ValueError(f"the observation space {obs} has no values")
    return size, int(action.n)


class Run:
    """A trained population: its training returns, its policies, its test.

    ``returns``: training returns, ``[agents, episodes]`` (NaN after an agent stopped early);
    ``config``: the run's settings (``config.json``); ``path``: its directory (native runs).
    """

    def __init__(self, policy, *, returns=None, path: Path | None = None, make_env=None):
        self._policy = policy
        self._returns = returns
        self._make_env = make_env
        self.path = path
        self.config: dict[str, Any] = json.loads(policy.config_json())

    @property
    def agents(self) -> int:
        """Number of agents."""
        return self._policy.agents

    @property
    def betas(self) -> np.ndarray:
        """Each agent's beta."""
        return np.array([a["beta"] for a in self.config["agents"]], dtype=np.float64)

    @property
    def seeds(self) -> np.ndarray:
        """Each agent's seed."""
        return np.array([a["seed"] for a in self.config["agents"]], dtype=np.int64)

    @property
    def returns(self) -> np.ndarray:
        """Training returns ``[agents, episodes]`` (from ``metrics.csv`` for a saved run)."""
        if self._returns is None:
            self._returns = _read_returns(self.path / "metrics.csv", self.agents)
        return self._returns

    def predict(self, obs, deterministic: bool = True, agent: int | None = None) -> np.ndarray | int:
        """Actions for observations: ``obs`` of shape ``[agents, d]`` gives one action per agent;
        of shape ``[d]`` with ``agent=k``, agent k's action. ``deterministic``: the most
        probable action; otherwise drawn from the policy (``seed(s)`` restarts the draws)."""
        obs = np.asarray(obs, dtype=np.float32)
        d = self._policy.observation_size
        if agent is not None:
            if not 0 <= agent < self.agents:
                raise ValueError(f"agent={agent}: the run has agents 0..{self.agents - 1}")
            if obs.size != d:
                raise ValueError(f"an observation of shape {obs.shape}: this policy takes {d} values")
            batch = np.zeros((self.agents, d), dtype=np.float32)
            batch[agent] = obs.ravel()
            return int(self._policy.predict(batch, deterministic)[agent])
        if obs.ndim == 1:
            if self.agents != 1:
                raise ValueError(
                    f"one observation for {self.agents} agents: give [agents, {d}] observations, or agent=k"
                )
            return int(self._policy.predict(obs.reshape(1, -1), deterministic)[0])
        return self._policy.predict(np.ascontiguousarray(obs), deterministic)

    def seed(self, seed: int) -> None:
        """Restart the draws of ``predict(deterministic=False)``: agent k's from ``seed + k``."""
        self._policy.seed(int(seed))

    def evaluate(self, episodes: int = 1000, seed: int | None = None, **constants: float) -> dict[str, Any]:
        """Test every agent for ``episodes`` episodes (stochastic policies, as the paper), as
        ``rs-train eval`` does: per agent and pooled, the mean, its 90% interval, CVaR10 and
        VaR10. ``constants`` change the physics of a native run (``length=0.8``)."""
        if self._make_env is not None:
            if constants:
                raise ValueError("constants change a native environment; make the Python environment with them instead")
            envs = [self._make_env() for _ in range(self.agents)]
            seed = self.config["eval_seed"] if seed is None else int(seed)
            return json.loads(self._policy.evaluate_python(envs, int(episodes), seed))
        sets = [(k, float(v)) for k, v in constants.items()]
        return json.loads(self._policy.evaluate_native(int(episodes), seed, sets))

    def __repr__(self) -> str:
        where = f" at {self.path}" if self.path else ""
        return f"Run({self.agents} agents, env={self.config['env'].get('name', 'python')}{where})"


def load(path: str | os.PathLike) -> Run:
    """A saved run: a run directory (its latest checkpoint) or a checkpoint directory, written
    by ``exptd.train`` or the command line."""
    path = Path(path)
    policy = _exptd.load_policy(os.fspath(path))
    run_dir = path if (path / "config.json").exists() else path.parent.parent
    return Run(policy, path=run_dir)


def _read_returns(metrics: Path, agents: int) -> np.ndarray:
    rows: dict[int, dict[int, float]] = {k: {} for k in range(agents)}
    with open(metrics, newline="") as f:
        for row in csv.DictReader(f):
            rows[int(row["agent"])][int(row["episode"])] = float(row["return"])
    episodes = max((max(r) + 1 for r in rows.values() if r), default=0)
    out = np.full((agents, episodes), math.nan)
    for k, r in rows.items():
        for e, v in r.items():
            out[k, e] = v
    return out
