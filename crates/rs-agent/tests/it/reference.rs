//! The hand-written update (`rs_agent::reference`, the speed limit of the update benchmark)
//! computes what the Burn learner computes: after several updates on the same transitions,
//! every parameter of every agent agrees to a relative 1e-5, on Cart-Pole's h = 16 and
//! Acrobot's h = 64 networks, with neutral and exponential agents of both signs in one
//! population and some transitions into terminal states.

use burn::backend::{Autodiff, NdArray};
use burn::tensor::Tensor;
use rs_agent::reference::{ReferenceBatch, ReferencePopulation};
use rs_agent::seeding::{Stream, stream};
use rs_agent::{
    ActorCriticConfig, AgentSpec, MlpConfig, PopulationLearner, Transitions, float_tensor,
};

type B = Autodiff<NdArray<f32>>;

fn compare(obs_size: usize, actions: usize, hidden: usize) {
    let device = Default::default();
    let agents: Vec<AgentSpec> = [0.0, 0.01, -0.01, 0.001, 0.0, -0.05]
        .iter()
        .enumerate()
        .map(|(k, &beta)| AgentSpec::new(k as u64, beta, 1e-3 * (k as f64 + 1.0)))
        .collect();
    let p = agents.len();
    let mut burn = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![hidden]))
        .with_critic(MlpConfig::new().with_hidden(vec![hidden]))
        .init::<B>(&agents, obs_size, actions, false, &device);
    let mut reference =
        ReferencePopulation::from_burn(&burn.actor.net, &burn.critic.net, &agents, 0.99);
    let mut rng = stream(7, Stream::Evaluation);
    for step in 0..6 {
        let obs: Vec<f32> = (0..p * obs_size)
            .map(|_| rng.uniform(-1.0, 1.0) as f32)
            .collect();
        let next_obs: Vec<f32> = (0..p * obs_size)
            .map(|_| rng.uniform(-1.0, 1.0) as f32)
            .collect();
        let acts: Vec<usize> = (0..p).map(|k| (k + step) % actions).collect();
        let rewards: Vec<f32> = (0..p)
            .map(|k| if (k + step) % 3 == 0 { -1.0 } else { 1.0 })
            .collect();
        let terminated: Vec<bool> = (0..p).map(|k| (k + step) % 4 == 0).collect();
        let done = terminated.clone();
        let steps = vec![step as u64; p];
        let active = vec![true; p];
        let x: Tensor<B, 3> = float_tensor(obs.clone(), [p, 1, obs_size], &device);
        let (_, pending) = burn.act(x.clone());
        let t = Transitions {
            obs: &obs,
            next_obs: &next_obs,
            actions: &acts,
            rewards: &rewards,
            terminated: &terminated,
            done: &done,
            step_in_episode: &steps,
            active: &active,
            obs_size,
        };
        burn.learn(pending, x, &t).unwrap();
        reference.update(&ReferenceBatch {
            obs: &obs,
            next_obs: &next_obs,
            actions: &acts,
            rewards: &rewards,
            terminated: &terminated,
        });
    }
    let mut worst: f32 = 0.0;
    for k in 0..p {
        for (ours, theirs) in [
            (
                reference.actor.agent_parameters(k),
                burn.actor.net.agent_parameters(k),
            ),
            (
                reference.critic.agent_parameters(k),
                burn.critic.net.agent_parameters(k),
            ),
        ] {
            assert_eq!(ours.len(), theirs.len());
            let scale = theirs.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            for (a, b) in ours.iter().zip(&theirs) {
                worst = worst.max((a - b).abs() / scale);
            }
        }
    }
    assert!(
        worst < 1e-5,
        "largest difference {worst:e} of the parameters' scale"
    );
    // and the update did move the parameters (a reference that did nothing would not match)
    let fresh = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![hidden]))
        .with_critic(MlpConfig::new().with_hidden(vec![hidden]))
        .init::<B>(&agents, obs_size, actions, false, &device);
    assert_ne!(
        fresh.actor.net.agent_parameters(0),
        reference.actor.agent_parameters(0)
    );
}

#[test]
fn the_hand_written_update_matches_burn_on_cartpole_h16() {
    compare(4, 2, 16);
}

#[test]
fn the_hand_written_update_matches_burn_on_acrobot_h64() {
    compare(6, 3, 64);
}
