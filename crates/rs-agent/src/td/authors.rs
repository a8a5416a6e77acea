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

use crate::td::terms::{PerAgent, TdTerms};
pub use crate::variant::{CriticSpace, SignRule, TerminalValue, Variant};
use burn::tensor::activation::relu;
use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Tensor};

/// The authors' target exp(β·r + γ·ln(1e-15 + relu(V̄'))) for a batch of transitions,
/// `[P, N, 1]`, where V̄' = V̄_w(s') (a target: computed without a graph) or, on termination,
/// `terminal_value` per agent; `beta` broadcasts `[P, 1, 1]`.
pub fn linear_target<B: Backend>(
    next_value: Tensor<B, 3>,
    reward: Tensor<B, 3>,
    terminated: Tensor<B, 3, Bool>,
    beta: Tensor<B, 3>,
    gamma: f64,
    terminal_value: &PerAgent<B>,
) -> Tensor<B, 3> {
    // V̄' := terminal value on termination, V̄(s') otherwise.
    let next_value = terminal_value.fill(next_value, terminated);
    // target = exp(βr + γ·ln(1e-15 + relu(V̄')))
    (beta * reward + (relu(next_value) + 1e-15).log().mul_scalar(gamma)).exp()
}

/// The authors' linear-space exponential TD terms, every tensor `[P, N, 1]`.
///
/// `value` is V̄_w(s) (with gradient), `target` [`linear_target`]'s, `beta` and `actor_scale`
/// per agent (`[P, 1, 1]`).
pub fn linear_exponential_td<B: Backend>(
    value: Tensor<B, 3>,
    target: Tensor<B, 3>,
    beta: Tensor<B, 3>,
    actor_scale: Tensor<B, 3>,
) -> TdTerms<B> {
    let diff = target.detach() - value.clone();
    // The certainty equivalent (1/β)·ln V̄(s), where V̄(s) > 0.
    let certainty_equivalent = value.detach().clamp_min(1e-30).log() / beta;
    TdTerms {
        critic_loss: diff.clone().square(),
        advantage: actor_scale * diff.detach(),
        certainty_equivalent,
    }
}
