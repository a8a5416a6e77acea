//! `check_env`: what Stable-Baselines3's `check_env` asks of a Gymnasium environment, asked of
//! an [`Env`] before it is trained on.
//!
//! ```
//! use rs_envs::{CartPole, CartPoleConfig, check_env};
//!
//! let report = check_env(&mut CartPole::new(CartPoleConfig::default())).unwrap();
//! assert!(report.stochastic_resets && report.saves);
//! ```

use crate::{Env, EnvError, Observation};

/// What [`check_env`] found of an environment that passed.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvReport {
    /// Seeds 0 to 9 did not all give the same first observation (false: resets look
    /// deterministic, which is right only for an environment that starts in one state).
    pub stochastic_resets: bool,
    /// The same seed gave the same first observation and the same episode twice.
    pub reproducible: bool,
    /// The environment saves itself and a restored copy continues bit for bit (false: it
    /// cannot be saved, so it cannot be checkpointed).
    pub saves: bool,
    /// Steps taken by the check.
    pub steps: usize,
}

/// Why [`check_env`] refused an environment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("check_env: {0}")]
pub struct EnvCheckError(pub String);

/// The most steps the check takes per episode.
const MAX_STEPS: usize = 10_000;

/// Check `env` as a learner will use it: a space of at least one observation and one action;
/// `reset` gives an observation of `observation_size` finite values (seeds 0 to 9: their
/// starts are compared, and seed 0 twice gives the same start and the same episode, action for
/// action); every `step` of an episode of actions cycling through the action space gives such
/// an observation and a finite reward, and an episode ends (terminated or truncated) within
/// 10,000 steps; an action outside the space is an error, not a panic; and where the
/// environment saves itself, a copy restored mid-episode continues bit for bit.
pub fn check_env(env: &mut dyn Env) -> Result<EnvReport, EnvCheckError> {
    let fail = |why: String| Err(EnvCheckError(why));
    let (d, n) = (env.observation_size(), env.num_actions());
    if d == 0 || n == 0 {
        return fail(format!(
            "observation_size() is {d} and num_actions() {n}; both must be at least 1"
        ));
    }
    let first = |env: &mut dyn Env, seed| -> Result<Observation, EnvCheckError> {
        let obs = env.reset(Some(seed));
        check_observation(&obs, d)
            .map_err(|why| EnvCheckError(format!("reset(Some({seed})): {why}")))?;
        Ok(obs)
    };
    let a = bits(&first(env, 0)?);
    let mut stochastic_resets = false;
    for seed in 1..10 {
        stochastic_resets |= bits(&first(env, seed)?) != a;
    }
    let (episode, steps) = play(env, 0, n)?;
    let (again, more) = play(env, 0, n)?;
    let reproducible = episode == again;
    if !reproducible {
        return fail(
            "the same seed gave another episode: every random choice must flow from reset's \
             seed"
                .into(),
        );
    }
    env.reset(Some(0));
    match env.step(n) {
        Err(EnvError::InvalidAction { .. }) => {}
        Err(other) => {
            return fail(format!(
                "step({n}), outside the action space 0..{n}, gave `{other}`, not InvalidAction"
            ));
        }
        Ok(_) => return fail(format!("step({n}) was accepted; the actions are 0..{n}")),
    }
    Ok(EnvReport {
        stochastic_resets,
        reproducible,
        saves: saves_and_restores(env, n)?,
        steps: steps + more + 1,
    })
}

/// An observation's values as bits (NaN compares by bits).
fn bits(obs: &[f32]) -> Vec<u32> {
    obs.iter().map(|v| v.to_bits()).collect()
}

fn check_observation(obs: &[f32], d: usize) -> Result<(), String> {
    if obs.len() != d {
        return Err(format!(
            "an observation of {} values; observation_size() says {d}",
            obs.len()
        ));
    }
    match obs.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("observation[{i}] = {}", obs[i])),
        None => Ok(()),
    }
}

/// One episode from `reset(Some(seed))`, action k mod `n` at step k: every step's output as
/// bits, and the steps taken.
fn play(env: &mut dyn Env, seed: u64, n: usize) -> Result<(Vec<Vec<u64>>, usize), EnvCheckError> {
    let d = env.observation_size();
    env.reset(Some(seed));
    let mut out = Vec::new();
    for k in 0..MAX_STEPS {
        let step = env
            .step(k % n)
            .map_err(|e| EnvCheckError(format!("step {k}: {e}")))?;
        check_observation(&step.observation, d)
            .map_err(|why| EnvCheckError(format!("step {k}: {why}")))?;
        if !step.reward.is_finite() {
            return Err(EnvCheckError(format!(
                "step {k}: the reward {}",
                step.reward
            )));
        }
        if let Some((lo, hi)) = env.reward_bounds()
            && !(lo..=hi).contains(&step.reward)
        {
            return Err(EnvCheckError(format!(
                "step {k}: the reward {} is outside the environment's reward_bounds [{lo}, {hi}]",
                step.reward
            )));
        }
        let mut row: Vec<u64> = step
            .observation
            .iter()
            .map(|v| u64::from(v.to_bits()))
            .collect();
        row.extend([
            step.reward.to_bits(),
            u64::from(step.terminated),
            u64::from(step.truncated),
        ]);
        out.push(row);
        if step.terminated || step.truncated {
            return Ok((out, k + 1));
        }
    }
    Err(EnvCheckError(format!(
        "no episode end (terminated or truncated) within {MAX_STEPS} steps: give the \
         environment a time limit"
    )))
}

