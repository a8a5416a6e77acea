//! The published code's departures from the mathematics as settings: which terminal value,
//! which actor sign rule, whether losses are weighted by γ^t, which critic space, when learning
//! stops. The
//! equations each selects are in [`crate::td`]; [`crate::td::authors`] explains them.

use serde::{Deserialize, Serialize};

/// The value of a terminal state for the exponential critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum TerminalValue {
    /// V̄(terminal) = 1, u' = 0 (the mathematics). Default.
    #[default]
    One,
    /// V̄(terminal) = 0, so the target is exp(βr + γ·ln 1e-15) ≈ 0 (the published code).
    Zero,
}

impl TerminalValue {
    /// V̄' used on termination.
    pub fn linear(self) -> f64 {
        match self {
            TerminalValue::One => 1.0,
            TerminalValue::Zero => 0.0,
        }
    }

    /// ln(1e-15 + relu(V̄')) as the authors' code takes it; for [`TerminalValue::One`] the
    /// mathematics' exact ln 1 = 0.
    pub fn log(self) -> f64 {
        match self {
            TerminalValue::One => 0.0,
            TerminalValue::Zero => 1e-15f64.ln(),
        }
    }
}

/// How the actor's advantage is scaled by β.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SignRule {
    /// β (the gradient of E[β e^{βR}]). Default.
    #[default]
    Beta,
    /// |β|, negated when β < 0 and the environment's rewards are negative (the published code).
    AbsBeta,
}

impl SignRule {
    /// The factor multiplying (e^τ − V̄) in the advantage.
    pub fn actor_scale(self, beta: f64, negative_rewards: bool) -> f64 {
        match self {
            SignRule::Beta => beta,
            SignRule::AbsBeta if beta < 0.0 && negative_rewards => -beta.abs(),
            SignRule::AbsBeta => beta.abs(),
        }
    }
}

/// What the exponential critic's output represents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum CriticSpace {
    /// u(s) ≈ ln V̄(s) (the project's log-space critic). Default.
    #[default]
    Log,
    /// V̄(s) itself (the published code).
    Linear,
}

/// When an agent stops learning (it keeps playing its episodes either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum StopRule {
    /// Learn for the whole budget (the mathematics). Default.
    #[default]
    None,
    /// The published code's rules for the environment ([`crate::runner::stopping`]): both
    /// stop learning once their ten-episode means go flat, and Acrobot also once ten
    /// consecutive ten-episode means past the twentieth reach the goal.
    Authors,
}

/// The departures from the mathematics, each on its own. `Variant::default()` is the
/// mathematics; [`Variant::authors`] is the published code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Variant {
    /// Terminal value of the exponential critic. Default [`TerminalValue::One`].
    pub terminal: TerminalValue,
    /// Actor sign rule. Default [`SignRule::Beta`].
    pub sign: SignRule,
    /// Weight both losses by γ^t (t = step within the episode). Default false.
    pub discount_weighting: bool,
    /// Critic output space. Default [`CriticSpace::Log`].
    pub critic_space: CriticSpace,
    /// When learning stops. Default [`StopRule::None`].
    pub stop_rule: StopRule,
}

impl Variant {
    /// Every departure of the published code at once.
    pub fn authors() -> Self {
        Variant {
            terminal: TerminalValue::Zero,
            sign: SignRule::AbsBeta,
            discount_weighting: true,
            critic_space: CriticSpace::Linear,
            stop_rule: StopRule::Authors,
        }
    }

    /// True for the mathematics (no departure).
    pub fn is_default(&self) -> bool {
        *self == Variant::default()
    }
}
