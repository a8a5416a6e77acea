"""exptd: risk-sensitive reinforcement learning with the exponential criterion.

- ``exptd.envs``: Gymnasium's Cart-Pole and Acrobot in Rust, bit for bit (registered as
  ``exptd/CartPole-v1``, ``exptd/CartPole-v0``, ``exptd/Acrobot-v1``), one or many at once;
- ``exptd.train``: the exponential TD actor-critic (and the risk-neutral learner, REINFORCE,
  the published code's variant) on those environments or on any Gymnasium environment with a
  discrete action space, trained as a population of independent agents;
- ``exptd.load``: a saved run (``exptd.train(out=...)`` or the command line ``rs-train``).

    import exptd
    run = exptd.train(env="cartpole", beta=[-0.01, 0.01], seeds=range(4), episodes=200)
    print(run.returns.shape)              # (8, 200): agents x episodes
    print(run.evaluate(episodes=100)["pooled"])
"""

from . import _exptd
from .envs import (
    AcrobotEnv,
    AcrobotVectorEnv,
    CartPoleEnv,
    CartPoleVectorEnv,
    register_envs,
)
from .training import Run, load, train

__version__ = _exptd.__version__

__all__ = [
    "AcrobotEnv",
    "AcrobotVectorEnv",
    "CartPoleEnv",
    "CartPoleVectorEnv",
    "Run",
    "load",
    "register_envs",
    "train",
]

register_envs()
