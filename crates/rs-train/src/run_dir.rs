//! A run directory trained, fresh or resumed ([`train`]): `metrics.csv`, progress,
//! checkpoints, Ctrl-C handling and the final evaluation around `rs_agent::Trainer`, which runs
//! the loop (itself stepping a `rs_agent::PopulationDriver`).

use crate::checkpoint;
use crate::checkpoint_eval;
use crate::config::{RunConfig, RunLearners};
use crate::error::CliError;
use crate::run_files::{EvalReport, MetricsRow, TrainSummary};
use anyhow::Context;
use burn::backend::Autodiff;
use burn::module::AutodiffModule;
use rs_agent::{AnyLearner, EpisodeRecord, Outcome, PopulationLearner, Trainer};
use rs_agent::{PopulationBackend, PopulationOps, RunOn, WithBackend};
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// How much the run prints.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// Nothing but errors (and the JSON summary with `json`).
    pub quiet: bool,
    /// Print the summary as JSON instead of a table.
    pub json: bool,
    /// Counters of a whole experiment this run is one population of (its progress display
    /// sums every population's).
    pub shared: Option<Arc<crate::progress::SharedProgress>>,
}

/// A `metrics.csv` row of agent `e.agent`'s finished episode.
fn metrics_row(config: &RunConfig, e: &EpisodeRecord) -> MetricsRow {
    let a = &config.agents[e.agent];
    MetricsRow {
        agent: e.agent,
        seed: a.seed,
        beta: a.beta,
        lr_actor: a.lr_actor,
        lr_critic: a.lr_critic,
        episode: e.episode,
        episode_return: e.episode_return,
        length: e.length,
        mean_certainty_equivalent: e.mean_certainty_equivalent,
        critic_loss: e.mean_critic_loss,
        actor_loss: e.mean_actor_loss,
    }
}

/// `rows` as CSV bytes (with the header line first when `header`).
fn csv_bytes(rows: &[MetricsRow], header: bool) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(header)
        .from_writer(Vec::new());
    if header && rows.is_empty() {
        w.write_record([
            "agent",
            "seed",
            "beta",
            "lr_actor",
            "lr_critic",
            "episode",
            "return",
            "length",
            "mean_certainty_equivalent",
            "critic_loss",
            "actor_loss",
        ])?;
    }
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
}

/// `metrics.csv`, one row per finished episode: an observer of the trainer's records. Rows
/// reach the file at least every second (and at every checkpoint), so it can be followed while
/// the run goes on. It keeps the SHA-256 of everything it holds, which each checkpoint records
/// with the length, so a resumed run continues only a file whose prefix is the one it wrote.
struct MetricsLog {
    path: std::path::PathBuf,
    file: std::io::BufWriter<std::fs::File>,
    last_flush: Instant,
    hasher: sha2::Sha256,
    written: u64,
}

/// What a checkpoint records of `metrics.csv`: its length and the SHA-256 of those bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetricsMark {
    /// The file's length.
    pub bytes: u64,
    /// The SHA-256 of its bytes, in lower-case hexadecimal.
    pub sha256: String,
}

