//! The population linear layer as one host kernel and one autodiff node on Burn's CPU
//! backends, with the bits of Burn's own `x.matmul(W) + b`.
//!
//! For one row per agent (x `[P, 1, in]`, W `[P, in, out]`, b `[P, 1, out]`):
//!
//! ```text
//! forward   y  = x·W + b       [P, 1, out]
//! backward  ∂x = ∂y·Wᵀ         [P, 1, in]     (when x is tracked: a hidden layer's input)
//!           ∂W = xᵀ·∂y         [P, in, out]
//!           ∂b = ∂y            [P, 1, out]
//! ```
//!
//! Burn's CPU backends run a batched matmul as one small gemm call per agent (P calls of
//! `[1, in] × [in, out]`, each too small to amortise its set-up), and the layer is two recorded
//! operations (matmul, then the bias add) whose backward passes make P more calls each. Here
//! the layer is one pass over the population's contiguous buffers forward, one backward, and a
//! single node in Burn's autodiff graph (its own [`Backward`]), so the graph and ∇J_r remain
//! Burn's.
//!
//! **Bits.** Each kernel performs, element by element, the f32 operations of the library that
//! the backend calls, in that library's order, so the layer gives exactly the bits of
//! `x.matmul(W) + b` and of its autodiff gradients (tested against Burn on every shape class,
//! signed zeros and underflowing products included, `tests/it/fused.rs`):
//!
//! - flex (`gemm` 0.19 with its AVX2+FMA kernels): the forward is gemm's column-major gemv,
//!   y_j = x_0·W_0j then y_j = fma(x_i, W_ij, y_j) for i = 1, 2, …; for out = 1 and for ∂x
//!   its horizontal kernel: eight lanes, lane l accumulating the terms l, l+8, … by fma from
//!   +0, the last partial group padded with 0·0, reduced as ((l0+l4)+(l2+l6)) + ((l1+l5)+(l3+l7));
//!   ∂W_ij = x_i·∂y_j (its `gevv`).
//! - ndarray (`matrixmultiply`'s AVX2+FMA kernel): every sum an fma chain from +0 in index
//!   order, stored as fma(1, sum, +0) (which turns −0 into +0).
//!
//! Everything else — another backend, several rows per agent, a CPU without AVX2 and FMA
//! (where both libraries pick other kernels), layer widths outside 3 ≤ in ≤ 256, 1 ≤ out ≤ 256
//! (where they block or dispatch differently), a non-contiguous tensor — goes through Burn's
//! `matmul` and `add`, so the result is Burn's in every case.

use super::{fused_kernels_available, primitive};
use crate::ops::{FusedLinear, PopulationOps};
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::tensor::backend::Backend;
use burn::tensor::ops::FloatTensor;
use burn::tensor::{Tensor, TensorPrimitive};

mod kernel;
pub use kernel::{forward, grad_input, grad_weight};

/// `y = x·W + b` for a population: the fused kernel where backend `B` runs it and it
/// reproduces Burn's bits (see the [module documentation](self)), Burn's `x.matmul(w) + b`
/// otherwise. `[P, N, in] × [P, in, out] + [P, 1, out] → [P, N, out]`.
pub fn population_linear<B: PopulationOps>(
    x: Tensor<B, 3>,
    w: Tensor<B, 3>,
    b: Tensor<B, 3>,
) -> Tensor<B, 3> {
    B::population_linear(x, w, b)
}

/// The fused layer, or the arguments back when it does not apply (another backend, shapes
/// outside the reproduced cases, a CPU without AVX2 and FMA, a non-contiguous tensor).
pub fn try_fused_linear<B: PopulationOps>(
    x: Tensor<B, 3>,
    w: Tensor<B, 3>,
    b: Tensor<B, 3>,
) -> FusedLinear<B> {
    B::fused_linear(x, w, b)
}

/// The sizes of one fused call: P agents, `input` → `output` units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Agents P.
    pub p: usize,
    /// Input units.
    pub input: usize,
    /// Output units.
    pub output: usize,
}

impl Dims {
    /// The sizes, when the call is one the kernels reproduce exactly.
    pub(crate) fn of<B: Backend>(
        x: &Tensor<B, 3>,
        w: &Tensor<B, 3>,
        b: &Tensor<B, 3>,
    ) -> Option<Self> {
        let [p, rows, input] = x.dims();
        let d = Dims::of_layer(p, w, b)?;
        (rows == 1 && d.input == input).then_some(d)
    }

    /// The sizes of the layer `w`, `b` for one row per agent of P agents, when the kernels
    /// reproduce it exactly.
    pub(crate) fn of_layer<B: Backend>(
        p: usize,
        w: &Tensor<B, 3>,
        b: &Tensor<B, 3>,
    ) -> Option<Self> {
        let [pw, input, output] = w.dims();
        let ok = pw == p
            && b.dims() == [p, 1, output]
            && (3..=256).contains(&input)
            && (1..=256).contains(&output)
            && fused_kernels_available();
        ok.then_some(Dims { p, input, output })
    }
}

