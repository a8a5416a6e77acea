//! The backends, in one place: which are compiled in (the Cargo features `ndarray`, `flex`,
//! `wgpu`), their names ([`BackendKind`], as `config.json` and `--backend` spell them), the
//! dispatch from a name to a type ([`RunOn::run`]), and [`PopulationOps`], the
//! operations a population's networks and losses need from a backend.
//!
//! [`PopulationOps`] ([`crate::ops`]) follows Burn's backend-extension pattern: a trait over `Backend` whose
//! default methods are Burn's own operations, implemented here for every backend the crate
//! builds. The host backends (flex, ndarray) override them with the fused kernels of
//! [`crate::fused`]; `Autodiff<B, C>`, for any inner `B` and any checkpoint strategy `C`, puts
//! each fused operation in the graph as one node with its own `Backward`, where `B` runs the
//! host kernels. A backend without kernels (wgpu, ndarray over f64) keeps the defaults, so
//! a fallback is the trait's default, never a failed downcast.
//!
//! Adding a kernel: a method on [`PopulationOps`] whose default is Burn's operations, its
//! host and autodiff versions in `fused/`, and one line in each impl below. Adding a backend:
//! a feature (here and in rs-settings), a [`BackendKind`] variant (rs-settings), an arm of [`RunOn::run`] and an impl of
//! [`PopulationOps`] (empty, for Burn's operations everywhere).
//!
//! ```text
//! x·W + b        [P, N, in] × [P, in, out] + [P, 1, out] → [P, N, out]   population_linear
//! log π(·|s)     [P, N, A] → [P, N, A]                                  population_log_softmax
//! TD loss        V(s) [P, 1, 1], log π [P, 1, A] → Σ_k loss_k [1]        fused_td_loss
//! relu           [P, N, h] → [P, N, h]                                  population_relu
//! one-hidden-layer network  [P, 1, in] → [P, 1, out]                     population_mlp
//! ```

use crate::fused::{linear, log_softmax, mlp, relu, td_loss};
use crate::ops::{Arithmetic, TdLossPlan, TdLossStep};
pub use crate::ops::{
    FusedLinear, FusedLogSoftmax, FusedMlp, FusedTdLoss, LinearArgs, MlpArgs, PopulationBackend,
    PopulationOps, TdLossArgs, TdLossOutput,
};
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::tensor::Tensor;
use burn::tensor::ops::FloatTensor;
use std::sync::Arc;

/// The host kernels on a host backend's own tensors.
macro_rules! host_population_ops {
    ($backend:ty, $arithmetic:expr, $values:expr $(, $extra:item)*) => {
        impl PopulationOps for $backend {
            const HOST: Option<Arithmetic> = Some($arithmetic);

            fn host_values<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> Option<R> {
                $values(t, f)
            }

            fn fused_linear(
                x: Tensor<Self, 3>,
                w: Tensor<Self, 3>,
                b: Tensor<Self, 3>,
            ) -> FusedLinear<Self> {
                linear::host(x, w, b)
            }

            fn fused_log_softmax(x: Tensor<Self, 3>) -> FusedLogSoftmax<Self> {
                log_softmax::host(x)
            }

            $($extra)*
        }
    };
}

#[cfg(feature = "flex")]
host_population_ops!(
    burn::backend::Flex,
    Arithmetic::Flex,
    |t: &FloatTensor<Self>, f| {
        // `as_slice` is `Some` only for the standard strides, which the dispatch of gemm
        // reproduced in `fused::linear` assumes.
        t.as_slice::<f32>().map(f)
    }
);

#[cfg(feature = "ndarray")]
host_population_ops!(
    burn::backend::NdArray<f32>,
    Arithmetic::NdArray,
    |t: &FloatTensor<Self>, f| match t {
        burn::backend::ndarray::NdArrayTensor::F32(s) => s.view().to_slice().map(f),
        _ => None,
    },
    /// Burn's default (ndarray has none of its own) in one pass: [`relu::host_backward`].
    fn population_relu_backward(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        relu::host_backward::<Self>(&x, &grad).unwrap_or_else(|| {
            <Self as burn::tensor::ops::ActivationOps<Self>>::relu_backward(x, grad)
        })
    }
);