impl MetricsLog {
    /// A new file holding only the header line.
    fn create(path: std::path::PathBuf) -> anyhow::Result<Self> {
        let mut f = crate::files::open_for_write(
            &path,
            std::fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true),
        )?;
        let header = csv_bytes(&[], true)?;
        f.write_all(&header)
            .with_context(|| format!("writing {}", path.display()))?;
        let mut log = Self::of(path, f);
        log.hashed(&header);
        Ok(log)
    }

    fn hashed(&mut self, bytes: &[u8]) {
        use sha2::Digest;
        self.hasher.update(bytes);
        self.written += bytes.len() as u64;
    }

    /// The file cut back to the `bytes` it held when checkpoint `ckpt` was taken: rows
    /// written after it are replayed by the resumed run. The first `bytes` must be those the
    /// run wrote: their SHA-256 the checkpoint's `sha256` (where it records one; an older
    /// checkpoint's prefix must at least end a row), else the file is refused as it is.
    fn reopen(
        path: std::path::PathBuf,
        bytes: u64,
        sha256: Option<&str>,
        ckpt: &Path,
    ) -> anyhow::Result<Self> {
        use sha2::Digest;
        let mut f = crate::files::open_for_write(
            &path,
            std::fs::OpenOptions::new().read(true).write(true),
        )?;
        // Only ever cut back to the checkpoint's length: a shorter file lost rows the
        // checkpoint's agents have trained past, and padding it would forge them.
        let len = f
            .metadata()
            .map_err(|e| CliError::bad_run(&path, e.to_string()))?
            .len();
        if len < bytes {
            return Err(CliError::bad_run(
                &path,
                format!(
                    "holds {len} bytes, but the checkpoint {} was taken when it held \
                     {bytes}: rows are missing, so the run cannot continue from it",
                    ckpt.display()
                ),
            )
            .into());
        }
        let prefix = crate::files::read_prefix(&mut f, bytes, &path)?;
        let refuse = |why: String| -> anyhow::Error { CliError::bad_run(&path, why).into() };
        match sha256 {
            Some(want) if format!("{:x}", sha2::Sha256::digest(&prefix)) != want => {
                return Err(refuse(format!(
                    "its first {bytes} bytes are not those the run had written when checkpoint \
                     {} was taken (their SHA-256 differs): the file was changed, so the run \
                     cannot continue from it",
                    ckpt.display()
                )));
            }
            Some(_) => {}
            None if !(prefix.starts_with(&csv_bytes(&[], true)?) && prefix.ends_with(b"\n")) => {
                return Err(refuse(format!(
                    "its first {bytes} bytes (the length checkpoint {} records) are not the \
                     header and whole rows: the file was changed, so the run cannot continue \
                     from it",
                    ckpt.display()
                )));
            }
            None => {}
        }
        f.set_len(bytes)
            .and_then(|()| std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).map(drop))
            .with_context(|| format!("truncating {}", path.display()))?;
        let mut log = Self::of(path, f);
        log.hashed(&prefix);
        Ok(log)
    }

    fn of(path: std::path::PathBuf, f: std::fs::File) -> Self {
        Self {
            path,
            file: std::io::BufWriter::new(f),
            last_flush: Instant::now(),
            hasher: <sha2::Sha256 as sha2::Digest>::new(),
            written: 0,
        }
    }

    /// Append the rows of `finished` episodes.
    fn record(&mut self, config: &RunConfig, finished: &[EpisodeRecord]) -> anyhow::Result<()> {
        let rows: Vec<MetricsRow> = finished.iter().map(|e| metrics_row(config, e)).collect();
        if !rows.is_empty() {
            let bytes = csv_bytes(&rows, false)?;
            self.file
                .write_all(&bytes)
                .with_context(|| format!("writing {}", self.path.display()))?;
            self.hashed(&bytes);
        }
        Ok(())
    }

    /// Flush when the last flush is a second old.
    fn tick(&mut self) -> anyhow::Result<()> {
        if self.last_flush.elapsed().as_secs_f64() >= 1.0 {
            self.flush()?;
        }
        Ok(())
    }

    /// Every row on disk; returns the file's length and digest (what a checkpoint records).
    fn flush(&mut self) -> anyhow::Result<MetricsMark> {
        use sha2::Digest;
        self.file
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))?;
        self.last_flush = Instant::now();
        Ok(MetricsMark {
            bytes: self.written,
            sha256: format!("{:x}", self.hasher.clone().finalize()),
        })
    }
}

/// When the next checkpoint is due: every `checkpoint_every` episodes of the slowest agent
/// (never at the end, where the final checkpoint is written anyway).
struct CheckpointSchedule {
    every: u64,
    next: u64,
}

impl CheckpointSchedule {
    fn new<B: PopulationBackend>(trainer: &Trainer<B>, every: u64) -> Self {
        Self {
            every,
            next: next_multiple(trainer.checkpoint_episodes(), every),
        }
    }

