//! Across the three crates, through the umbrella crate's public API: a run of the paper's
//! learner on one backend is a function of its seeds. Two runs of the same population give the
//! same episode records and the same test returns bit for bit, and another seed gives others.

use burn::backend::{Autodiff, NdArray};
use burn::module::AutodiffModule;
use exptd::agent::{ActorCriticConfig, AgentSpec, EnvKind, EnvSpec, MlpConfig, PopulationDriver};

/// Train `agents` for 20 episodes on the paper's Acrobot and test them on 3 episodes: every
/// episode's return and length, then every test return, as bits.
fn run(agents: &[AgentSpec]) -> Vec<u64> {
    let env = EnvSpec::paper(EnvKind::Acrobot);
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![8]))
        .with_critic(MlpConfig::new().with_hidden(vec![8]))
        .init_for::<Autodiff<NdArray>>(agents, &*env.make(), &Default::default());
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, 20).unwrap();
    let mut bits = Vec::new();
    driver
        .run(|e| bits.extend([e.agent as u64, e.episode_return.to_bits(), e.length]))
        .unwrap();
    let seeds: Vec<u64> = agents.iter().map(|a| a.seed).collect();
    let actor = driver.learner().actor.valid();
    let returns = exptd::agent::runner::evaluation::evaluate(&actor, &env, &seeds, 3, 9).unwrap();
    bits.extend(returns.iter().flatten().map(|r| r.to_bits()));
    bits
}

#[test]
fn the_same_seeds_give_the_same_bits() {
    let agents = [AgentSpec::new(0, -0.01, 1e-3), AgentSpec::new(1, 0.0, 1e-3)];
    let first = run(&agents);
    assert_eq!(first.len(), 2 * 20 * 3 + 2 * 3);
    assert_eq!(run(&agents), first);
    let other = [AgentSpec::new(2, -0.01, 1e-3), AgentSpec::new(1, 0.0, 1e-3)];
    assert_ne!(run(&other), first);
}
