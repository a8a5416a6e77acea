//! What the networks and the TD loss ask of a backend, [`PopulationOps`] (Burn's
//! backend-extension pattern: Burn's operations by default, a fused kernel where a backend
//! overrides one), and what a kernel is handed: whose arithmetic it reproduces
//! ([`Arithmetic`]) and the TD loss's plan and step ([`TdLossPlan`], [`TdLossStep`]). The
//! kernels ([`crate::fused`]) import this module; [`crate::backends`] implements the trait for
//! each backend with them, so imports run one way: `ops` ← `fused` ← `backends`.

use burn::tensor::Tensor;
use burn::tensor::activation::{log_softmax as burn_log_softmax, relu as burn_relu};
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::ops::FloatTensor;
use rs_settings::CriticLoss;
use std::sync::Arc;

/// Whose arithmetic a kernel reproduces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arithmetic {
    /// burn-flex: `gemm` 0.19 for matmuls, its own reductions.
    Flex,
    /// burn-ndarray: `matrixmultiply` for matmuls, `ndarray`'s reductions.
    NdArray,
}

/// The arguments of the population layer, handed back where it is not fused.
pub type LinearArgs<B> = (Tensor<B, 3>, Tensor<B, 3>, Tensor<B, 3>);

/// The arguments of a network of one hidden layer: the input and `[W₁, b₁, W₂, b₂]`, handed
/// back where it is not fused.
pub type MlpArgs<B> = (Tensor<B, 3>, [Tensor<B, 3>; 4]);

/// The arguments of the summed TD loss (V(s), log π), handed back where it is not fused.
pub type TdLossArgs<B> = (Tensor<B, 3>, Tensor<B, 3>);

/// The summed TD loss as one node and each agent's numbers.
pub type TdLossOutput<B> = (Tensor<B, 1>, Vec<AgentTerms>);

/// What the networks and the TD loss need from a backend: Burn's operations by default, the
/// fused kernels where a backend overrides them (see [`crate::backends`]).
pub trait PopulationOps: Backend {
    /// Whose arithmetic the host kernels reproduce on this backend's own tensors (`None`, the
    /// default: the backend runs no host kernels).
    const HOST: Option<Arithmetic> = None;

    /// Whether [`PopulationOps::fused_td_loss`] can answer (for one transition per agent).
    const FUSES_TD_LOSS: bool = false;

    /// `f` of a tensor's values where they are contiguous row-major f32 in host memory (the
    /// default: never).
    fn host_values<R>(_t: &FloatTensor<Self>, _f: impl FnOnce(&[f32]) -> R) -> Option<R> {
        None
    }

    /// `y = x·W + b` as one fused operation, or the arguments back where it does not apply
    /// (the default: never fused).
    fn fused_linear(
        x: Tensor<Self, 3>,
        w: Tensor<Self, 3>,
        b: Tensor<Self, 3>,
    ) -> FusedLinear<Self> {
        Err((x, w, b))
    }

    /// A network of one hidden layer, `relu(x·W₁ + b₁)·W₂ + b₂`, as one fused operation, or
    /// the arguments back (the default: never fused).
    fn fused_mlp(x: Tensor<Self, 3>, params: [Tensor<Self, 3>; 4]) -> FusedMlp<Self> {
        Err((x, params))
    }

    /// log-softmax over the last dimension as one fused operation, or the argument back (the
    /// default: never fused).
    fn fused_log_softmax(x: Tensor<Self, 3>) -> FusedLogSoftmax<Self> {
        Err(x)
    }

    /// The TD actor-critic's summed loss as one node, or the arguments back, for the learner
    /// to compose from Burn's operations (the default: never fused).
    fn fused_td_loss(
        value: Tensor<Self, 3>,
        log_probs: Tensor<Self, 3>,
        _plan: &Arc<TdLossPlan>,
        _step: &TdLossStep,
    ) -> FusedTdLoss<Self> {
        Err((value, log_probs))
    }

    /// The population layer `x·W + b`: fused where this backend fuses it, Burn's
    /// `x.matmul(w) + b` otherwise (the same bits either way).
    fn population_linear(
        x: Tensor<Self, 3>,
        w: Tensor<Self, 3>,
        b: Tensor<Self, 3>,
    ) -> Tensor<Self, 3> {
        Self::fused_linear(x, w, b).unwrap_or_else(|(x, w, b)| x.matmul(w) + b)
    }

    /// A network of one hidden layer, `relu(x·W₁ + b₁)·W₂ + b₂` with `params` = `[W₁, b₁, W₂,
    /// b₂]`: one fused operation where this backend fuses it, else its two layers and the
    /// ReLU (the same bits either way).
    fn population_mlp(x: Tensor<Self, 3>, params: [Tensor<Self, 3>; 4]) -> Tensor<Self, 3> {
        Self::fused_mlp(x, params).unwrap_or_else(|(x, [w1, b1, w2, b2])| {
            let z = Self::population_relu(Self::population_linear(x, w1, b1));
            Self::population_linear(z, w2, b2)
        })
    }

