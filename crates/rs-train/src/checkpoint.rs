//! Checkpoints: everything needed to continue a run bit-identically.
//!
//! A checkpoint is a directory `checkpoints/ep-NNNNNN/` (NNNNNN = episodes completed by the
//! slowest agent still training; `ep-NNNNNN.K` for a later one of the same count) holding
//! `actor.mpk`, `critic.mpk` and `optimizer.mpk` (Adam's moments, an [`OptimizerRecord`]; all
//! three with Burn's named MessagePack file recorder, full precision) and `state.json` (format
//! version, Adam's step counts, every random stream,
//! every environment, episode and step counters, REINFORCE's episodes in progress, the length
//! of `metrics.csv` at that moment, and the run's config). It is written into a temporary
//! directory and renamed into place; `checkpoints/latest` (itself replaced by rename) names the
//! newest complete one, and older ones are pruned only after that (see [`save`]).
//!
//! The network files and most of `state.json` are `rs_agent::checkpoint`'s (the library's
//! checkpoint format, which `rs_agent::Trainer::resume` reads); this module adds the run's
//! config, the metrics length, the directory layout, `latest` and the retention.

use crate::config::{Algo, Retention, RunConfig};
use crate::error::CliError;
use crate::files::{sync_dir, sync_file, write_atomic};
use anyhow::Context;
use burn::tensor::backend::{AutodiffBackend, Backend};
use rs_agent::checkpoint::{CheckpointError, LearnerState};
use rs_agent::nn::Actor;
use rs_agent::{DriverState, Learner};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use rs_agent::checkpoint::{FORMAT_VERSION, OPTIMIZER_FILE, OptimizerRecord};

fn format_v1() -> u32 {
    1
}

/// `state.json` of a checkpoint: the library's [`LearnerState`] (flattened, so this is a
/// checkpoint of `rs_agent::checkpoint`'s format that `Trainer::resume` reads too) and what the
/// command line keeps beside it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Checkpoint layout version ([`FORMAT_VERSION`]; absent in the first checkpoints, which
    /// are version 1). Version 1 kept the optimizer's moments in this file; version 2 keeps
    /// them in [`OPTIMIZER_FILE`]. Both are read.
    #[serde(default = "format_v1")]
    pub format: u32,
    /// The run's config.
    pub config: RunConfig,
    /// Episodes completed by the slowest agent.
    pub min_episodes: u64,
    /// Length in bytes of `metrics.csv` when the checkpoint was taken.
    pub metrics_bytes: u64,
    /// Environments, streams, counters, Adam's step counts, parameter shapes.
    #[serde(flatten)]
    pub learner: LearnerState,
}

/// A library checkpoint error as the command line's (naming the file).
fn cli_error(e: CheckpointError) -> CliError {
    match e.path() {
        Some(p) => CliError::bad_run(p.to_path_buf(), e.reason()),
        None => CliError::usage(e.to_string()),
    }
}

/// The parameter shapes a population network `input → hidden… → output` of `agents` agents
/// has: per layer the weight `[P, in, out]` and the bias `[P, 1, out]`.
pub fn expected_shapes(
    agents: usize,
    input: usize,
    hidden: &[usize],
    output: usize,
) -> Vec<[usize; 3]> {
    let mut widths = vec![input];
    widths.extend_from_slice(hidden);
    widths.push(output);
    widths
        .windows(2)
        .flat_map(|w| [[agents, w[0], w[1]], [agents, 1, w[1]]])
        .collect()
}

/// The files of a checkpoint directory, all written by [`save`]. Nothing else in it is ever
/// deleted or overwritten.
pub const CHECKPOINT_FILES: [&str; 4] = ["actor.mpk", "critic.mpk", "state.json", "config.json"];

