//! Checkpoints: everything needed to continue a run bit-identically.
//!
//! A checkpoint is a directory `checkpoints/ep-NNNNNN/` (NNNNNN = episodes completed by the
//! slowest agent) holding `actor.mpk` and `critic.mpk` (Burn's named MessagePack file recorder,
//! full precision) and `state.json` (Adam's moments and step counts, every random stream,
//! every environment, episode and step counters, REINFORCE's episodes in progress, the length
//! of `metrics.csv` at that moment, and the run's config). It is written into a temporary
//! directory and renamed into place; `checkpoints/latest` (itself replaced by rename) names the
//! newest complete one, and the previous checkpoint stays until the new one is complete.

use crate::config::{Algo, RunConfig};
use crate::error::CliError;
use anyhow::Context;
use burn::module::Module;
use burn::record::{FullPrecisionSettings, NamedMpkFileRecorder};
use burn::tensor::Tensor;
use burn::tensor::backend::{AutodiffBackend, Backend};
use rs_agent::adam::AdamSnapshot;
use rs_agent::reinforce::Episode;
use rs_agent::{
    Actor, ActorCritic, AgentError, AgentSpec, Critic, DriverState, PopulationLearner,
    PopulationMlp, Reinforce, Transitions, UpdateStats,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Either learner, so one training loop serves both.
pub enum Learner<B: AutodiffBackend> {
    /// TD actor-critic.
    Ac(ActorCritic<B>),
    /// REINFORCE.
    Reinforce(Reinforce<B>),
}

/// What either learner's acting hands to its learning.
pub enum Pending<B: AutodiffBackend> {
    /// The TD learner's log-probabilities with their graph.
    Ac(Tensor<B, 3>),
    /// REINFORCE keeps nothing.
    Reinforce,
}

impl<B: AutodiffBackend> Learner<B> {
    /// A fresh learner for `config`.
    pub fn new(config: &RunConfig, device: &B::Device) -> Self {
        let env = &config.env;
        let (d, a) = (env.observation_size(), env.num_actions());
        match config.algo {
            Algo::Ac => Learner::Ac(config.actor_critic().init(
                &config.agents,
                d,
                a,
                env.negative_rewards(),
                device,
            )),
            Algo::Reinforce => {
                Learner::Reinforce(config.reinforce().init(&config.agents, d, a, device))
            }
        }
    }

    fn parts(&self) -> (&Actor<B>, &Critic<B>) {
        match self {
            Learner::Ac(l) => (&l.actor, &l.critic),
            Learner::Reinforce(l) => (&l.actor, &l.critic),
        }
    }
}

impl<B: AutodiffBackend> PopulationLearner<B> for Learner<B> {
    type Pending = Pending<B>;

    fn select_agents(&self, keep: &[usize]) -> Option<Self> {
        match self {
            Learner::Ac(l) => l.select_agents(keep).map(Learner::Ac),
            Learner::Reinforce(_) => None,
        }
    }

    fn absorb(&mut self, part: Self, keep: &[usize]) {
        if let (Learner::Ac(l), Learner::Ac(p)) = (self, part) {
            l.absorb(p, keep);
        }
    }

    fn agents(&self) -> &[AgentSpec] {
        match self {
            Learner::Ac(l) => l.agents(),
            Learner::Reinforce(l) => PopulationLearner::agents(l),
        }
    }

    fn actor(&self) -> &Actor<B> {
        self.parts().0
    }

    fn reward_scale(&self, agent: usize) -> f64 {
        match self {
            Learner::Ac(l) => PopulationLearner::reward_scale(l, agent),
            Learner::Reinforce(l) => PopulationLearner::reward_scale(l, agent),
        }
    }

    fn device(&self) -> &B::Device {
        match self {
            Learner::Ac(l) => PopulationLearner::device(l),
            Learner::Reinforce(l) => PopulationLearner::device(l),
        }
    }

    fn act(&mut self, obs: Tensor<B, 3>) -> (Vec<f32>, Pending<B>) {
        match self {
            Learner::Ac(l) => {
                let (p, g) = l.act(obs);
                (p, Pending::Ac(g))
            }
            Learner::Reinforce(l) => (l.act(obs).0, Pending::Reinforce),
        }
    }

    fn learn(
        &mut self,
        pending: Pending<B>,
        obs: Tensor<B, 3>,
        t: &Transitions<'_>,
    ) -> Result<Vec<Option<UpdateStats>>, AgentError> {
        match (self, pending) {
            (Learner::Ac(l), Pending::Ac(g)) => l.learn(g, obs, t),
            (Learner::Reinforce(l), Pending::Reinforce) => l.learn((), obs, t),
            _ => unreachable!("pending data comes from the same learner"),
        }
    }
}

/// `state.json` of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointState {
    /// The run's config.
    pub config: RunConfig,
    /// Episodes completed by the slowest agent.
    pub min_episodes: u64,
    /// Environments, streams and counters.
    pub driver: DriverState,
    /// Adam state of the actors.
    pub actor_adam: AdamSnapshot,
    /// Adam state of the critics.
    pub critic_adam: AdamSnapshot,
    /// REINFORCE: episodes in progress and per-agent episode counters.
    pub reinforce: Option<(Vec<Episode>, Vec<u64>)>,
    /// Length in bytes of `metrics.csv` when the checkpoint was taken.
    pub metrics_bytes: u64,
    /// Parameter shapes of the actor and the critic (checked on load).
    pub shapes: (Vec<[usize; 3]>, Vec<[usize; 3]>),
}

