//! Burn-native checkpoints of a training population: everything needed to continue it bit for
//! bit.
//!
//! A checkpoint is a directory holding
//!
//! - `actor.mpk`, `critic.mpk` — the networks, with Burn's named MessagePack file recorder at
//!   full precision;
//! - `optimizer.mpk` — Adam's moments as an [`OptimizerRecord`] (four `[P, n]` tensors, f32
//!   bits with infinities), with the same recorder;
//! - `state.json` — metadata only: the format version, Adam's per-agent step counts, every
//!   random stream and environment, the episode and step counters, REINFORCE's episodes in
//!   progress and the parameter shapes ([`LearnerState`]).
//!
//! [`crate::trainer::Trainer::save`] and [`crate::trainer::Trainer::resume`] write and read
//! such a directory. A program that keeps more in its checkpoints (the command line keeps its
//! run's config and the length of its metrics file) writes the network files with
//! [`write_learner`] and puts the [`LearnerState`] it returns into its own `state.json`
//! (flattened), so its checkpoints are checkpoints of this format too.
//!
//! Every file is checked before Burn reads it (structure and every tensor's shape, see
//! [`mpk`]): a truncated file, or one of another architecture, is an error, never a panic.

pub mod mpk;

use crate::any_learner::Learner;
use crate::nn::PopulationMlp;
use crate::optim::AdamSnapshot;
use crate::reinforce::Episode;
use crate::runner::driver::DriverState;
use burn::module::Module;
use burn::record::{FullPrecisionSettings, NamedMpkFileRecorder};
use burn::tensor::Tensor;
use burn::tensor::backend::{AutodiffBackend, Backend};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The version of the checkpoint layout this build writes. Versions 1 (Adam's moments as JSON
/// numbers in `state.json`) and 2 (moments in [`OPTIMIZER_FILE`]) are read; any other is
/// refused with [`CheckpointError::Version`], never misread.
pub const FORMAT_VERSION: u32 = 2;

/// The file of Adam's moments (format 2 on).
pub const OPTIMIZER_FILE: &str = "optimizer.mpk";

/// The network files of a checkpoint, in the order [`write_learner`] writes them.
pub const NETWORK_FILES: [&str; 3] = ["actor.mpk", "critic.mpk", OPTIMIZER_FILE];

/// Adam's first and second moments of the actors and the critics, each `[P, n]`.
#[derive(burn::record::Record)]
pub struct OptimizerRecord<B: Backend> {
    /// The actors' first moments.
    pub actor_m: Tensor<B, 2>,
    /// The actors' second moments.
    pub actor_v: Tensor<B, 2>,
    /// The critics' first moments.
    pub critic_m: Tensor<B, 2>,
    /// The critics' second moments.
    pub critic_v: Tensor<B, 2>,
}

/// What a checkpoint keeps of a population beside its network files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerState {
    /// Environments, streams and counters.
    pub driver: DriverState,
    /// Adam state of the actors (step counts; format 1 also the moments).
    pub actor_adam: AdamSnapshot,
    /// Adam state of the critics.
    pub critic_adam: AdamSnapshot,
    /// REINFORCE: episodes in progress and per-agent episode counters.
    pub reinforce: Option<(Vec<Episode>, Vec<u64>)>,
    /// Parameter shapes of the actor and the critic (checked on load).
    pub shapes: (Vec<[usize; 3]>, Vec<[usize; 3]>),
}

fn format_v1() -> u32 {
    1
}

