//! Reading a checkpoint back: every file checked before Burn sees it (digest, structure,
//! shapes, finite values), the networks and Adam's moments loaded into a learner, the saved
//! environments restored, a checkpoint found from a run or store directory.

use super::*;

/// Read a checkpoint's `.mpk` file and check it before Burn sees it: its SHA-256 against
/// `digest` (where the checkpoint records one), its structure, and each tensor's element type
/// and length ([`mpk::check_f32_tensors`], values finite when `finite`). Returns the tensors'
/// shapes in file order.
fn checked_record(
    path: &Path,
    digest: Option<&str>,
    finite: bool,
    what: &str,
) -> Result<Vec<Vec<usize>>, CheckpointError> {
    let bad = |r: String| invalid(path, r);
    let bytes = atomic::read_file(path, NETWORK_LIMIT)?;
    if let Some(want) = digest
        && atomic::digest(&bytes) != want
    {
        return Err(bad(
            "its SHA-256 is not the one state.json records: a file of another checkpoint, or \
             damaged"
                .into(),
        ));
    }
    let entries = mpk::tensors(&bytes)
        .map_err(|e| bad(format!("cannot read: not a complete {what} record ({e})")))?;
    mpk::check_f32_tensors(&bytes, &entries, finite)
        .map_err(|e| bad(format!("cannot read: {e}")))?;
    Ok(entries.into_iter().map(|t| t.shape).collect())
}