fn recorder() -> NamedMpkFileRecorder<FullPrecisionSettings> {
    NamedMpkFileRecorder::new()
}

fn shapes<B: Backend>(net: &PopulationMlp<B>) -> Vec<[usize; 3]> {
    net.params().iter().map(|p| p.dims()).collect()
}

/// Write `value` to `path` atomically: a temporary file beside it, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))
}

/// Save a checkpoint of `learner` and `driver` state under `run_dir/checkpoints/`.
pub fn save<B: AutodiffBackend>(
    run_dir: &Path,
    config: &RunConfig,
    learner: &Learner<B>,
    driver: DriverState,
    metrics_bytes: u64,
) -> anyhow::Result<PathBuf> {
    let min_episodes = driver
        .progress
        .iter()
        .map(|p| p.episodes_done)
        .min()
        .unwrap_or(0);
    let root = run_dir.join("checkpoints");
    std::fs::create_dir_all(&root).with_context(|| format!("creating {}", root.display()))?;
    let name = format!("ep-{min_episodes:06}");
    let tmp = root.join(format!(".tmp-{name}"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp)?;
    }
    std::fs::create_dir_all(&tmp)?;
    let (actor, critic) = learner.parts();
    let (actor_opt, critic_opt) = match learner {
        Learner::Ac(l) => (&l.actor_opt, &l.critic_opt),
        Learner::Reinforce(l) => (&l.actor_opt, &l.critic_opt),
    };
    actor
        .clone()
        .save_file(tmp.join("actor"), &recorder())
        .context("saving the actor")?;
    critic
        .clone()
        .save_file(tmp.join("critic"), &recorder())
        .context("saving the critic")?;
    let state = CheckpointState {
        config: config.clone(),
        min_episodes,
        driver,
        actor_adam: actor_opt.snapshot(),
        critic_adam: critic_opt.snapshot(),
        reinforce: match learner {
            Learner::Reinforce(l) => Some(l.pending()),
            Learner::Ac(_) => None,
        },
        metrics_bytes,
        shapes: (shapes(&actor.net), shapes(&critic.net)),
    };
    std::fs::write(tmp.join("state.json"), serde_json::to_vec(&state)?)?;
    std::fs::write(tmp.join("config.json"), serde_json::to_vec_pretty(config)?)?;
    let dest = root.join(&name);
    let old = root.join(format!(".old-{name}"));
    if dest.exists() {
        std::fs::rename(&dest, &old)?;
    }
    std::fs::rename(&tmp, &dest).with_context(|| format!("renaming into {}", dest.display()))?;
    write_atomic(&root.join("latest"), name.as_bytes())?;
    if old.exists() {
        std::fs::remove_dir_all(&old)?;
    }
    Ok(dest)
}

/// The checkpoint a path names: a checkpoint directory itself, or a run directory (its
/// latest checkpoint).
pub fn resolve(path: &Path) -> Result<(PathBuf, PathBuf), CliError> {
    let bad = |p: &Path, r: &str| CliError::BadRun {
        path: p.to_path_buf(),
        reason: r.to_string(),
    };
    if !path.exists() {
        return Err(bad(path, "no such run directory or checkpoint"));
    }
    if path.join("state.json").exists() {
        let run_dir = path
            .parent()
            .and_then(Path::parent)
            .ok_or_else(|| bad(path, "a checkpoint must lie in RUN_DIR/checkpoints/"))?;
        return Ok((run_dir.to_path_buf(), path.to_path_buf()));
    }
    let latest = path.join("checkpoints").join("latest");
    let name = std::fs::read_to_string(&latest)
        .map_err(|_| bad(path, "not a run directory (no checkpoints/latest)"))?;
    let ckpt = path.join("checkpoints").join(name.trim());
    if !ckpt.join("state.json").exists() {
        return Err(bad(&ckpt, "the latest checkpoint is missing"));
    }
    Ok((path.to_path_buf(), ckpt))
}

