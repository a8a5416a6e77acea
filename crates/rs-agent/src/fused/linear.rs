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

use super::{Arithmetic, fused_kernels_available, primitive};
use crate::ops::{FusedLinear, PopulationOps};
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::tensor::backend::Backend;
use burn::tensor::ops::FloatTensor;
use burn::tensor::{Tensor, TensorPrimitive};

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

/// y = x·W + b, every agent (x `[P, in]`, W `[P, in, out]`, b `[P, out]` row-major).
pub fn forward(a: Arithmetic, x: &[f32], w: &[f32], b: &[f32], d: Dims) -> Vec<f32> {
    let mut y = Vec::with_capacity(d.p * d.output);
    pulp::Arch::new().dispatch(Kernel {
        a,
        d,
        pass: Pass::Forward { x, w, b },
        out: &mut y,
    });
    y
}

/// ∂x = ∂y·Wᵀ, every agent (∂y `[P, out]`): ∂x_i = Σ_j ∂y_j·W_ij.
pub fn grad_input(a: Arithmetic, dy: &[f32], w: &[f32], d: Dims) -> Vec<f32> {
    let mut dx = Vec::with_capacity(d.p * d.input);
    pulp::Arch::new().dispatch(Kernel {
        a,
        d,
        pass: Pass::GradInput { dy, w },
        out: &mut dx,
    });
    dx
}

/// ∂W = xᵀ·∂y, every agent: ∂W_ij = x_i·∂y_j.
pub fn grad_weight(a: Arithmetic, x: &[f32], dy: &[f32], d: Dims) -> Vec<f32> {
    let mut dw = Vec::with_capacity(d.p * d.input * d.output);
    pulp::Arch::new().dispatch(Kernel {
        a,
        d,
        pass: Pass::GradWeight { x, dy },
        out: &mut dw,
    });
    dw
}

/// One kernel call, compiled for the machine's SIMD (pulp picks it at run time, so the
/// `mul_add`s are the FMA instruction, not a call to libm's `fmaf`). The output vector is
/// sized once and each agent's values are written into their own slice of it, a row of a
/// hidden layer eight lanes at a time (one AVX register); a hidden layer's wide ∂W is appended
/// row by row instead.
struct Kernel<'a> {
    a: Arithmetic,
    d: Dims,
    pass: Pass<'a>,
    out: &'a mut Vec<f32>,
}

/// The inputs of one of the three products.
enum Pass<'a> {
    Forward {
        x: &'a [f32],
        w: &'a [f32],
        b: &'a [f32],
    },
    GradInput {
        dy: &'a [f32],
        w: &'a [f32],
    },
    GradWeight {
        x: &'a [f32],
        dy: &'a [f32],
    },
}

impl pulp::WithSimd for Kernel<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        // The networks' output layers (1 value, 2 or 3 actions) get loops unrolled over the
        // outputs, and interleaved over agents where a sum would otherwise be one latency-bound
        // chain; the arithmetic of every element is the same.
        match self.d.output {
            1 => self.run::<1, S>(simd),
            2 => self.run::<2, S>(simd),
            3 => self.run::<3, S>(simd),
            4 => self.run::<4, S>(simd),
            _ => self.run::<0, S>(simd),
        }
    }
}