/// Load a saved network into `module`'s architecture, refusing a file of another shape. The
/// file is checked (its digest where one is given, its structure, every tensor's shape, type,
/// length and finite values) before Burn reads it, so a truncated, corrupt or foreign file, or
/// one of another depth, is an error rather than a panic inside Burn or a silent evaluation.
pub fn load_net<B: Backend, M: Module<B>>(
    module: M,
    file: PathBuf,
    nets: impl Fn(&M) -> &PopulationMlp<B>,
    expected: &[[usize; 3]],
    digest: Option<&str>,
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
    let in_file = checked_record(&mpk, digest, true, "network")?;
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
    format: u32,
    state: &LearnerState,
    device: &B::Device,
) -> Result<[Vec<f32>; 4], CheckpointError> {
    let path = dir.join(OPTIMIZER_FILE);
    let bad = |r: String| invalid(&path, r);
    let p = state.driver.progress.len();
    let n = |shapes: &[[usize; 3]]| shapes.iter().map(|d| d[1] * d[2]).sum::<usize>();
    let (na, nc) = (n(&state.shapes.0), n(&state.shapes.1));
    let digest = state
        .digest_of(format, OPTIMIZER_FILE)
        .map_err(|e| invalid(&dir.join(STATE_FILE), e))?;
    let in_file = checked_record(&path, digest, false, "optimizer")?;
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
/// networks, Adam's moments and step counts, the learner's own state.
pub fn read_learner<B: PopulationBackend, L: CheckpointLearner<B>>(
    dir: &Path,
    format: u32,
    state: &LearnerState,
    mut learner: L,
    device: &B::Device,
) -> Result<L, CheckpointError> {
    let bad = |r: String| invalid(&dir.join(STATE_FILE), r);
    if !(1..=FORMAT_VERSION).contains(&format) {
        return Err(CheckpointError::Version {
            path: dir.join(STATE_FILE),
            found: format,
        });
    }
    let p = learner.agents().len();
    if state.driver.envs.len() != p || state.driver.progress.len() != p {
        return Err(bad(format!(
            "the checkpoint holds {} agents, the learner {p}",
            state.driver.progress.len()
        )));
    }
    state.driver.check_counters().map_err(bad)?;
    let obs_size = state.shapes.0.first().map_or(0, |d| d[1]);
    if state.driver.obs.len() != p * obs_size {
        return Err(bad(format!(
            "driver.obs has {} values, {p} agents of {obs_size} observations need {}",
            state.driver.obs.len(),
            p * obs_size
        )));
    }
    learner
        .restore_state(state.learner_state.as_ref())
        .map_err(bad)?;
    let digest = |file: &str| state.digest_of(format, file).map_err(&bad);
    let (actor_digest, critic_digest) = (digest(NETWORK_FILES[0])?, digest(NETWORK_FILES[1])?);
    let (actor, critic, actor_opt, critic_opt) = learner.networks_mut();
    *actor = load_net(
        actor.clone(),
        dir.join("actor"),
        |a| &a.net,
        &state.shapes.0,
        actor_digest,
        device,
    )?;
    *critic = load_net(
        critic.clone(),
        dir.join("critic"),
        |c| &c.net,
        &state.shapes.1,
        critic_digest,
        device,
    )?;
    let (mut actor_adam, mut critic_adam) = (state.actor_adam.clone(), state.critic_adam.clone());
    if format >= 2 {
        let [am, av, cm, cv] = load_moments::<B::InnerBackend>(dir, format, state, device)?;
        (actor_adam.m, actor_adam.v, critic_adam.m, critic_adam.v) = (am, av, cm, cv);
    }
    actor_opt.restore(&actor_adam).map_err(bad)?;
    critic_opt.restore(&critic_adam).map_err(bad)?;
    Ok(learner)
}

/// Restore each saved environment of `state` into `envs` (fresh environments of the run's
/// settings, agent k's in `envs[k]`), refusing one of another kind or other constants.
pub fn restore_envs(
    dir: &Path,
    state: &DriverState,
    envs: &mut [Box<dyn rs_envs::Env + Send>],
) -> Result<(), CheckpointError> {
    if envs.len() != state.envs.len() {
        return Err(invalid(
            &dir.join(STATE_FILE),
            format!(
                "the checkpoint holds {} environments, {} were given",
                state.envs.len(),
                envs.len()
            ),
        ));
    }
    for (agent, (env, saved)) in envs.iter_mut().zip(&state.envs).enumerate() {
        env.restore(saved.clone())
            .map_err(|source| CheckpointError::Env {
                path: dir.join(STATE_FILE),
                agent,
                source,
            })?;
    }
    Ok(())
}

/// The checkpoint `path` names, by any of the paths a user would give: a checkpoint directory
/// (it holds `state.json`), a [`CheckpointStore`]'s directory or its `latest` file (the store's
/// newest complete checkpoint), or a run directory of `rs-train` (its `checkpoints/` store).
/// `Err` says what the path holds instead.
pub fn find_checkpoint(path: &Path) -> Result<PathBuf, CheckpointError> {
    if path.join(STATE_FILE).exists() {
        return Ok(path.to_path_buf());
    }
    let store_of = |root: &Path| {
        let store = CheckpointStore::new(root);
        store.latest()
    };
    let found = if path.file_name().is_some_and(|n| n == "latest") && path.is_file() {
        path.parent().and_then(store_of)
    } else if path.join("checkpoints").is_dir() {
        store_of(&path.join("checkpoints"))
    } else if path.is_dir() {
        store_of(path)
    } else {
        None
    };
    found.ok_or_else(|| {
        invalid(
            path,
            if path.exists() {
                format!(
                    "holds no checkpoint: give a checkpoint directory (with {STATE_FILE}), a \
                     checkpoint store (with `latest`), or a run directory (with checkpoints/)"
                )
            } else {
                "does not exist".to_string()
            },
        )
    })
}

/// Read and parse `dir/state.json` as `T` (a [`CheckpointFile`] of the caller's payload).
pub fn read_state_file<T: serde::de::DeserializeOwned>(dir: &Path) -> Result<T, CheckpointError> {
    let path = dir.join(STATE_FILE);
    let bytes = atomic::read_file(&path, STATE_LIMIT)?;
    serde_json::from_slice(&bytes).map_err(|e| invalid(&path, format!("truncated or corrupt: {e}")))
}

/// The learner settings saved in the checkpoint `dir` (none for formats 1 and 2).
pub fn saved_settings(dir: &Path) -> Result<Option<LearnerSettings>, CheckpointError> {
    let file: CheckpointFile = read_state_file(dir)?;
    Ok(file.settings)
}