/// Read a checkpoint's `state.json`, checking it against the architecture its config implies.
pub fn read_state(ckpt: &Path) -> Result<CheckpointState, CliError> {
    let path = ckpt.join("state.json");
    let bad = |r: String| CliError::BadRun {
        path: path.clone(),
        reason: r,
    };
    let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
    let state: CheckpointState =
        serde_json::from_str(&text).map_err(|e| bad(format!("truncated or corrupt: {e}")))?;
    Ok(state)
}

/// Load a saved network into `net`'s architecture, refusing a file of another shape.
fn load_net<B: Backend, M: Module<B>>(
    module: M,
    file: PathBuf,
    nets: impl Fn(&M) -> &PopulationMlp<B>,
    expected: &[[usize; 3]],
    device: &B::Device,
) -> Result<M, CliError> {
    let bad = |r: String| CliError::BadRun {
        path: file.with_extension("mpk"),
        reason: r,
    };
    let got = shapes(nets(&module));
    if got != expected {
        return Err(bad(format!(
            "checkpoint is for another architecture: parameters {expected:?}, config gives {got:?}"
        )));
    }
    let loaded = module
        .load_file(file.clone(), &recorder(), device)
        .map_err(|e| bad(format!("cannot read: {e}")))?;
    let after = shapes(nets(&loaded));
    if after != expected {
        return Err(bad(format!(
            "checkpoint holds parameters {after:?}, expected {expected:?} (another env or architecture)"
        )));
    }
    Ok(loaded)
}

/// The actor of a checkpoint on any backend, for evaluation (no autodiff).
pub fn load_actor<B: Backend>(
    ckpt: &Path,
    state: &CheckpointState,
    device: &B::Device,
) -> Result<Actor<B>, CliError> {
    let c = &state.config;
    let seeds: Vec<u64> = c.agents.iter().map(|a| a.seed).collect();
    let actor = Actor {
        net: rs_agent::MlpConfig::new()
            .with_hidden(c.hidden.clone())
            .init(
                c.env.observation_size(),
                c.env.num_actions(),
                &seeds,
                rs_agent::seeding::Stream::ActorInit,
                device,
            ),
    };
    load_net(
        actor,
        ckpt.join("actor"),
        |a| &a.net,
        &state.shapes.0,
        device,
    )
}

/// A learner restored from a checkpoint, ready to continue.
pub fn load_learner<B: AutodiffBackend>(
    ckpt: &Path,
    state: &CheckpointState,
    device: &B::Device,
) -> Result<Learner<B>, CliError> {
    let mut learner = Learner::<B>::new(&state.config, device);
    let bad = |r: String| CliError::BadRun {
        path: ckpt.join("state.json"),
        reason: r,
    };
    {
        let (actor, critic, actor_opt, critic_opt) = match &mut learner {
            Learner::Ac(l) => (
                &mut l.actor,
                &mut l.critic,
                &mut l.actor_opt,
                &mut l.critic_opt,
            ),
            Learner::Reinforce(l) => (
                &mut l.actor,
                &mut l.critic,
                &mut l.actor_opt,
                &mut l.critic_opt,
            ),
        };
        *actor = load_net(
            actor.clone(),
            ckpt.join("actor"),
            |a| &a.net,
            &state.shapes.0,
            device,
        )?;
        *critic = load_net(
            critic.clone(),
            ckpt.join("critic"),
            |c| &c.net,
            &state.shapes.1,
            device,
        )?;
        actor_opt.restore(&state.actor_adam).map_err(bad)?;
        critic_opt.restore(&state.critic_adam).map_err(bad)?;
    }
    if let (Learner::Reinforce(l), Some((eps, idx))) = (&mut learner, &state.reinforce) {
        l.set_pending(eps.clone(), idx.clone());
    }
    if state.driver.envs.len() != state.config.agents.len() {
        return Err(bad("environment count does not match the population".into()));
    }
    Ok(learner)
}
