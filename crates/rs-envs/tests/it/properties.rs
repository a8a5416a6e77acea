//! Property tests: no input makes an environment panic; bad input is an error.

use proptest::prelude::*;
use rs_envs::{Acrobot, AcrobotConfig, CartPole, CartPoleConfig, Env, EnvError};

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![-1e3..1e3f64, -1e300..1e300f64, Just(0.0), Just(-0.0)]
}

proptest! {
    #[test]
    fn cartpole_steps_from_any_finite_state(state in prop::array::uniform4(finite()),
                                            actions in prop::collection::vec(0usize..2, 1..50),
                                            seed in any::<u64>()) {
        let mut env = CartPole::new(CartPoleConfig::default());
        env.reset(Some(seed));
        env.set_state(&state).unwrap();
        for a in actions {
            let step = env.step(a).unwrap();
            prop_assert!(step.reward == 1.0 || step.reward == 0.0);
        }
    }

    #[test]
    fn acrobot_steps_from_any_finite_state(state in prop::array::uniform4(finite()),
                                           actions in prop::collection::vec(0usize..3, 1..20),
                                           seed in any::<u64>()) {
        let mut env = Acrobot::new(AcrobotConfig::default());
        env.reset(Some(seed));
        env.set_state(&state).unwrap();
        for a in actions {
            let step = env.step(a).unwrap();
            prop_assert!(step.reward == -1.0 || step.reward == 0.0);
            let s = env.state();
            // Finite angles are wrapped into [-π, π]; finite velocities are bounded.
            if s.iter().all(|x| x.is_finite()) {
                prop_assert!(s[0].abs() <= std::f64::consts::PI && s[1].abs() <= std::f64::consts::PI);
                prop_assert!(s[2].abs() <= 4.0 * std::f64::consts::PI);
            }
        }
    }

    #[test]
    fn invalid_actions_are_errors(a in 2usize.., b in 3usize..) {
        let mut cp = CartPole::new(CartPoleConfig::default());
        cp.reset(Some(0));
        prop_assert_eq!(cp.step(a), Err(EnvError::InvalidAction { action: a, num_actions: 2 }));
        let mut ac = Acrobot::new(AcrobotConfig::default());
        ac.reset(Some(0));
        prop_assert_eq!(ac.step(b), Err(EnvError::InvalidAction { action: b, num_actions: 3 }));
    }

    #[test]
    fn stepping_before_reset_is_an_error(a in 0usize..2) {
        let mut cp = CartPole::new(CartPoleConfig::default());
        prop_assert_eq!(cp.step(a), Err(EnvError::ResetNeeded));
        let mut ac = Acrobot::new(AcrobotConfig::default());
        prop_assert_eq!(ac.step(a), Err(EnvError::ResetNeeded));
    }

    #[test]
    fn same_seed_same_episode(seed in any::<u64>()) {
        let run = |seed| {
            let mut env = Acrobot::new(AcrobotConfig::default());
            let mut out = vec![env.reset(Some(seed)).to_vec()];
            for t in 0..10 { out.push(env.step(t % 3).unwrap().observation.to_vec()); }
            out
        };
        prop_assert_eq!(run(seed), run(seed));
    }
}

#[test]
fn wrong_state_length_is_an_error() {
    let mut env = CartPole::new(CartPoleConfig::default());
    assert_eq!(
        env.set_state(&[0.0; 3]),
        Err(EnvError::StateLength {
            got: 3,
            expected: 4
        })
    );
}

