//! Checkpoints: everything needed to continue a run bit-identically.
//!
//! A run's checkpoints are a library [`CheckpointStore`] in `RUN_DIR/checkpoints/`
//! (`ep-NNNNNN`, `ep-NNNNNN.K` for a later one of the same count, `latest`, the run's
//! retention; see `rs_agent::checkpoint::store` for the crash-safety of a save). Each is a
//! library checkpoint (`actor.mpk`, `critic.mpk`, `optimizer.mpk`, `state.json` with the
//! learner's settings) whose payload ([`RunPayload`]) is the run's config and the length of
//! `metrics.csv` at that moment, plus a copy of the run's `config.json`. So
//! `rs_agent::Trainer::load` reads the command line's checkpoints, and `info` and `eval` read
//! the library's (a checkpoint directory saved by `Trainer::save`, of a built-in
//! environment: [`library_config`]).

use crate::config::{Algo, RunConfig, RunLearners};
use crate::error::CliError;
use burn::tensor::backend::Backend;
use rs_agent::PopulationBackend;
use rs_agent::checkpoint::{
    CheckpointError, CheckpointFile, CheckpointStore, LearnerConfig, LearnerSettings,
};
use rs_agent::nn::Actor;
use rs_agent::{AnyLearner, DriverState};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod library;
mod validate;
pub use library::library_config;
use validate::{run_settings, validate_state};

pub use rs_agent::checkpoint::{FORMAT_VERSION, OPTIMIZER_FILE, OptimizerRecord, checkpoint_order};

/// What the command line keeps in a checkpoint's `state.json` beside the library's fields.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunPayload {
    /// The run's config.
    pub config: RunConfig,
    /// Episodes completed by the slowest agent.
    pub min_episodes: u64,
    /// Length in bytes of `metrics.csv` when the checkpoint was taken.
    pub metrics_bytes: u64,
    /// The SHA-256 of those bytes (format 4 on): a resumed run continues only the file it
    /// wrote.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics_sha256: Option<String>,
}

/// `state.json` of a checkpoint: the library's part and the run's payload.
pub type CheckpointState = CheckpointFile<RunPayload>;

/// The payload as read: absent in a library checkpoint.
#[derive(Debug, Deserialize)]
struct ReadPayload {
    #[serde(default)]
    config: Option<RunConfig>,
    #[serde(default)]
    min_episodes: Option<u64>,
    #[serde(default)]
    metrics_bytes: Option<u64>,
    #[serde(default)]
    metrics_sha256: Option<String>,
}

/// A failed save: an I/O error (exit 1, `writing FILE: why`) or the command line's error.
fn save_error(e: CheckpointError) -> anyhow::Error {
    match e {
        CheckpointError::Io { path, source } => {
            anyhow::Error::new(source).context(format!("writing {}", path.display()))
        }
        other => cli_error(other).into(),
    }
}

/// A library checkpoint error as the command line's (naming the file).
fn cli_error(e: CheckpointError) -> CliError {
    match e.path() {
        Some(p) => CliError::bad_run(p.to_path_buf(), e.reason()),
        None => CliError::usage(e.to_string()),
    }
}

pub use rs_agent::checkpoint::expected_shapes;

/// The copy of the run's config each checkpoint holds beside the library's files.
pub const CONFIG_FILE: &str = "config.json";

/// The run's checkpoint store: `RUN_DIR/checkpoints`, the run's retention, `config.json` in
/// every checkpoint, and the fault-injection points.
pub fn store(run_dir: &Path, config: &RunConfig) -> CheckpointStore {
    CheckpointStore::new(run_dir.join("checkpoints"))
        .with_retention(config.retention())
        .with_extra_files(&[CONFIG_FILE])
        .with_hook(crate::fault::point)
}

/// The store of `run_dir` for reading (retention does not matter there).
fn reader(run_dir: &Path) -> CheckpointStore {
    CheckpointStore::new(run_dir.join("checkpoints")).with_extra_files(&[CONFIG_FILE])
}

pub use rs_agent::checkpoint::checkpoint_episodes;

/// A checkpoint directory of a run with all of its files, each a regular file.
pub fn is_complete(ckpt: &Path) -> bool {
    reader(Path::new("")).is_complete(ckpt)
}

/// The complete checkpoints under `run_dir/checkpoints`, oldest first.
pub fn complete_checkpoints(run_dir: &Path) -> Vec<PathBuf> {
    reader(run_dir).checkpoints()
}