/// The layer on a host backend's own tensors ([`PopulationOps::fused_linear`] of flex and
/// ndarray).
pub(crate) fn host<I: PopulationOps>(
    x: Tensor<I, 3>,
    w: Tensor<I, 3>,
    b: Tensor<I, 3>,
) -> FusedLinear<I> {
    let y =
        Dims::of(&x, &w, &b).and_then(|d| forward_host::<I>(&float(&x), &float(&w), &float(&b), d));
    match y {
        Some(y) => Ok(Tensor::from_primitive(TensorPrimitive::Float(y))),
        None => Err((x, w, b)),
    }
}

/// The layer as one node of `Autodiff<I, C>`'s graph, computed by the host kernels on the
/// inner backend `I` ([`PopulationOps::fused_linear`] of autodiff).
pub(crate) fn autodiff<I: PopulationOps, C: CheckpointStrategy>(
    x: Tensor<Autodiff<I, C>, 3>,
    w: Tensor<Autodiff<I, C>, 3>,
    b: Tensor<Autodiff<I, C>, 3>,
) -> FusedLinear<Autodiff<I, C>> {
    let Some(dims) = Dims::of(&x, &w, &b) else {
        return Err((x, w, b));
    };
    let (xp, wp, bp) = (float(&x), float(&w), float(&b));
    let Some(y) = forward_host::<I>(&xp.primitive, &wp.primitive, &bp.primitive, dims) else {
        return Err((x, w, b));
    };
    let nodes = [xp.node.clone(), wp.node.clone(), bp.node.clone()];
    let y = match LinearBackward
        .prepare::<C>(nodes)
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => prep.finish(
            LinearState {
                x: xp.primitive,
                w: wp.primitive,
                dims,
            },
            y,
        ),
        OpsKind::UnTracked(prep) => prep.finish(y),
    };
    Ok(Tensor::from_primitive(TensorPrimitive::Float(y)))
}

/// A tensor's float primitive (a shared handle: no copy).
pub(crate) fn float<B: Backend>(t: &Tensor<B, 3>) -> FloatTensor<B> {
    t.clone().into_primitive().tensor()
}

/// y = x·W + b on the host, as a primitive of `I` (`None`: `I` runs no host kernels, or a
/// tensor is not contiguous f32).
pub(crate) fn forward_host<I: PopulationOps>(
    x: &FloatTensor<I>,
    w: &FloatTensor<I>,
    b: &FloatTensor<I>,
    d: Dims,
) -> Option<FloatTensor<I>> {
    let a = I::HOST?;
    let y = I::host_values(x, |x| {
        I::host_values(w, |w| I::host_values(b, |b| forward(a, x, w, b, d)))
    })
    .flatten()
    .flatten()?;
    Some(primitive::<I>(y, [d.p, 1, d.output], &I::float_device(x)))
}

/// What the backward pass needs: the layer's input and weights (inner primitives).
#[derive(Debug, Clone)]
struct LinearState<I: Backend> {
    x: FloatTensor<I>,
    w: FloatTensor<I>,
    dims: Dims,
}

/// The layer's node in the autodiff graph.
#[derive(Debug)]
struct LinearBackward;

impl<I: PopulationOps> Backward<I, 3> for LinearBackward {
    type State = LinearState<I>;

    fn backward(
        self,
        ops: Ops<Self::State, 3>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let LinearState { x, w, dims: d } = ops.state;
        let dy = grads.consume::<I>(&ops.node);
        let [node_x, node_w, node_b] = ops.parents;
        let (dx, dw) = backward_host::<I>(x, w, &dy, d, node_x.is_some(), node_w.is_some());
        if let (Some(node), Some(dx)) = (node_x, dx) {
            grads.register::<I>(node.id, dx);
        }
        if let (Some(node), Some(dw)) = (node_w, dw) {
            grads.register::<I>(node.id, dw);
        }
        // ∂b = ∂y (one row per agent: the bias add broadcasts nothing)
        if let Some(node) = node_b {
            grads.register::<I>(node.id, dy);
        }
    }
}

/// The layer's ∂x = ∂y·Wᵀ (when `want_x`) and ∂W = xᵀ·∂y (when `want_w`) for ∂y: on the host
/// where ∂y is contiguous, else as Burn's matmul backward computes them.
pub(crate) fn backward_host<I: PopulationOps>(
    x: FloatTensor<I>,
    w: FloatTensor<I>,
    dy: &FloatTensor<I>,
    d: Dims,
    want_x: bool,
    want_w: bool,
) -> (Option<FloatTensor<I>>, Option<FloatTensor<I>>) {
    let device = I::float_device(dy);
    let host = I::HOST.and_then(|a| {
        I::host_values(dy, |g| {
            let dx = want_x
                .then(|| I::host_values(&w, |w| grad_input(a, g, w, d)))
                .flatten();
            let dw = want_w
                .then(|| I::host_values(&x, |x| grad_weight(a, x, g, d)))
                .flatten();
            (dx, dw)
        })
    });
    let (dx, dw) = host.unwrap_or((None, None));
    let dx = want_x.then(|| match dx {
        Some(v) => primitive::<I>(v, [d.p, 1, d.input], &device),
        None => I::float_matmul(dy.clone(), I::float_transpose(w)),
    });
    let dw = want_w.then(|| match dw {
        Some(v) => primitive::<I>(v, [d.p, d.input, d.output], &device),
        None => I::float_matmul(I::float_transpose(x), dy.clone()),
    });
    (dx, dw)
}