/// ndarray over f64 (the gradient checks' backend): Burn's operations.
#[cfg(feature = "ndarray")]
impl PopulationOps for burn::backend::NdArray<f64> {}

/// wgpu: Burn's operations.
#[cfg(feature = "wgpu")]
impl PopulationOps for burn::backend::Wgpu {}

/// Each fused operation as one node of the graph, with its own `Backward`, where the inner
/// backend runs the host kernels; Burn's recorded operations otherwise.
impl<B: PopulationOps, C: CheckpointStrategy> PopulationOps for Autodiff<B, C> {
    const FUSES_TD_LOSS: bool = B::HOST.is_some();

    fn fused_linear(
        x: Tensor<Self, 3>,
        w: Tensor<Self, 3>,
        b: Tensor<Self, 3>,
    ) -> FusedLinear<Self> {
        linear::autodiff::<B, C>(x, w, b)
    }

    fn fused_mlp(x: Tensor<Self, 3>, params: [Tensor<Self, 3>; 4]) -> FusedMlp<Self> {
        mlp::autodiff::<B, C>(x, params)
    }

    fn fused_log_softmax(x: Tensor<Self, 3>) -> FusedLogSoftmax<Self> {
        log_softmax::autodiff::<B, C>(x)
    }

    fn fused_td_loss(
        value: Tensor<Self, 3>,
        log_probs: Tensor<Self, 3>,
        plan: &Arc<TdLossPlan>,
        step: &TdLossStep,
    ) -> FusedTdLoss<Self> {
        td_loss::autodiff::<B, C>(value, log_probs, plan, step)
    }

    fn population_relu(x: Tensor<Self, 3>) -> Tensor<Self, 3> {
        relu::autodiff::<B, C>(x)
    }
}

pub use rs_settings::BackendKind;

/// Code generic over the backend, run by [`RunOn::run`] on the one a name picks.
pub trait WithBackend {
    /// What the code returns.
    type Output;

    /// The code on backend `B` (without autodiff: `Autodiff<B>` trains).
    fn run<B: PopulationOps>(self) -> Self::Output;
}

/// `backend.run(code)`: code on the backend a name picks (`BackendKind` is plain data, in
/// rs-settings; this is where a name meets its type).
pub trait RunOn {
    /// `code` on the backend this names.
    fn run<W: WithBackend>(self, code: W) -> W::Output;
}

impl RunOn for BackendKind {
    fn run<W: WithBackend>(self, code: W) -> W::Output {
        match self {
            #[cfg(feature = "ndarray")]
            BackendKind::Ndarray => code.run::<burn::backend::NdArray<f32>>(),
            #[cfg(feature = "flex")]
            BackendKind::Flex => code.run::<burn::backend::Flex>(),
            #[cfg(feature = "wgpu")]
            BackendKind::Wgpu => code.run::<burn::backend::Wgpu>(),
        }
    }
}

/// The backend the doc examples and a quick program use: the first of the CPU backends the
/// crate's features enable (`NdArray<f32>`, else `Flex`). Wrap it in `Autodiff` to train.
#[cfg(feature = "ndarray")]
pub type DefaultBackend = burn::backend::NdArray<f32>;
/// The backend the doc examples and a quick program use: the first of the CPU backends the
/// crate's features enable (`NdArray<f32>`, else `Flex`). Wrap it in `Autodiff` to train.
#[cfg(all(not(feature = "ndarray"), feature = "flex"))]
pub type DefaultBackend = burn::backend::Flex;
/// The backend the doc examples and a quick program use (here the only one enabled, `Wgpu`).
#[cfg(all(not(feature = "ndarray"), not(feature = "flex"), feature = "wgpu"))]
pub type DefaultBackend = burn::backend::Wgpu;