impl Kernel<'_> {
    /// The pass, for `OUT` outputs (0: any number).
    #[inline(always)]
    fn run<const OUT: usize, S: pulp::Simd>(self, simd: S) {
        let Dims { p, input, output } = self.d;
        let a = self.a;
        match self.pass {
            Pass::Forward { x, w, b } if OUT > 0 => {
                self.out.resize(p * output, 0.0);
                // BLOCK·OUT accumulators: 8, 12, 12, 12
                match OUT {
                    1 => forward_small::<OUT, 8>(a, x, w, b, self.out, input),
                    2 => forward_small::<OUT, 6>(a, x, w, b, self.out, input),
                    3 => forward_small::<OUT, 4>(a, x, w, b, self.out, input),
                    _ => forward_small::<OUT, 3>(a, x, w, b, self.out, input),
                }
            }
            Pass::Forward { x, w, b } => {
                self.out.resize(p * output, 0.0);
                let agents = self
                    .out
                    .chunks_exact_mut(output)
                    .zip(x.chunks_exact(input))
                    .zip(w.chunks_exact(input * output))
                    .zip(b.chunks_exact(output));
                for (((y, x), w), b) in agents {
                    forward_lanes(simd, a, x, w, b, y);
                }
            }
            Pass::GradInput { dy, w } => {
                self.out.resize(p * input, 0.0);
                let agents = self
                    .out
                    .chunks_exact_mut(input)
                    .zip(dy.chunks_exact(output))
                    .zip(w.chunks_exact(input * output));
                for ((dx, g), w) in agents {
                    if OUT > 0 {
                        let g: &[f32; OUT] = g.try_into().expect("OUT outputs");
                        for (dx, row) in dx.iter_mut().zip(w.chunks_exact(OUT)) {
                            *dx = dot_small(a, g, row);
                        }
                    } else {
                        for (i, dx) in dx.iter_mut().enumerate() {
                            let row = &w[i * output..][..output];
                            *dx = match a {
                                Arithmetic::Flex => horizontal_dot(g, row),
                                Arithmetic::NdArray => {
                                    let mut acc = 0.0f32;
                                    for (&gj, &wij) in g.iter().zip(row) {
                                        acc = gj.mul_add(wij, acc);
                                    }
                                    matrixmultiply_store(acc)
                                }
                            };
                        }
                    }
                }
            }
            // Wide rows (a hidden layer's ∂W, the largest output) are appended row by row, with
            // no zero fill first; short rows would not repay each append's capacity check.
            Pass::GradWeight { x, dy } if OUT == 0 && output >= 32 => {
                for (x, g) in x.chunks_exact(input).zip(dy.chunks_exact(output)) {
                    for &xi in x {
                        self.out.extend(g.iter().map(|&gj| outer_term(a, xi, gj)));
                    }
                }
            }
            Pass::GradWeight { x, dy } => {
                self.out.resize(p * input * output, 0.0);
                let agents = self
                    .out
                    .chunks_exact_mut(input * output)
                    .zip(x.chunks_exact(input))
                    .zip(dy.chunks_exact(output));
                for ((dw, x), g) in agents {
                    if OUT > 0 {
                        let g: &[f32; OUT] = g.try_into().expect("OUT outputs");
                        for (row, &xi) in dw.as_chunks_mut::<OUT>().0.iter_mut().zip(x) {
                            *row = g.map(|gj| outer_term(a, xi, gj));
                        }
                    } else {
                        for (i, &xi) in x.iter().enumerate() {
                            outer_lanes(simd, a, xi, g, &mut dw[i * output..][..output]);
                        }
                    }
                }
            }
        }
    }
}

/// One agent's y = x·W + b for a layer of any width (a hidden layer): groups of registers of
/// outputs (8, 4, 2 or 1 registers of lanes), each sum kept in its register over the inputs,
/// so that a group's chains of fused multiply-adds run side by side; the outputs past the last
/// full register one by one. Every element's operations are [`forward_agent`]'s.
#[inline(always)]
fn forward_lanes<S: pulp::Simd>(
    simd: S,
    a: Arithmetic,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    y: &mut [f32],
) {
    let output = y.len();
    let (y_lanes, y_rest) = S::as_mut_simd_f32s(y);
    let (b_lanes, b_rest) = S::as_simd_f32s(b);
    let done = output - y_rest.len();
    let layer = Lanes {
        simd,
        a,
        x,
        w,
        output,
    };
    let mut c = 0;
    while c < y_lanes.len() {
        c += match y_lanes.len() - c {
            8.. => layer.group::<8>(c, y_lanes, b_lanes),
            4.. => layer.group::<4>(c, y_lanes, b_lanes),
            2.. => layer.group::<2>(c, y_lanes, b_lanes),
            _ => layer.group::<1>(c, y_lanes, b_lanes),
        };
    }
    for (j, (y, &bj)) in y_rest.iter_mut().zip(b_rest).enumerate() {
        let column = x
            .iter()
            .enumerate()
            .map(|(i, xi)| (xi, w[i * output + done + j]));
        let sum = match a {
            Arithmetic::Flex => column.enumerate().fold(0.0, |acc, (i, (&xi, wij))| {
                if i == 0 {
                    wij * xi
                } else {
                    wij.mul_add(xi, acc)
                }
            }),
            Arithmetic::NdArray => {
                matrixmultiply_store(column.fold(0.0, |acc, (&xi, wij)| xi.mul_add(wij, acc)))
            }
        };
        *y = sum + bj;
    }
}

/// One agent's hidden layer, for [`forward_lanes`]: x `[in]`, W `[in, out]` row-major.
#[derive(Clone, Copy)]
struct Lanes<'a, S> {
    simd: S,
    a: Arithmetic,
    x: &'a [f32],
    w: &'a [f32],
    output: usize,
}