/// `state.json` of a checkpoint written by [`crate::trainer::Trainer::save`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointFile {
    /// Layout version ([`FORMAT_VERSION`]; absent in the first checkpoints, which are 1).
    #[serde(default = "format_v1")]
    pub format: u32,
    /// The population's state.
    #[serde(flatten)]
    pub learner: LearnerState,
}

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// A file could not be written, read, synced or renamed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file's contents are not what the population needs.
    #[error("{}: {reason}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A checkpoint of a layout version this build does not read.
    #[error("{}: {}", path.display(), version_text(*found))]
    Version {
        /// Its `state.json`.
        path: PathBuf,
        /// The version it says.
        found: u32,
    },
    /// An environment of the population cannot be saved (only the built-in ones can).
    #[error("environment of agent {agent} cannot be saved (only the built-in environments can)")]
    Unsaveable {
        /// The agent.
        agent: usize,
    },
    /// [`crate::trainer::Trainer::save`] never replaces a directory that holds files.
    #[error("{} exists and is not empty: a checkpoint is saved into a new directory", path.display())]
    Exists {
        /// The directory.
        path: PathBuf,
    },
}

impl CheckpointError {
    /// The file the error is about, if any.
    pub fn path(&self) -> Option<&Path> {
        match self {
            CheckpointError::Io { path, .. }
            | CheckpointError::Invalid { path, .. }
            | CheckpointError::Version { path, .. }
            | CheckpointError::Exists { path } => Some(path),
            CheckpointError::Unsaveable { .. } => None,
        }
    }

    /// The error without its file: what a caller that names the file itself shows.
    pub fn reason(&self) -> String {
        match self {
            CheckpointError::Io { source, .. } => source.to_string(),
            CheckpointError::Invalid { reason, .. } => reason.clone(),
            CheckpointError::Version { found, .. } => version_text(*found),
            other => other.to_string(),
        }
    }
}

fn version_text(found: u32) -> String {
    format!("checkpoint format version {found} (this build reads versions 1 to {FORMAT_VERSION})")
}

pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn invalid(path: &Path, reason: String) -> CheckpointError {
    CheckpointError::Invalid {
        path: path.to_path_buf(),
        reason,
    }
}

fn recorder() -> NamedMpkFileRecorder<FullPrecisionSettings> {
    NamedMpkFileRecorder::new()
}

/// The parameter shapes of a population network, layer after layer (weight, then bias).
pub fn shapes<B: Backend>(net: &PopulationMlp<B>) -> Vec<[usize; 3]> {
    net.params().iter().map(|p| p.dims()).collect()
}

/// The episode count a checkpoint is named by: that of the slowest agent still training
/// (agents with smaller budgets that finished do not hold the name back), or, once all have
/// finished, the largest.
pub fn checkpoint_episodes(progress: &[crate::runner::driver::AgentProgress]) -> u64 {
    progress
        .iter()
        .filter(|q| q.active())
        .map(|q| q.episodes_done)
        .min()
        .or_else(|| progress.iter().map(|q| q.episodes_done).max())
        .unwrap_or(0)
}

/// The directory `path` is in (`.` for a bare name) and its file name (`fallback` if it has
/// none): where a temporary sibling of `path` goes, and what it is called after.
pub fn parent_and_name<'a>(path: &'a Path, fallback: &str) -> (&'a Path, String) {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map_or_else(|| fallback.into(), |n| n.to_string_lossy().into_owned());
    (parent, name)
}

/// Flush a file's data to the disk.
pub fn sync_file(path: &Path) -> Result<(), CheckpointError> {
    std::fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(io(path))
}

/// Flush a directory's entries (a rename inside it) to the disk.
pub fn sync_dir(dir: &Path) -> Result<(), CheckpointError> {
    sync_file(dir)
}