    /// log π(·|s): fused where this backend fuses it, Burn's `log_softmax(x, 2)` otherwise.
    fn population_log_softmax(x: Tensor<Self, 3>) -> Tensor<Self, 3> {
        Self::fused_log_softmax(x).unwrap_or_else(|x| burn_log_softmax(x, 2))
    }

    /// A hidden layer's ReLU: Burn's `relu` (on autodiff, one node whose backward step is
    /// [`PopulationOps::population_relu_backward`]).
    fn population_relu(x: Tensor<Self, 3>) -> Tensor<Self, 3> {
        burn_relu(x)
    }

    /// ReLU's backward step from its input x, ∂x = ∂y where x > 0: Burn's `relu_backward`
    /// (the default), or a kernel with its bits.
    fn population_relu_backward(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        Self::relu_backward(x, grad)
    }
}

/// The fused layer's result: the output, or the arguments back.
pub type FusedLinear<B> = Result<Tensor<B, 3>, LinearArgs<B>>;

/// The fused network's result: the output, or the arguments back.
pub type FusedMlp<B> = Result<Tensor<B, 3>, MlpArgs<B>>;

/// The fused log-softmax's result: the output, or the argument back.
pub type FusedLogSoftmax<B> = Result<Tensor<B, 3>, Tensor<B, 3>>;

/// The fused TD loss's result: the loss and each agent's numbers, or the arguments back.
pub type FusedTdLoss<B> = Result<TdLossOutput<B>, TdLossArgs<B>>;

/// An autodiff backend the learners train on: [`PopulationOps`] on it and on its inner
/// backend (where the targets and test rollouts run, without a graph).
pub trait PopulationBackend: AutodiffBackend<InnerBackend: PopulationOps> + PopulationOps {}

impl<B> PopulationBackend for B
where
    B: AutodiffBackend + PopulationOps,
    B::InnerBackend: PopulationOps,
{
}

/// Which critic branch computes an agent's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// β = 0: the neutral TD critic.
    Neutral,
    /// β ≠ 0, critic in log space (the mathematics).
    Log,
    /// β ≠ 0, critic in linear space (the `authors` critic).
    Linear,
}

/// A population's fixed description: each agent's branch and constants.
#[derive(Debug, Clone, PartialEq)]
pub struct TdLossPlan {
    pub(crate) branch: Vec<Branch>,
    pub(crate) beta: Vec<f32>,
    pub(crate) actor_scale: Vec<f32>,
    pub(crate) form: CriticLoss,
    /// Whether any agent is in each branch (neutral, log, linear).
    has: [bool; 3],
}

impl TdLossPlan {
    /// Agent k's branch, its β as the update uses it (1 for neutral agents when other branches
    /// are present) and the factor of its advantage; the log-space critic's loss form.
    pub fn new(
        branch: Vec<Branch>,
        beta: Vec<f32>,
        actor_scale: Vec<f32>,
        form: CriticLoss,
    ) -> Self {
        let has = [Branch::Neutral, Branch::Log, Branch::Linear].map(|b| branch.contains(&b));
        TdLossPlan {
            branch,
            beta,
            actor_scale,
            form,
            has,
        }
    }

    pub(crate) fn has(&self, branch: Branch) -> bool {
        self.has[branch as usize]
    }

    /// More than one branch: each branch's inputs are masked and its results merged.
    pub(crate) fn mixed(&self) -> bool {
        self.has.iter().filter(|&&b| b).count() > 1
    }
}

/// One step's data, one entry per agent (`P` values; `log_probs` and the actions index rows of
/// `A` values).
#[derive(Debug, Clone, Default)]
pub struct TdLossStep {
    /// The neutral branch's target r + γV' (when the plan has neutral agents).
    pub neutral_target: Option<Vec<f32>>,
    /// The log-space branch's target τ (when the plan has log-space agents).
    pub log_target: Option<Vec<f32>>,
    /// The linear-space branch's target (when the plan has linear-space agents).
    pub linear_target: Option<Vec<f32>>,
    /// The actions taken.
    pub actions: Vec<usize>,
    /// The loss weights w_k; `None` when every one is 1.
    pub weight: Option<Vec<f32>>,
    /// The frozen agents (spent budgets), which contribute nothing; `None` when none is.
    pub frozen: Option<Vec<bool>>,
}

/// One agent's forward numbers: critic loss, actor loss, certainty equivalent.
pub type AgentTerms = [f32; 3];
