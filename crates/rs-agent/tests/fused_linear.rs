//! The fused population layer (`rs_agent::fused_linear`) gives exactly the bits of Burn's
//! `x.matmul(w) + b` and of its autodiff gradients, on flex and ndarray, for every class of
//! shape the kernels handle, with signed zeros and underflowing products in the data.

use burn::backend::{Autodiff, Flex, NdArray};
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{Tensor, TensorData};
use rs_agent::fused_linear::{
    Arithmetic, Dims, forward, fused_kernels_available, grad_input, grad_weight, population_linear,
    try_fused_linear,
};

/// (P, in, out): the paper's layers (Cart-Pole h16, Acrobot h64, actor and critic), the
/// bounds (in 3 and 256, out 1 and 256), widths that are not multiples of the lanes, and
/// populations of blocks of eight agents and a remainder for the unrolled outputs 1–4.
const SHAPES: [(usize, usize, usize); 20] = [
    (19, 16, 2),
    (17, 64, 3),
    (11, 16, 1),
    (9, 5, 4),
    (16, 7, 1),
    (5, 4, 16),
    (5, 16, 2),
    (5, 16, 1),
    (5, 6, 64),
    (5, 64, 3),
    (5, 64, 1),
    (3, 3, 1),
    (3, 3, 256),
    (3, 256, 1),
    (3, 256, 3),
    (2, 256, 256),
    (4, 9, 7),
    (4, 17, 5),
    (4, 100, 33),
    (7, 8, 8),
];

/// Values in ±1 with exact +0 and −0 and tiny magnitudes (whose products underflow) mixed in.
fn values(n: usize, seed: &mut u64) -> Vec<f32> {
    (0..n)
        .map(|_| {
            *seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = (*seed >> 40) as f32 / (1u64 << 24) as f32;
            match (*seed >> 33) % 20 {
                0 | 1 => 0.0,
                2 => -0.0,
                3 => (u - 0.5) * 1e-25,
                _ => u * 2.0 - 1.0,
            }
        })
        .collect()
}

/// Agent 0 and agent P − 1 (one in a block of eight, one left over, when P ≥ 9) get zeros of
/// both signs for every value of `v` (`n` values per agent), as a dead layer gives: the sign of a
/// zero result then shows the order and form of every operation.
fn zero_agents(v: &mut [f32], n: usize) {
    let p = v.len() / n;
    for k in [0, p - 1] {
        for (i, x) in v[k * n..(k + 1) * n].iter_mut().enumerate() {
            *x = if (i + k) % 3 == 0 { 0.0 } else { -0.0 };
        }
    }
}

fn tensor<B: Backend>(v: &[f32], shape: [usize; 3]) -> Tensor<B, 3> {
    Tensor::from_data(TensorData::new(v.to_vec(), shape), &Default::default())
}

fn bits<B: Backend>(t: Tensor<B, 3>) -> Vec<u32> {
    t.into_data().iter::<f32>().map(f32::to_bits).collect()
}

fn as_bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The three kernels against Burn's matmul on backend `B`, the products autodiff computes.
fn kernels_match<B: Backend>(arithmetic: Arithmetic) {
    let mut seed = 11;
    for (p, input, output) in SHAPES {
        let (mut x, w, mut b, mut dy) = (
            values(p * input, &mut seed),
            values(p * input * output, &mut seed),
            values(p * output, &mut seed),
            values(p * output, &mut seed),
        );
        zero_agents(&mut x, input);
        zero_agents(&mut b, output);
        zero_agents(&mut dy, output);
        let d = Dims { p, input, output };
        let xt = tensor::<B>(&x, [p, 1, input]);
        let wt = tensor::<B>(&w, [p, input, output]);
        let dyt = tensor::<B>(&dy, [p, 1, output]);
        let y = xt.clone().matmul(wt.clone()) + tensor::<B>(&b, [p, 1, output]);
        let dx = dyt.clone().matmul(wt.transpose());
        let dw = xt.transpose().matmul(dyt);
        let case = format!("{arithmetic:?} P={p} in={input} out={output}");
        assert_eq!(
            as_bits(&forward(arithmetic, &x, &w, &b, d)),
            bits(y),
            "y, {case}"
        );
        assert_eq!(
            as_bits(&grad_input(arithmetic, &dy, &w, d)),
            bits(dx),
            "∂x, {case}"
        );
        assert_eq!(
            as_bits(&grad_weight(arithmetic, &x, &dy, d)),
            bits(dw),
            "∂W, {case}"
        );
    }
}

#[test]
fn the_kernels_give_the_bits_of_burns_matmul() {
    if !fused_kernels_available() {
        eprintln!("no AVX2+FMA here: the fused layer is not used, nothing to compare");
        return;
    }
    kernels_match::<Flex>(Arithmetic::Gemm);
    kernels_match::<NdArray<f32>>(Arithmetic::MatrixMultiply);
}

