//! Learning on Cart-Pole with fixed seeds (run in release mode: `cargo test --release`).

use burn::backend::{Autodiff, NdArray};
use rs_agent::{ActorCriticConfig, AgentSpec, EnvSpec, MlpConfig, PopulationDriver};

type B = Autodiff<NdArray<f32>>;

/// The exponential learner with β = 0.001 (200-step episodes, lr 7e-4, h = 16, one population
/// of 4 seeds) reaches a mean return of at least 80 over its last 100 of 1,000 episodes,
/// averaged over the seeds (a random policy scores about 22).
#[test]
fn exponential_learner_learns_cartpole() {
    let device = Default::default();
    let env = EnvSpec::paper_cartpole();
    let agents: Vec<AgentSpec> = (0..4).map(|s| AgentSpec::new(s, 0.001, 7e-4)).collect();
    let config = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]));
    let learner = config.init_for::<B>(&agents, &*env.make(), &device);
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, 1000).unwrap();
    let mut returns = vec![Vec::new(); 4];
    let start = std::time::Instant::now();
    driver
        .run(|e| returns[e.agent].push(e.episode_return))
        .unwrap();
    let steps: u64 = driver.progress().iter().map(|p| p.total_steps).sum();
    let mut finals = Vec::new();
    for (k, r) in returns.iter().enumerate() {
        assert_eq!(r.len(), 1000);
        let curve: Vec<String> = r
            .chunks(100)
            .map(|c| format!("{:.0}", c.iter().sum::<f64>() / c.len() as f64))
            .collect();
        println!(
            "seed {k}: mean return per 100 episodes: {}",
            curve.join(" ")
        );
        finals.push(r[900..].iter().sum::<f64>() / 100.0);
    }
    let mean = finals.iter().sum::<f64>() / 4.0;
    println!(
        "last-100 means {finals:?}, average {mean:.1}; {steps} agent-steps in {:.1?}",
        start.elapsed()
    );
    assert!(mean >= 80.0, "average of last-100 means {mean} < 80");
}
