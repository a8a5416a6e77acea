//! Discrete-observation environments as [`Env`]s: the state index one-hot encoded.
//!
//! A tabular problem (a chain, a grid, a random walk) implements [`DiscreteEnv`], whose states
//! are numbered `0..num_states()`, and [`OneHot`] turns it into an [`Env`] whose observation is
//! the vector with a 1 at the current state's index and 0 elsewhere, so the networks of
//! `rs-agent` can learn on it.
//!
//! ```
//! use rs_envs::onehot::{DiscreteEnv, DiscreteStep, OneHot};
//! use rs_envs::{Env, EnvError};
//!
//! /// Two states: action 1 in state 0 ends the episode with reward 1.
//! struct Door(usize);
//! impl DiscreteEnv for Door {
//!     fn num_states(&self) -> usize { 2 }
//!     fn num_actions(&self) -> usize { 2 }
//!     fn reset(&mut self, _seed: Option<u64>) -> usize { self.0 = 0; 0 }
//!     fn step(&mut self, action: usize) -> Result<DiscreteStep, EnvError> {
//!         self.0 = action;
//!         Ok(DiscreteStep { state: action, reward: action as f64, terminated: action == 1, truncated: false })
//!     }
//!     fn state(&self) -> usize { self.0 }
//!     fn set_state(&mut self, s: usize) -> Result<(), EnvError> { self.0 = s; Ok(()) }
//! }
//!
//! let mut env = OneHot::new(Door(0));
//! assert_eq!(&*env.reset(Some(0)), &[1.0, 0.0]);
//! assert_eq!(&*env.step(1).unwrap().observation, &[0.0, 1.0]);
//! ```

use crate::{Env, EnvError, Observation, Step};

/// What one step of a [`DiscreteEnv`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteStep {
    /// The next state's index, in `0..num_states()`.
    pub state: usize,
    /// The reward.
    pub reward: f64,
    /// The state is terminal.
    pub terminated: bool,
    /// A time limit cut the episode (the state is not terminal).
    pub truncated: bool,
}

/// An environment with finitely many states, numbered `0..num_states()`, and discrete actions.
pub trait DiscreteEnv {
    /// Number of states.
    fn num_states(&self) -> usize;
    /// Number of actions.
    fn num_actions(&self) -> usize;
    /// Start an episode (re-seeding with `Some(seed)`); the first state's index.
    fn reset(&mut self, seed: Option<u64>) -> usize;
    /// One step with `action` in `0..num_actions()`.
    fn step(&mut self, action: usize) -> Result<DiscreteStep, EnvError>;
    /// The current state's index.
    fn state(&self) -> usize;
    /// Put the environment in state `state`.
    fn set_state(&mut self, state: usize) -> Result<(), EnvError>;
}

/// A [`DiscreteEnv`] seen through one-hot observations of size `num_states()`.
#[derive(Debug, Clone)]
pub struct OneHot<E> {
    inner: E,
}

impl<E: DiscreteEnv> OneHot<E> {
    /// Wrap `inner`.
    pub fn new(inner: E) -> Self {
        OneHot { inner }
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The one-hot vector of state `s`.
    pub fn encode(&self, s: usize) -> Observation {
        let mut v = vec![0.0f32; self.inner.num_states()];
        if let Some(x) = v.get_mut(s) {
            *x = 1.0;
        }
        Observation::from(v)
    }
}

impl<E: DiscreteEnv> Env for OneHot<E> {
    fn observation_size(&self) -> usize {
        self.inner.num_states()
    }

    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }

    fn reset(&mut self, seed: Option<u64>) -> Observation {
        let s = self.inner.reset(seed);
        self.encode(s)
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if action >= self.inner.num_actions() {
            return Err(EnvError::InvalidAction {
                action,
                num_actions: self.inner.num_actions(),
            });
        }
        let st = self.inner.step(action)?;
        Ok(Step {
            observation: self.encode(st.state),
            reward: st.reward,
            terminated: st.terminated,
            truncated: st.truncated,
        })
    }

    fn state(&self) -> Vec<f64> {
        vec![self.inner.state() as f64]
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), EnvError> {
        crate::check_state_len(state, 1)?;
        let s = state[0];
        if !(s >= 0.0 && s.fract() == 0.0 && (s as usize) < self.inner.num_states()) {
            return Err(EnvError::InvalidParameter {
                name: "state".into(),
                value: s,
                reason: "not the index of a state",
            });
        }
        self.inner.set_state(s as usize)
    }

    fn observation(&self) -> Observation {
        self.encode(self.inner.state())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ten-state walk: action 0 left, 1 right; the right end terminates with reward 1.
    struct Walk(usize);

    impl DiscreteEnv for Walk {
        fn num_states(&self) -> usize {
            10
        }
        fn num_actions(&self) -> usize {
            2
        }
        fn reset(&mut self, _seed: Option<u64>) -> usize {
            self.0 = 5;
            5
        }
        fn step(&mut self, action: usize) -> Result<DiscreteStep, EnvError> {
            self.0 = if action == 0 {
                self.0.saturating_sub(1)
            } else {
                (self.0 + 1).min(9)
            };
            Ok(DiscreteStep {
                state: self.0,
                reward: f64::from(u8::from(self.0 == 9)),
                terminated: self.0 == 9,
                truncated: false,
            })
        }
        fn state(&self) -> usize {
            self.0
        }
        fn set_state(&mut self, s: usize) -> Result<(), EnvError> {
            self.0 = s;
            Ok(())
        }
    }

    #[test]
    fn ten_states_are_ten_one_hot_values() {
        let mut env = OneHot::new(Walk(0));
        assert_eq!(env.observation_size(), 10);
        let obs = env.reset(Some(1));
        assert_eq!(obs.len(), 10, "longer than the inline size");
        assert_eq!(obs.iter().position(|&x| x == 1.0), Some(5));
        assert_eq!(obs.iter().sum::<f32>(), 1.0);
        for _ in 0..4 {
            env.step(1).unwrap();
        }
        let last = env.step(1).unwrap();
        assert!(last.terminated && last.reward == 1.0);
        assert_eq!(last.observation.iter().position(|&x| x == 1.0), Some(9));
        assert!(env.step(2).is_err());
        assert!(env.set_state(&[3.5]).is_err() && env.set_state(&[10.0]).is_err());
        env.set_state(&[2.0]).unwrap();
        assert_eq!(env.observation().iter().position(|&x| x == 1.0), Some(2));
    }

    #[test]
    fn observations_of_any_size() {
        for n in [0, 1, 6, 8, 9, 100] {
            let v: Vec<f32> = (0..n).map(|i| i as f32).collect();
            let o = Observation::from_slice(&v);
            assert_eq!(o.as_slice(), &v[..], "n = {n}");
            assert_eq!(Observation::from(v.clone()), o);
        }
    }
}