impl<S: pulp::Simd> Lanes<'_, S> {
    /// Registers `c … c+N` of y; returns N.
    #[inline(always)]
    fn group<const N: usize>(self, c: usize, y: &mut [S::f32s], b: &[S::f32s]) -> usize {
        let Lanes {
            simd,
            a,
            x,
            w,
            output,
        } = self;
        let zero = simd.splat_f32s(0.0);
        // registers c … c+N of row i of W (no `chunks_exact`: its length would be an integer
        // division)
        let row = |i: usize| -> &[S::f32s; N] {
            S::as_simd_f32s(&w[i * output..][..output]).0[c..c + N]
                .try_into()
                .expect("N registers")
        };
        let (&x0, rest) = x.split_first().expect("one input at least");
        let (x0, row0) = (simd.splat_f32s(x0), row(0));
        let mut acc: [S::f32s; N] = match a {
            // gemv: the first term a product, then fused multiply-adds
            Arithmetic::Flex => core::array::from_fn(|k| simd.mul_f32s(row0[k], x0)),
            // an fma chain from +0
            Arithmetic::NdArray => core::array::from_fn(|k| simd.mul_add_e_f32s(x0, row0[k], zero)),
        };
        for (i, &xi) in rest.iter().enumerate() {
            let (xi, row) = (simd.splat_f32s(xi), row(i + 1));
            for (acc, &r) in acc.iter_mut().zip(row) {
                *acc = match a {
                    Arithmetic::Flex => simd.mul_add_e_f32s(r, xi, *acc),
                    Arithmetic::NdArray => simd.mul_add_e_f32s(xi, r, *acc),
                };
            }
        }
        for ((y, &b), acc) in y[c..c + N].iter_mut().zip(&b[c..c + N]).zip(acc) {
            let sum = match a {
                Arithmetic::Flex => acc,
                // stored as fma(1, sum, +0) = sum + 0
                Arithmetic::NdArray => simd.add_f32s(acc, zero),
            };
            *y = simd.add_f32s(sum, b);
        }
        N
    }
}

/// ∂W's row i of one agent, x_i·∂y, a register of lanes at a time (the rest one by one), each
/// element as [`outer_term`].
#[inline(always)]
fn outer_lanes<S: pulp::Simd>(simd: S, a: Arithmetic, xi: f32, g: &[f32], row: &mut [f32]) {
    let zero = simd.splat_f32s(0.0);
    let x = simd.splat_f32s(xi);
    let (row_lanes, row_rest) = S::as_mut_simd_f32s(row);
    let (g_lanes, g_rest) = S::as_simd_f32s(g);
    for (r, &g) in row_lanes.iter_mut().zip(g_lanes) {
        *r = match a {
            Arithmetic::Flex => simd.mul_f32s(x, g),
            Arithmetic::NdArray => simd.add_f32s(simd.mul_add_e_f32s(x, g, zero), zero),
        };
    }
    for (r, &gj) in row_rest.iter_mut().zip(g_rest) {
        *r = outer_term(a, xi, gj);
    }
}

/// ∂W_ij = x_i·∂y_j: gemm's `gevv` product, or matrixmultiply's one-term fma chain from +0.
#[inline(always)]
fn outer_term(a: Arithmetic, xi: f32, gj: f32) -> f32 {
    match a {
        Arithmetic::Flex => xi * gj,
        Arithmetic::NdArray => matrixmultiply_store(xi.mul_add(gj, 0.0)),
    }
}

/// Σ_q g_q·w_q for OUT ≤ 8 terms (∂x of an output layer), as [`horizontal_dot`] (one masked
/// group of lanes) or matrixmultiply's chain computes it.
#[inline(always)]
fn dot_small<const OUT: usize>(a: Arithmetic, g: &[f32; OUT], w: &[f32]) -> f32 {
    match a {
        Arithmetic::Flex => {
            let mut lanes = [0.0f32; 8];
            for q in 0..8 {
                lanes[q] = if q < OUT {
                    g[q].mul_add(w[q], 0.0)
                } else {
                    0.0f32.mul_add(0.0, 0.0)
                };
            }
            reduce_lanes(&lanes)
        }
        Arithmetic::NdArray => {
            let mut acc = 0.0f32;
            for q in 0..OUT {
                acc = g[q].mul_add(w[q], acc);
            }
            matrixmultiply_store(acc)
        }
    }
}

