//! Which environment a run uses: [`EnvKind`] names it, [`EnvSpec`] holds it with all its
//! constants (serialisable into a run's `config.json`).

use crate::{Acrobot, AcrobotConfig, CartPole, CartPoleConfig, Env, EnvError};
use serde::{Deserialize, Serialize};

/// The built-in environments, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum EnvKind {
    /// Cart-Pole (Gymnasium CartPole-v1 dynamics).
    Cartpole,
    /// Acrobot (Gymnasium Acrobot-v1 dynamics).
    Acrobot,
}

impl EnvKind {
    /// Short name (`cartpole`, `acrobot`).
    pub fn name(self) -> &'static str {
        match self {
            EnvKind::Cartpole => "cartpole",
            EnvKind::Acrobot => "acrobot",
        }
    }

    /// The name as people write it (`Cart-Pole`, `Acrobot`).
    pub fn title(self) -> &'static str {
        match self {
            EnvKind::Cartpole => "Cart-Pole",
            EnvKind::Acrobot => "Acrobot",
        }
    }
}

/// An environment and its configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case")]
pub enum EnvSpec {
    /// Cart-Pole.
    Cartpole(CartPoleConfig),
    /// Acrobot.
    Acrobot(AcrobotConfig),
}

impl EnvSpec {
    /// The paper's Cart-Pole: Gymnasium's constants, episodes capped at 200 steps.
    pub fn paper_cartpole() -> Self {
        EnvSpec::Cartpole(CartPoleConfig::v0())
    }

    /// The paper's Acrobot: Gymnasium's constants, episodes capped at 200 steps.
    pub fn paper_acrobot() -> Self {
        EnvSpec::Acrobot(AcrobotConfig {
            max_episode_steps: Some(200),
            ..AcrobotConfig::default()
        })
    }

    /// The paper's configuration of `kind` (episodes capped at 200 steps).
    pub fn paper(kind: EnvKind) -> Self {
        match kind {
            EnvKind::Cartpole => Self::paper_cartpole(),
            EnvKind::Acrobot => Self::paper_acrobot(),
        }
    }

    /// Which environment this is.
    pub fn kind(&self) -> EnvKind {
        match self {
            EnvSpec::Cartpole(_) => EnvKind::Cartpole,
            EnvSpec::Acrobot(_) => EnvKind::Acrobot,
        }
    }

    /// Short name (`cartpole`, `acrobot`).
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// A fresh environment.
    pub fn make(&self) -> Box<dyn Env + Send> {
        match self {
            EnvSpec::Cartpole(c) => Box::new(CartPole::new(c.clone())),
            EnvSpec::Acrobot(c) => Box::new(Acrobot::new(c.clone())),
        }
    }

    /// Observation size.
    pub fn observation_size(&self) -> usize {
        match self {
            EnvSpec::Cartpole(_) => 4,
            EnvSpec::Acrobot(_) => 6,
        }
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        match self {
            EnvSpec::Cartpole(_) => 2,
            EnvSpec::Acrobot(_) => 3,
        }
    }

    /// The smallest and the largest reward a step can give ([`crate::Env::reward_bounds`]).
    pub fn reward_bounds(&self) -> Option<(f64, f64)> {
        self.make().reward_bounds()
    }

    /// Set a constant by name.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        match self {
            EnvSpec::Cartpole(c) => c.set_param(name, value),
            EnvSpec::Acrobot(c) => c.set_param(name, value),
        }
    }

    /// Check every constant as [`EnvSpec::set_param`] would.
    pub fn validate(&self) -> Result<(), EnvError> {
        match self {
            EnvSpec::Cartpole(c) => c.validate(),
            EnvSpec::Acrobot(c) => c.validate(),
        }
    }

    /// The episode time limit.
    pub fn max_episode_steps(&self) -> Option<u32> {
        match self {
            EnvSpec::Cartpole(c) => c.max_episode_steps,
            EnvSpec::Acrobot(c) => c.max_episode_steps,
        }
    }
}
