//! Burn-native checkpoints of a training population: everything needed to continue it bit for
//! bit, and to rebuild its learner from the file alone.
//!
//! A checkpoint is a directory holding
//!
//! - `actor.mpk`, `critic.mpk` — the networks, with Burn's named MessagePack file recorder at
//!   full precision;
//! - `optimizer.mpk` — Adam's moments as an [`OptimizerRecord`] (four `[P, n]` tensors, f32
//!   bits with infinities), with the same recorder;
//! - `state.json` — a [`CheckpointFile`]: the format version, the learner's settings
//!   ([`LearnerSettings`]: algorithm, config, every agent), Adam's per-agent step counts, every
//!   random stream and environment ([`rs_envs::SavedEnv`], so a user's environment saves
//!   itself), the episode and step counters, the learner's own state (REINFORCE's episodes in
//!   progress, through [`CheckpointLearner::save_state`]), the parameter shapes, and the
//!   caller's payload (fields of its own beside these).
//!
//! [`crate::Trainer::save`] writes one such directory, [`crate::Trainer::save_to`] a new one
//! in a [`CheckpointStore`] (`ep-NNNNNN`, `latest`, retention); [`crate::Trainer::load`]
//! rebuilds the learner from it and [`crate::Trainer::resume`] continues with a learner of the
//! same settings. The command line's checkpoints are checkpoints of this format whose payload
//! is its run's config and the length of its metrics file.
//!
//! Every file is checked before Burn reads it (structure, every tensor's shape, element type and
//! length, see [`mpk`]; the networks' values finite; from format 4 on, each network file's
//! SHA-256 against the one `state.json` records): a truncated file, one of another
//! architecture, or one taken from another checkpoint is an error, never a panic.

pub mod atomic;
mod learners;
pub mod mpk;
mod read;
pub mod settings;
pub mod store;
mod validate;
pub use read::{
    find_checkpoint, load_net, read_learner, read_state_file, restore_envs, saved_settings,
};

pub use atomic::{parent_and_name, sync_dir, sync_file, write_atomic};
pub use settings::{FromSettings, LearnerConfig, LearnerSettings};
pub use store::{CheckpointStore, Retention, checkpoint_order};
pub use validate::{Expected, expected_shapes};

use crate::learner::PopulationLearner;
use crate::nn::{Actor, Critic, PopulationMlp};
use crate::ops::PopulationBackend;
use crate::optim::{AdamSnapshot, PopulationAdam};
use crate::runner::driver::DriverState;
use burn::module::Module;
use burn::record::{FullPrecisionSettings, NamedMpkFileRecorder};
use burn::tensor::Tensor;
use burn::tensor::backend::{AutodiffBackend, Backend};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The version of the checkpoint layout this build writes. Versions 1 (Adam's moments as JSON
/// numbers in `state.json`), 2 (moments in [`OPTIMIZER_FILE`]), 3 (the learner's settings
/// in `state.json`) and 4 (the SHA-256 of each network file in `state.json`) are read; any
/// other is refused with [`CheckpointError::Version`], never misread.
pub const FORMAT_VERSION: u32 = 4;

/// The most bytes a checkpoint's `state.json` may hold.
pub const STATE_LIMIT: u64 = 1 << 30;

/// The most bytes one network or optimizer file may hold.
pub const NETWORK_LIMIT: u64 = 1 << 30;

/// The metadata file of a checkpoint.
pub const STATE_FILE: &str = "state.json";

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
    /// The learner's own state beside its networks ([`CheckpointLearner::save_state`]:
    /// REINFORCE's episodes in progress and episode counters; none for the TD learner).
    #[serde(default, rename = "learner_state", alias = "reinforce")]
    pub learner_state: Option<serde_json::Value>,
    /// Parameter shapes of the actor and the critic (checked on load).
    pub shapes: (Vec<[usize; 3]>, Vec<[usize; 3]>),
    /// The SHA-256 of each of [`NETWORK_FILES`] (format 4 on), checked before the file is
    /// read: the network files belong to this `state.json` and no other.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub digests: std::collections::BTreeMap<String, String>,
    /// Every episode finished so far, in the order they finished, where the trainer kept them
    /// ([`crate::Trainer::with_history`]): a loaded run has its whole learning curve.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub history: Vec<crate::spec::EpisodeRecord>,
}