/// The name a new checkpoint of `episodes` gets in `root`: `ep-NNNNNN`, or `ep-NNNNNN.K` when
/// checkpoints of that many episodes exist already (a run stopped and resumed before its
/// slowest agent finished another episode), K one above the largest there. A new checkpoint
/// therefore always sorts after every existing one, and saving never touches an existing
/// checkpoint — not even one whose name was freed by retention.
fn fresh_name(root: &Path, episodes: u64) -> String {
    let base = format!("ep-{episodes:06}");
    let taken: Vec<u64> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| checkpoint_order(&e.file_name().to_string_lossy()))
        .filter(|&(n, _)| n == episodes)
        .map(|(_, k)| k)
        .collect();
    match taken.iter().max() {
        None if !root.join(&base).exists() => base,
        None => format!("{base}.1"),
        Some(k) => format!("{base}.{}", k + 1),
    }
}

pub use rs_agent::checkpoint::checkpoint_episodes;

/// (episodes, suffix) of a checkpoint directory name, for ordering; `None` for other names.
pub fn checkpoint_order(name: &str) -> Option<(u64, u64)> {
    let rest = name.strip_prefix("ep-")?;
    let (n, k) = match rest.split_once('.') {
        Some((n, k)) => (n, k.parse().ok()?),
        None => (rest, 0),
    };
    (n.len() >= 6 && n.bytes().all(|b| b.is_ascii_digit())).then_some((n.parse().ok()?, k))
}

/// A checkpoint directory with all of its files (the last one written is `config.json`, and a
/// directory only gets its `ep-` name once every file is synced, so this holds by construction
/// for every checkpoint this program moved into place).
/// Every file must be a regular file (not a link, a FIFO or a directory), `optimizer.mpk` too
/// where there is one.
pub fn is_complete(ckpt: &Path) -> bool {
    let regular =
        |f: &str| std::fs::symlink_metadata(ckpt.join(f)).is_ok_and(|m| m.file_type().is_file());
    std::fs::symlink_metadata(ckpt).is_ok_and(|m| m.file_type().is_dir())
        && CHECKPOINT_FILES.iter().all(|f| regular(f))
        && (std::fs::symlink_metadata(ckpt.join(OPTIMIZER_FILE)).is_err()
            || regular(OPTIMIZER_FILE))
}

/// Why `ckpt` is not complete, for messages ("actor.mpk is missing").
fn incompleteness(ckpt: &Path) -> String {
    let mut why = Vec::new();
    for f in CHECKPOINT_FILES.iter().copied().chain([OPTIMIZER_FILE]) {
        match std::fs::symlink_metadata(ckpt.join(f)) {
            Err(_) if f == OPTIMIZER_FILE => {}
            Err(_) => why.push(format!("{f} is missing")),
            Ok(m) => {
                if let Err(e) = crate::files::check_regular(&m) {
                    why.push(format!("{f} {}", e.split(';').next().unwrap_or("")));
                }
            }
        }
    }
    why.join(", ")
}

/// The complete checkpoints under `run_dir/checkpoints`, oldest first.
pub fn complete_checkpoints(run_dir: &Path) -> Vec<PathBuf> {
    let root = run_dir.join("checkpoints");
    let mut found: Vec<((u64, u64), PathBuf)> = std::fs::read_dir(&root)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let order = checkpoint_order(&name)?;
            let path = e.path();
            is_complete(&path).then_some((order, path))
        })
        .collect();
    found.sort();
    found.into_iter().map(|(_, p)| p).collect()
}

