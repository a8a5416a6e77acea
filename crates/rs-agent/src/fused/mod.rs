//! Fused host kernels for the networks' hot operations on Burn's CPU backends (flex and
//! ndarray), each one node in Burn's autodiff graph with its own `Backward`, and each giving
//! exactly the bits of the Burn operations it replaces.
//!
//! - [`linear`]: the population layer `x·W + b` (one small gemm call per agent in Burn);
//! - [`log_softmax`]: the policy's log-probabilities (seven recorded operations in Burn);
//! - [`td_loss`]: the TD actor-critic's summed loss from the critic's output and the
//!   log-probabilities (up to eighteen recorded operations in Burn).
//!
//! A population step is dominated by per-operation costs — each Burn operation records a node
//! in the autodiff graph and makes its own pass (or, for the batched matmul, P calls) — so
//! fewer, fused operations are what makes it fast. The bits stay Burn's: each kernel performs,
//! element by element, the f32 operations of the library that backend calls, in that library's
//! order (the tests in `tests/it/fused.rs` compare every bit against Burn, signed zeros and
//! underflow included), so a run with the fused kernels is the same run as without them.
//! Anything a kernel does not reproduce — another backend, a shape outside the verified cases,
//! a CPU without AVX2 and FMA, a non-contiguous tensor — goes through Burn's own operations.

pub mod linear;
pub mod log_softmax;
pub mod td_loss;

pub use linear::population_linear;
pub use log_softmax::population_log_softmax;

use burn::tensor::TensorData;
use burn::tensor::backend::Backend;
use burn::tensor::ops::FloatTensor;
use std::any::Any;
use std::sync::OnceLock;

/// The first `Some` of `$try::<B, C>(args…)` over the backends C the kernels run on:
/// autodiff over each host backend compiled in, then the host backend itself. The one list of
/// those backends; each kernel's `try_fused::<B, C>` takes its arguments when `B` is `C` and
/// the kernel applies, and leaves them otherwise.
macro_rules! first_fused {
    ($try:ident::<$b:ty>($($arg:expr),*)) => {{
        #[allow(unused_mut)]
        let mut out = None;
        #[cfg(feature = "flex")]
        {
            use burn::backend::{Autodiff, Flex};
            out = out
                .or_else(|| $try::<$b, Autodiff<Flex>>($($arg),*))
                .or_else(|| $try::<$b, Flex>($($arg),*));
        }
        #[cfg(feature = "ndarray")]
        {
            use burn::backend::{Autodiff, NdArray};
            out = out
                .or_else(|| $try::<$b, Autodiff<NdArray<f32>>>($($arg),*))
                .or_else(|| $try::<$b, NdArray<f32>>($($arg),*));
        }
        out
    }};
}
pub(crate) use first_fused;

/// Whose arithmetic a kernel reproduces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arithmetic {
    /// burn-flex: `gemm` 0.19 for matmuls, its own reductions.
    Flex,
    /// burn-ndarray: `matrixmultiply` for matmuls, `ndarray`'s reductions.
    NdArray,
}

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

/// A CPU backend whose f32 tensors the kernels read in place.
pub(crate) trait Host: Backend {
    /// Whose arithmetic this backend's operations perform.
    const ARITHMETIC: Arithmetic;

    /// `f` of the tensor's values when it is contiguous f32 with the standard row-major
    /// strides (`None` otherwise).
    fn with_values<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> Option<R>;
}

#[cfg(feature = "flex")]
impl Host for burn::backend::Flex {
    const ARITHMETIC: Arithmetic = Arithmetic::Flex;

    fn with_values<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> Option<R> {
        // `as_slice` is `Some` only for the standard strides, which the dispatch of gemm
        // reproduced in `linear` assumes.
        t.as_slice::<f32>().map(f)
    }
}

#[cfg(feature = "ndarray")]
impl Host for burn::backend::NdArray<f32> {
    const ARITHMETIC: Arithmetic = Arithmetic::NdArray;

    fn with_values<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> Option<R> {
        match t {
            burn::backend::ndarray::NdArrayTensor::F32(s) => s.view().to_slice().map(f),
            _ => None,
        }
    }
}

/// A primitive of `I` holding `values`.
pub(crate) fn primitive<I: Backend>(
    values: Vec<f32>,
    shape: [usize; 3],
    device: &I::Device,
) -> FloatTensor<I> {
    I::float_from_data(TensorData::new(values, shape), device)
}

/// `slot` as a slot of `U` when `T` is `U` (a generic backend that is a concrete one).
pub(crate) fn as_backend<T: 'static, U: 'static>(slot: &mut Option<T>) -> Option<&mut Option<U>> {
    let any: &mut dyn Any = slot;
    any.downcast_mut::<Option<U>>()
}

/// `value` as its own type under another name (`T` is `U`: checked by [`as_backend`] before).
pub(crate) fn same_type<T: 'static, U: 'static>(value: T) -> U {
    let mut slot = Some(value);
    as_backend::<T, U>(&mut slot)
        .and_then(Option::take)
        .expect("the same type")
}