/// Save a checkpoint of `learner` and `driver` state in the run's store (see
/// `rs_agent::checkpoint::store`): a crash at any point leaves `latest` naming a complete
/// checkpoint.
pub fn save<B: PopulationBackend>(
    run_dir: &Path,
    config: &RunConfig,
    learner: &AnyLearner<B>,
    driver: DriverState,
    metrics: crate::run_dir::MetricsMark,
) -> anyhow::Result<PathBuf> {
    let min_episodes = driver
        .progress
        .iter()
        .map(|p| p.episodes_done)
        .min()
        .unwrap_or(0);
    let payload = RunPayload {
        config: config.clone(),
        min_episodes,
        metrics_bytes: metrics.bytes,
        metrics_sha256: Some(metrics.sha256),
    };
    let episodes = checkpoint_episodes(&driver.progress);
    let config_json = serde_json::to_vec_pretty(config)?;
    let dest = store(run_dir, config)
        .save_with(episodes, |tmp| {
            rs_agent::checkpoint::write_checkpoint(
                tmp,
                learner,
                driver,
                &payload,
                &[(CONFIG_FILE, config_json)],
            )
        })
        .map_err(save_error)?;
    Ok(dest)
}

/// Make `checkpoints/latest` name `ckpt` (a run resumed from the newest complete checkpoint
/// after `latest` was lost repairs it before anything else).
pub fn mark_latest(run_dir: &Path, ckpt: &Path) -> anyhow::Result<()> {
    reader(run_dir).mark_latest(ckpt).map_err(save_error)?;
    Ok(())
}

/// What a path given to `eval`, `resume` or `info` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Resolved {
    /// A checkpoint (`run_dir`, `checkpoint`).
    Checkpoint(PathBuf, PathBuf),
    /// A run directory whose run has not written its first checkpoint yet (it was stopped
    /// before its first save): `resume` starts it from its `config.json`.
    NotStarted(PathBuf),
    /// A run directory that has checkpoints, none of them complete (`run_dir`, what is wrong):
    /// `resume` refuses it unless told to `--restart`.
    Damaged(PathBuf, String),
}

/// The checkpoint a path names: a checkpoint directory itself, or a run directory (its
/// latest checkpoint). When `checkpoints/latest` names a checkpoint that is missing or
/// incomplete, the newest complete one is used, with a warning on stderr.
pub fn resolve(path: &Path) -> Result<(PathBuf, PathBuf), CliError> {
    match resolve_run(path)? {
        Resolved::Checkpoint(run, ckpt) => Ok((run, ckpt)),
        Resolved::NotStarted(run) => Err(CliError::bad_run(
            run.clone(),
            match crate::lock::holder(&run) {
                Some(pid) => format!(
                    "the run is training (pid {pid}) and has not written its first checkpoint \
                     yet; try again once it has"
                ),
                None => format!(
                    "no checkpoint yet (the run stopped before its first one); start it with \
                     `{}`",
                    crate::shell::quoted_command(&["rs-train", "resume"], &run)
                ),
            },
        )),
        Resolved::Damaged(run, why) => Err(CliError::bad_run(run, why)),
    }
}

/// Like [`resolve`], but a run directory without any checkpoint is [`Resolved::NotStarted`],
/// and one whose checkpoints are all incomplete [`Resolved::Damaged`].
pub fn resolve_run(path: &Path) -> Result<Resolved, CliError> {
    let Ok(meta) = std::fs::metadata(path) else {
        return Err(CliError::bad_run(
            path,
            "no such run directory or checkpoint",
        ));
    };
    if !meta.is_dir() {
        return Err(CliError::bad_run(
            path,
            "is a file; give a run directory (the one holding config.json) or a checkpoint \
             directory",
        ));
    }
    if std::fs::symlink_metadata(path.join("state.json")).is_ok() {
        return resolve_checkpoint(path);
    }
    let root = path.join("checkpoints");
    crate::files::check_run_subdir(&root)?;
    let store = reader(path);
    let named = store.named_latest();
    if let Ok(Some(ckpt)) = &named
        && is_complete(ckpt)
    {
        return Ok(Resolved::Checkpoint(path.to_path_buf(), ckpt.clone()));
    }
    if let Some(newest) = complete_checkpoints(path).pop() {
        let what = match &named {
            Ok(Some(n)) => format!(
                "{} names {}, which is missing or incomplete",
                root.join("latest").display(),
                n.display()
            ),
            Ok(None) => format!("{} is missing", root.join("latest").display()),
            Err(e) => e.clone(),
        };
        crate::errln!(
            "warning: {what}; using the newest complete checkpoint, {}",
            newest.display()
        );
        return Ok(Resolved::Checkpoint(path.to_path_buf(), newest));
    }
    if !path.join("config.json").is_file() {
        return Err(CliError::bad_run(
            path,
            "not a run directory (no config.json, no checkpoints)",
        ));
    }
    Ok(damaged_or_new(path, &store, named))
}

