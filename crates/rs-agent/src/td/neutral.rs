//! Risk-neutral TD(0) actor-critic (paper eq. 9), the learner for β = 0.
//!
//! ```text
//! V' = 0 if terminated else sg(V_w(s'))        (truncated: bootstrap from s')
//! δ  = r + γ·V' − V_w(s)
//! critic loss = δ²
//! actor  loss = −sg(δ) · log π_θ(a|s)
//! ```
//!
//! One Adam step for the critic and one for the actor after every environment step.

use crate::td::terms::TdTerms;
use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Tensor};

/// The neutral TD terms for a batch of transitions, every tensor `[P, N, 1]`.
///
/// `value` is V_w(s) (with gradient), `next_value` is V_w(s') (detached here), `reward` the
/// (scaled) reward and `terminated` marks transitions into a terminal state.
pub fn neutral_td<B: Backend>(
    value: Tensor<B, 3>,
    next_value: Tensor<B, 3>,
    reward: Tensor<B, 3>,
    terminated: Tensor<B, 3, Bool>,
    gamma: f64,
) -> TdTerms<B> {
    // V' = 0 on termination, sg(V(s')) otherwise (truncation bootstraps).
    let next_value = next_value.detach().mask_fill(terminated, 0.0);
    let target = reward + next_value.mul_scalar(gamma);
    let delta = target - value.clone();
    TdTerms {
        critic_loss: delta.clone().square(),
        advantage: delta.detach(),
        certainty_equivalent: value.detach(),
    }
}
