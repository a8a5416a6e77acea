//! Test environments and helpers shared by the rs-agent tests.
#![allow(dead_code)]

use rs_envs::{Env, EnvError, NumpyRng, Observation, Step};

/// A two-armed bandit with equal means: arm 0 pays 1; arm 1 pays 0 or 2 with probability ½.
/// Every episode is one step; the observation is the constant [1].
pub struct Bandit {
    rng: Option<NumpyRng>,
    /// Added to every reward (a negative shift makes every reward ≤ 0).
    pub shift: f64,
}

impl Bandit {
    pub fn new(shift: f64) -> Self {
        Bandit { rng: None, shift }
    }
}

impl Env for Bandit {
    fn observation_size(&self) -> usize {
        1
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: Option<u64>) -> Observation {
        if let Some(s) = seed {
            self.rng = Some(NumpyRng::from_seed(s));
        }
        self.observation()
    }
    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        let rng = self.rng.as_mut().ok_or(EnvError::ResetNeeded)?;
        let reward = match action {
            0 => 1.0,
            1 => {
                if rng.next_double() < 0.5 {
                    0.0
                } else {
                    2.0
                }
            }
            _ => {
                return Err(EnvError::InvalidAction {
                    action,
                    num_actions: 2,
                });
            }
        };
        Ok(Step {
            observation: self.observation(),
            reward: reward + self.shift,
            terminated: true,
            truncated: false,
        })
    }
    fn state(&self) -> Vec<f64> {
        vec![]
    }
    fn set_state(&mut self, _: &[f64]) -> Result<(), EnvError> {
        Ok(())
    }
    fn observation(&self) -> Observation {
        Observation::from_slice(&[1.0])
    }
}

/// A chain of `len` states with one action: state i → i+1, reward 0 or 2 with probability ½
/// at every step. The episode terminates after `len` steps, or — with `truncate` — is cut by
/// a time limit there instead (never terminal). Observation: one-hot of the state.
pub struct Chain {
    pub len: usize,
    pub truncate: bool,
    /// Deterministic reward 1 instead of the coin.
    pub deterministic: bool,
    state: usize,
    rng: Option<NumpyRng>,
}

impl Chain {
    pub fn new(len: usize, truncate: bool, deterministic: bool) -> Self {
        Chain {
            len,
            truncate,
            deterministic,
            state: 0,
            rng: None,
        }
    }
}

impl Env for Chain {
    fn observation_size(&self) -> usize {
        self.len
    }
    fn num_actions(&self) -> usize {
        1
    }
    fn reset(&mut self, seed: Option<u64>) -> Observation {
        if let Some(s) = seed {
            self.rng = Some(NumpyRng::from_seed(s));
        }
        self.state = 0;
        self.observation()
    }
    fn step(&mut self, _action: usize) -> Result<Step, EnvError> {
        let rng = self.rng.as_mut().ok_or(EnvError::ResetNeeded)?;
        let reward = if self.deterministic {
            1.0
        } else if rng.next_double() < 0.5 {
            0.0
        } else {
            2.0
        };
        self.state += 1;
        let end = self.state >= self.len;
        if end && self.truncate {
            // A time limit: the last state is not terminal, the learner bootstraps from it.
            self.state = self.len - 1;
        }
        Ok(Step {
            observation: self.observation(),
            reward,
            terminated: end && !self.truncate,
            truncated: end && self.truncate,
        })
    }
    fn state(&self) -> Vec<f64> {
        vec![self.state as f64]
    }
    fn set_state(&mut self, s: &[f64]) -> Result<(), EnvError> {
        self.state = s[0] as usize;
        Ok(())
    }
    fn observation(&self) -> Observation {
        let mut v = [0.0f32; 6];
        v[self.state.min(self.len - 1)] = 1.0;
        Observation::from_slice(&v[..self.len])
    }
}