impl LearnerState {
    /// The digest `file` must have in a checkpoint of layout `format`: the recorded one from
    /// format 4 on (an error where none is recorded), none before.
    pub fn digest_of(&self, format: u32, file: &str) -> Result<Option<&str>, String> {
        if format < 4 {
            return Ok(None);
        }
        self.digests
            .get(file)
            .map(|d| Some(d.as_str()))
            .ok_or_else(|| format!("digests holds no SHA-256 of {file}"))
    }
}

fn format_v1() -> u32 {
    1
}

/// No payload: the `state.json` of a checkpoint that keeps nothing beside the library's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct NoPayload {}

/// `state.json` of a checkpoint: the library's part and the caller's payload `P` (its fields
/// beside the library's, so every checkpoint reads as a `CheckpointFile<NoPayload>`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointFile<P = NoPayload> {
    /// Layout version ([`FORMAT_VERSION`]; absent in the first checkpoints, which are 1).
    #[serde(default = "format_v1")]
    pub format: u32,
    /// The learner's settings (format 3 on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<LearnerSettings>,
    /// The population's state.
    #[serde(flatten)]
    pub learner: LearnerState,
    /// The caller's fields.
    #[serde(flatten)]
    pub payload: P,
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
    /// An environment of the population cannot be saved: it does not implement
    /// `Env::save` (see [`rs_envs::SavedEnv`]).
    #[error(
        "the environment of agent {agent} cannot be saved: implement Env::save and \
         Env::restore for it (rs_envs::SavedEnv::of and into_env do the work for a serde type)"
    )]
    Unsaveable {
        /// The agent.
        agent: usize,
    },
    /// A saved environment could not be restored into the environment given for its agent.
    #[error("{}: agent {agent}: {source}", path.display())]
    Env {
        /// The checkpoint's `state.json`.
        path: PathBuf,
        /// The agent.
        agent: usize,
        /// Why.
        source: rs_envs::EnvError,
    },
    /// The learner given to resume has other settings than the checkpoint's.
    #[error(
        "{}: the learner's settings differ from the checkpoint's in {}; resume with the \
         saved settings (Trainer::load), or allow the change (Trainer::resume_changing)",
        path.display(), fields.join(", ")
    )]
    Settings {
        /// The checkpoint's `state.json`.
        path: PathBuf,
        /// The fields that differ (`agents[3].beta`, `config.gamma`).
        fields: Vec<String>,
    },
    /// The checkpoint does not record its learner's settings (format 1 or 2, before they were
    /// saved): it resumes only with a learner given ([`crate::Trainer::resume`]).
    #[error("{}: the checkpoint (format {format}) does not record its learner's settings; resume it with Trainer::resume and a learner", path.display())]
    NoSettings {
        /// The checkpoint's `state.json`.
        path: PathBuf,
        /// Its format.
        format: u32,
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
            | CheckpointError::Env { path, .. }
            | CheckpointError::Settings { path, .. }
            | CheckpointError::NoSettings { path, .. }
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
            CheckpointError::Env { agent, source, .. } => {
                format!("driver.envs[{agent}]: {}", restore_reason(source))
            }
            other => other.to_string(),
        }
    }
}

fn version_text(found: u32) -> String {
    format!("checkpoint format version {found} (this build reads versions 1 to {FORMAT_VERSION})")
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

/// A learner's actors, critics and their optimizers, borrowed.
pub type Networks<'a, B> = (
    &'a Actor<B>,
    &'a Critic<B>,
    &'a PopulationAdam<<B as AutodiffBackend>::InnerBackend>,
    &'a PopulationAdam<<B as AutodiffBackend>::InnerBackend>,
);

/// [`Networks`], mutably.
pub type NetworksMut<'a, B> = (
    &'a mut Actor<B>,
    &'a mut Critic<B>,
    &'a mut PopulationAdam<<B as AutodiffBackend>::InnerBackend>,
    &'a mut PopulationAdam<<B as AutodiffBackend>::InnerBackend>,
);