    /// Whether a checkpoint is due now, the slowest agent having completed `episodes` (the
    /// trainer's [`Trainer::checkpoint_episodes`]); the schedule moves on when it is.
    fn due<B: PopulationBackend>(&mut self, trainer: &Trainer<B>, episodes: u64) -> bool {
        let due = self.every > 0 && episodes >= self.next && !trainer.is_done();
        if due {
            self.next = next_multiple(episodes, self.every);
        }
        due
    }
}

/// Train `config` in `run_dir`, from scratch or from the checkpoint `resume_from`.
pub fn train<B: PopulationBackend>(
    run_dir: &Path,
    config: &RunConfig,
    resume_from: Option<&Path>,
    out: Output,
) -> anyhow::Result<TrainSummary> {
    let device = B::Device::default();
    let metrics_path = run_dir.join("metrics.csv");
    let budgets = config.budgets();
    let (trainer, mut metrics) = match resume_from {
        None => {
            let learner: AnyLearner<B> = config.learner(&device);
            let envs = config.agents.iter().map(|_| config.env.make()).collect();
            let log = MetricsLog::create(metrics_path)?;
            (Trainer::new(learner, envs, config.episodes)?, log)
        }
        Some(ckpt) => {
            checkpoint::mark_latest(run_dir, ckpt)?;
            let state = checkpoint::read_state(ckpt)?;
            let metrics_bytes = state.payload.metrics_bytes;
            let sha256 = state.payload.metrics_sha256.clone();
            if state.format >= 4 && sha256.is_none() {
                return Err(CliError::bad_run(
                    ckpt.join("state.json"),
                    "truncated or corrupt: missing field `metrics_sha256`",
                )
                .into());
            }
            let trainer = checkpoint::load_trainer::<B>(ckpt, state, &device)?;
            let log = MetricsLog::reopen(metrics_path, metrics_bytes, sha256.as_deref(), ckpt)?;
            (trainer, log)
        }
    };
    // Ctrl-C, SIGTERM and SIGHUP cancel the run (see `signals`).
    let mut trainer = trainer
        .with_episode_budgets(&budgets)
        .with_cancel_token(crate::signals::token());
    let was_done = resume_from.is_some() && trainer.is_done();
    let mut view = crate::progress::ProgressView::new(&trainer, &budgets, &out);
    let mut schedule = CheckpointSchedule::new(&trainer, config.checkpoint_every);
    let start = Instant::now();

    // Each batch of finished episodes goes to the metrics file, the display and the
    // checkpoint schedule.
    let outcome = trainer.run(|trainer, finished| -> anyhow::Result<()> {
        metrics.record(config, finished)?;
        // The slowest agent's count (a pass over the agents) moves only when episodes end.
        let episodes = (!finished.is_empty()).then(|| trainer.checkpoint_episodes());
        if let Some(episodes) = episodes {
            crate::fault::episode(episodes);
        }
        view.record(trainer, finished);
        metrics.tick()?;
        if episodes.is_some_and(|e| schedule.due(trainer, e)) {
            let bytes = metrics.flush()?;
            save(run_dir, config, trainer, bytes)?;
        }
        Ok(())
    });
    let outcome = outcome.map_err(|e| match e.downcast::<rs_agent::AgentError>() {
        Ok(agent) => explain(agent, config),
        Err(other) => other,
    })?;
    if outcome == Outcome::Cancelled {
        let bytes = metrics.flush()?;
        save(run_dir, config, &mut trainer, bytes)?;
        view.abandon();
        return Err(CliError::Interrupted {
            signal: crate::signals::received().unwrap_or(crate::signals::StopSignal::Interrupt),
            resume: crate::shell::quoted_command(&["rs-train", "resume"], run_dir),
        }
        .into());
    }
    let bytes = metrics.flush()?;
    // A run that was finished already keeps the checkpoint it was resumed from.
    let ckpt = match resume_from {
        Some(c) if was_done => c.to_path_buf(),
        _ => save(run_dir, config, &mut trainer, bytes)?,
    };
    view.finish();
    let train_seconds = start.elapsed().as_secs_f64();
    finish(run_dir, config, &mut trainer, &ckpt, &out, train_seconds)
}

