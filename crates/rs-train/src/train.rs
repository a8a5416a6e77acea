//! Training (fresh or resumed): the population loop, `metrics.csv`, progress, checkpoints,
//! Ctrl-C handling, and the final evaluation.

use crate::checkpoint::{self, Learner};
use crate::config::RunConfig;
use crate::error::CliError;
use crate::eval;
use anyhow::Context;
use burn::module::AutodiffModule;
use burn::tensor::backend::AutodiffBackend;
use indicatif::{ProgressBar, ProgressStyle};
use rs_agent::{EpisodeRecord, PopulationDriver, PopulationLearner};
use std::collections::VecDeque;
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by the Ctrl-C handler; the loop checkpoints and stops when it sees it.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// How much the run prints.
#[derive(Debug, Clone, Copy, Default)]
pub struct Output {
    /// Nothing but errors (and the JSON summary with `json`).
    pub quiet: bool,
    /// Print the summary as JSON instead of a table.
    pub json: bool,
}

/// What a finished training reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainSummary {
    /// The run directory.
    pub run_dir: String,
    /// Environment steps, all agents together.
    pub env_steps: u64,
    /// Wall-clock seconds of this invocation's training.
    pub train_seconds: f64,
    /// Wall-clock seconds of the final evaluation.
    pub eval_seconds: f64,
    /// Evaluation of the final policies.
    pub evaluation: eval::EvalReport,
}

const HEADER: &str = "agent,seed,beta,lr_actor,lr_critic,episode,return,length,mean_certainty_equivalent,critic_loss,actor_loss\n";

fn metrics_row(config: &RunConfig, e: &EpisodeRecord) -> String {
    let a = &config.agents[e.agent];
    format!(
        "{},{},{},{},{},{},{},{},{},{},{}\n",
        e.agent,
        a.seed,
        a.beta,
        a.lr_actor,
        a.lr_critic,
        e.episode,
        e.episode_return,
        e.length,
        e.mean_certainty_equivalent,
        e.mean_critic_loss,
        e.mean_actor_loss
    )
}

