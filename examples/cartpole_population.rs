//! Train a small population of exponential TD actor-critic agents on Cart-Pole and test them.
//!
//! `cargo run --release --example cartpole_population`

use burn::backend::{Autodiff, NdArray};
use burn::module::AutodiffModule;
use exptd::agent::{ActorCriticConfig, AgentSpec, EnvSpec, MlpConfig, Trainer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let device = Default::default();
    let env = EnvSpec::paper_cartpole();
    // Two risk-seeking and two risk-averse agents, one population.
    let agents: Vec<AgentSpec> = [(0, 0.001), (1, 0.001), (0, -0.001), (1, -0.001)]
        .into_iter()
        .map(|(seed, beta)| AgentSpec::new(seed, beta, 7e-4))
        .collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
        .init_for::<Autodiff<NdArray>>(&agents, &*env.make(), &device);
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut trainer = Trainer::new(learner, envs, 500)?;
    let mut sums = vec![0.0; agents.len()];
    trainer.run_episodes(|e| {
        sums[e.agent] += e.episode_return;
        if (e.episode + 1) % 100 == 0 {
            println!(
                "agent {} (beta {:+}): episodes {}-{} mean return {:.1}",
                e.agent,
                agents[e.agent].beta,
                e.episode - 99,
                e.episode,
                sums[e.agent] / 100.0
            );
            sums[e.agent] = 0.0;
        }
    })?;
    let seeds: Vec<u64> = agents.iter().map(|a| a.seed).collect();
    let returns = exptd::agent::runner::evaluation::evaluate(
        &trainer.learner().actor.valid(),
        &env,
        &seeds,
        100,
        1,
    )?;
    for (a, r) in agents.iter().zip(&returns) {
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        println!(
            "seed {} beta {:+}: test mean {mean:.1} over {} episodes",
            a.seed,
            a.beta,
            r.len()
        );
    }
    Ok(())
}
