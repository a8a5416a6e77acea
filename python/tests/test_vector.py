"""The vector environments against Gymnasium's SyncVectorEnv of its own, step for step."""

import gymnasium as gym
import numpy as np
import pytest

import exptd


@pytest.mark.parametrize("env_id,n_actions", [("CartPole-v1", 2), ("Acrobot-v1", 3)])
def test_vector_env_equals_sync_vector_env_step_for_step(env_id, n_actions):
    n = 6
    theirs = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(n)])
    ours = gym.make_vec("exptd/" + env_id, num_envs=n)
    assert isinstance(ours, exptd.envs._NativeVectorEnv)
    assert ours.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert ours.single_observation_space == theirs.single_observation_space
    assert ours.action_space == theirs.action_space
    oa, _ = theirs.reset(seed=42)
    ob, _ = ours.reset(seed=42)
    assert oa.tobytes() == ob.tobytes()
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(1200):
        actions = rng.integers(n_actions, size=n)
        sa, sb = theirs.step(actions), ours.step(actions)
        for x, y in zip(sa[:4], sb[:4]):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
        ends += int(np.sum(sa[2] | sa[3]))
    # Each environment ends at least twice (Acrobot is truncated at 500 steps).
    assert ends >= 2 * n
    # A list of seeds, and a partial reset.
    oa, _ = theirs.reset(seed=[1, 2, 3, 4, 5, 6])
    ob, _ = ours.reset(seed=[1, 2, 3, 4, 5, 6])
    assert oa.tobytes() == ob.tobytes()
    mask = np.array([True, False, True, False, False, True])
    oa, _ = theirs.reset(options={"reset_mask": mask})
    ob, _ = ours.reset(options={"reset_mask": mask})
    assert oa.tobytes() == ob.tobytes()


def test_vector_env_errors():
    v = exptd.CartPoleVectorEnv(num_envs=3)
    with pytest.raises(ValueError, match="before reset"):
        v.step(np.zeros(3))
    v.reset(seed=0)
    with pytest.raises(ValueError, match="2 actions for 3"):
        v.step(np.zeros(2))
    with pytest.raises(ValueError, match="invalid action 5"):
        v.step(np.array([0, 5, 1]))
    with pytest.raises(ValueError, match="num_envs"):
        exptd.CartPoleVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="seeds for 3"):
        v.reset(seed=[1, 2])
