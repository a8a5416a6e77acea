//! The population Adam performs Burn 0.21's `Adam` arithmetic exactly for every agent, whatever
//! its learning rate and however many steps it sat out, and flushes subnormal moments.

use burn::backend::{Autodiff, NdArray};
use burn::optim::{AdamConfig, GradientsParams, Optimizer};
use burn::tensor::{Tensor, TensorData};
use rs_agent::PopulationAdamConfig;
use rs_agent::nn::{Actor, MlpConfig};
use rs_agent::optim::param_shapes;
use rs_agent::seeding::Stream;

type B = Autodiff<NdArray<f32>>;

fn loss(actor: &Actor<B>, t: usize) -> Tensor<B, 1> {
    let device = Default::default();
    let x: Vec<f32> = (0..3 * 5 * 4)
        .map(|i| ((i * 7 + t * 13) % 17) as f32 / 8.0 - 1.0)
        .collect();
    let x = Tensor::<B, 3>::from_data(TensorData::new(x, [3, 5, 4]), &device);
    // Gradients of mixed scales, down to ~1e-6, where ε matters.
    let scale = Tensor::<B, 3>::from_data(
        TensorData::new(vec![1.0f32, 1e-3, 1e-6], [3, 1, 1]),
        &device,
    );
    (actor.log_probs(x).narrow(2, 0, 1) * scale).sum()
}

fn make() -> Actor<B> {
    Actor::<B> {
        net: MlpConfig::new().with_hidden(vec![8]).init(
            4,
            2,
            &[1, 2, 3],
            Stream::ActorInit,
            &Default::default(),
        ),
    }
}

/// Burn's Adam with rate `lr` on a fresh population, stepped at the loss indices `steps`.
fn burn_reference(lr: f64, steps: std::ops::Range<usize>) -> Actor<B> {
    let mut theirs = make();
    let mut burn_adam = AdamConfig::new().with_epsilon(1e-8).init::<B, Actor<B>>();
    for t in steps {
        let grads = loss(&theirs, t).backward();
        let grads = GradientsParams::from_grads(grads, &theirs);
        theirs = burn_adam.step(lr, theirs, grads);
    }
    theirs
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn equals_burn_adam_bit_for_bit() {
    let device = Default::default();
    let lr = 7e-4;
    let mut ours = make();
    let mut adam = PopulationAdamConfig::new().init::<NdArray<f32>>(
        &[lr; 3],
        &param_shapes(&ours.net),
        &device,
    );
    for t in 0..20 {
        let mut grads = loss(&ours, t).backward();
        adam.step(&mut ours.net, &mut grads, &[true; 3]);
    }
    let theirs = burn_reference(lr, 0..20);
    for k in 0..3 {
        let a = ours.net.agent_parameters(k);
        let b = theirs.net.agent_parameters(k);
        assert!(same_bits(&a, &b), "agent {k}");
        assert_ne!(a, make().net.agent_parameters(k), "parameters moved");
    }
}

#[test]
fn frozen_agents_keep_everything() {
    let device = Default::default();
    let mut actor = make();
    let before = actor.net.agent_parameters(1);
    let mut adam = PopulationAdamConfig::new().init::<NdArray<f32>>(
        &[1e-3; 3],
        &param_shapes(&actor.net),
        &device,
    );
    for t in 0..5 {
        let mut grads = loss(&actor, t).backward();
        adam.step(&mut actor.net, &mut grads, &[true, false, true]);
    }
    assert_eq!(adam.time(), &[5, 0, 5]);
    assert_eq!(actor.net.agent_parameters(1), before);
    let snap = adam.snapshot();
    // agent 1's row of the moments is still zero, the others' are not
    let n = snap.m.len() / 3;
    assert!(
        snap.m[n..2 * n]
            .iter()
            .chain(&snap.v[n..2 * n])
            .all(|&x| x == 0.0)
    );
    assert!(snap.m[..n].iter().any(|&x| x != 0.0));
    // Agent 0 freezes with non-zero moments: its parameters and moments keep their bits.
    let (params0, row) = (actor.net.agent_parameters(0), |x: &[f32]| x[..n].to_vec());
    for t in 5..10 {
        let mut grads = loss(&actor, t).backward();
        adam.step(&mut actor.net, &mut grads, &[false, false, true]);
    }
    let after = adam.snapshot();
    assert_eq!(adam.time(), &[5, 0, 10]);
    assert!(same_bits(&actor.net.agent_parameters(0), &params0));
    assert!(same_bits(&row(&after.m), &row(&snap.m)));
    assert!(same_bits(&row(&after.v), &row(&snap.v)));
    assert_ne!(after.m[2 * n..], snap.m[2 * n..], "agent 2 went on");
}

#[test]
fn each_agent_equals_burn_adam_with_its_own_rate_and_start() {
    // Three rates (a full-size rate tensor) and agent 1 frozen for the first 5 steps (its step
    // count lags, so the bias corrections differ per agent).
    let lrs = [7e-4, 1e-3, 3e-4];
    let mut ours = make();
    let mut adam = PopulationAdamConfig::new().init::<NdArray<f32>>(
        &lrs,
        &param_shapes(&ours.net),
        &Default::default(),
    );
    for t in 0..12 {
        let mut grads = loss(&ours, t).backward();
        adam.step(&mut ours.net, &mut grads, &[true, t >= 5, true]);
    }
    assert_eq!(adam.time(), &[12, 7, 12]);
    for (k, &lr) in lrs.iter().enumerate() {
        let start = if k == 1 { 5 } else { 0 };
        let theirs = burn_reference(lr, start..12);
        assert!(
            same_bits(
                &ours.net.agent_parameters(k),
                &theirs.net.agent_parameters(k)
            ),
            "agent {k}"
        );
    }
}

#[test]
fn subnormal_moments_are_flushed_to_zero() {
    // One gradient, then none: m decays by 0.9 a step and would stick at the smallest
    // subnormal (0.9 · 2^-149 rounds back to 2^-149) forever; subnormal arithmetic is ~100×
    // slower on x86. The optimizer sets such moments to zero instead.
    let mut actor = make();
    let mut adam = PopulationAdamConfig::new().init::<NdArray<f32>>(
        &[1e-3; 3],
        &param_shapes(&actor.net),
        &Default::default(),
    );
    for t in 0..1200 {
        let mut grads = if t == 0 {
            loss(&actor, t)
        } else {
            loss(&actor, t) * 0.0
        }
        .backward();
        adam.step(&mut actor.net, &mut grads, &[true; 3]);
        let snap = adam.snapshot();
        assert!(
            !snap.m.iter().chain(&snap.v).any(|x| x.is_subnormal()),
            "step {t}"
        );
    }
    let snap = adam.snapshot();
    assert!(
        snap.m.iter().all(|&m| m == 0.0),
        "first moments reached zero"
    );
    assert!(
        snap.v.iter().any(|&v| v > 0.0),
        "second moments are still normal"
    );
}
