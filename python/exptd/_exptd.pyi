"""Type stubs of the Rust extension ``exptd._exptd`` (the Python modules wrap it)."""

from os import PathLike
from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

def param_names(name: str) -> list[str]:
    """The constants the environment ``name`` ("cartpole", "acrobot") takes."""

class NativeEnv:
    """One Cart-Pole or Acrobot, bit for bit Gymnasium's."""

    def __init__(
        self,
        name: str,
        params: Optional[dict[str, float]] = None,
        max_episode_steps: Optional[int] = None,
        sutton_barto_reward: bool = False,
    ) -> None: ...
    def reset(
        self, seed: Optional[int] = None, low: Optional[float] = None, high: Optional[float] = None
    ) -> npt.NDArray[np.float32]: ...
    def step(self, action: int) -> tuple[npt.NDArray[np.float32], float, bool, bool]: ...
    def get_state(self) -> list[float]: ...
    def set_state(self, state: Sequence[float]) -> None: ...
    def render(self, width: Optional[int] = None, height: Optional[int] = None) -> npt.NDArray[np.uint8]: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def num_actions(self) -> int: ...
    @property
    def max_episode_steps(self) -> Optional[int]: ...

class NativeVectorEnv:
    """N native environments stepped in one call, with NEXT_STEP autoreset."""

    def __init__(
        self,
        name: str,
        num_envs: int,
        params: Optional[dict[str, float]] = None,
        max_episode_steps: Optional[int] = None,
        sutton_barto_reward: bool = False,
    ) -> None: ...
    def reset(
        self,
        seeds: Optional[Sequence[Optional[int]]] = None,
        low: Optional[float] = None,
        high: Optional[float] = None,
        mask: Optional[Sequence[bool]] = None,
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.int64]
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_]
    ]: ...
    def render(self, index: int = 0) -> npt.NDArray[np.uint8]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def num_actions(self) -> int: ...

class Policy:
    """A population's trained actor and its run's configuration."""

    def predict(self, obs: npt.NDArray[np.float32], deterministic: bool = True) -> npt.NDArray[np.int64]: ...
    def seed(self, seed: int) -> None: ...
    def evaluate_native(
        self, episodes: int, seed: Optional[int] = None, sets: Optional[Sequence[tuple[str, float]]] = None
    ) -> str: ...
    def evaluate_python(self, envs: Sequence[Any], episodes: int, seed: int) -> str: ...
    def config_json(self) -> str: ...
    @property
    def agents(self) -> int: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def num_actions(self) -> int: ...

def train_cli(args: Sequence[str]) -> str:
    """``rs-train train ARGS...``; returns the run directory."""

def train_python(
    args: Sequence[str], envs: Sequence[Any], observation_size: int, num_actions: int, progress: bool
) -> tuple[npt.NDArray[np.float64], Policy]: ...
def load_policy(path: str | PathLike[str]) -> Policy: ...
