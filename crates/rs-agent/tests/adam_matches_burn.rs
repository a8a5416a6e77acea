//! The population Adam performs Burn 0.21's `Adam` arithmetic exactly when all rates are equal.

use burn::backend::{Autodiff, NdArray};
use burn::optim::{AdamConfig, GradientsParams, Optimizer};
use burn::tensor::{Tensor, TensorData};
use rs_agent::PopulationAdamConfig;
use rs_agent::adam::param_shapes;
use rs_agent::population::{Actor, MlpConfig};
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

#[test]
fn equals_burn_adam_bit_for_bit() {
    let device = Default::default();
    let make = || Actor::<B> {
        net: MlpConfig::new().with_hidden(vec![8]).init(
            4,
            2,
            &[1, 2, 3],
            Stream::ActorInit,
            &device,
        ),
    };
    let lr = 7e-4;
    let mut ours = make();
    let mut theirs = make();
    let mut adam = PopulationAdamConfig::new().init::<NdArray<f32>>(
        &[lr; 3],
        &param_shapes(&ours.net),
        &device,
    );
    let mut burn_adam = AdamConfig::new().with_epsilon(1e-8).init::<B, Actor<B>>();
    for t in 0..20 {
        let grads = loss(&ours, t).backward();
        adam.step(&mut ours.net, &grads, &[true; 3]);
        let grads = loss(&theirs, t).backward();
        let grads = GradientsParams::from_grads(grads, &theirs);
        theirs = burn_adam.step(lr, theirs, grads);
    }
    for k in 0..3 {
        let a = ours.net.agent_parameters(k);
        let b = theirs.net.agent_parameters(k);
        assert!(
            a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "agent {k}"
        );
        assert_ne!(a, make().net.agent_parameters(k), "parameters moved");
    }
}

#[test]
fn frozen_agents_keep_everything() {
    let device = Default::default();
    let mut actor = Actor::<B> {
        net: MlpConfig::new().with_hidden(vec![8]).init(
            4,
            2,
            &[1, 2, 3],
            Stream::ActorInit,
            &device,
        ),
    };
    let before = actor.net.agent_parameters(1);
    let mut adam = PopulationAdamConfig::new().init::<NdArray<f32>>(
        &[1e-3; 3],
        &param_shapes(&actor.net),
        &device,
    );
    for t in 0..5 {
        let grads = loss(&actor, t).backward();
        adam.step(&mut actor.net, &grads, &[true, false, true]);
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
}
