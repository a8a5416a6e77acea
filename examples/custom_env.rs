//! Your own environment, trained with the exponential TD learner: a four-cell walk whose end
//! pays 4, or a shortcut that pays 10 or −2 on a coin flip (the same mean). Risk-averse agents
//! (β < 0) should learn to walk, risk-seeking ones (β > 0) to take the shortcut.
//!
//! `cargo run --release --example custom_env`

use burn::backend::{Autodiff, NdArray};
use exptd::agent::{ActorCriticConfig, AgentSpec, MlpConfig, Trainer};
use exptd::envs::onehot::{DiscreteEnv, DiscreteStep, OneHot};
use exptd::envs::{Env, EnvError, NumpyRng};
use rand::{Rng, SeedableRng};

struct Shortcut {
    cell: usize,
    rng: NumpyRng,
}

impl DiscreteEnv for Shortcut {
    fn num_states(&self) -> usize {
        4
    }
    fn num_actions(&self) -> usize {
        2 // 0: walk one cell, 1: the shortcut
    }
    fn reset(&mut self, seed: Option<u64>) -> usize {
        if let Some(s) = seed {
            self.rng = NumpyRng::seed_from_u64(s);
        }
        self.cell = 0;
        0
    }
    fn step(&mut self, action: usize) -> Result<DiscreteStep, EnvError> {
        let (reward, done) = match action {
            0 if self.cell == 3 => (4.0, true),
            0 => (0.0, false),
            _ if self.rng.random_bool(0.5) => (10.0, true),
            _ => (-2.0, true),
        };
        self.cell = (self.cell + 1).min(3);
        let (state, terminated, truncated) = (self.cell, done, false);
        Ok(DiscreteStep {
            state,
            reward,
            terminated,
            truncated,
        })
    }
    fn state(&self) -> usize {
        self.cell
    }
    fn set_state(&mut self, cell: usize) -> Result<(), EnvError> {
        self.cell = cell;
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let make = || {
        OneHot::new(Shortcut {
            cell: 0,
            rng: NumpyRng::seed_from_u64(0),
        })
    };
    let betas = [-0.5, 0.5];
    let agents: Vec<AgentSpec> = (0..8u64)
        .map(|k| AgentSpec::new(k, betas[k as usize % 2], 3e-3))
        .collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
        .init_for::<Autodiff<NdArray>>(&agents, &make(), &Default::default());
    let envs: Vec<Box<dyn Env + Send>> = agents.iter().map(|_| Box::new(make()) as _).collect();
    // Over each agent's last 500 episodes: how often it took the shortcut (walking pays 4).
    let mut shortcuts = [0u32; 2];
    for e in Trainer::new(learner, envs, 2000)?.episodes() {
        let e = e?;
        if e.episode >= 1500 && e.episode_return != 4.0 {
            shortcuts[e.agent % 2] += 1;
        }
    }
    for (i, beta) in betas.iter().enumerate() {
        let share = f64::from(shortcuts[i]) / (4.0 * 500.0);
        println!(
            "beta {beta:+}: shortcut in {:.0}% of the last 500 episodes",
            100.0 * share
        );
    }
    if shortcuts[0] >= shortcuts[1] {
        return Err("the risk-averse agents took the shortcut as often as the risk-seeking".into());
    }
    Ok(())
}
