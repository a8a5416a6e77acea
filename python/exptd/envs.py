"""Gymnasium's Cart-Pole and Acrobot, stepped in Rust, bit for bit.

``CartPoleEnv`` and ``AcrobotEnv`` are ``gymnasium.Env`` subclasses whose observations (float32),
rewards, ``terminated``/``truncated`` flags and seeded resets equal Gymnasium 1.4's
``CartPole-v1`` and ``Acrobot-v1`` exactly. Their physical constants are constructor arguments
(Gymnasium's attribute names, lower case: ``length=0.8``, ``gravity=9.8``, ``link_mass_2=1.5``).

Like Gymnasium's own classes, a directly constructed environment has no time limit;
``gymnasium.make("exptd/CartPole-v1")`` adds Gymnasium's ``TimeLimit`` (500 steps) and checks,
as ``gymnasium.make("CartPole-v1")`` does. ``max_episode_steps=`` gives the environment a time
limit of its own instead.

``CartPoleVectorEnv`` and ``AcrobotVectorEnv`` step N environments in one call
(``gymnasium.make_vec("exptd/CartPole-v1", num_envs=N)``), with ``SyncVectorEnv``'s autoreset
(``AutoresetMode.NEXT_STEP``).

Rendering: ``render_mode="rgb_array"`` (Gymnasium's picture sizes: 600 x 400, 500 x 500).
"""

from __future__ import annotations

import secrets
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _exptd

_F32_MAX = np.finfo(np.float32).max


def _observation_space(name: str, constants: dict[str, float]) -> spaces.Box:
    if name == "cartpole":
        x = constants.get("x_threshold", 2.4)
        theta = constants.get("theta_threshold_radians", 12 * 2 * np.pi / 360)
        high = np.array([x * 2, np.inf, theta * 2, np.inf], dtype=np.float32)
    else:
        v1 = constants.get("max_vel_1", 4 * np.pi)
        v2 = constants.get("max_vel_2", 9 * np.pi)
        high = np.array([1.0, 1.0, 1.0, 1.0, v1, v2], dtype=np.float32)
    return spaces.Box(low=-high, high=high, dtype=np.float32)


def _params(name: str, constants: dict[str, Any]) -> dict[str, float]:
    known = [k for k in _exptd.param_names(name) if k != "max_episode_steps"]
    unknown = sorted(set(constants) - set(known))
    if unknown:
        raise TypeError(f"unknown constant(s) {', '.join(unknown)}; this environment takes {', '.join(known)}")
    return {k: float(v) for k, v in constants.items()}


def _bounds(options: dict | None) -> tuple[float | None, float | None]:
    if not options:
        return None, None
    low, high = options.get("low"), options.get("high")
    return (None if low is None else float(low)), (None if high is None else float(high))


class _NativeEnv(gym.Env):
    _name = ""
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        max_episode_steps: int | None = None,
        sutton_barto_reward: bool = False,
        **constants: float,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r}: exptd draws {self.metadata['render_modes']} (frames as arrays)"
            )
        self._core = _exptd.NativeEnv(
            self._name, _params(self._name, constants), max_episode_steps, sutton_barto_reward
        )
        self.render_mode = render_mode
        self.constants = {k: float(v) for k, v in constants.items()}
        self.observation_space = _observation_space(self._name, constants)
        self.action_space = spaces.Discrete(self._core.num_actions)
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            # Gymnasium seeds an unseeded environment from the operating system's entropy.
            seed = secrets.randbits(63)
        if seed is not None:
            self._seeded = True
        low, high = _bounds(options)
        return self._core.reset(seed, low, high), {}

    def step(self, action):
        obs, reward, terminated, truncated = self._core.step(int(action))
        return obs, reward, terminated, truncated, {}

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                f'You can specify the render_mode at initialization, e.g. gym.make("{self.spec.id if self.spec else self._name}", render_mode="rgb_array")'
            )
            return None
        return self._core.render()

    @property
    def state(self) -> np.ndarray:
        """The internal float64 state (Cart-Pole: x, x_dot, theta, theta_dot; Acrobot: theta1,
        theta2, theta1_dot, theta2_dot), as Gymnasium's ``env.unwrapped.state``."""
        return np.array(self._core.get_state(), dtype=np.float64)

    @state.setter
    def state(self, value) -> None:
        self._core.set_state([float(v) for v in np.asarray(value, dtype=np.float64).ravel()])


