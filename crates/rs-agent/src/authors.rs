//! The published code's behaviour (`MavridisChristos/RiskSensitiveRL`, `rsrl.py`) as a named
//! variant, with each of its departures from the mathematics selectable on its own.
//!
//! The authors' critic outputs V̄ directly (no log space) and computes
//!
//! ```text
//! V̄(s') := 0 when terminated, else sg(V̄_w(s'))
//! target  = exp(β·r + γ·ln(1e-15 + relu(V̄(s'))))     ≈ 0 on termination, not e^{βr}
//! critic loss = γ^t · (target − V̄_w(s))²
//! actor  loss = −γ^t · log π_θ(a|s) · A,   A = |β|·(target − V̄_w(s)),
//!               negated when β < 0 and the environment's rewards are negative (their Acrobot)
//! β = 0: target r + γ·V(s') with V(s') := 0 at termination, and the same γ^t weights
//! ```
//!
//! where t is the step index within the episode. The four departures, each a field of
//! [`Variant`]:
//!
//! 1. [`TerminalValue`]: V̄(terminal) = 0 (authors) instead of 1 (eq. 17's empty sum);
//! 2. [`SignRule`]: |β| with their negation rule instead of β — wrong for β < 0 with positive
//!    rewards, where a risk-averse agent unlearns its good actions;
//! 3. γ^t weighting of both losses;
//! 4. [`CriticSpace`]: the critic in linear rather than log space.

use crate::{PerAgent, TdTerms};
use burn::tensor::activation::relu;
use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Tensor};
use serde::{Deserialize, Serialize};

/// The value of a terminal state for the exponential critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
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
#[serde(rename_all = "kebab-case")]
pub enum CriticSpace {
    /// u(s) ≈ ln V̄(s) (the project's log-space critic). Default.
    #[default]
    Log,
    /// V̄(s) itself (the published code).
    Linear,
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
}

impl Variant {
    /// Every departure of the published code at once.
    pub fn authors() -> Self {
        Variant {
            terminal: TerminalValue::Zero,
            sign: SignRule::AbsBeta,
            discount_weighting: true,
            critic_space: CriticSpace::Linear,
        }
    }

    /// True for the mathematics (no departure).
    pub fn is_default(&self) -> bool {
        *self == Variant::default()
    }
}

/// The authors' linear-space exponential TD terms, every tensor `[P, N, 1]`.
///
/// `value` is V̄_w(s) (with gradient), `next_value` V̄_w(s') (detached here), `beta` and
/// `actor_scale` per agent (`[P, 1, 1]`), `terminal_value` the V̄' used on termination (per agent).
#[allow(clippy::too_many_arguments)]
pub fn linear_exponential_td<B: Backend>(
    value: Tensor<B, 3>,
    next_value: Tensor<B, 3>,
    reward: Tensor<B, 3>,
    terminated: Tensor<B, 3, Bool>,
    beta: Tensor<B, 3>,
    actor_scale: Tensor<B, 3>,
    gamma: f64,
    terminal_value: PerAgent<B>,
) -> TdTerms<B> {
    // V̄' := terminal value on termination, sg(V̄(s')) otherwise.
    let next_value = terminal_value.fill(next_value.detach(), terminated);
    // target = exp(βr + γ·ln(1e-15 + relu(V̄')))
    let target = (beta.clone() * reward + (relu(next_value) + 1e-15).log().mul_scalar(gamma)).exp();
    let diff = target - value.clone();
    // The certainty equivalent (1/β)·ln V̄(s), where V̄(s) > 0.
    let certainty_equivalent = value.detach().clamp_min(1e-30).log() / beta;
    TdTerms {
        critic_loss: diff.clone().square(),
        advantage: (actor_scale * diff).detach(),
        certainty_equivalent,
    }
}
