//! Exponential TD actor-critic (paper eq. 19) with a log-space critic.
//!
//! The critic learns the fixed point of the multiplicative Bellman equation
//! V̄(s) = E[e^{βr} · V̄(s')^γ] > 0 with V̄(terminal) = 1, i.e. in log space
//! u(s) = ln E[e^{βr + γ·u(s')}]: a nested (recursive) entropic value. For γ = 1, or when
//! rewards are deterministic, it is the static E[exp(β Σ_i γ^i r_i) | s]; for γ < 1 and random
//! rewards it is not (two steps, γ = 0.5, β = 1, a reward of 0 or 2 on the second: the
//! recursion gives 2.048, the static value 1.859), since V̄(s')^γ ≠ E[·^γ]. The critic outputs
//! u_w(s) ≈ ln V̄(s), so the target lives in log space:
//!
//! ```text
//! u' = 0 if terminated else sg(u_w(s'))        ln V̄(terminal) = ln 1 = 0
//! τ  = β·r + γ·u'                              ln R^β
//! critic loss J_r = (e^τ − e^{u_w(s)})²        the paper's J_r; Burn's autodiff gives ∇_w J_r
//! advantage   A   = sg(β · (e^τ − e^{u_w(s)})) β, not the paper's |β|
//! actor loss      = −A · log π_θ(a|s)
//! ```
//!
//! The difference e^τ − e^u is formed as e^u·(e^{τ−u} − 1), in log space. In f32 this
//! [`CriticLoss::Paper`] form holds for |u| ≲ 40 (e^{2u} overflows near 44). For larger
//! |β|·|R| the [`CriticLoss::Relative`] form divides by the detached scale sg(e^{2u}):
//!
//! ```text
//! critic loss = (e^{τ − sg(u)} − e^{u − sg(u)})²     same fixed point E[e^{τ−u}] = 1
//! advantage   = sg(β · (e^{τ−u} − 1))                every exponent O(δ)
//! ```
//!
//! (1/β)·u_w(s) is the certainty-equivalent value in reward units (the entropic risk measure);
//! it tends to the neutral V(s) as β → 0. With u_w = β·V_w the advantage is
//! β(e^τ − e^u) ≈ β²·δ, so the actor's update direction tends to the neutral one.

use crate::td::terms::{PerAgent, TdTerms};
use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Tensor};

pub use rs_settings::CriticLoss;

/// e^τ − e^u, formed as e^u · (e^{τ−u} − 1) so that it stays finite wherever its value does
/// (the exponential critic's J_r is its square; REINFORCE's baseline loss uses it too).
pub fn exponential_difference<B: Backend>(
    tau: Tensor<B, 3>,
    log_value: Tensor<B, 3>,
) -> Tensor<B, 3> {
    log_value.clone().exp() * ((tau - log_value).exp() - 1.0)
}

/// The target τ = β·r + γ·u' for a batch of transitions, `[P, N, 1]`, where u' = u_w(s') (a
/// target: computed without a graph) or, on termination, each agent's ln V̄(terminal) (0 = ln 1
/// by default); `beta` broadcasts `[P, 1, 1]`.
pub fn exponential_target<B: Backend>(
    next_log_value: Tensor<B, 3>,
    reward: Tensor<B, 3>,
    terminated: Tensor<B, 3, Bool>,
    beta: Tensor<B, 3>,
    gamma: f64,
    terminal_log_value: &PerAgent<B>,
) -> Tensor<B, 3> {
    // u' = ln V̄(terminal) on termination, u(s') otherwise (truncation bootstraps).
    let next_log_value = terminal_log_value.fill(next_log_value, terminated);
    // τ = βr + γu'
    beta * reward + next_log_value.mul_scalar(gamma)
}

/// The exponential TD terms for a batch of transitions, every tensor `[P, N, 1]`.
///
/// `log_value` is u_w(s) (with gradient), `tau` the target ([`exponential_target`]), `beta`
/// each agent's β (broadcast `[P, 1, 1]`) and `actor_scale` the factor of the advantage (β by
/// default; see [`crate::td::authors`] for the published code's rule).
pub fn exponential_td<B: Backend>(
    log_value: Tensor<B, 3>,
    tau: Tensor<B, 3>,
    beta: Tensor<B, 3>,
    actor_scale: Tensor<B, 3>,
    form: CriticLoss,
) -> TdTerms<B> {
    let tau = tau.detach();
    let certainty_equivalent = log_value.clone().detach() / beta;
    match form {
        CriticLoss::Paper => {
            let diff = exponential_difference(tau, log_value);
            TdTerms {
                critic_loss: diff.clone().square(),
                advantage: actor_scale * diff.detach(),
                certainty_equivalent,
            }
        }
        CriticLoss::Relative => {
            let u0 = log_value.clone().detach();
            let ratio = (tau - u0.clone()).exp();
            let critic_loss = (ratio.clone() - (log_value - u0).exp()).square();
            TdTerms {
                critic_loss,
                advantage: (actor_scale * (ratio - 1.0)).detach(),
                certainty_equivalent,
            }
        }
    }
}