class CartPoleEnv(_NativeEnv):
    """Gymnasium's ``CartPole-v1`` (``CartPoleEnv``) in Rust, bit for bit.

    Action space ``Discrete(2)``: push the cart left (0) or right (1). Observation: cart
    position, cart velocity, pole angle, pole angular velocity (float32). Reward 1 per step
    (``sutton_barto_reward=True``: 0 per step, -1 on termination). Start: every state value
    uniform in [-0.05, 0.05] (``options={"low": ..., "high": ...}`` change the bounds). End:
    terminated when the pole angle leaves +-12 degrees or the cart +-2.4; truncated at the time
    limit. Constants: gravity, masscart, masspole, length (half the pole), polemass_length,
    force_mag, tau, theta_threshold_radians, x_threshold.
    """

    _name = "cartpole"
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}


class AcrobotEnv(_NativeEnv):
    """Gymnasium's ``Acrobot-v1`` (``AcrobotEnv``) in Rust, bit for bit.

    Action space ``Discrete(3)``: torque -1, 0, +1 on the joint between the links.
    Observation: cos theta1, sin theta1, cos theta2, sin theta2, theta1_dot, theta2_dot (float32).
    Reward -1 per step, 0 on the step that reaches the goal. Start: the four state values
    uniform in [-0.1, 0.1]. End: terminated when the tip rises above the goal line
    (-cos theta1 - cos(theta1 + theta2) > 1); truncated at the time limit. Constants: dt,
    link_length_1, link_length_2, link_mass_1, link_mass_2, link_com_pos_1, link_com_pos_2,
    link_moi, max_vel_1, max_vel_2, torque_noise_max, gravity.
    """

    _name = "acrobot"
    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}


class _NativeVectorEnv(VectorEnv):
    _name = ""
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        *,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        sutton_barto_reward: bool = False,
        **constants: float,
    ):
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode={render_mode!r}: exptd draws ['rgb_array']")
        self._core = _exptd.NativeVectorEnv(
            self._name, int(num_envs), _params(self._name, constants), max_episode_steps, sutton_barto_reward
        )
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.single_observation_space = _observation_space(self._name, constants)
        self.single_action_space = spaces.Discrete(self._core.num_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        # As SyncVectorEnv: an integer seeds environment k with seed + k, a list each its own.
        if seed is None and not self._seeded:
            seed = secrets.randbits(62)
        if isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + k for k in range(self.num_envs)]
        elif seed is None:
            seeds = None
        else:
            seeds = [None if s is None else int(s) for s in seed]
        if seeds is not None:
            self._seeded = True
        low, high = _bounds(options)
        mask = None
        if options and "reset_mask" in options:
            mask = [bool(m) for m in np.asarray(options["reset_mask"], dtype=bool)]
        return self._core.reset(seeds, low, high, mask), {}

    def step(self, actions):
        obs, rewards, terminated, truncated = self._core.step(np.asarray(actions, dtype=np.int64).ravel())
        return obs, rewards, terminated, truncated, {}

    def render(self):
        if self.render_mode is None:
            return None
        return tuple(self._core.render(k) for k in range(self.num_envs))


class CartPoleVectorEnv(_NativeVectorEnv):
    """``num_envs`` Cart-Poles stepped in one call (see ``CartPoleEnv``)."""

    _name = "cartpole"


class AcrobotVectorEnv(_NativeVectorEnv):
    """``num_envs`` Acrobots stepped in one call (see ``AcrobotEnv``)."""

    _name = "acrobot"


def register_envs() -> None:
    """Register ``exptd/CartPole-v1``, ``exptd/CartPole-v0`` and ``exptd/Acrobot-v1`` (done on
    ``import exptd``) with Gymnasium's time limits and reward thresholds."""
    for env_id, entry, vector, steps, threshold in [
        ("exptd/CartPole-v1", "CartPoleEnv", "CartPoleVectorEnv", 500, 475.0),
        ("exptd/CartPole-v0", "CartPoleEnv", "CartPoleVectorEnv", 200, 195.0),
        ("exptd/Acrobot-v1", "AcrobotEnv", "AcrobotVectorEnv", 500, -100.0),
    ]:
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"exptd.envs:{entry}",
            vector_entry_point=f"exptd.envs:{vector}",
            max_episode_steps=steps,
            reward_threshold=threshold,
        )
