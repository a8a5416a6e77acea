//! What a user outside the workspace does with the library, flex-only: define an environment
//! (10 observations, 4 actions, a hazard on the short path) and `check_env` it, train 8 agents
//! with `Trainer` under a `Monitor`, cancel from the callback, save to disk; the same with
//! agents of the published code's variant, whose stopping rules (given for this environment)
//! are part of the learner's settings; then, in a fresh process, `DefaultTrainer::load` each
//! from its checkpoint alone, finish, and check every record and parameter (and which agents
//! stopped) against a straight run; then `EvalConfig::evaluate` and `predict`.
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

fn agents() -> Vec<AgentSpec> {
    (0..AGENTS)
        .map(|s| AgentSpec::new(s, if s % 2 == 0 { -0.05 } else { 0.05 }, 5e-3))
        .collect()
}

fn trainer() -> Trainer<B, ActorCritic<B>> {
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
        .init_for::<B>(&agents(), &Hazard::new(), &Default::default());
    Trainer::new(learner, envs(), EPISODES).expect("the learner fits its environments")
}

/// Episodes of the published-variant run: rule 2 (every loop mean at the goal, here −1000,
/// which every episode reaches) stops its agents after episode 210.
const AUTHORS_EPISODES: u64 = 260;

/// Agents 0–3 of the published code's variant, with the stopping rules this environment
/// needs (it is not Cart-Pole or Acrobot, whose rules are built in); agents 4–7 the mathematics.
fn authors_trainer() -> Trainer<B, ActorCritic<B>> {
    let mut agents = agents();
    for a in &mut agents[..4] {
        a.variant = Some(Variant::authors());
    }
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
        .with_stopping(Some(AuthorsStopping::for_returns(200.0, Some(-1000.0))))
        .init_for::<B>(&agents, &Hazard::new(), &Default::default());
    Trainer::new(learner, envs(), AUTHORS_EPISODES).expect("the learner fits its environments")
}

/// Which agents a stopping rule stopped.
fn stopped<L: PopulationLearner<B>>(t: &Trainer<B, L>) -> Vec<bool> {
    t.progress().iter().map(|q| q.stop.stopped).collect()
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
    stopped: Vec<bool>,
}

/// A straight run of `make()`'s trainer under a monitor, and one cancelled after `cut`
/// records and saved to `ckpt`.
fn straight_and_cancelled(
    make: fn() -> Trainer<B, ActorCritic<B>>,
    cut: usize,
    ckpt: &Path,
) -> Result<(Straight, Monitor), Box<dyn std::error::Error>> {
    let mut straight = make();
    let mut records = Vec::new();
    let budget = straight.progress()[0].episode_budget;
    let mut monitor = Monitor::new(straight.learner().agents(), 20, budget);
    straight.run(|_, finished| {
        monitor.record(finished);
        records.extend(finished.iter().map(key));
    })?;
    let mut t = make();
    let token = t.cancel_token();
    let mut partial = Vec::new();
    let outcome = t.run(|_, finished| {
        partial.extend(finished.iter().map(key));
        if partial.len() >= cut {
            token.cancel();
        }
    })?;
    assert_eq!(outcome, Outcome::Cancelled);
    t.save(ckpt)?;
    let file = Straight {
        records,
        parameters: parameters(&*straight.learner()),
        partial,
        stopped: stopped(&straight),
    };
    Ok((file, monitor))
}

fn first(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let report = check_env(&mut Hazard::new())?;
    assert!(report.stochastic_resets && report.reproducible && report.saves, "{report:?}");
    let (file, monitor) = straight_and_cancelled(trainer, 100, &dir.join("ckpt"))?;
    assert_eq!(monitor.episodes(), AGENTS * EPISODES);
    assert_eq!(monitor.groups().len(), 2, "β = −0.05 and β = +0.05");
    println!("first: check_env passed ({} steps); {}", report.steps, monitor.line());
    let (authors, _) = straight_and_cancelled(authors_trainer, 600, &dir.join("ckpt-authors"))?;
    assert_eq!(
        authors.stopped,
        [true, true, true, true, false, false, false, false],
        "the published variant's agents stop, the mathematics' do not"
    );
    write_json(&dir.join("straight-authors.json"), &authors)?;
    write_json(&dir.join("straight.json"), &file)?;
    println!(
        "first: trained, cancelled after {} episodes, saved",
        file.partial.len()
    );
    Ok(())
}

/// Written whole or not at all: a temporary file beside it, renamed over it.
fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), Box<dyn std::error::Error>> {
    let mut tmp = tempfile::NamedTempFile::new_in(path.parent().unwrap_or(Path::new(".")))?;
    serde_json::to_writer(&mut tmp, value)?;
    tmp.persist(path)?;
    Ok(())
}

/// Load the run saved in `ckpt` (from the checkpoint alone), finish it, and compare it with
/// the straight run in `straight`; exits 1 where they differ.
fn load_and_finish(
    ckpt: &Path,
    straight: &Path,
) -> Result<(DefaultTrainer, usize), Box<dyn std::error::Error>> {
    let want: Straight = serde_json::from_slice(&std::fs::read(straight)?)?;
    let mut t = DefaultTrainer::load(ckpt, envs(), &Default::default())?;
    let mut got = want.partial.clone();
    t.run_episodes(|e| got.push(key(e)))?;
    if got != want.records
        || parameters(&*t.learner()) != want.parameters
        || stopped(&t) != want.stopped
    {
        eprintln!("second: the run loaded from {} differs from the straight run", ckpt.display());
        std::process::exit(1);
    }
    Ok((t, got.len()))
}

fn second(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let (_, authors) = load_and_finish(&dir.join("ckpt-authors"), &dir.join("straight-authors.json"))?;
    let (t, records) = load_and_finish(&dir.join("ckpt"), &dir.join("straight.json"))?;
    let policy = t.policy();
    let seeds: Vec<u64> = (0..AGENTS).collect();
    // the environments borrowed: their own counters are there to read afterwards
    let mut test_envs = envs();
    let eval = EvalConfig::new()
        .with_episodes(50)
        .with_seed(7)
        .evaluate(&policy, &mut test_envs, &seeds)?;
    assert_eq!(test_envs.len(), AGENTS as usize);
    let obs: Vec<f32> = (0..AGENTS as usize)
        .flat_map(|k| {
            let mut o = [0.0f32; 10];
            o[k] = 1.0;
            o
        })
        .collect();
    let actions = policy.predict(&obs, Prediction::Greedy);
    println!(
        "second: the published variant's run loaded, its stopping rules with it, and finished \
         bit for bit ({authors} records)"
    );
    println!(
        "second: loaded, finished bit for bit ({} records); test mean {:.2}, CVaR10 {:.2}; greedy actions {actions:?}",
        records,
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