/// Write the networks and Adam's moments of `learner` into the directory `dir` (which must
/// exist) as [`NETWORK_FILES`], each synced, and return the rest of the population's state,
/// for the caller's `state.json`.
pub fn write_learner<B: AutodiffBackend>(
    dir: &Path,
    learner: &Learner<B>,
    driver: DriverState,
) -> Result<LearnerState, CheckpointError> {
    let (actor, critic) = learner.parts();
    let (actor_opt, critic_opt) = learner.optimizers();
    let (mut actor_adam, mut critic_adam) = (actor_opt.snapshot(), critic_opt.snapshot());
    let p = driver.progress.len();
    let moments = |m: Vec<f32>| {
        let cols = m.len().checked_div(p).unwrap_or(0);
        Tensor::<B::InnerBackend, 2>::from_data(
            burn::tensor::TensorData::new(m, [p, cols]),
            &Default::default(),
        )
    };
    let record = OptimizerRecord::<B::InnerBackend> {
        actor_m: moments(std::mem::take(&mut actor_adam.m)),
        actor_v: moments(std::mem::take(&mut actor_adam.v)),
        critic_m: moments(std::mem::take(&mut critic_adam.m)),
        critic_v: moments(std::mem::take(&mut critic_adam.v)),
    };
    let recorded = |file: &str, r: Result<(), burn::record::RecorderError>| {
        r.map_err(|e| invalid(&dir.join(file), format!("cannot write: {e}")))
    };
    recorded(
        OPTIMIZER_FILE,
        burn::record::Recorder::<B::InnerBackend>::record(
            &recorder(),
            record,
            dir.join(OPTIMIZER_FILE).with_extension(""),
        )
        .map(drop),
    )?;
    recorded(
        "actor.mpk",
        actor.clone().save_file(dir.join("actor"), &recorder()),
    )?;
    recorded(
        "critic.mpk",
        critic.clone().save_file(dir.join("critic"), &recorder()),
    )?;
    for file in NETWORK_FILES {
        sync_file(&dir.join(file))?;
    }
    Ok(LearnerState {
        driver,
        actor_adam,
        critic_adam,
        reinforce: match learner {
            Learner::Reinforce(l) => Some(l.pending()),
            Learner::Ac(_) => None,
        },
        shapes: (shapes(&actor.net), shapes(&critic.net)),
    })
}

