//! The linear layer's three products on the host — y = x·W + b, ∂x = ∂y·Wᵀ, ∂W = xᵀ·∂y —
//! compiled for the machine's SIMD by pulp, each in the f32 operations and order of the
//! library its backend calls (see the [parent module](super)).

use super::Dims;
use crate::fused::Arithmetic;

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
