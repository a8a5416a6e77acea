//! Risk-neutral TD(0) actor-critic (paper eq. 9), the learner for β = 0.
//!
//! ```text
//! V' = K if terminated else sg(V_w(s'))        (truncated: bootstrap from s'; K = 0, or a
//!                                               constant failure value as a control)
//! δ  = r + γ·V' − V_w(s)
//! critic loss = δ²
//! actor  loss = −sg(δ) · log π_θ(a|s)
//! ```
//!
//! One Adam step for the critic and one for the actor after every environment step.

use crate::td::terms::{PerAgent, TdTerms};
use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Tensor};

/// The target r + γ·V' for a batch of transitions, `[P, N, 1]`, where V' = V_w(s') (a target:
/// computed without a graph) or, on termination, V(terminal) per agent (`terminal`: 0 for the
/// mathematics; the reported returns never see it).
pub fn neutral_target<B: Backend>(
    next_value: Tensor<B, 3>,
    reward: Tensor<B, 3>,
    terminated: Tensor<B, 3, Bool>,
    gamma: f64,
    terminal: &PerAgent<B>,
) -> Tensor<B, 3> {
    // V' = K on termination, V(s') otherwise (truncation bootstraps).
    let next_value = terminal.fill(next_value, terminated);
    reward + next_value.mul_scalar(gamma)
}

/// The neutral TD terms for a batch of transitions, every tensor `[P, N, 1]`: `value` is
/// V_w(s) (with gradient), `target` is [`neutral_target`]'s.
pub fn neutral_td<B: Backend>(value: Tensor<B, 3>, target: Tensor<B, 3>) -> TdTerms<B> {
    let delta = target.detach() - value.clone();
    TdTerms {
        critic_loss: delta.clone().square(),
        advantage: delta.detach(),
        certainty_equivalent: value.detach(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    type B = crate::DefaultBackend;

    #[test]
    fn a_terminal_value_enters_the_target_only_on_termination() {
        let d = Default::default();
        let t = |v: [f32; 2]| Tensor::<B, 3>::from_data(TensorData::new(v.to_vec(), [2, 1, 1]), &d);
        let terminated =
            Tensor::<B, 3, Bool>::from_data(TensorData::new(vec![true, false], [2, 1, 1]), &d);
        // V(s) = 1, V(s') = 5, r = 1, γ = 0.5, V(terminal) = −100:
        // terminated: δ = 1 + 0.5·(−100) − 1 = −50; not: δ = 1 + 0.5·5 − 1 = 2.5.
        let target = neutral_target(
            t([5.0, 5.0]),
            t([1.0, 1.0]),
            terminated,
            0.5,
            &PerAgent::All(-100.0),
        );
        let terms = neutral_td(t([1.0, 1.0]), target);
        let adv: Vec<f32> = terms.advantage.into_data().iter::<f32>().collect();
        let loss: Vec<f32> = terms.critic_loss.into_data().iter::<f32>().collect();
        assert_eq!(adv, vec![-50.0, 2.5]);
        assert_eq!(loss, vec![2500.0, 6.25]);
    }
}
