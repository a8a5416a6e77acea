//! log π(·|s): the log-softmax over the last dimension as one host kernel and one autodiff
//! node, with the bits of Burn's `log_softmax(x, 2)` and of its gradient.
//!
//! Burn computes it as five recorded operations (and two detached ones); per row of A logits:
//!
//! ```text
//! forward   m = max_j x_j (detached)   z_j = x_j − m   s = Σ_j e^{z_j}   out_j = z_j − ln s
//! backward  ∂x_j = ∂out_j + ((Σ_k −∂out_k) · (1/s)) · e^{z_j}
//! ```
//!
//! the backward being the chain of Burn's: the second subtraction (∂out to z, and its negation
//! summed over the row to ln s), `ln` (times 1/s), the sum (ones times the one-value sum of its
//! gradient), `exp` (times e^z), the two contributions to z added, the first subtraction
//! (passed to x). Both backends add a row shorter than their SIMD width left to right. Rows of
//! 2 to 7 values (the environments' action counts) are fused; others go through Burn's
//! `log_softmax`.

use super::linear::float;
use super::{fused_kernels_available, primitive};
use crate::ops::{FusedLogSoftmax, PopulationOps};
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::tensor::{Tensor, TensorMetadata, TensorPrimitive};

/// log-softmax over the last dimension, `[P, N, A] → [P, N, A]`: the fused kernel where
/// backend `B` runs it, Burn's `log_softmax(x, 2)` otherwise.
pub fn population_log_softmax<B: PopulationOps>(x: Tensor<B, 3>) -> Tensor<B, 3> {
    B::population_log_softmax(x)
}

/// The fused log-softmax, or the argument back when it does not apply (another backend, rows
/// of 1 or more than 7 values, a CPU without AVX2 and FMA, a non-contiguous tensor).
pub fn try_fused_log_softmax<B: PopulationOps>(x: Tensor<B, 3>) -> FusedLogSoftmax<B> {
    B::fused_log_softmax(x)
}

/// Whether the kernel reproduces Burn's log-softmax for rows of this shape on this CPU.
fn fits(shape: [usize; 3]) -> bool {
    (2..=7).contains(&shape[2]) && fused_kernels_available()
}

/// The log-softmax on a host backend's own tensors ([`PopulationOps::fused_log_softmax`] of
/// flex and ndarray).
pub(crate) fn host<I: PopulationOps>(x: Tensor<I, 3>) -> FusedLogSoftmax<I> {
    let shape = x.dims();
    let xp = float(&x);
    let out = (fits(shape) && I::HOST.is_some())
        .then(|| I::host_values(&xp, |v| forward(v, shape[2])))
        .flatten();
    match out {
        Some((out, _, _)) => Ok(Tensor::from_primitive(TensorPrimitive::Float(
            primitive::<I>(out, shape, &I::float_device(&xp)),
        ))),
        None => Err(x),
    }
}

/// The log-softmax as one node of `Autodiff<I, C>`'s graph, computed on the inner backend's
/// host values ([`PopulationOps::fused_log_softmax`] of autodiff).
pub(crate) fn autodiff<I: PopulationOps, C: CheckpointStrategy>(
    x: Tensor<Autodiff<I, C>, 3>,
) -> FusedLogSoftmax<Autodiff<I, C>> {
    let shape = x.dims();
    let xp = float(&x);
    let Some((out, exp, sum)) = (fits(shape) && I::HOST.is_some())
        .then(|| I::host_values(&xp.primitive, |v| forward(v, shape[2])))
        .flatten()
    else {
        return Err(x);
    };
    let out = primitive::<I>(out, shape, &I::float_device(&xp.primitive));
    let y = match LogSoftmaxBackward
        .prepare::<C>([xp.node.clone()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => prep.finish(LogSoftmaxState { exp, sum, shape }, out),
        OpsKind::UnTracked(prep) => prep.finish(out),
    };
    Ok(Tensor::from_primitive(TensorPrimitive::Float(y)))
}

/// What the backward pass needs: e^{z} per value and s per row.
#[derive(Debug, Clone)]
struct LogSoftmaxState {
    exp: Vec<f32>,
    sum: Vec<f32>,
    shape: [usize; 3],
}

/// The log-softmax's node in the autodiff graph.
#[derive(Debug)]
struct LogSoftmaxBackward;

impl<I: PopulationOps> Backward<I, 1> for LogSoftmaxBackward {
    type State = LogSoftmaxState;

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let LogSoftmaxState { exp, sum, shape } = ops.state;
        let grad = grads.consume::<I>(&ops.node);
        let [node] = ops.parents;
        let Some(node) = node else { return };
        let device = I::float_device(&grad);
        // ∂x on the host where ∂out is contiguous; else by Burn's operations, in its order.
        let dx = match I::host_values(&grad, |g| backward(g, &exp, &sum, shape[2])) {
            Some(dx) => primitive::<I>(dx, shape, &device),
            None => {
                let e = primitive::<I>(exp, shape, &device);
                let s = primitive::<I>(sum, [shape[0], shape[1], 1], &device);
                let ones = I::float_ones(shape.into(), &device, grad.dtype().into());
                let neg_sum = I::float_sum_dim(I::float_neg(grad.clone()), 2);
                let to_sum = I::float_mul(neg_sum, I::float_recip(s));
                let to_exp = I::float_mul(ones, I::float_sum_dim(to_sum, 2));
                I::float_add(I::float_mul(to_exp, e), grad)
            }
        };
        grads.register::<I>(node.id, dx);
    }
}

/// A row sum as both backends add a row this short: left to right (flex from −0 and then its
/// vector part's +0, ndarray from +0, which give the same value in every case).
#[inline(always)]
fn row_sum(row: impl Iterator<Item = f32>) -> f32 {
    row.fold(0.0, |acc, v| acc + v)
}

/// log-softmax of every row of `a` values: (out, e^{z}, s per row).
pub fn forward(x: &[f32], a: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let rows = x.len() / a;
    let mut out = Vec::with_capacity(x.len());
    let mut exp = Vec::with_capacity(x.len());
    let mut sum = Vec::with_capacity(rows);
    for row in x.chunks_exact(a) {
        // max: a left-to-right scan keeping the first of equals (a NaN wins)
        let mut m = row[0];
        for &v in row {
            if v.is_nan() {
                m = f32::NAN;
                break;
            }
            if v > m {
                m = v;
            }
        }
        let start = exp.len();
        exp.extend(row.iter().map(|&v| (v - m).exp()));
        let s = row_sum(exp[start..].iter().copied());
        let ln_s = s.ln();
        out.extend(row.iter().map(|&v| (v - m) - ln_s));
        sum.push(s);
    }
    (out, exp, sum)
}

/// ∂x of every row from ∂out, e^{z} and s: ∂x_j = ∂out_j + ((Σ_k −∂out_k) / s) · e^{z_j}.
pub fn backward(grad: &[f32], exp: &[f32], sum: &[f32], a: usize) -> Vec<f32> {
    let mut dx = Vec::with_capacity(grad.len());
    for ((g, e), &s) in grad.chunks_exact(a).zip(exp.chunks_exact(a)).zip(sum) {
        // second subtraction: −∂out summed over the row; ln: times recip(s)
        let to_sum = row_sum(g.iter().map(|&v| -v)) * s.recip();
        // the sum's backward: ones · sum_dim(∂) (a sum of one value)
        let to_exp = 1.0 * row_sum(std::iter::once(to_sum));
        // exp: times e^z; the two contributions to z added
        dx.extend(g.iter().zip(e).map(|(&gj, &ej)| to_exp * ej + gj));
    }
    dx
}