/// y = x·W + b for OUT outputs into `y` (`[P, OUT]`), BLOCK agents at a time so that their
/// sums, each a chain of dependent fused multiply-adds, run side by side (BLOCK·OUT ≤ 12 of
/// them, so that they stay in registers; the agents left over one by one).
#[inline(always)]
fn forward_small<const OUT: usize, const BLOCK: usize>(
    a: Arithmetic,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    y: &mut [f32],
    input: usize,
) {
    let p = y.len() / OUT;
    let per_w = input * OUT;
    let blocked = if a == Arithmetic::Flex && OUT == 1 {
        0 // gemm's horizontal kernel: lanes within each agent already
    } else {
        p / BLOCK * BLOCK
    };
    let blocks = y[..blocked * OUT]
        .chunks_exact_mut(BLOCK * OUT)
        .zip(x.chunks_exact(BLOCK * input))
        .zip(w.chunks_exact(BLOCK * per_w))
        .zip(b.chunks_exact(BLOCK * OUT));
    for (((y, x), w), b) in blocks {
        // agent m's inputs and W's rows
        let xs: [&[f32]; BLOCK] = core::array::from_fn(|m| &x[m * input..][..input]);
        let rows: [&[[f32; OUT]]; BLOCK] =
            core::array::from_fn(|m| w[m * per_w..][..per_w].as_chunks::<OUT>().0);
        let mut acc = [[0.0f32; OUT]; BLOCK];
        for (m, acc) in acc.iter_mut().enumerate() {
            let (x0, row) = (xs[m][0], &rows[m][0]);
            for q in 0..OUT {
                acc[q] = match a {
                    // gemv: the first term a product, then fused multiply-adds
                    Arithmetic::Flex => row[q] * x0,
                    Arithmetic::NdArray => x0.mul_add(row[q], 0.0),
                };
            }
        }
        for i in 1..input {
            for (m, acc) in acc.iter_mut().enumerate() {
                let (xi, row) = (xs[m][i], &rows[m][i]);
                for q in 0..OUT {
                    acc[q] = match a {
                        Arithmetic::Flex => row[q].mul_add(xi, acc[q]),
                        Arithmetic::NdArray => xi.mul_add(row[q], acc[q]),
                    };
                }
            }
        }
        for ((y, acc), b) in y.chunks_exact_mut(OUT).zip(&acc).zip(b.chunks_exact(OUT)) {
            for q in 0..OUT {
                let sum = match a {
                    Arithmetic::Flex => acc[q],
                    Arithmetic::NdArray => matrixmultiply_store(acc[q]),
                };
                y[q] = sum + b[q];
            }
        }
    }
    let rest = y[blocked * OUT..]
        .chunks_exact_mut(OUT)
        .zip(x[blocked * input..].chunks_exact(input))
        .zip(w[blocked * per_w..].chunks_exact(per_w))
        .zip(b[blocked * OUT..].chunks_exact(OUT));
    for (((y, x), w), b) in rest {
        forward_agent(a, x, w, b, y);
    }
}

/// One agent's y = x·W + b for an output layer (`y` zeroed on entry).
#[inline(always)]
fn forward_agent(a: Arithmetic, x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) {
    let output = y.len();
    match (a, output) {
        (Arithmetic::Flex, 1) => y[0] = horizontal_dot(x, w),
        (Arithmetic::Flex, _) => {
            // gemv: the first term a product, then fused multiply-adds
            for (y, &w0) in y.iter_mut().zip(&w[..output]) {
                *y = w0 * x[0];
            }
            for (&xi, row) in x.iter().zip(w.chunks_exact(output)).skip(1) {
                for (y, &wij) in y.iter_mut().zip(row) {
                    *y = wij.mul_add(xi, *y);
                }
            }
        }
        (Arithmetic::NdArray, _) => {
            for (&xi, row) in x.iter().zip(w.chunks_exact(output)) {
                for (y, &wij) in y.iter_mut().zip(row) {
                    *y = xi.mul_add(wij, *y);
                }
            }
            for y in y.iter_mut() {
                *y = matrixmultiply_store(*y);
            }
        }
    }
    for (y, &bj) in y.iter_mut().zip(b) {
        *y += bj;
    }
}

/// matrixmultiply's epilogue C = fma(α = 1, AB, β·C = +0): AB itself, except that −0 becomes +0.
#[inline(always)]
fn matrixmultiply_store(ab: f32) -> f32 {
    1.0f32.mul_add(ab, 0.0)
}

/// Σ a_i·b_i as gemm's horizontal kernel computes it (AVX2: eight f32 lanes).
#[inline(always)]
fn horizontal_dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let mut chunks_a = a.chunks_exact(8);
    let mut chunks_b = b.chunks_exact(8);
    for (ca, cb) in (&mut chunks_a).zip(&mut chunks_b) {
        for l in 0..8 {
            lanes[l] = ca[l].mul_add(cb[l], lanes[l]);
        }
    }
    let (ra, rb) = (chunks_a.remainder(), chunks_b.remainder());
    if !ra.is_empty() {
        // a masked load: the lanes past the end multiply 0·0
        for l in 0..8 {
            let (x, y) = if l < ra.len() {
                (ra[l], rb[l])
            } else {
                (0.0, 0.0)
            };
            lanes[l] = x.mul_add(y, lanes[l]);
        }
    }
    reduce_lanes(&lanes)
}

/// gemm's `reduce_sum` of eight lanes: ((l0+l4)+(l2+l6)) + ((l1+l5)+(l3+l7)).
#[inline(always)]
fn reduce_lanes(lanes: &[f32; 8]) -> f32 {
    let x = [
        lanes[0] + lanes[4],
        lanes[1] + lanes[5],
        lanes[2] + lanes[6],
        lanes[3] + lanes[7],
    ];
    (x[0] + x[2]) + (x[1] + x[3])
}