/// Whether `env` saves itself; if it does, a copy restored after three steps must continue
/// as the original does.
fn saves_and_restores(env: &mut dyn Env, n: usize) -> Result<bool, EnvCheckError> {
    env.reset(Some(0));
    for k in 0..3 {
        let s = env
            .step(k % n)
            .map_err(|e| EnvCheckError(format!("step {k}: {e}")))?;
        if s.terminated || s.truncated {
            env.reset(None);
        }
    }
    let Some(saved) = env.save() else {
        return Ok(false);
    };
    let ahead = |env: &mut dyn Env| -> Result<Vec<u64>, EnvCheckError> {
        let mut out = Vec::new();
        for k in 0..5 {
            let s = env
                .step(k % n)
                .map_err(|e| EnvCheckError(format!("after restore, step {k}: {e}")))?;
            out.extend(s.observation.iter().map(|v| u64::from(v.to_bits())));
            out.push(s.reward.to_bits());
            if s.terminated || s.truncated {
                env.reset(None);
            }
        }
        Ok(out)
    };
    let original = ahead(env)?;
    env.restore(saved)
        .map_err(|e| EnvCheckError(format!("restore of its own save: {e}")))?;
    if ahead(env)? != original {
        return Err(EnvCheckError(
            "a restored copy went on differently from the original: save must hold the whole \
             state (constants, state, generator, counters)"
                .into(),
        ));
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Acrobot, AcrobotConfig, CartPole, CartPoleConfig, Step};

    #[test]
    fn the_built_in_environments_pass() {
        for env in [
            &mut CartPole::new(CartPoleConfig::default()) as &mut dyn Env,
            &mut Acrobot::new(AcrobotConfig::default()),
        ] {
            let r = check_env(env).unwrap();
            assert!(r.stochastic_resets && r.reproducible && r.saves, "{r:?}");
        }
    }

    /// An environment with one thing wrong at a time.
    struct Broken {
        nan_at: Option<usize>,
        len: usize,
        ends: bool,
        t: usize,
        /// What it declares as its reward bounds (its rewards are 1).
        bounds: Option<(f64, f64)>,
    }

    impl Env for Broken {
        fn observation_size(&self) -> usize {
            2
        }
        fn num_actions(&self) -> usize {
            2
        }
        fn reset(&mut self, _seed: Option<u64>) -> Observation {
            self.t = 0;
            Observation::from_slice(&[0.0, 0.0])
        }
        fn step(&mut self, action: usize) -> Result<Step, EnvError> {
            if action >= 2 {
                return Err(EnvError::InvalidAction {
                    action,
                    num_actions: 2,
                });
            }
            self.t += 1;
            let v = if self.nan_at == Some(self.t) {
                f32::NAN
            } else {
                0.5
            };
            Ok(Step {
                observation: Observation::from_slice(&vec![v; self.len]),
                reward: 1.0,
                terminated: self.ends && self.t >= 5,
                truncated: false,
            })
        }
        fn state(&self) -> Vec<f64> {
            Vec::new()
        }
        fn set_state(&mut self, _: &[f64]) -> Result<(), EnvError> {
            Ok(())
        }
        fn observation(&self) -> Observation {
            Observation::from_slice(&[0.0, 0.0])
        }
        fn reward_bounds(&self) -> Option<(f64, f64)> {
            self.bounds
        }
    }

    #[test]
    fn each_fault_is_named() {
        let check = |nan_at, len, ends| {
            check_env(&mut Broken {
                nan_at,
                len,
                ends,
                t: 0,
                bounds: Some((0.0, 1.0)),
            })
        };
        let r = check(None, 2, true).unwrap();
        assert!(!r.stochastic_resets && !r.saves && r.reproducible);
        let err = check(Some(3), 2, true).unwrap_err().to_string();
        assert!(err.contains("step 2: observation[0] = NaN"), "{err}");
        let err = check(None, 3, true).unwrap_err().to_string();
        assert!(err.contains("an observation of 3 values"), "{err}");
        let err = check(None, 2, false).unwrap_err().to_string();
        assert!(err.contains("no episode end"), "{err}");
        // a reward of 1 from an environment that says its rewards are at most 0
        let err = check_env(&mut Broken {
            nan_at: None,
            len: 2,
            ends: true,
            t: 0,
            bounds: Some((-1.0, 0.0)),
        })
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("step 0: the reward 1 is outside the environment's reward_bounds [-1, 0]"),
            "{err}"
        );
    }

    #[test]
    fn the_built_in_reward_bounds_hold_what_the_environments_pay() {
        let sutton = CartPoleConfig {
            sutton_barto_reward: true,
            ..CartPoleConfig::default()
        };
        for (env, bounds) in [
            (
                Box::new(CartPole::new(CartPoleConfig::default())) as Box<dyn Env>,
                (0.0, 1.0),
            ),
            (Box::new(CartPole::new(sutton)), (-1.0, 0.0)),
            (
                Box::new(Acrobot::new(AcrobotConfig::default())),
                (-1.0, 0.0),
            ),
        ] {
            let mut env = env;
            assert_eq!(env.reward_bounds(), Some(bounds));
            check_env(&mut *env).unwrap();
        }
    }
}