/// After training: the final test (when the run has one), `summary.json`, and what the run
/// prints.
fn finish<B: PopulationBackend>(
    run_dir: &Path,
    config: &RunConfig,
    trainer: &mut Trainer<B>,
    ckpt: &Path,
    out: &Output,
    train_seconds: f64,
) -> anyhow::Result<TrainSummary> {
    let env_steps = trainer.total_steps();
    // Evaluate the final stochastic policies on fresh test episodes.
    let eval_start = Instant::now();
    let evaluation = if config.final_test {
        Some(final_test(run_dir, config, trainer, ckpt, out)?)
    } else {
        None
    };
    let tested = evaluation.is_some();
    let summary = TrainSummary {
        run_dir: run_dir.display().to_string(),
        env_steps,
        train_seconds,
        eval_seconds: if tested {
            eval_start.elapsed().as_secs_f64()
        } else {
            0.0
        },
        evaluation,
    };
    crate::files::write_atomic(
        &run_dir.join("summary.json"),
        &serde_json::to_vec_pretty(&summary)?,
    )?;
    if !tested {
        // an experiment's tuning population: nothing to show
        return Ok(summary);
    }
    if out.json {
        crate::outln!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !out.quiet {
        crate::outln!(
            "trained {} agents for {} episodes ({env_steps} env steps, {train_seconds:.1} s) in {}",
            config.agents.len(),
            describe_budgets(&config.budgets()),
            run_dir.display()
        );
        if let Some(e) = &summary.evaluation {
            checkpoint_eval::print_table(&e.agents, &e.pooled);
        }
    }
    Ok(summary)
}

/// Test the final stochastic policies on fresh episodes and write `eval.json`.
fn final_test<B: PopulationBackend>(
    run_dir: &Path,
    config: &RunConfig,
    trainer: &mut Trainer<B>,
    ckpt: &Path,
    out: &Output,
) -> anyhow::Result<EvalReport> {
    if !out.quiet {
        crate::errln!(
            "testing {} agents on {} episodes each…",
            config.agents.len(),
            config.eval_episodes
        );
    }
    if let Some(sh) = &out.shared {
        sh.testing.fetch_add(1, Ordering::Relaxed);
    }
    let stop = || crate::signals::token().is_cancelled();
    let returns = rs_agent::runner::evaluation::evaluate_until(
        &PopulationLearner::actor(trainer.learner_mut()).valid(),
        &config.env,
        &config.agents.iter().map(|a| a.seed).collect::<Vec<_>>(),
        config.eval_episodes,
        config.eval_seed,
        &stop,
    );
    if let Some(sh) = &out.shared {
        sh.testing.fetch_sub(1, Ordering::Relaxed);
    }
    // Stopped by a signal: training is complete in its final checkpoint; `resume` tests again.
    let Some(returns) = returns? else {
        return Err(CliError::Stopped {
            signal: crate::signals::received().unwrap_or(crate::signals::StopSignal::Interrupt),
            during: "the final test (training is complete in its last checkpoint)".into(),
            resume: Some(crate::shell::quoted_command(
                &["rs-train", "resume"],
                run_dir,
            )),
        }
        .into());
    };
    let evaluation = checkpoint_eval::report(
        config,
        &returns,
        config.eval_episodes,
        config.eval_seed,
        ckpt,
    );
    crate::files::write_atomic(
        &run_dir.join("eval.json"),
        &serde_json::to_vec_pretty(&evaluation)?,
    )?;
    Ok(evaluation)
}

/// A learner's error with the likely cause named: a non-finite loss comes from a learning
/// rate too large, physics changed to extremes, or β × reward × return beyond what
/// e^(β·return) can hold in f32 — whichever of those this run's settings make likely.
fn explain(err: rs_agent::AgentError, config: &RunConfig) -> anyhow::Error {
    if !matches!(err, rs_agent::AgentError::NonFinite { .. }) {
        return err.into();
    }
    let mut causes = Vec::new();
    let lr = config
        .agents
        .iter()
        .flat_map(|a| [a.lr_actor, a.lr_critic])
        .fold(0.0f64, f64::max);
    if lr > 1e-2 {
        causes.push(format!(
            "the learning rate {} is large (the paper uses 7e-4)",
            rs_envs::short_number(lr)
        ));
    }
    let mut paper = match config.env.name() {
        "acrobot" => rs_agent::EnvSpec::paper_acrobot(),
        _ => rs_agent::EnvSpec::paper_cartpole(),
    };
    if let Some(m) = config.env.max_episode_steps() {
        let _ = paper.set_param("max_episode_steps", f64::from(m));
    }
    if paper != config.env {
        causes.push("the physics was changed with --set".into());
    }
    let horizon = f64::from(config.env.max_episode_steps().unwrap_or(500));
    let exponent = (0..config.agents.len())
        .map(|k| (config.agents[k].beta * config.reward_scale_of(k)).abs() * horizon)
        .fold(0.0f64, f64::max);
    if exponent > 40.0 && config.critic_loss == rs_agent::CriticLoss::Paper {
        causes.push(format!(
            "|beta| x reward scale x episode length reaches {}, so e^(beta*return) overflows \
             f32 in the paper's critic loss: try --critic-loss relative or a smaller \
             --reward-scale",
            rs_envs::short_number(exponent.round())
        ));
    }
    let hint = if causes.is_empty() {
        "no setting of this run stands out (learning rate, physics and beta x reward scale \
         are ordinary)"
            .to_string()
    } else {
        format!("likely cause: {}", causes.join("; "))
    };
    match err {
        rs_agent::AgentError::NonFinite {
            agent,
            episode,
            step,
            critic_loss,
            actor_loss,
        } => CliError::Diverged {
            agent,
            message: format!(
                "non-finite loss for agent {agent} in episode {episode} at step {step} \
                 (critic loss {critic_loss}, actor loss {actor_loss}); {hint}"
            ),
        }
        .into(),
        other => other.into(),
    }
}

/// "2000", or "2000 to 5000" when the agents' budgets differ.
fn describe_budgets(budgets: &[u64]) -> String {
    let lo = budgets.iter().min().copied().unwrap_or(0);
    let hi = budgets.iter().max().copied().unwrap_or(0);
    if lo == hi {
        lo.to_string()
    } else {
        format!("{lo} to {hi}")
    }
}

fn next_multiple(x: u64, every: u64) -> u64 {
    x.checked_div(every)
        .map_or(u64::MAX, |q| (q + 1).saturating_mul(every))
}

fn save<B: PopulationBackend>(
    run_dir: &Path,
    config: &RunConfig,
    trainer: &mut Trainer<B>,
    metrics: MetricsMark,
) -> anyhow::Result<std::path::PathBuf> {
    let state = trainer.snapshot()?;
    checkpoint::save(run_dir, config, trainer.learner_mut(), state, metrics)
}

/// Train `config` in `run_dir` on its backend, afresh or from the checkpoint `resume`.
pub fn train_on(
    run_dir: &Path,
    config: &RunConfig,
    resume: Option<&Path>,
    out: Output,
) -> anyhow::Result<()> {
    config.backend.run(Train {
        run_dir,
        config,
        resume,
        out,
    })?;
    Ok(())
}

/// [`crate::run_dir::train`] on the backend a name picks, with autodiff.
struct Train<'a> {
    run_dir: &'a Path,
    config: &'a RunConfig,
    resume: Option<&'a Path>,
    out: Output,
}

impl WithBackend for Train<'_> {
    type Output = anyhow::Result<()>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        crate::run_dir::train::<Autodiff<B>>(self.run_dir, self.config, self.resume, self.out)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