/// The layer through `try_fused_linear` (which must apply) and through Burn's ops: the same
/// output, and after `(y·g).sum().backward()` the same gradients of x (tracked or not), W, b.
fn layer_matches<B: AutodiffBackend>() {
    let mut seed = 5;
    for (p, input, output) in SHAPES {
        for track_x in [false, true] {
            let (mut x, w, mut b, mut g) = (
                values(p * input, &mut seed),
                values(p * input * output, &mut seed),
                values(p * output, &mut seed),
                values(p * output, &mut seed),
            );
            zero_agents(&mut x, input);
            zero_agents(&mut b, output);
            zero_agents(&mut g, output);
            let run = |fused: bool| {
                let mut xt = tensor::<B>(&x, [p, 1, input]);
                if track_x {
                    xt = xt.require_grad();
                }
                let wt = tensor::<B>(&w, [p, input, output]).require_grad();
                let bt = tensor::<B>(&b, [p, 1, output]).require_grad();
                let y = if fused {
                    try_fused_linear(xt.clone(), wt.clone(), bt.clone())
                        .unwrap_or_else(|_| panic!("fused on P={p} in={input} out={output}"))
                } else {
                    xt.clone().matmul(wt.clone()) + bt.clone()
                };
                let grads = (y.clone() * tensor::<B>(&g, [p, 1, output]))
                    .sum()
                    .backward();
                let dx = xt.grad(&grads).map(bits);
                let dw = bits(wt.grad(&grads).expect("∂W"));
                let db = bits(bt.grad(&grads).expect("∂b"));
                (bits(y.inner()), dx, dw, db)
            };
            assert_eq!(
                run(true),
                run(false),
                "P={p} in={input} out={output} x tracked: {track_x}"
            );
        }
    }
}

#[test]
fn the_fused_layer_and_its_gradients_are_burns() {
    if !fused_kernels_available() {
        eprintln!("no AVX2+FMA here: the fused layer is not used, nothing to compare");
        return;
    }
    layer_matches::<Autodiff<Flex>>();
    layer_matches::<Autodiff<NdArray<f32>>>();
    // and the forward alone on the inner backends
    let mut seed = 3;
    for (p, input, output) in SHAPES {
        let (x, w, b) = (
            values(p * input, &mut seed),
            values(p * input * output, &mut seed),
            values(p * output, &mut seed),
        );
        let both = |fused: bool| -> (Vec<u32>, Vec<u32>) {
            fn one<B: Backend>(
                x: &[f32],
                w: &[f32],
                b: &[f32],
                d: [usize; 3],
                fused: bool,
            ) -> Vec<u32> {
                let [p, i, o] = d;
                let (x, w, b) = (
                    tensor::<B>(x, [p, 1, i]),
                    tensor::<B>(w, [p, i, o]),
                    tensor::<B>(b, [p, 1, o]),
                );
                let y = if fused {
                    try_fused_linear(x, w, b).unwrap_or_else(|_| panic!("fused"))
                } else {
                    x.matmul(w) + b
                };
                bits(y)
            }
            let d = [p, input, output];
            (
                one::<Flex>(&x, &w, &b, d, fused),
                one::<NdArray<f32>>(&x, &w, &b, d, fused),
            )
        };
        assert_eq!(
            both(true),
            both(false),
            "inner P={p} in={input} out={output}"
        );
    }
}

#[test]
fn other_cases_go_through_burns_ops() {
    type B = Autodiff<Flex>;
    let mut seed = 9;
    let v = |n: usize, seed: &mut u64| values(n, seed);
    // several rows per agent, an input of 2, an output of 257, a transposed (strided) W
    let cases: Vec<(Tensor<B, 3>, Tensor<B, 3>, Tensor<B, 3>)> = vec![
        (
            tensor(&v(3 * 2 * 4, &mut seed), [3, 2, 4]),
            tensor(&v(3 * 4 * 5, &mut seed), [3, 4, 5]),
            tensor(&v(15, &mut seed), [3, 1, 5]),
        ),
        (
            tensor(&v(6, &mut seed), [3, 1, 2]),
            tensor(&v(3 * 2 * 5, &mut seed), [3, 2, 5]),
            tensor(&v(15, &mut seed), [3, 1, 5]),
        ),
        (
            tensor(&v(12, &mut seed), [3, 1, 4]),
            tensor(&v(3 * 4 * 257, &mut seed), [3, 4, 257]),
            tensor(&v(3 * 257, &mut seed), [3, 1, 257]),
        ),
        (
            tensor(&v(12, &mut seed), [3, 1, 4]),
            tensor(&v(3 * 5 * 4, &mut seed), [3, 5, 4]).transpose(),
            tensor(&v(15, &mut seed), [3, 1, 5]),
        ),
    ];
    for (x, w, b) in cases {
        let dims = (x.dims(), w.dims());
        let expected = bits((x.clone().matmul(w.clone()) + b.clone()).inner());
        assert!(
            try_fused_linear(x.clone(), w.clone(), b.clone()).is_err(),
            "{dims:?}"
        );
        assert_eq!(
            bits(population_linear(x, w, b).inner()),
            expected,
            "{dims:?}"
        );
    }
}