/// Load a saved network into `module`'s architecture, refusing a file of another shape. The
/// file is checked (structure, every tensor's shape) before Burn reads it, so a truncated or
/// corrupt file, or one of another depth, is an error rather than a panic inside Burn.
pub fn load_net<B: Backend, M: Module<B>>(
    module: M,
    file: PathBuf,
    nets: impl Fn(&M) -> &PopulationMlp<B>,
    expected: &[[usize; 3]],
    device: &B::Device,
) -> Result<M, CheckpointError> {
    let mpk = file.with_extension("mpk");
    let bad = |r: String| invalid(&mpk, r);
    let got = shapes(nets(&module));
    if got != expected {
        return Err(bad(format!(
            "checkpoint is for another architecture: parameters {expected:?}, config gives {got:?}"
        )));
    }
    let bytes = std::fs::read(&mpk).map_err(|e| bad(format!("cannot read: {e}")))?;
    let in_file = mpk::tensor_shapes(&bytes)
        .map_err(|e| bad(format!("cannot read: not a complete network record ({e})")))?;
    let want: Vec<Vec<usize>> = expected.iter().map(|d| d.to_vec()).collect();
    if in_file != want {
        return Err(bad(format!(
            "holds parameters {in_file:?}, expected {want:?} (another env or architecture)"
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

/// The optimizer's moments of a format-2 checkpoint (actor m, v, critic m, v), their shapes
/// checked in the file before Burn reads it.
fn load_moments<B: Backend>(
    dir: &Path,
    state: &LearnerState,
    device: &B::Device,
) -> Result<[Vec<f32>; 4], CheckpointError> {
    let path = dir.join(OPTIMIZER_FILE);
    let bad = |r: String| invalid(&path, r);
    let p = state.driver.progress.len();
    let n = |shapes: &[[usize; 3]]| shapes.iter().map(|d| d[1] * d[2]).sum::<usize>();
    let (na, nc) = (n(&state.shapes.0), n(&state.shapes.1));
    let bytes = std::fs::read(&path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let in_file = mpk::tensor_shapes(&bytes).map_err(|e| {
        bad(format!(
            "cannot read: not a complete optimizer record ({e})"
        ))
    })?;
    // the record's fields in their (alphabetical) order: actor_m, actor_v, critic_m, critic_v
    let want = vec![vec![p, na], vec![p, na], vec![p, nc], vec![p, nc]];
    if in_file != want {
        return Err(bad(format!(
            "holds moments {in_file:?}, the run's networks need {want:?}"
        )));
    }
    let r: OptimizerRecord<B> = burn::record::Recorder::<B>::load(
        &recorder(),
        dir.join(OPTIMIZER_FILE).with_extension(""),
        device,
    )
    .map_err(|e| bad(format!("cannot read: {e}")))?;
    let host = |t: Tensor<B, 2>| -> Result<Vec<f32>, CheckpointError> {
        t.into_data()
            .convert::<f32>()
            .into_vec::<f32>()
            .map_err(|e| bad(format!("cannot read: {e:?}")))
    };
    Ok([
        host(r.actor_m)?,
        host(r.actor_v)?,
        host(r.critic_m)?,
        host(r.critic_v)?,
    ])
}

/// Restore `learner` (a fresh learner of the saved population's settings: its agents and
/// architecture) from the checkpoint directory `dir` of layout `format` and its `state`:
/// networks, Adam's moments and step counts, REINFORCE's episodes in progress.
pub fn read_learner<B: AutodiffBackend>(
    dir: &Path,
    format: u32,
    state: &LearnerState,
    mut learner: Learner<B>,
    device: &B::Device,
) -> Result<Learner<B>, CheckpointError> {
    let bad = |r: String| invalid(&dir.join("state.json"), r);
    if !(1..=FORMAT_VERSION).contains(&format) {
        return Err(CheckpointError::Version {
            path: dir.join("state.json"),
            found: format,
        });
    }
    let p = crate::learner::PopulationLearner::agents(&learner).len();
    if state.driver.envs.len() != p || state.driver.progress.len() != p {
        return Err(bad(format!(
            "the checkpoint holds {} agents, the learner {p}",
            state.driver.progress.len()
        )));
    }
    let obs_size = state.shapes.0.first().map_or(0, |d| d[1]);
    if state.driver.obs.len() != p * obs_size {
        return Err(bad(format!(
            "driver.obs has {} values, {p} agents of {obs_size} observations need {}",
            state.driver.obs.len(),
            p * obs_size
        )));
    }
    match (&mut learner, &state.reinforce) {
        (Learner::Reinforce(l), Some((eps, idx))) if eps.len() == p && idx.len() == p => {
            l.set_pending(eps.clone(), idx.clone());
        }
        (Learner::Ac(_), None) => {}
        _ => {
            return Err(bad(
                "the state is not that of the learner's algorithm".into()
            ));
        }
    }
    let (actor, critic, actor_opt, critic_opt) = learner.parts_mut();
    *actor = load_net(
        actor.clone(),
        dir.join("actor"),
        |a| &a.net,
        &state.shapes.0,
        device,
    )?;
    *critic = load_net(
        critic.clone(),
        dir.join("critic"),
        |c| &c.net,
        &state.shapes.1,
        device,
    )?;
    let (mut actor_adam, mut critic_adam) = (state.actor_adam.clone(), state.critic_adam.clone());
    if format >= 2 {
        let [am, av, cm, cv] = load_moments::<B::InnerBackend>(dir, state, device)?;
        (actor_adam.m, actor_adam.v, critic_adam.m, critic_adam.v) = (am, av, cm, cv);
    }
    actor_opt.restore(&actor_adam).map_err(bad)?;
    critic_opt.restore(&critic_adam).map_err(bad)?;
    Ok(learner)
}

/// Read and parse `dir/state.json` as `T` (a [`CheckpointFile`], or a program's own
/// `state.json` that flattens a [`LearnerState`] into it).
pub fn read_state_file<T: serde::de::DeserializeOwned>(dir: &Path) -> Result<T, CheckpointError> {
    let path = dir.join("state.json");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| invalid(&path, format!("truncated or corrupt: {e}")))
}
