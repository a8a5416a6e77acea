//! The fused kernels (`rs_agent::fused`) give exactly the bits of the Burn operations they
//! replace, and of their autodiff gradients, on flex and ndarray: the population layer against
//! `x.matmul(w) + b` for every class of shape it handles, the log-softmax against
//! `log_softmax(x, 2)` for rows of 2 to 7, with signed zeros, ties and underflow in the data.

use burn::backend::{Autodiff, Flex, NdArray};
use burn::tensor::activation::log_softmax;
use burn::tensor::backend::Backend;
use burn::tensor::{Tensor, TensorData};
use rs_agent::PopulationBackend;
use rs_agent::fused::linear::{
    Dims, forward, grad_input, grad_weight, population_linear, try_fused_linear,
};
use rs_agent::fused::log_softmax::{population_log_softmax, try_fused_log_softmax};
use rs_agent::fused::{Arithmetic, fused_kernels_available};

/// (P, in, out): the paper's layers (Cart-Pole h16, Acrobot h64, actor and critic), the
/// bounds (in 3 and 256, out 1 and 256), widths that are not multiples of the lanes or that
/// need every group of registers (127: 8 + 4 + 2 + 1 registers and 7 lanes), and populations
/// of whole blocks of agents and a remainder for the unrolled outputs 1–4 (blocks of 8, 6, 4
/// and 3 agents).
const SHAPES: [(usize, usize, usize); 22] = [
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
    (10, 12, 4),
    (3, 5, 127),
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

/// Whether this CPU runs the fused kernels (without AVX2+FMA they are not used, and there is
/// nothing to compare).
fn kernels_here() -> bool {
    let here = fused_kernels_available();
    if !here {
        eprintln!("no AVX2+FMA here: the fused kernels are not used, nothing to compare");
    }
    here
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
    if !kernels_here() {
        return;
    }
    kernels_match::<Flex>(Arithmetic::Flex);
    kernels_match::<NdArray<f32>>(Arithmetic::NdArray);
}

/// The layer through `try_fused_linear` (which must apply) and through Burn's ops: the same
/// output, and after `(y·g).sum().backward()` the same gradients of x (tracked or not), W, b.
fn layer_matches<B: PopulationBackend>() {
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
    if !kernels_here() {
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
            fn one<B: rs_agent::PopulationOps>(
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

// ---------------------------------------------------------------- log-softmax

/// Logits with ties, exact zeros of both signs and a wide range, `n` values.
fn logits(n: usize, seed: &mut u64) -> Vec<f32> {
    values(n, seed)
        .into_iter()
        .enumerate()
        .map(|(i, v)| match i % 7 {
            0 => v * 30.0,
            3 => 0.25, // ties across rows and within rows
            _ => v,
        })
        .collect()
}

/// Upstream gradients as the actor's loss sends them: one non-zero per row (the action taken)
/// and zeros of both signs elsewhere, with some rows all zeros.
fn action_grads(rows: usize, a: usize, seed: &mut u64) -> Vec<f32> {
    let v = values(rows, seed);
    (0..rows * a)
        .map(|i| {
            let (r, j) = (i / a, i % a);
            if r % 5 == 4 {
                if j % 2 == 0 { 0.0 } else { -0.0 }
            } else if j == r % a {
                v[r]
            } else if (r + j) % 3 == 0 {
                -0.0
            } else {
                0.0
            }
        })
        .collect()
}

fn log_softmax_matches<B: PopulationBackend>() {
    let mut seed = 21;
    for a in 2..=7 {
        for (p, n) in [(1, 1), (9, 1), (3, 4)] {
            let shape = [p, n, a];
            let x = logits(p * n * a, &mut seed);
            let g = action_grads(p * n, a, &mut seed);
            let run = |fused: bool| {
                let xt = tensor::<B>(&x, shape).require_grad();
                let y = if fused {
                    try_fused_log_softmax(xt.clone())
                        .unwrap_or_else(|_| panic!("fused on {shape:?}"))
                } else {
                    log_softmax(xt.clone(), 2)
                };
                let grads = (y.clone() * tensor::<B>(&g, shape)).sum().backward();
                (bits(y.inner()), bits(xt.grad(&grads).expect("∂x")))
            };
            assert_eq!(run(true), run(false), "{shape:?}");
            // and untracked, on the inner backend
            let inner = |fused: bool| {
                let xt = tensor::<B::InnerBackend>(&x, shape);
                bits(if fused {
                    try_fused_log_softmax(xt).unwrap_or_else(|_| panic!("fused"))
                } else {
                    log_softmax(xt, 2)
                })
            };
            assert_eq!(inner(true), inner(false), "inner {shape:?}");
        }
    }
}

#[test]
fn the_fused_log_softmax_and_its_gradient_are_burns() {
    if !kernels_here() {
        return;
    }
    log_softmax_matches::<Autodiff<Flex>>();
    log_softmax_matches::<Autodiff<NdArray<f32>>>();
}

#[test]
fn rows_of_one_or_of_eight_go_through_burns_log_softmax() {
    type B = Autodiff<Flex>;
    let mut seed = 4;
    for shape in [[3, 1, 1], [3, 1, 8], [2, 2, 9]] {
        let x = tensor::<B>(&logits(shape.iter().product(), &mut seed), shape);
        let expected = bits(log_softmax(x.clone(), 2).inner());
        assert!(try_fused_log_softmax(x.clone()).is_err(), "{shape:?}");
        assert_eq!(
            bits(population_log_softmax(x).inner()),
            expected,
            "{shape:?}"
        );
    }
}

/// The agents of a TD population with the branches `kinds` asks for: 'n' neutral (β = 0), 'l'
/// log space (β = ±0.01), 'a' the `authors` linear-space critic (β = ±0.01).
fn td_agents(kinds: &str) -> Vec<rs_agent::AgentSpec> {
    kinds
        .chars()
        .enumerate()
        .map(|(k, c)| {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut a = rs_agent::AgentSpec::new(k as u64, sign * 0.01, 7e-4);
            match c {
                'n' => a.beta = 0.0,
                'a' => a.variant = Some(rs_agent::variant::Variant::authors()),
                _ => {}
            }
            a
        })
        .collect()
}

/// Per-agent values of one TD update: u or V on s and s′ (some equal, so that δ is an exact
/// zero; some large, so that e^{2u} overflows), rewards, terminations, actions.
struct TdData {
    value: Vec<f32>,
    next: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    log_probs: Vec<f32>,
    actions: Vec<usize>,
}

fn td_data(p: usize, a: usize, seed: &mut u64) -> TdData {
    let mut value = values(p, seed);
    let next = values(p, seed);
    let reward = values(p, seed);
    for (k, v) in value.iter_mut().enumerate() {
        match k % 7 {
            0 => *v = 0.0,
            1 => *v = -0.0,
            3 => *v = 50.0 * *v + 1.0,
            5 => *v = -200.0,
            _ => {}
        }
    }
    let mut log_probs = logits(p * a, seed);
    log_probs.iter_mut().for_each(|x| *x = -x.abs());
    TdData {
        terminated: (0..p).map(|k| k % 3 == 1).collect(),
        actions: (0..p).map(|k| (k * 7 + 3) % a).collect(),
        value,
        next,
        reward,
        log_probs,
    }
}

/// The fused TD loss against Burn's composed operations on backend `B`: every bit of the
/// per-agent numbers and of ∂value and ∂log π.
fn td_loss_matches<B: PopulationBackend>() {
    use rs_agent::{ActorCriticConfig, CriticLoss, LossPath, TdBatch};
    assert!(
        rs_agent::fused::td_loss::fuses_on::<B>(),
        "the fused path is taken"
    );
    let mut seed = 23;
    let cases = [
        "llllllll",
        "nnnnnnn",
        "aaaaaaa",
        "nlnlnlnlnl",
        "nanana",
        "lalala",
        "nlanlanlanla",
        "lnaalnnla",
    ];
    for form in [CriticLoss::Paper, CriticLoss::Relative] {
        for (c, kinds) in cases.iter().enumerate() {
            for (weighted, frozen_some) in
                [(false, false), (true, false), (false, true), (true, true)]
            {
                let agents = td_agents(kinds);
                let p = agents.len();
                let a = 2 + c % 3;
                let d = td_data(p, a, &mut seed);
                let mut config = ActorCriticConfig::new().with_critic_loss(form);
                config.actor.hidden = vec![4];
                config.critic.hidden = vec![4];
                let learner = config.init::<B>(&agents, 3, a, c % 2 == 0, &Default::default());
                let active: Vec<bool> = (0..p).map(|k| !(frozen_some && k % 4 == 2)).collect();
                let weight = weighted.then(|| (0..p).map(|k| 0.99f32.powi(k as i32 * 3)).collect());
                let case =
                    format!("{form:?} {kinds} A={a} weighted={weighted} frozen={frozen_some}");
                let run = |path: LossPath| {
                    let value = tensor::<B>(&d.value, [p, 1, 1]).require_grad();
                    let log_probs = tensor::<B>(&d.log_probs, [p, 1, a]).require_grad();
                    let batch = TdBatch {
                        log_probs: log_probs.clone(),
                        actions: d.actions.clone(),
                        obs: tensor::<B>(&vec![0.0; p * 3], [p, 1, 3]),
                        next_obs: tensor::<B::InnerBackend>(&vec![0.0; p * 3], [p, 1, 3]),
                        reward: tensor::<B::InnerBackend>(&d.reward, [p, 1, 1]),
                        terminated: Tensor::from_data(
                            TensorData::new(d.terminated.clone(), [p, 1, 1]),
                            &Default::default(),
                        ),
                        weight: weight.clone(),
                    };
                    let next = tensor::<B::InnerBackend>(&d.next, [p, 1, 1]);
                    let (loss, stats) = learner.loss(value.clone(), next, batch, &active, path);
                    let grads = loss.backward();
                    let stats: Vec<[u32; 3]> = stats
                        .iter()
                        .map(|s| {
                            [s.critic_loss, s.actor_loss, s.certainty_equivalent].map(f32::to_bits)
                        })
                        .collect();
                    (
                        stats,
                        bits(value.grad(&grads).expect("∂value")),
                        bits(log_probs.grad(&grads).expect("∂log π")),
                    )
                };
                // A NaN's sign and payload are left unspecified by IEEE 754 (and differ with
                // the order of a negation and a product): NaNs compare as NaNs.
                let canonical = |v: Vec<u32>| -> Vec<u32> {
                    v.into_iter()
                        .map(|b| {
                            if f32::from_bits(b).is_nan() {
                                u32::MAX
                            } else {
                                b
                            }
                        })
                        .collect()
                };
                let run = |path| {
                    let (s, dv, dlp) = run(path);
                    (canonical(s.concat()), canonical(dv), canonical(dlp))
                };
                let (fused, composed) = (run(LossPath::Fused), run(LossPath::Composed));
                assert_eq!(fused.0, composed.0, "per-agent numbers, {case}");
                assert_eq!(fused.1, composed.1, "∂value, {case}");
                assert_eq!(fused.2, composed.2, "∂log π, {case}");
            }
        }
    }
}

#[test]
fn the_fused_td_loss_and_its_gradients_are_burns() {
    td_loss_matches::<Autodiff<Flex>>();
    td_loss_matches::<Autodiff<NdArray<f32>>>();
}

/// Autodiff with another checkpoint strategy runs the same fused nodes (it fell back to Burn's
/// operations, silently, when the dispatch named `Autodiff<B>` alone), with the same bits.
#[test]
fn another_checkpoint_strategy_fuses_too() {
    use burn::backend::autodiff::checkpoint::strategy::BalancedCheckpointing;
    type Balanced = Autodiff<Flex, BalancedCheckpointing>;
    assert!(rs_agent::fused::td_loss::fuses_on::<Balanced>());
    td_loss_matches::<Balanced>();
    td_loss_matches::<Autodiff<NdArray<f32>, BalancedCheckpointing>>();
    if !kernels_here() {
        return;
    }
    layer_matches::<Balanced>();
    log_softmax_matches::<Balanced>();
    let x = tensor::<Balanced>(&values(2 * 5, &mut 7), [2, 1, 5]);
    let w = tensor::<Balanced>(&values(2 * 5 * 3, &mut 8), [2, 5, 3]);
    let b = tensor::<Balanced>(&values(2 * 3, &mut 9), [2, 1, 3]);
    assert!(
        try_fused_linear(x.clone(), w, b).is_ok(),
        "the layer is one node"
    );
    assert!(
        try_fused_log_softmax(x).is_ok(),
        "the log-softmax is one node"
    );
}

/// Inputs for the ReLU: `values`, with NaN, ±∞, subnormals and the smallest normal mixed in.
fn relu_inputs(n: usize, seed: &mut u64) -> Vec<f32> {
    let mut v = values(n, seed);
    let special = [
        f32::NAN,
        -f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::from_bits(1),
        -f32::from_bits(1),
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
    ];
    for (i, s) in special.iter().enumerate() {
        v[(7 * i + 3) % n] = *s;
    }
    v
}

/// `population_relu` (one node, with ndarray's one-pass backward) against Burn's `relu`: the
/// same output and, after `(y·g).sum().backward()`, the same ∂x, every bit (NaN in x keeps its
/// ∂y, as Burn's `x ≤ 0` mask does on ndarray; flex's `x > 0` zeroes it).
fn relu_matches<B: PopulationBackend>() {
    let mut seed = 21;
    for (p, n, h) in [(1, 1, 16), (3, 1, 64), (100, 1, 16), (5, 20, 7)] {
        let x = relu_inputs(p * n * h, &mut seed);
        let mut g = relu_inputs(p * n * h, &mut seed);
        zero_agents(&mut g, n * h);
        let run = |fused: bool| {
            let xt = tensor::<B>(&x, [p, n, h]).require_grad();
            let y = if fused {
                B::population_relu(xt.clone())
            } else {
                burn::tensor::activation::relu(xt.clone())
            };
            let grads = (y.clone() * tensor::<B>(&g, [p, n, h])).sum().backward();
            (bits(y.inner()), bits(xt.grad(&grads).expect("∂x")))
        };
        assert_eq!(run(true), run(false), "P={p} N={n} h={h}");
    }
}

#[test]
fn the_relu_node_and_its_gradient_are_burns() {
    use burn::backend::autodiff::checkpoint::strategy::BalancedCheckpointing;
    use rs_agent::PopulationOps;
    relu_matches::<Autodiff<Flex>>();
    relu_matches::<Autodiff<NdArray<f32>>>();
    relu_matches::<Autodiff<Flex, BalancedCheckpointing>>();
    relu_matches::<Autodiff<NdArray<f32>, BalancedCheckpointing>>();
    // and on the inner backends, where it is Burn's relu itself
    let x = relu_inputs(40, &mut 5);
    assert_eq!(
        bits(NdArray::<f32>::population_relu(tensor(&x, [2, 1, 20]))),
        bits(burn::tensor::activation::relu(tensor::<NdArray<f32>>(
            &x,
            [2, 1, 20]
        )))
    );
}

/// `population_mlp` (one node where both layers are fused) against its three nodes and
/// against Burn's `relu(x.matmul(W₁) + b₁).matmul(W₂) + b₂`: the same output and, after
/// `(y·g).sum().backward()`, the same gradients of x (tracked or not) and of every parameter
/// (the first layer's frozen, too), every bit, with signed zeros and underflowing products in
/// the data.
fn mlp_matches<B: PopulationBackend>() {
    let mut seed = 31;
    for (p, input, h, output) in [
        (100, 4, 16, 2),
        (100, 4, 16, 1),
        (35, 6, 64, 3),
        (9, 5, 7, 4),
        (3, 3, 256, 1),
    ] {
        for (track_x, track_first) in [(false, true), (true, true), (false, false)] {
            let x = values(p * input, &mut seed);
            let w1 = values(p * input * h, &mut seed);
            let b1 = values(p * h, &mut seed);
            let w2 = values(p * h * output, &mut seed);
            let b2 = values(p * output, &mut seed);
            let g = values(p * output, &mut seed);
            let run = |how: u8| {
                let mut xt = tensor::<B>(&x, [p, 1, input]);
                if track_x {
                    xt = xt.require_grad();
                }
                let mut w1t = tensor::<B>(&w1, [p, input, h]);
                let mut b1t = tensor::<B>(&b1, [p, 1, h]);
                if track_first {
                    (w1t, b1t) = (w1t.require_grad(), b1t.require_grad());
                }
                let w2t = tensor::<B>(&w2, [p, h, output]).require_grad();
                let b2t = tensor::<B>(&b2, [p, 1, output]).require_grad();
                let params = [w1t.clone(), b1t.clone(), w2t.clone(), b2t.clone()];
                let y = match how {
                    0 => B::fused_mlp(xt.clone(), params)
                        .unwrap_or_else(|_| panic!("fused: P={p} {input}-{h}-{output}")),
                    1 => {
                        let z = B::population_relu(B::population_linear(
                            xt.clone(),
                            w1t.clone(),
                            b1t.clone(),
                        ));
                        B::population_linear(z, w2t.clone(), b2t.clone())
                    }
                    _ => {
                        let z = burn::tensor::activation::relu(
                            xt.clone().matmul(w1t.clone()) + b1t.clone(),
                        );
                        z.matmul(w2t.clone()) + b2t.clone()
                    }
                };
                let grads = (y.clone() * tensor::<B>(&g, [p, 1, output]))
                    .sum()
                    .backward();
                let grad = |t: &Tensor<B, 3>| t.grad(&grads).map(bits);
                (
                    bits(y.inner()),
                    [grad(&xt), grad(&w1t), grad(&b1t), grad(&w2t), grad(&b2t)],
                )
            };
            let fused = run(0);
            assert_eq!(
                fused.1.iter().map(Option::is_some).collect::<Vec<_>>(),
                [track_x, track_first, track_first, true, true],
                "the tracked tensors get gradients"
            );
            let case = format!("P={p} {input}-{h}-{output} x: {track_x} first: {track_first}");
            assert_eq!(fused, run(1), "against the three nodes, {case}");
            assert_eq!(fused, run(2), "against Burn's operations, {case}");
        }
    }
}

#[test]
fn the_network_node_and_its_gradients_are_burns() {
    use burn::backend::autodiff::checkpoint::strategy::BalancedCheckpointing;
    if !kernels_here() {
        return;
    }
    mlp_matches::<Autodiff<Flex>>();
    mlp_matches::<Autodiff<NdArray<f32>>>();
    mlp_matches::<Autodiff<Flex, BalancedCheckpointing>>();
    mlp_matches::<Autodiff<NdArray<f32>, BalancedCheckpointing>>();
}
