//! The built-in environments behind Burn's `burn_rl::Environment` (feature `burn-rl`): the
//! same states, rewards and ends as `rs_envs` itself, `done` for a terminal state and
//! `truncated` for the time limit.

use exptd::agent::burn_rl::{BurnRlEnv, BurnRlError, Environment};
use exptd::envs::{EnvKind, EnvSpec};

/// Steps `env` (through `burn_rl`) and a twin (directly) with the same actions; returns the
/// steps until the first episode ended and how it ended (done, truncated).
fn compare(kind: EnvKind, seed: u64, action: impl Fn(usize) -> usize) -> (usize, bool, bool) {
    let spec = EnvSpec::paper(kind);
    let mut wrapped: BurnRlEnv = BurnRlEnv::from_spec(&spec, Some(seed)).unwrap();
    let mut direct = spec.make();
    let first = direct.reset(Some(seed));
    assert_eq!(wrapped.state(), first.to_vec(), "seeded reset");
    for t in 0.. {
        let a = action(t);
        let want = direct.step(a).unwrap();
        let got = wrapped.step(a);
        assert_eq!(got.next_state, want.observation.to_vec(), "step {t}");
        assert_eq!(got.reward.to_bits(), want.reward.to_bits());
        assert_eq!((got.done, got.truncated), (want.terminated, want.truncated));
        assert_eq!(wrapped.state(), got.next_state);
        if got.done || got.truncated {
            // burn_rl's reset takes no seed: it continues the stream, as an unseeded reset
            wrapped.reset();
            assert_eq!(wrapped.state(), direct.reset(None).to_vec());
            return (t + 1, got.done, got.truncated);
        }
    }
    unreachable!()
}

#[test]
fn cartpole_falls_and_is_done() {
    // pushing right all the time tips the pole within a few dozen steps
    let (steps, done, truncated) = compare(EnvKind::Cartpole, 3, |_| 1);
    assert!(done && !truncated && steps < 50, "{steps}");
}

#[test]
fn acrobot_without_swinging_is_truncated_at_its_limit() {
    // torque that never follows the swing does not raise the tip: the time limit ends it
    let (steps, done, truncated) = compare(EnvKind::Acrobot, 5, |_| 1);
    assert!(!done && truncated, "{steps}");
    assert_eq!(
        steps,
        EnvSpec::paper(EnvKind::Acrobot)
            .max_episode_steps()
            .unwrap() as usize
    );
    assert_eq!(<BurnRlEnv as Environment>::MAX_STEPS, 200);
}

#[test]
fn a_wrong_step_limit_and_an_invalid_action_are_errors() {
    let spec = EnvSpec::paper(EnvKind::Cartpole);
    let err = BurnRlEnv::<500>::from_spec(&spec, Some(0)).err().unwrap();
    assert!(
        matches!(
            err,
            BurnRlError::StepLimit {
                limit: Some(200),
                max: 500
            }
        ),
        "{err}"
    );
    let mut env: BurnRlEnv = BurnRlEnv::from_spec(&spec, Some(0)).unwrap();
    let before = env.state();
    let err = env.try_step(2).err().unwrap();
    assert_eq!(
        err.to_string(),
        "invalid action 2: this environment takes actions 0..2"
    );
    assert_eq!(env.state(), before);
    assert!(env.try_step(1).is_ok());
}
