//! The terms every TD critic produces for the learner to combine, and per-agent constants.

use crate::spec::float_tensor;
use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Tensor};

/// The critic's terms for a batch of transitions, every tensor `[P, N, 1]`.
#[derive(Debug, Clone)]
pub struct TdTerms<B: Backend> {
    /// The critic's loss (with gradient).
    pub critic_loss: Tensor<B, 3>,
    /// The actor's advantage (detached).
    pub advantage: Tensor<B, 3>,
    /// The certainty-equivalent value of s in (scaled) reward units (detached).
    pub certainty_equivalent: Tensor<B, 3>,
}

/// A number per agent: one shared by every agent, or a `[P, 1, 1]` column.
#[derive(Debug, Clone)]
pub enum PerAgent<B: Backend> {
    /// The same value for every agent.
    All(f64),
    /// Agent k's value in row k, `[P, 1, 1]`.
    Each(Tensor<B, 3>),
}

impl<B: Backend> PerAgent<B> {
    /// `x` with each agent's value where `mask` is true (`x` and `mask` `[P, N, 1]`).
    pub fn fill(&self, x: Tensor<B, 3>, mask: Tensor<B, 3, Bool>) -> Tensor<B, 3> {
        match self {
            PerAgent::All(v) => x.mask_fill(mask, *v),
            PerAgent::Each(column) => {
                let shape = x.dims();
                x.mask_where(mask, column.clone().expand(shape))
            }
        }
    }

    /// One value per agent: [`PerAgent::All`] when they are all equal.
    pub fn from_values(values: &[f64], device: &B::Device) -> Self {
        match values.split_first() {
            Some((&first, rest)) if rest.iter().all(|&v| v.to_bits() == first.to_bits()) => {
                PerAgent::All(first)
            }
            _ => {
                let column = values.iter().map(|&v| v as f32).collect();
                PerAgent::Each(float_tensor(column, [values.len(), 1, 1], device))
            }
        }
    }
}

impl<B: Backend> From<f64> for PerAgent<B> {
    fn from(value: f64) -> Self {
        PerAgent::All(value)
    }
}