/// Train `config` in `run_dir`, from scratch or from the checkpoint `resume_from`.
pub fn run<B: AutodiffBackend>(
    run_dir: &Path,
    config: &RunConfig,
    resume_from: Option<&Path>,
    out: Output,
) -> anyhow::Result<TrainSummary> {
    let device = B::Device::default();
    let metrics_path = run_dir.join("metrics.csv");
    let budgets = config.budgets();
    let (mut driver, metrics) = match resume_from {
        None => {
            let learner = Learner::<B>::new(config, &device);
            let envs = config.agents.iter().map(|_| config.env.make()).collect();
            let mut f = std::fs::File::create(&metrics_path)
                .with_context(|| format!("creating {}", metrics_path.display()))?;
            f.write_all(HEADER.as_bytes())?;
            let mut driver = PopulationDriver::new(learner, envs, config.episodes);
            driver.set_episode_budgets(&budgets);
            (driver, f)
        }
        Some(ckpt) => {
            let state = checkpoint::read_state(ckpt)?;
            let learner = checkpoint::load_learner::<B>(ckpt, &state, &device)?;
            let mut driver = PopulationDriver::from_state(learner, state.driver);
            driver.set_episode_budgets(&budgets);
            // Rows written after the checkpoint are replayed by the resumed run.
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(&metrics_path)
                .map_err(|e| CliError::BadRun {
                    path: metrics_path.clone(),
                    reason: e.to_string(),
                })?;
            f.set_len(state.metrics_bytes)?;
            let mut f = f;
            std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0))?;
            (driver, f)
        }
    };
    // Rows reach the file at least every second (and at every checkpoint), so metrics.csv
    // can be followed while the run goes on.
    let mut metrics = std::io::BufWriter::new(metrics);
    let mut last_flush = Instant::now();

    let total: u64 = budgets.iter().sum();
    let done_now = |d: &PopulationDriver<B, Learner<B>>| -> u64 {
        d.progress()
            .iter()
            .zip(&budgets)
            .map(|(q, &b)| q.episodes_done.min(b))
            .sum()
    };
    let tty = std::io::stderr().is_terminal();
    let bar = if out.quiet || !tty {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(total);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:30} {pos}/{len} episodes  {msg}  [{elapsed_precise} < {eta_precise}]",
            )
            .expect("valid template"),
        );
        b
    };
    bar.set_position(done_now(&driver));
    let start = Instant::now();
    let steps_at_start: u64 = driver.progress().iter().map(|q| q.total_steps).sum();
    let mut recent: VecDeque<f64> = VecDeque::with_capacity(100);
    let mut next_checkpoint = next_multiple(min_episodes(&driver), config.checkpoint_every);
    let mut last_line = Instant::now();

    while !driver.is_done() {
        if INTERRUPTED.load(Ordering::SeqCst) {
            metrics.flush()?;
            let bytes = metrics.get_ref().metadata()?.len();
            save(run_dir, config, &mut driver, bytes)?;
            bar.abandon();
            return Err(CliError::Interrupted {
                resume: format!("rs-train resume {}", run_dir.display()),
            }
            .into());
        }
        let (finished, _) = driver.step()?;
        for e in &finished {
            metrics.write_all(metrics_row(config, e).as_bytes())?;
            if recent.len() == 100 {
                recent.pop_front();
            }
            recent.push_back(e.episode_return);
        }
        if !finished.is_empty() {
            bar.set_position(done_now(&driver));
            let steps: u64 = driver.progress().iter().map(|q| q.total_steps).sum();
            let rate = (steps - steps_at_start) as f64 / start.elapsed().as_secs_f64().max(1e-9);
            let avg = recent.iter().sum::<f64>() / recent.len().max(1) as f64;
            bar.set_message(format!("avg100 {avg:8.2}  {rate:9.0} steps/s"));
            if !out.quiet && !tty && last_line.elapsed().as_secs_f64() >= 10.0 {
                eprintln!(
                    "episodes {}/{total}  avg100 {avg:.2}  {rate:.0} steps/s",
                    done_now(&driver)
                );
                last_line = Instant::now();
            }
        }
        if last_flush.elapsed().as_secs_f64() >= 1.0 {
            metrics.flush()?;
            last_flush = Instant::now();
        }
        if config.checkpoint_every > 0
            && min_episodes(&driver) >= next_checkpoint
            && !driver.is_done()
        {
            metrics.flush()?;
            save(
                run_dir,
                config,
                &mut driver,
                metrics.get_ref().metadata()?.len(),
            )?;
            next_checkpoint = next_multiple(min_episodes(&driver), config.checkpoint_every);
        }
    }
    metrics.flush()?;
    let ckpt = save(
        run_dir,
        config,
        &mut driver,
        metrics.get_ref().metadata()?.len(),
    )?;
    bar.finish_and_clear();
    let train_seconds = start.elapsed().as_secs_f64();
    let env_steps: u64 = driver.progress().iter().map(|q| q.total_steps).sum();

    // Evaluate the final stochastic policies on fresh test episodes.
    let eval_start = Instant::now();
    let returns = rs_agent::evaluation::evaluate(
        &PopulationLearner::actor(driver.learner()).valid(),
        &config.env,
        &config.agents.iter().map(|a| a.seed).collect::<Vec<_>>(),
        config.eval_episodes,
        config.eval_seed,
    )?;
    let evaluation = eval::report(
        config,
        &returns,
        config.eval_episodes,
        config.eval_seed,
        &ckpt,
    );
    checkpoint::write_atomic(
        &run_dir.join("eval.json"),
        &serde_json::to_vec_pretty(&evaluation)?,
    )?;
    let summary = TrainSummary {
        run_dir: run_dir.display().to_string(),
        env_steps,
        train_seconds,
        eval_seconds: eval_start.elapsed().as_secs_f64(),
        evaluation,
    };
    checkpoint::write_atomic(
        &run_dir.join("summary.json"),
        &serde_json::to_vec_pretty(&summary)?,
    )?;
    if out.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !out.quiet {
        println!(
            "trained {} agents for {} episodes ({env_steps} env steps, {train_seconds:.1} s) in {}",
            config.agents.len(),
            describe_budgets(&budgets),
            run_dir.display()
        );
        eval::print_table(&summary.evaluation.agents, &summary.evaluation.pooled);
    }
    Ok(summary)
}

/// Episodes done by the slowest agent still in training (checkpoints follow it).
fn min_episodes<B: AutodiffBackend>(d: &PopulationDriver<B, Learner<B>>) -> u64 {
    let p = d.progress();
    p.iter()
        .filter(|q| q.active())
        .map(|q| q.episodes_done)
        .min()
        .or_else(|| p.iter().map(|q| q.episodes_done).max())
        .unwrap_or(0)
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

fn save<B: AutodiffBackend>(
    run_dir: &Path,
    config: &RunConfig,
    driver: &mut PopulationDriver<B, Learner<B>>,
    metrics_bytes: u64,
) -> anyhow::Result<std::path::PathBuf> {
    let state = driver
        .snapshot()
        .expect("the built-in environments can always be saved");
    checkpoint::save(run_dir, config, driver.learner(), state, metrics_bytes)
}
