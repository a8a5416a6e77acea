//! What a user outside the workspace does with the library, flex-only: define an environment
//! (10 observations, 4 actions, a hazard on the short path), train 8 agents with `Trainer`,
//! cancel from the callback, save to disk; then, in a fresh process, `Trainer::load` from the
//! checkpoint alone, finish, and check every record and parameter against a straight run;
//! then `evaluate_policy` and `predict`.
//!
//! `external-user first DIR` (straight run, cancelled run, save) then
//! `external-user second DIR` (load, finish, compare, evaluate). Exits 1 on any mismatch.

use rs_agent::nn::Prediction;
use rs_agent::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

type B = Autodiff<DefaultBackend>;

const AGENTS: u64 = 8;
const EPISODES: u64 = 40;

/// Ten cells; actions left, right, jump two (into a hazard with probability 0.3), stay. −1 a
/// step, +10 at cell 9, −10 in the hazard; truncated after 30 steps. Its own generator.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Hazard {
    cell: usize,
    steps: u32,
    rng: u64,
}

impl Hazard {
    fn new() -> Self {
        Hazard {
            cell: 0,
            steps: 0,
            rng: 1,
        }
    }

    /// xorshift64*, uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Env for Hazard {
    fn observation_size(&self) -> usize {
        10
    }
    fn num_actions(&self) -> usize {
        4
    }
    fn reset(&mut self, seed: Option<u64>) -> Observation {
        if let Some(s) = seed {
            self.rng = s.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        }
        self.cell = (self.uniform() * 3.0) as usize;
        self.steps = 0;
        self.observation()
    }
    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        let (mut reward, mut terminated) = (-1.0, false);
        match action {
            0 => self.cell = self.cell.saturating_sub(1),
            1 => self.cell = (self.cell + 1).min(9),
            2 if self.uniform() < 0.3 => (reward, terminated) = (-10.0, true),
            2 => self.cell = (self.cell + 2).min(9),
            3 => {}
            _ => {
                return Err(EnvError::InvalidAction {
                    action,
                    num_actions: 4,
                });
            }
        }
        if self.cell == 9 && !terminated {
            (reward, terminated) = (10.0, true);
        }
        self.steps += 1;
        Ok(Step {
            observation: self.observation(),
            reward,
            terminated,
            truncated: self.steps >= 30,
        })
    }
    fn state(&self) -> Vec<f64> {
        vec![self.cell as f64]
    }
    fn set_state(&mut self, state: &[f64]) -> Result<(), EnvError> {
        self.cell = state.first().map_or(0, |&c| c as usize).min(9);
        Ok(())
    }
    fn observation(&self) -> Observation {
        let mut o = [0.0; 10];
        o[self.cell] = 1.0;
        Observation::from_slice(&o)
    }
    fn save(&self) -> Option<SavedEnv> {
        SavedEnv::of("hazard", self).ok()
    }
    fn restore(&mut self, saved: SavedEnv) -> Result<(), EnvError> {
        *self = saved.into_env("hazard")?;
        Ok(())
    }
}

fn envs() -> Vec<Box<dyn Env + Send>> {
    boxed_envs((0..AGENTS).map(|_| Hazard::new()))
}

fn trainer() -> Trainer<B, rs_agent::ActorCritic<B>> {
    let agents: Vec<AgentSpec> = (0..AGENTS)
        .map(|s| AgentSpec::new(s, if s % 2 == 0 { -0.05 } else { 0.05 }, 5e-3))
        .collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
        .init_for::<B>(&agents, &Hazard::new(), &Default::default());
    Trainer::new(learner, envs(), EPISODES)
}

/// A record as bits.
fn key(e: &EpisodeRecord) -> [u64; 6] {
    [
        e.agent as u64,
        e.episode,
        e.episode_return.to_bits(),
        e.length,
        e.mean_critic_loss.to_bits(),
        u64::from(e.terminated) | u64::from(e.truncated) << 1,
    ]
}

/// Every parameter of the actors, as bits.
fn parameters<L: PopulationLearner<B>>(learner: &L) -> Vec<u32> {
    learner
        .actor()
        .net
        .params()
        .into_iter()
        .flat_map(|p| p.val().into_data().into_vec::<f32>().unwrap())
        .map(f32::to_bits)
        .collect()
}

#[derive(Serialize, Deserialize)]
struct Straight {
    records: Vec<[u64; 6]>,
    parameters: Vec<u32>,
    partial: Vec<[u64; 6]>,
}

fn first(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let mut straight = trainer();
    let mut records = Vec::new();
    straight.run_episodes(|e| records.push(key(e)))?;
    let mut t = trainer();
    let token = t.cancel_token();
    let mut partial = Vec::new();
    let outcome = t.run(|_, finished| {
        partial.extend(finished.iter().map(key));
        if partial.len() >= 100 {
            token.cancel();
        }
    })?;
    assert_eq!(outcome, Outcome::Cancelled);
    t.save(&dir.join("ckpt"))?;
    let file = Straight {
        records,
        parameters: parameters(&*straight.learner()),
        partial,
    };
    // Written whole or not at all: a temporary file beside it, renamed over it.
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    serde_json::to_writer(&mut tmp, &file)?;
    tmp.persist(dir.join("straight.json"))?;
    println!(
        "first: trained, cancelled after {} episodes, saved",
        file.partial.len()
    );
    Ok(())
}

fn second(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let want: Straight = serde_json::from_slice(&std::fs::read(dir.join("straight.json"))?)?;
    let mut t = Trainer::<B>::load(&dir.join("ckpt"), envs(), &Default::default())?;
    let mut got = want.partial.clone();
    t.run_episodes(|e| got.push(key(e)))?;
    if got != want.records || parameters(&*t.learner()) != want.parameters {
        eprintln!("second: the loaded run differs from the straight run");
        std::process::exit(1);
    }
    let policy = t.policy();
    let seeds: Vec<u64> = (0..AGENTS).collect();
    let eval = evaluate_policy(&policy, envs(), &seeds, 50, 7)?;
    let obs: Vec<f32> = (0..AGENTS as usize)
        .flat_map(|k| {
            let mut o = [0.0f32; 10];
            o[k] = 1.0;
            o
        })
        .collect();
    let actions = policy.predict(&obs, Prediction::Greedy);
    println!(
        "second: loaded, finished bit for bit ({} records); test mean {:.2}, CVaR10 {:.2}; greedy actions {actions:?}",
        got.len(),
        eval.pooled.mean,
        eval.pooled.cvar10
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    match (args.get(1).map(String::as_str), args.get(2)) {
        (Some("first"), Some(dir)) => first(Path::new(dir)),
        (Some("second"), Some(dir)) => second(Path::new(dir)),
        _ => {
            eprintln!("usage: external-user first|second DIR");
            std::process::exit(2);
        }
    }
}
