//! The published code's departures from the mathematics as settings: which terminal value,
//! which actor sign rule, whether losses are weighted by γ^t, which critic space, when learning
//! stops. The
//! equations each selects are in rs-agent's `td` module; `td::authors` explains them.

use rs_envs::EnvKind;
use serde::{Deserialize, Serialize};

/// The published stopping rules' parameters ([`StopRule::Authors`]; the rules themselves are
/// in rs-agent's `runner::stopping`): rule 1 stops an agent once the last 20 ten-episode means
/// span less than `sensitivity`; rule 2, where a `goal` is given, once the last ten are all at
/// least `goal`. The built-in environments' are those of their published run scripts
/// ([`Self::for_env`]); another environment's are given as a learner setting
/// (`ActorCriticConfig::stopping`), e.g. [`Self::for_returns`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AuthorsStopping {
    /// Rule 1's threshold on the span of the last 20 loop means, in return units: int(2% of
    /// the return range); 4 for the built-in environments' range of 200.
    pub sensitivity: f64,
    /// Rule 2's goal: a loop mean at least this is at the goal (Acrobot: −100); `None`: rule 1
    /// alone (Cart-Pole).
    pub goal: Option<f64>,
}

impl AuthorsStopping {
    /// Rule 1 alone, at the built-in sensitivity 4 (Cart-Pole's run script, `cut_lr = 0`).
    pub const fn flat() -> Self {
        AuthorsStopping {
            sensitivity: 4.0,
            goal: None,
        }
    }

    /// Rules 1 and 2 with `goal`, at the built-in sensitivity 4 (Acrobot's run script,
    /// `cut_lr = 1`, goal −100).
    pub const fn flat_or_goal(goal: f64) -> Self {
        AuthorsStopping {
            sensitivity: 4.0,
            goal: Some(goal),
        }
    }

    /// The rules the published run script of `env` applies.
    pub fn for_env(env: EnvKind) -> Self {
        match env {
            EnvKind::Cartpole => Self::flat(),
            EnvKind::Acrobot => Self::flat_or_goal(-100.0),
        }
    }

    /// The rules as the published code derives them for an environment whose episode returns
    /// span `range` (its largest return less its smallest): sensitivity int(2% of `range`),
    /// rule 2 with `goal` where one is given. `for_returns(200.0, None)` is [`Self::flat`].
    pub fn for_returns(range: f64, goal: Option<f64>) -> Self {
        AuthorsStopping {
            sensitivity: (0.02 * range.abs()).trunc(),
            goal,
        }
    }
}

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

/// Whether an environment's rewards are never positive (its `reward_bounds` end at or below 0,
/// as Acrobot's do): the published code's sign rule ([`SignRule::AbsBeta`]) negates |β| for
/// β < 0 there. Unknown bounds count as not negative.
pub fn rewards_are_negative(reward_bounds: Option<(f64, f64)>) -> bool {
    reward_bounds.is_some_and(|(_, highest)| highest <= 0.0)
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
    /// The published code's rules for the environment (rs-agent's `runner::stopping`): both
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

    /// The critic in linear space, V̄ itself, and nothing else of the published code (the
    /// `linear` learner of the experiments).
    pub fn linear() -> Self {
        Variant {
            critic_space: CriticSpace::Linear,
            ..Variant::default()
        }
    }

    /// True for the mathematics (no departure).
    pub fn is_default(&self) -> bool {
        *self == Variant::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_sign_rule_reads_the_reward_bounds() {
        assert!(rewards_are_negative(Some((-1.0, 0.0))));
        assert!(!rewards_are_negative(Some((0.0, 1.0))));
        assert!(!rewards_are_negative(Some((-1.0, 0.5))));
        assert!(!rewards_are_negative(None));
        // |β| negated for β < 0 where the rewards are negative, |β| otherwise
        assert_eq!(SignRule::AbsBeta.actor_scale(-0.1, true), -0.1);
        assert_eq!(SignRule::AbsBeta.actor_scale(-0.1, false), 0.1);
        assert_eq!(SignRule::Beta.actor_scale(-0.1, true), -0.1);
    }
}
