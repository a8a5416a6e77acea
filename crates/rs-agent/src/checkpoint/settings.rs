//! A learner's settings as a checkpoint keeps them: which algorithm and its config, every
//! agent's spec, and the spaces of the environment, so that [`crate::Trainer::load`] rebuilds
//! the learner from the file alone and [`crate::Trainer::resume`] refuses a learner whose
//! settings differ, naming the field.

use crate::any_learner::AnyLearner;
use crate::ops::PopulationBackend;
use crate::reinforce::ReinforceConfig;
use crate::spec::AgentSpec;
use crate::td::ActorCriticConfig;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Which learner, and its configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "algorithm", rename_all = "kebab-case")]
pub enum LearnerConfig {
    /// The TD actor-critic ([`crate::ActorCritic`]).
    ActorCritic(ActorCriticConfig),
    /// Risk-sensitive REINFORCE ([`crate::Reinforce`]).
    Reinforce(ReinforceConfig),
}

/// Everything a learner is built from ([`Self::init`] builds it again).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LearnerSettings {
    /// The algorithm and its config.
    pub config: LearnerConfig,
    /// The agents, in population order: seed, β, rates, per-agent overrides.
    pub agents: Vec<AgentSpec>,
    /// The environment's observation size.
    pub observation_size: usize,
    /// The environment's number of actions.
    pub num_actions: usize,
    /// Whether the environment's rewards are never positive (the `authors` sign rule).
    pub negative_rewards: bool,
}

/// A learner [`crate::Trainer::load`] can rebuild from a checkpoint's settings: [`AnyLearner`]
/// (either algorithm; what `Trainer::<B>::load` gives), or [`crate::ActorCritic`] or
/// [`crate::Reinforce`] alone (the type `Trainer::new` gave the run), refusing a checkpoint of
/// the other algorithm.
pub trait FromSettings<B: PopulationBackend>: super::CheckpointLearner<B> {
    /// A fresh learner of `settings`, or why these settings are not this learner's.
    fn from_settings(settings: &LearnerSettings, device: &B::Device) -> Result<Self, String>;
}

impl<B: PopulationBackend> FromSettings<B> for AnyLearner<B> {
    fn from_settings(settings: &LearnerSettings, device: &B::Device) -> Result<Self, String> {
        Ok(settings.init(device))
    }
}

impl<B: PopulationBackend> FromSettings<B> for crate::ActorCritic<B> {
    fn from_settings(settings: &LearnerSettings, device: &B::Device) -> Result<Self, String> {
        match settings.init(device) {
            AnyLearner::Ac(l) => Ok(l),
            AnyLearner::Reinforce(_) => Err(
                "the checkpoint is of REINFORCE, not the TD actor-critic: load it as \
                 Trainer<B, Reinforce<B>> or Trainer<B> (AnyLearner)"
                    .into(),
            ),
        }
    }
}

impl<B: PopulationBackend> FromSettings<B> for crate::Reinforce<B> {
    fn from_settings(settings: &LearnerSettings, device: &B::Device) -> Result<Self, String> {
        match settings.init(device) {
            AnyLearner::Reinforce(l) => Ok(l),
            AnyLearner::Ac(_) => Err(
                "the checkpoint is of the TD actor-critic, not REINFORCE: load it as \
                 Trainer<B, ActorCritic<B>> or Trainer<B> (AnyLearner)"
                    .into(),
            ),
        }
    }
}

impl LearnerSettings {
    /// A fresh learner of these settings (the initial weights of every agent's seed).
    pub fn init<B: PopulationBackend>(&self, device: &B::Device) -> AnyLearner<B> {
        let (d, a) = (self.observation_size, self.num_actions);
        match &self.config {
            LearnerConfig::ActorCritic(c) => {
                AnyLearner::Ac(c.init(&self.agents, d, a, self.negative_rewards, device))
            }
            LearnerConfig::Reinforce(c) => {
                AnyLearner::Reinforce(c.init(&self.agents, d, a, device))
            }
        }
    }

    /// The fields in which `other` differs from `self`, as paths (`agents[3].beta`,
    /// `config.gamma`, `config.actor.hidden`), in document order. An agent's `episodes` is
    /// not a learner setting (a resumed run may extend its budget) and is not compared.
    pub fn differences(&self, other: &LearnerSettings) -> Vec<String> {
        let mut a = serde_json::to_value(self).expect("settings serialize");
        let mut b = serde_json::to_value(other).expect("settings serialize");
        for v in [&mut a, &mut b] {
            if let Some(agents) = v.get_mut("agents").and_then(Value::as_array_mut) {
                for agent in agents {
                    if let Some(o) = agent.as_object_mut() {
                        o.remove("episodes");
                    }
                }
            }
        }
        let mut out = Vec::new();
        diff("", &a, &b, &mut out);
        out
    }
}

/// Whether the difference at `path` is one the caller allowed: an entry of `allowed` names the
/// full path (`agents[3].lr_actor`), the path without its indices (`agents.lr_actor`) or its
/// last field (`lr_actor`).
pub fn is_allowed(path: &str, allowed: &[&str]) -> bool {
    let mut plain = String::with_capacity(path.len());
    let mut depth = 0usize;
    for c in path.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth = depth.saturating_sub(1),
            _ if depth == 0 => plain.push(c),
            _ => {}
        }
    }
    let last = plain.rsplit('.').next().unwrap_or(&plain);
    allowed
        .iter()
        .any(|&a| a == path || a == plain || a == last)
}

fn diff(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    let child = |key: &str| {
        if path.is_empty() {
            key.to_string()
        } else {
            format!("{path}.{key}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                match y.get(k) {
                    Some(vb) => diff(&child(k), va, vb, out),
                    None => out.push(child(k)),
                }
            }
            out.extend(y.keys().filter(|k| !x.contains_key(*k)).map(|k| child(k)));
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() && path == "agents" => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                diff(&format!("{path}[{i}]"), va, vb, out);
            }
        }
        _ if a != b => out.push(if path.is_empty() {
            "settings".into()
        } else {
            path.into()
        }),
        _ => {}
    }
}
