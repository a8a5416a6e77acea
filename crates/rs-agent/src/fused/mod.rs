//! Fused host kernels for the networks' hot operations on Burn's CPU backends (flex and
//! ndarray), each one node in Burn's autodiff graph with its own `Backward`, and each giving
//! exactly the bits of the Burn operations it replaces.
//!
//! - [`linear`]: the population layer `x·W + b` (one small gemm call per agent in Burn);
//! - [`log_softmax`]: the policy's log-probabilities (seven recorded operations in Burn);
//! - [`td_loss`]: the TD actor-critic's summed loss from the critic's output and the
//!   log-probabilities (up to eighteen recorded operations in Burn);
//! - [`relu`]: the hidden layers' ReLU, Burn's forward, a one-pass backward on ndarray;
//! - [`mlp`]: a network of one hidden layer (layer, ReLU, layer) as one node.
//!
//! A population step is dominated by per-operation costs — each Burn operation records a node
//! in the autodiff graph and makes its own pass (or, for the batched matmul, P calls) — so
//! fewer, fused operations are what makes it fast. The bits stay Burn's: each kernel performs,
//! element by element, the f32 operations of the library that backend calls, in that library's
//! order (the tests in `tests/it/fused.rs` compare every bit against Burn, signed zeros and
//! underflow included), so a run with the fused kernels is the same run as without them.
//! Anything a kernel does not reproduce — another backend, a shape outside the verified cases,
//! a CPU without AVX2 and FMA, a non-contiguous tensor — goes through Burn's own operations.
//!
//! Which backend runs which kernel is decided in one place, [`crate::ops::PopulationOps`]:
//! the host backends' impls call each kernel's `host`, `Autodiff<B, C>`'s its `autodiff` (one
//! node with its own `Backward`, over any inner backend whose tensors the kernels read).

pub mod linear;
pub mod log_softmax;
pub mod mlp;
pub mod relu;
pub mod td_loss;

pub use linear::population_linear;
pub use log_softmax::population_log_softmax;

use burn::tensor::TensorData;
use burn::tensor::backend::Backend;
use burn::tensor::ops::FloatTensor;
use std::sync::OnceLock;

pub use crate::ops::Arithmetic;

/// Whether this CPU runs the fused kernels: AVX2 and FMA, where gemm and matrixmultiply both
/// choose the FMA kernels reproduced here.
pub fn fused_kernels_available() -> bool {
    static FMA: OnceLock<bool> = OnceLock::new();
    *FMA.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// A primitive of `I` holding `values`.
pub(crate) fn primitive<I: Backend>(
    values: Vec<f32>,
    shape: [usize; 3],
    device: &I::Device,
) -> FloatTensor<I> {
    I::float_from_data(TensorData::new(values, shape), device)
}