#[test]
fn bad_reset_bounds_are_an_error() {
    let mut env = CartPole::new(CartPoleConfig::default());
    assert!(matches!(
        env.reset_with_bounds(Some(0), 0.1, -0.1),
        Err(EnvError::InvalidBounds { .. })
    ));
    let mut env = Acrobot::new(AcrobotConfig::default());
    let obs = env.reset_with_bounds(Some(0), 0.0, 0.0).unwrap();
    assert_eq!(obs.as_slice(), &[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn time_limit_truncates_on_the_limit_step_and_after() {
    let mut env = CartPole::new(CartPoleConfig {
        max_episode_steps: Some(3),
        ..CartPoleConfig::default()
    });
    env.reset(Some(0));
    let flags: Vec<bool> = (0..5).map(|t| env.step(t % 2).unwrap().truncated).collect();
    assert_eq!(flags, [false, false, true, true, true]);
    env.reset(None);
    assert!(!env.step(0).unwrap().truncated);
}

#[test]
fn cartpole_pays_once_after_termination() {
    let mut env = CartPole::new(CartPoleConfig::default());
    env.reset(Some(0));
    env.set_state(&[2.39, 5.0, 0.0, 0.0]).unwrap();
    let first = env.step(1).unwrap();
    assert!(first.terminated);
    assert_eq!(first.reward, 1.0);
    let second = env.step(1).unwrap();
    assert!(second.terminated);
    assert_eq!(second.reward, 0.0);
}

#[test]
fn set_param_validates() {
    let mut c = CartPoleConfig::default();
    c.set_param("length", 0.8).unwrap();
    assert_eq!(c.length, 0.8);
    // length alone leaves polemass_length derived from it unless set explicitly
    assert_eq!(c.polemass_length(), 0.1 * 0.8);
    c.set_param("polemass_length", 0.05).unwrap();
    assert_eq!(c.polemass_length(), 0.05);
    assert!(matches!(
        c.set_param("length", -1.0),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(matches!(
        c.set_param("masspole", f64::NAN),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(matches!(
        c.set_param("lenght", 1.0),
        Err(EnvError::UnknownParameter { .. })
    ));
    assert!(matches!(
        c.set_param("max_episode_steps", 1.5),
        Err(EnvError::InvalidParameter { .. })
    ));
    let mut a = AcrobotConfig::default();
    a.set_param("LINK_LENGTH_1", 1.3).unwrap();
    assert_eq!(a.link_length_1, 1.3);
    assert!(matches!(
        a.set_param("link_mass_2", 0.0),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(matches!(
        a.set_param("torque_noise_max", -0.1),
        Err(EnvError::InvalidParameter { .. })
    ));
}

#[test]
fn snapshots_continue_bit_for_bit() {
    let mut a = Acrobot::new(AcrobotConfig {
        torque_noise_max: 0.1,
        ..AcrobotConfig::default()
    });
    a.reset(Some(3));
    for t in 0..7 {
        a.step(t % 3).unwrap();
    }
    let json = serde_json::to_string(&a.save().unwrap()).unwrap();
    let mut b = Acrobot::new(AcrobotConfig {
        torque_noise_max: 0.1,
        ..AcrobotConfig::default()
    });
    b.restore(serde_json::from_str::<rs_envs::SavedEnv>(&json).unwrap())
        .unwrap();
    // `a` has stepped (and keeps its lengths' squares), `b` not yet: the same environment
    assert_eq!(a, b);
    for t in 0..50 {
        let (x, y) = (a.step(t % 3).unwrap(), b.step(t % 3).unwrap());
        assert_eq!(x, y);
        if x.terminated || x.truncated {
            assert_eq!(a.reset(None), b.reset(None));
        }
    }
    assert_eq!(a.state(), b.state());
}

#[test]
fn a_saved_environment_is_refused_by_another_kind_or_other_constants() {
    let mut a = CartPole::new(CartPoleConfig::default());
    a.reset(Some(1));
    let saved = a.save().unwrap();
    assert_eq!(saved.env, "cartpole");
    let err = Acrobot::new(AcrobotConfig::default())
        .restore(saved.clone())
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "cannot restore a saved environment into `acrobot`: it is a `cartpole` environment, not `acrobot`"
    );
    let mut heavier = CartPole::new(CartPoleConfig {
        masspole: 0.2,
        ..CartPoleConfig::default()
    });
    let err = heavier.restore(saved.clone()).unwrap_err();
    assert!(err.to_string().contains("its constants differ"), "{err}");
    let never_reset = CartPole::new(CartPoleConfig::default()).save().unwrap();
    let err = CartPole::new(CartPoleConfig::default())
        .restore(never_reset)
        .unwrap_err();
    assert!(err.to_string().contains("never reset"), "{err}");
    // the fields are the environment's own serde fields beside its name
    let json = serde_json::to_value(&saved).unwrap();
    assert_eq!(json["env"], "cartpole");
    assert!(json.get("config").is_some() && json.get("state").is_some());
}
