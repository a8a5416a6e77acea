//! The agents of a population: each one's seed, risk parameter and learning rates, and what it
//! may override of its learner's settings.

use crate::variant::Variant;
use serde::{Deserialize, Serialize};

/// One agent of a population: its seed, risk parameter and learning rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentSpec {
    /// The agent's seed: its initial weights, action stream and environment resets.
    pub seed: u64,
    /// Risk parameter β (0 = risk-neutral learner; < 0 risk-averse; > 0 risk-seeking).
    pub beta: f64,
    /// The actor's learning rate.
    pub lr_actor: f64,
    /// The critic's learning rate.
    pub lr_critic: f64,
    /// This agent's departures from the mathematics where they differ from its learner's
    /// (rs-agent's `ActorCriticConfig::variant`), so that agents of several variants train as one
    /// population. Default: none (the learner's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<Variant>,
    /// This agent's reward scale where it differs from its learner's. Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward_scale: Option<f64>,
    /// This agent's neutral terminal value where it differs from its learner's
    /// (rs-agent's `ActorCriticConfig::terminal_value`). Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminal_value: Option<f64>,
    /// This agent's training episodes where they differ from its run's (read by the
    /// command line, not by the learners). Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episodes: Option<u64>,
}

impl AgentSpec {
    /// An agent with one learning rate for actor and critic (as in the paper).
    pub fn new(seed: u64, beta: f64, lr: f64) -> Self {
        AgentSpec {
            seed,
            beta,
            lr_actor: lr,
            lr_critic: lr,
            variant: None,
            reward_scale: None,
            terminal_value: None,
            episodes: None,
        }
    }

    /// Whether the agent overrides its learner's variant or reward scale.
    pub fn has_overrides(&self) -> bool {
        self.variant.is_some() || self.reward_scale.is_some() || self.terminal_value.is_some()
    }
}