/// Delete the checkpoints `retention` does not keep. A checkpoint directory holding anything
/// besides its own files (an `eval` sweep written there, a user's notes) is kept whole: this
/// program deletes only what it wrote.
fn prune(run_dir: &Path, retention: Retention) -> anyhow::Result<()> {
    if retention.keep_last == 0 {
        return Ok(());
    }
    let all = complete_checkpoints(run_dir);
    // The newest checkpoint (the one `latest` names) is never pruned, whatever the setting.
    let keep_last = retention.keep_last.max(1);
    let Some(cut) = all.len().checked_sub(keep_last) else {
        return Ok(());
    };
    for ckpt in &all[..cut] {
        let name = ckpt.file_name().map(|n| n.to_string_lossy().into_owned());
        let episodes = name.as_deref().and_then(checkpoint_order).map(|o| o.0);
        if let (Some(every), Some(ep)) = (retention.keep_every, episodes)
            && every > 0
            && ep % every == 0
        {
            continue;
        }
        let foreign = std::fs::read_dir(ckpt)
            .with_context(|| format!("reading {}", ckpt.display()))?
            .flatten()
            .any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                !CHECKPOINT_FILES.contains(&name.as_str()) && name != OPTIMIZER_FILE
            });
        if foreign {
            continue;
        }
        // config.json last: a directory left half-pruned by a crash is incomplete, never used.
        if ckpt.join(OPTIMIZER_FILE).exists() {
            let f = ckpt.join(OPTIMIZER_FILE);
            std::fs::remove_file(&f).with_context(|| format!("removing {}", f.display()))?;
        }
        for f in ["state.json", "actor.mpk", "critic.mpk", "config.json"] {
            std::fs::remove_file(ckpt.join(f))
                .with_context(|| format!("removing {}", ckpt.join(f).display()))?;
        }
        std::fs::remove_dir(ckpt).with_context(|| format!("removing {}", ckpt.display()))?;
    }
    Ok(())
}