/// What a checkpoint needs of a learner beyond [`PopulationLearner`]: its networks and
/// optimizers, its settings, and any state of its own (implemented by the TD actor-critic,
/// REINFORCE and [`AnyLearner`]).
pub trait CheckpointLearner<B: PopulationBackend>: PopulationLearner<B> + Sized {
    /// The actors, the critics and their optimizers.
    fn networks(&self) -> Networks<'_, B>;

    /// The same, mutably (for restoring).
    fn networks_mut(&mut self) -> NetworksMut<'_, B>;

    /// The settings the learner was built from.
    fn settings(&self) -> LearnerSettings;

    /// The learner's state beside its networks and optimizers, if it has any (REINFORCE: its
    /// episodes in progress). Default: none.
    fn save_state(&self) -> Option<serde_json::Value> {
        None
    }

    /// Restore what [`Self::save_state`] returned, refusing a state of another learner or
    /// population size. Default: only "no state" is accepted.
    fn restore_state(&mut self, state: Option<&serde_json::Value>) -> Result<(), String> {
        match state {
            None => Ok(()),
            Some(_) => Err("the state is not that of the learner's algorithm".into()),
        }
    }
}

/// A saved environment's refusal as a checkpoint message: the reason alone.
fn restore_reason(e: &rs_envs::EnvError) -> String {
    match e {
        rs_envs::EnvError::Restore { reason, .. } => reason.clone(),
        other => other.to_string(),
    }
}

/// Write the networks and Adam's moments of `learner` into the directory `dir` (which must
/// exist) as [`NETWORK_FILES`], each synced, and return the rest of the population's state.
pub fn write_learner<B: PopulationBackend, L: CheckpointLearner<B>>(
    dir: &Path,
    learner: &L,
    driver: DriverState,
) -> Result<LearnerState, CheckpointError> {
    let (actor, critic, actor_opt, critic_opt) = learner.networks();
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
    let mut digests = std::collections::BTreeMap::new();
    for file in NETWORK_FILES {
        sync_file(&dir.join(file))?;
        let written = atomic::read_file(&dir.join(file), NETWORK_LIMIT)?;
        digests.insert(file.to_string(), atomic::digest(&written));
    }
    Ok(LearnerState {
        driver,
        actor_adam,
        critic_adam,
        learner_state: learner.save_state(),
        shapes: (shapes(&actor.net), shapes(&critic.net)),
        digests,
        history: Vec::new(),
    })
}

/// Write a whole checkpoint into the directory `dir` (which must exist, and is not yet in
/// place): the network files, `state.json` with the learner's settings and `payload`'s
/// fields, then each of `extra_files` (name, contents), every file synced.
pub fn write_checkpoint<B: PopulationBackend, L: CheckpointLearner<B>, P: Serialize>(
    dir: &Path,
    learner: &L,
    driver: DriverState,
    payload: &P,
    extra_files: &[(&str, Vec<u8>)],
) -> Result<(), CheckpointError> {
    write_checkpoint_with_history(dir, learner, driver, payload, extra_files, &[])
}

/// [`write_checkpoint`] with the episodes finished so far in `state.json` ([`LearnerState::history`]).
pub fn write_checkpoint_with_history<
    B: PopulationBackend,
    L: CheckpointLearner<B>,
    P: Serialize,
>(
    dir: &Path,
    learner: &L,
    driver: DriverState,
    payload: &P,
    extra_files: &[(&str, Vec<u8>)],
    history: &[crate::spec::EpisodeRecord],
) -> Result<(), CheckpointError> {
    let mut state = write_learner(dir, learner, driver)?;
    state.history = history.to_vec();
    let file = CheckpointFile {
        format: FORMAT_VERSION,
        settings: Some(learner.settings()),
        learner: state,
        payload,
    };
    let bytes = serde_json::to_vec(&file)
        .map_err(|e| invalid(&dir.join(STATE_FILE), format!("cannot serialize: {e}")))?;
    atomic::write_synced(&dir.join(STATE_FILE), &bytes)?;
    for (name, bytes) in extra_files {
        atomic::write_synced(&dir.join(name), bytes)?;
    }
    Ok(())
}
