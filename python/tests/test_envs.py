"""exptd's environments against Gymnasium's own, bit for bit, and their error cases."""

import gymnasium as gym
import numpy as np
import pytest

import exptd

PAIRS = [("CartPole-v1", "exptd/CartPole-v1", 2), ("Acrobot-v1", "exptd/Acrobot-v1", 3)]


@pytest.mark.parametrize("theirs,ours,actions", PAIRS)
def test_trajectories_equal_gymnasiums_under_seeded_random_actions(theirs, ours, actions):
    a, b = gym.make(theirs), gym.make(ours)
    episodes = 0
    for seed in range(6):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        assert oa.dtype == ob.dtype == np.float32
        assert oa.tobytes() == ob.tobytes() and ia == ib
        rng = np.random.default_rng(seed)
        for _ in range(1100):
            act = int(rng.integers(actions))
            sa, sb = a.step(act), b.step(act)
            assert sa[0].tobytes() == sb[0].tobytes()
            assert type(sa[1]) is type(sb[1]) and sa[1] == sb[1]
            assert sa[2:4] == sb[2:4]
            if sa[2] or sa[3]:
                episodes += 1
                # Unseeded resets continue each generator the same way.
                assert a.reset()[0].tobytes() == b.reset()[0].tobytes()
    # Cart-Pole falls within tens of steps; Acrobot is truncated at 500 (or reaches the goal).
    assert episodes >= 12


def test_truncation_at_the_time_limit_and_reset_bounds():
    a, b = gym.make("CartPole-v0"), gym.make("exptd/CartPole-v0")
    assert b.spec.max_episode_steps == 200
    opts = {"low": -0.01, "high": 0.01}
    oa, _ = a.reset(seed=3, options=opts)
    ob, _ = b.reset(seed=3, options=opts)
    assert oa.tobytes() == ob.tobytes()
    # Hold the pole up with a hand-made controller until the limit truncates the episode.
    for t in range(200):
        act = int(oa[2] + 0.5 * oa[3] > 0)
        oa, ra, ta, tra, _ = a.step(act)
        ob, rb, tb, trb, _ = b.step(act)
        assert oa.tobytes() == ob.tobytes() and (ra, ta, tra) == (rb, tb, trb)
        if ta:
            break
    assert tra and not ta and t == 199


def test_changed_physics_match_gymnasiums_attributes():
    a = gym.make("CartPole-v1")
    a.unwrapped.length = 0.8
    a.unwrapped.polemass_length = a.unwrapped.masspole * 0.8
    b = gym.make("exptd/CartPole-v1", length=0.8)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    for _ in range(100):
        sa, sb = a.step(1), b.step(1)
        assert sa[0].tobytes() == sb[0].tobytes() and sa[1:4] == sb[1:4]
        if sa[2]:
            break
    assert sa[2]


def test_state_reads_and_writes_like_gymnasiums():
    a, b = gym.make("exptd/Acrobot-v1"), gym.make("Acrobot-v1")
    a.reset(seed=0)
    b.reset(seed=0)
    assert np.array_equal(a.unwrapped.state, b.unwrapped.state)
    a.unwrapped.state = [1.0, -0.5, 0.2, 0.1]
    b.unwrapped.state = np.array([1.0, -0.5, 0.2, 0.1])
    assert a.step(2)[0].tobytes() == b.step(2)[0].tobytes()


def test_spaces_are_gymnasiums():
    for theirs, ours, _ in PAIRS:
        a, b = gym.make(theirs), gym.make(ours)
        assert a.observation_space == b.observation_space
        assert a.action_space == b.action_space


def test_bad_input_is_a_python_exception():
    env = exptd.CartPoleEnv()
    with pytest.raises(ValueError, match="before reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action 2"):
        env.step(2)
    with pytest.raises(ValueError, match="invalid action -1"):
        env.step(-1)
    with pytest.raises(TypeError, match="unknown constant"):
        exptd.CartPoleEnv(lenght=0.8)
    with pytest.raises(ValueError, match="length"):
        exptd.CartPoleEnv(length=-1.0)
    with pytest.raises(ValueError, match="render_mode"):
        exptd.CartPoleEnv(render_mode="human")
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"low": 1.0, "high": -1.0})
    with pytest.raises(ValueError, match="state has 3 values"):
        env.unwrapped.state = [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="max_episode_steps"):
        exptd.AcrobotEnv(max_episode_steps=0)


def test_a_rendered_frame_has_gymnasiums_size_and_follows_the_state():
    env = gym.make("exptd/CartPole-v1", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (400, 600, 3) and first.dtype == np.uint8
    for _ in range(10):
        env.step(1)
    assert not np.array_equal(first, env.render())
    acro = gym.make("exptd/Acrobot-v1", render_mode="rgb_array")
    acro.reset(seed=0)
    assert acro.render().shape == (500, 500, 3)
    # No render mode: Gymnasium's warning and None.
    plain = exptd.CartPoleEnv()
    plain.reset(seed=0)
    with pytest.warns(UserWarning):
        assert plain.render() is None


def test_frames_reach_gymnasiums_wrappers():
    # RecordVideo and RenderCollection read env.render(); RenderCollection keeps the frames.
    env = gym.wrappers.RenderCollection(gym.make("exptd/Acrobot-v1", render_mode="rgb_array"))
    env.reset(seed=0)
    for _ in range(5):
        env.step(2)
    frames = env.render()
    assert len(frames) == 6 and all(f.shape == (500, 500, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[-1])