/// A checkpoint directory (one holding `state.json`): in `RUN_DIR/checkpoints/`, or a library
/// checkpoint of its own.
fn resolve_checkpoint(path: &Path) -> Result<Resolved, CliError> {
    let in_run = path
        .parent()
        .and_then(Path::parent)
        .filter(|r| r.join("config.json").exists());
    let Some(run_dir) = in_run else {
        if std::fs::symlink_metadata(path.join(CONFIG_FILE)).is_err() {
            // A library checkpoint (`Trainer::save`, a store of its own): its own run.
            let library = CheckpointStore::new("");
            if !library.is_complete(path) {
                return Err(CliError::bad_run(
                    path,
                    format!("incomplete checkpoint: {}", library.incompleteness(path)),
                ));
            }
            return Ok(Resolved::Checkpoint(path.to_path_buf(), path.to_path_buf()));
        }
        return Err(CliError::bad_run(
            path,
            "a checkpoint must lie in RUN_DIR/checkpoints/",
        ));
    };
    if !is_complete(path) {
        return Err(CliError::bad_run(
            path,
            format!(
                "incomplete checkpoint: {}",
                reader(run_dir).incompleteness(path)
            ),
        ));
    }
    Ok(Resolved::Checkpoint(
        run_dir.to_path_buf(),
        path.to_path_buf(),
    ))
}

/// A run with no usable checkpoint: damaged (checkpoints were written, or `latest` names one)
/// or not started.
fn damaged_or_new(
    path: &Path,
    store: &CheckpointStore,
    named: Result<Option<PathBuf>, String>,
) -> Resolved {
    let root = path.join("checkpoints");
    // Checkpoints were written (or `latest` names one), but none is usable.
    let damaged: Vec<String> = std::fs::read_dir(&root)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            checkpoint_order(&name)?;
            Some(format!("{name}: {}", store.incompleteness(&e.path())))
        })
        .collect();
    if !damaged.is_empty() || matches!(named, Ok(Some(_)) | Err(_)) {
        let mut why = damaged;
        if let Err(e) = named {
            why.push(e);
        } else if why.is_empty() {
            why.push(format!(
                "{} names a checkpoint that is missing",
                root.join("latest").display()
            ));
        }
        return Resolved::Damaged(
            path.to_path_buf(),
            format!(
                "its checkpoints are damaged ({}); `{}` trains it again from the start",
                why.join("; "),
                crate::shell::quoted_command(&["rs-train", "resume", "--restart"], path)
            ),
        );
    }
    Resolved::NotStarted(path.to_path_buf())
}

/// Read a checkpoint's `state.json` and check all of it: its format version, the run's
/// configuration, and that every part (environments, counters, optimizer moments, parameter
/// shapes) has the size the configuration implies. A state that passes can be restored
/// without any assertion or panic further on.
pub fn read_state(ckpt: &Path) -> Result<CheckpointState, CliError> {
    let path = ckpt.join("state.json");
    let bad = |r: String| CliError::bad_run(path.clone(), r);
    if let Ok(meta) = std::fs::symlink_metadata(&path) {
        crate::files::check_regular(&meta).map_err(bad)?;
    }
    let read: CheckpointFile<ReadPayload> =
        rs_agent::checkpoint::read_state_file(ckpt).map_err(cli_error)?;
    let library = read.payload.config.is_none();
    let payload = match read.payload {
        ReadPayload {
            config: Some(config),
            min_episodes: Some(min_episodes),
            metrics_bytes: Some(metrics_bytes),
            metrics_sha256,
        } => RunPayload {
            config,
            min_episodes,
            metrics_bytes,
            metrics_sha256,
        },
        ReadPayload {
            config: Some(_), ..
        } => {
            return Err(bad(
                "truncated or corrupt: missing field `min_episodes` or `metrics_bytes`".into(),
            ));
        }
        ReadPayload { config: None, .. } => {
            // A library checkpoint: the run's config from its learner's settings.
            let settings = read.settings.as_ref().ok_or_else(|| {
                bad("truncated or corrupt: missing field `config` (and no learner settings)".into())
            })?;
            RunPayload {
                config: library_config(settings, &read.learner.driver).map_err(bad)?,
                min_episodes: read
                    .learner
                    .driver
                    .progress
                    .iter()
                    .map(|q| q.episodes_done)
                    .min()
                    .unwrap_or(0),
                metrics_bytes: 0,
                metrics_sha256: None,
            }
        }
    };
    let state = CheckpointState {
        format: read.format,
        settings: read.settings,
        learner: read.learner,
        payload,
    };
    validate_state(&state, library).map_err(bad)?;
    Ok(state)
}