/// Save a checkpoint of `learner` and `driver` state under `run_dir/checkpoints/`.
///
/// The files are written into `checkpoints/.tmp-NAME`, each synced, the directory renamed to
/// its own new name (an existing checkpoint is never replaced) and synced, then
/// `checkpoints/latest` switched to it by an atomic rename, and finally checkpoints beyond
/// `retention` pruned. A crash at any point leaves `latest` naming a complete checkpoint.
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
    let name = fresh_name(&root, checkpoint_episodes(&driver.progress));
    // A `.tmp-` directory is this program's own unfinished save (of a crashed run).
    let tmp = root.join(format!(".tmp-{name}"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let learner = rs_agent::checkpoint::write_learner(&tmp, learner, driver).map_err(cli_error)?;
    let state = CheckpointState {
        format: FORMAT_VERSION,
        config: config.clone(),
        min_episodes,
        metrics_bytes,
        learner,
    };
    for (file, bytes) in [
        ("state.json", serde_json::to_vec(&state)?),
        ("config.json", serde_json::to_vec_pretty(config)?),
    ] {
        let path = tmp.join(file);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    // (the network files were synced as they were written)
    for file in ["state.json", "config.json"] {
        sync_file(&tmp.join(file))?;
    }
    sync_dir(&tmp)?;
    crate::fault::point("checkpoint-files");
    let dest = root.join(&name);
    std::fs::rename(&tmp, &dest).with_context(|| format!("renaming into {}", dest.display()))?;
    sync_dir(&root)?;
    crate::fault::point("checkpoint-renamed");
    write_atomic(&root.join("latest"), name.as_bytes())?;
    crate::fault::point("checkpoint-latest");
    prune(run_dir, config.retention())?;
    Ok(dest)
}

/// Make `checkpoints/latest` name `ckpt` (a run resumed from the newest complete checkpoint
/// after `latest` was lost repairs it before anything else).
pub fn mark_latest(run_dir: &Path, ckpt: &Path) -> anyhow::Result<()> {
    let root = run_dir.join("checkpoints");
    let Some(name) = ckpt.file_name() else {
        return Ok(());
    };
    let name = name.to_string_lossy();
    let current =
        crate::files::read_regular_text(&root.join("latest"), LATEST_LIMIT).unwrap_or_default();
    if current.trim() != name {
        write_atomic(&root.join("latest"), name.as_bytes())?;
    }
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

/// The most bytes `checkpoints/latest` may hold (a checkpoint's name).
const LATEST_LIMIT: u64 = 4096;

/// The checkpoint `checkpoints/latest` names: only the name of a checkpoint directory inside
/// the run's own `checkpoints/` is accepted (no path, no `..`); `Err` says what it holds
/// instead, `Ok(None)` when there is no `latest`.
fn named_latest(root: &Path) -> Result<Option<PathBuf>, String> {
    let path = root.join("latest");
    if std::fs::symlink_metadata(&path).is_err() {
        return Ok(None);
    }
    let text = crate::files::read_regular_text(&path, LATEST_LIMIT).map_err(|e| e.to_string())?;
    let name = text.trim();
    if checkpoint_order(name).is_none() || name.contains('/') {
        return Err(format!(
            "{} holds {:?}, which is not the name of a checkpoint in {}",
            path.display(),
            name.chars().take(80).collect::<String>(),
            root.display()
        ));
    }
    Ok(Some(root.join(name)))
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
                    crate::commands::quoted_command(&["rs-train", "resume"], &run)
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
        let run_dir = path
            .parent()
            .and_then(Path::parent)
            .filter(|r| r.join("config.json").exists())
            .ok_or_else(|| {
                CliError::bad_run(path, "a checkpoint must lie in RUN_DIR/checkpoints/")
            })?;
        if !is_complete(path) {
            return Err(CliError::bad_run(
                path,
                format!("incomplete checkpoint: {}", incompleteness(path)),
            ));
        }
        return Ok(Resolved::Checkpoint(
            run_dir.to_path_buf(),
            path.to_path_buf(),
        ));
    }
    let root = path.join("checkpoints");
    crate::files::check_run_subdir(&root)?;
    let named = named_latest(&root);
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
    // Checkpoints were written (or `latest` names one), but none is usable.
    let damaged: Vec<String> = std::fs::read_dir(&root)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            checkpoint_order(&name)?;
            Some(format!("{name}: {}", incompleteness(&e.path())))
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
        return Ok(Resolved::Damaged(
            path.to_path_buf(),
            format!(
                "its checkpoints are damaged ({}); `{}` trains it again from the start",
                why.join("; "),
                crate::commands::quoted_command(&["rs-train", "resume", "--restart"], path)
            ),
        ));
    }
    Ok(Resolved::NotStarted(path.to_path_buf()))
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
    let state: CheckpointState = rs_agent::checkpoint::read_state_file(ckpt).map_err(cli_error)?;
    validate_state(&state).map_err(bad)?;
    Ok(state)
}

fn validate_state(s: &CheckpointState) -> Result<(), String> {
    if !(1..=FORMAT_VERSION).contains(&s.format) {
        return Err(format!(
            "checkpoint format version {} (this rs-train reads versions 1 to {FORMAT_VERSION})",
            s.format
        ));
    }
    let c = &s.config;
    crate::config::check_version(&c.exptd_version)?;
    c.validate()
        .map_err(|e| format!("its config is invalid: {e}"))?;
    let p = c.agents.len();
    let (obs, actions) = (c.env.observation_size(), c.env.num_actions());
    let sized = |what: &str, got: usize, want: usize| {
        if got == want {
            Ok(())
        } else {
            Err(format!(
                "{what} has {got} entries, the run's {p} agents need {want}"
            ))
        }
    };
    sized("driver.progress", s.learner.driver.progress.len(), p)?;
    sized("driver.envs", s.learner.driver.envs.len(), p)?;
    sized("driver.obs", s.learner.driver.obs.len(), p * obs)?;
    if let Some(e) = s
        .learner
        .driver
        .envs
        .iter()
        .find(|e| e.name() != c.env.name())
    {
        return Err(format!(
            "driver.envs holds a {} environment in a {} run",
            e.name(),
            c.env.name()
        ));
    }
    for (k, e) in s.learner.driver.envs.iter().enumerate() {
        e.check_against(&c.env)
            .map_err(|why| format!("driver.envs[{k}]: {why}"))?;
    }
    if let Some(k) = s.learner.driver.obs.iter().position(|v| !v.is_finite()) {
        return Err(format!("driver.obs[{k}] is not finite"));
    }
    let budgets = c.budgets();
    for (k, (q, budget)) in s.learner.driver.progress.iter().zip(&budgets).enumerate() {
        if q.episodes_done > *budget {
            return Err(format!(
                "driver.progress[{k}].episodes_done is {}, beyond the agent's {budget} episodes",
                q.episodes_done
            ));
        }
        if !q.episode_return.is_finite() {
            return Err(format!("driver.progress[{k}].episode_return is not finite"));
        }
    }
    let min_done = s
        .learner
        .driver
        .progress
        .iter()
        .map(|q| q.episodes_done)
        .min();
    if min_done != Some(s.min_episodes) {
        return Err(format!(
            "min_episodes is {}, but the agents' least episodes_done is {}",
            s.min_episodes,
            min_done.unwrap_or(0)
        ));
    }
    let actor = expected_shapes(p, obs, &c.hidden, actions);
    let critic = expected_shapes(p, obs, &c.hidden, 1);
    if s.learner.shapes.0 != actor || s.learner.shapes.1 != critic {
        return Err(format!(
            "parameter shapes {:?} / {:?} are not those of the config's networks {:?} / {:?}",
            s.learner.shapes.0, s.learner.shapes.1, actor, critic
        ));
    }
    for (what, adam, net) in [
        ("actor_adam", &s.learner.actor_adam, &actor),
        ("critic_adam", &s.learner.critic_adam, &critic),
    ] {
        let n: usize = net.iter().map(|d| d[1] * d[2]).sum();
        // format 1: the moments are here; from 2 on they are in optimizer.mpk
        let moments = if s.format == 1 { p * n } else { 0 };
        if adam.shapes != *net
            || adam.time.len() != p
            || adam.m.len() != moments
            || adam.v.len() != moments
        {
            return Err(format!("{what} does not match the networks"));
        }
    }
    match (&s.learner.reinforce, c.algo) {
        (None, Algo::Ac) => {}
        (Some((eps, idx)), Algo::Reinforce) => {
            sized("reinforce episodes", eps.len(), p)?;
            sized("reinforce counters", idx.len(), p)?;
        }
        (_, algo) => {
            return Err(format!(
                "the state is not that of the config's algorithm ({algo:?})"
            ));
        }
    }
    Ok(())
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
/// architecture and agents (a resumed run may have changed only its episode budget and its
/// checkpoint retention).
pub fn check_belongs(
    ckpt: &Path,
    state: &CheckpointState,
    run: &RunConfig,
) -> Result<(), CliError> {
    let c = &state.config;
    let what = if c.algo != run.algo {
        Some("algorithm")
    } else if c.env != run.env {
        Some("environment")
    } else if c.hidden != run.hidden {
        Some("network architecture")
    } else if c.agents != run.agents {
        Some("agents")
    } else if c.variant != run.variant
        || c.gamma != run.gamma
        || c.reward_scale != run.reward_scale
        || c.critic_loss != run.critic_loss
        || c.baseline != run.baseline
    {
        Some("learner settings")
    } else {
        None
    };
    match what {
        None => Ok(()),
        Some(w) => Err(CliError::bad_run(
            ckpt.join("state.json"),
            format!("checkpoint does not belong to this run's config.json (its {w} differs)"),
        )),
    }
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
    rs_agent::checkpoint::load_net(
        actor,
        ckpt.join("actor"),
        |a| &a.net,
        &state.learner.shapes.0,
        device,
    )
    .map_err(cli_error)
}

/// A learner restored from a checkpoint, ready to continue (see `rs_agent::Trainer::resume`).
pub fn load_trainer<B: AutodiffBackend>(
    ckpt: &Path,
    state: CheckpointState,
    device: &B::Device,
) -> Result<rs_agent::Trainer<B>, CliError> {
    let learner: Learner<B> = state.config.learner(device);
    rs_agent::Trainer::resume_from(ckpt, state.format, state.learner, learner, device)
        .map_err(cli_error)
}