/// Whether `ckpt` is a library checkpoint (its own run directory, no `config.json` of a run).
pub fn is_library(run_dir: &Path, ckpt: &Path) -> bool {
    run_dir == ckpt
}

/// A checkpoint found, read, validated and checked against its run (see [`check_belongs`]).
#[derive(Debug, Clone)]
pub struct Checked {
    /// The run directory.
    pub run_dir: PathBuf,
    /// The checkpoint directory.
    pub ckpt: PathBuf,
    /// Its state.
    pub state: CheckpointState,
    /// The run's `config.json`.
    pub run: RunConfig,
}

/// Check a checkpoint against its run's `config.json`: same algorithm, environment,
/// architecture, agents and every learner setting (a resumed run may have changed only its
/// episode budget, its checkpoint retention and how it is tested: [`RESUMABLE_FIELDS`]).
pub fn check_belongs(
    ckpt: &Path,
    state: &CheckpointState,
    run: &RunConfig,
) -> Result<(), CliError> {
    let c = &state.payload.config;
    let what = if c.algo != run.algo {
        Some("algorithm".to_string())
    } else if c.env != run.env {
        Some("environment".to_string())
    } else if c.hidden != run.hidden {
        Some("network architecture".to_string())
    } else if c.agents != run.agents {
        Some("agents".to_string())
    } else {
        // every field of the learner's settings, whatever fields they gain
        let differs = run_settings(c).differences(&run_settings(run));
        (!differs.is_empty()).then(|| format!("learner settings: {}", differs.join(", ")))
    };
    if let Some(w) = what {
        return Err(CliError::bad_run(
            ckpt.join("state.json"),
            format!("checkpoint does not belong to this run's config.json (its {w} differs)"),
        ));
    }
    // config.json's budgets must cover what the checkpoint's agents have trained
    let budgets = run.budgets();
    let progress = &state.learner.driver.progress;
    if let Some((k, (q, b))) = progress
        .iter()
        .zip(&budgets)
        .enumerate()
        .find(|(_, (q, b))| q.episodes_done > **b)
    {
        return Err(CliError::bad_run(
            ckpt.parent()
                .and_then(Path::parent)
                .map_or_else(|| ckpt.join("config.json"), |r| r.join("config.json")),
            format!(
                "gives agent {k} {b} episodes, but checkpoint {} has trained it {}: a run can \
                 only be extended",
                ckpt.display(),
                q.episodes_done
            ),
        ));
    }
    Ok(())
}

/// The fields of a run's `config.json` that may differ from its checkpoints' (a resumed run may
/// change them): every other field is a learner setting or the run's identity, and a change to
/// it is refused by [`check_belongs`].
pub const RESUMABLE_FIELDS: [&str; 9] = [
    "exptd_version",
    "episodes",
    "backend",
    "checkpoint_every",
    "eval_episodes",
    "eval_seed",
    "keep_checkpoints",
    "keep_every",
    "final_test",
];

/// The actor of a checkpoint on any backend, for evaluation (no autodiff).
pub fn load_actor<B: Backend>(
    ckpt: &Path,
    state: &CheckpointState,
    device: &B::Device,
) -> Result<Actor<B>, CliError> {
    let c = &state.payload.config;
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
    let digest = state
        .learner
        .digest_of(state.format, "actor.mpk")
        .map_err(|e| CliError::bad_run(ckpt.join("state.json"), e))?;
    rs_agent::checkpoint::load_net(
        actor,
        ckpt.join("actor"),
        |a| &a.net,
        &state.learner.shapes.0,
        digest,
        device,
    )
    .map_err(cli_error)
}

/// A learner restored from a checkpoint, ready to continue (see `rs_agent::Trainer::resume`).
pub fn load_trainer<B: PopulationBackend>(
    ckpt: &Path,
    state: CheckpointState,
    device: &B::Device,
) -> Result<rs_agent::Trainer<B>, CliError> {
    let config = &state.payload.config;
    let learner: AnyLearner<B> = config.learner(device);
    let envs = config.agents.iter().map(|_| config.env.make()).collect();
    rs_agent::Trainer::resume_from(ckpt, state.format, state.learner, learner, envs, device)
        .map_err(cli_error)
}

#[cfg(test)]
mod tests;
