//! Flags and commands of `rs-train`.

use crate::checkpoint;
use crate::config::{Algo, BackendKind, RunConfig};
use crate::error::CliError;
use crate::eval::{self, Sweep};
use crate::train::{self, Output};
use anyhow::Context;
use burn::backend::{Autodiff, Flex, NdArray};
use clap::{Args, Parser, Subcommand, ValueEnum};
use rs_agent::{AgentSpec, CriticLoss, CriticSpace, EnvSpec, SignRule, TerminalValue, Variant};
use std::path::{Path, PathBuf};

/// Risk-sensitive RL with the exponential criterion: reproduce "Exponential TD Learning"
/// (Noorani, Mavridis, Baras).
///
/// Without a command, `rs-train` trains (`rs-train --env acrobot --beta 0.1`). Every
/// combination of --seeds × --beta × --lr is one agent; all agents train together as one
/// population on one backend.
#[derive(Parser, Debug)]
#[command(name = "rs-train", version, args_conflicts_with_subcommands = true)]
pub struct Cli {
    /// Command (default: train).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Training flags (when no command is given).
    #[command(flatten)]
    pub train: TrainArgs,
}

/// The commands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train a population (the default command).
    Train(TrainArgs),
    /// Evaluate a run's latest checkpoint, or a given checkpoint.
    Eval(EvalArgs),
    /// Continue a run from its latest checkpoint.
    Resume(ResumeArgs),
    /// Describe what a checkpoint holds.
    Info(InfoArgs),
    /// Train a preset of the paper's experiments (§IV), or one shard of it.
    Experiment(ExperimentArgs),
    /// Merge an experiment's shards and write report.md, report.json and the plots.
    Report(ReportArgs),
}

/// Flags of `report`.
#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// Experiment directories: one, or every shard of one experiment.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory (default: `report` inside the first directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Test episodes per agent under each perturbed physical constant.
    #[arg(long, default_value_t = 1000)]
    pub perturb_episodes: usize,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Flags of `experiment`.
#[derive(Args, Debug, Clone)]
pub struct ExperimentArgs {
    /// Preset: fig1, fig2, fig3, fig4, ablation, or all.
    pub preset: String,
    /// Number of seeds (0..N).
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Learning-rate grid.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1e-4,3e-4,5e-4,7e-4,1e-3"
    )]
    pub lrs: Vec<f64>,
    /// Output directory (one run directory per population inside).
    #[arg(long, default_value = "runs/experiment")]
    pub out: PathBuf,
    /// Run only shard I of N of the job list (e.g. `--shard 2/8` in a Slurm array).
    #[arg(long)]
    pub shard: Option<crate::experiment::Shard>,
    /// Burn backend (flex: the fastest CPU backend for these small networks).
    #[arg(long, value_enum, default_value = "flex")]
    pub backend: BackendKind,
    /// Override every preset's training episodes (for quick trials).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Test episodes per agent.
    #[arg(long, default_value_t = 1000)]
    pub eval_episodes: usize,
    /// Populations trained at once, one thread each (default: the machine's CPUs). Results
    /// do not depend on it: every population is its own computation.
    #[arg(long)]
    pub workers: Option<usize>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// The environments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EnvName {
    /// Cart-Pole (Gymnasium CartPole-v1 dynamics).
    Cartpole,
    /// Acrobot (Gymnasium Acrobot-v1 dynamics).
    Acrobot,
}

/// Named sets of the variant switches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum VariantName {
    /// The mathematics (spec §2).
    Default,
    /// The published code: V̄(terminal) = 0, |β| sign rule, γ^t weights, linear critic.
    Authors,
}

/// Flags of `train`.
#[derive(Args, Debug, Clone)]
pub struct TrainArgs {
    /// Environment (episodes capped by --max-steps, 200 in the paper).
    #[arg(long, value_enum, default_value = "cartpole")]
    pub env: EnvName,
    /// Learner: TD actor-critic (eq. 19; eq. 9 when β = 0) or risk-sensitive REINFORCE (eq. 14).
    #[arg(long, value_enum, default_value = "ac")]
    pub algo: Algo,
    /// Risk parameter(s) β, comma-separated for a population (β < 0 risk-averse, 0 neutral).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "0"
    )]
    pub beta: Vec<f64>,
    /// Seeds: a range `0..10` (end exclusive) or a list `0,3,7`.
    #[arg(long, default_value = "0")]
    pub seeds: String,
    /// Learning rate(s) of actor and critic, comma-separated for a grid (paper: 7e-4).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "7e-4"
    )]
    pub lr: Vec<f64>,
    /// Actor learning rate (overrides --lr).
    #[arg(long, allow_negative_numbers = true)]
    pub lr_actor: Option<f64>,
    /// Critic learning rate (overrides --lr).
    #[arg(long, allow_negative_numbers = true)]
    pub lr_critic: Option<f64>,
    /// Discount factor γ, in (0, 1].
    #[arg(long, default_value_t = 0.99, allow_negative_numbers = true)]
    pub gamma: f64,
    /// Hidden layer sizes, e.g. `64` or `64,64` [default: 16 for Cart-Pole, 64 for Acrobot].
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// Training episodes per agent (paper §IV: 2000).
    #[arg(long, default_value_t = 2000)]
    pub episodes: u64,
    /// Episode time limit in steps (paper §IV: 200).
    #[arg(long, default_value_t = 200)]
    pub max_steps: u32,
    /// Variant of the learner: the mathematics or the published code's behaviour.
    #[arg(long, value_enum, default_value = "default")]
    pub variant: VariantName,
    /// Override the variant's terminal value V̄(terminal): one (mathematics) or zero (authors).
    #[arg(long, value_enum)]
    pub terminal: Option<TerminalArg>,
    /// Override the variant's actor sign rule: beta (mathematics) or abs-beta (authors).
    #[arg(long, value_enum)]
    pub sign: Option<SignArg>,
    /// Override the variant's γ^t loss weighting (true: authors).
    #[arg(long)]
    pub discount_weighting: Option<bool>,
    /// Override the variant's critic space: log (mathematics) or linear (authors).
    #[arg(long, value_enum)]
    pub critic_space: Option<SpaceArg>,
    /// Exponential critic loss: the paper's J_r or the relative form for large |β|·|R|.
    #[arg(long, value_enum, default_value = "paper")]
    pub critic_loss: LossArg,
    /// Multiply rewards by this before learning (reported returns are unscaled).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub reward_scale: f64,
    /// REINFORCE: subtract a learned critic baseline.
    #[arg(long)]
    pub baseline: bool,
    /// Burn backend.
    #[arg(long, value_enum, default_value = "ndarray")]
    pub backend: BackendKind,
    /// Run directory [default: runs/<env>-<algo>-b<β>-<timestamp>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write a checkpoint every N episodes (of the slowest agent); 0 = only the final one.
    #[arg(long, default_value_t = 500)]
    pub checkpoint_every: u64,
    /// Test episodes after training (paper §IV: 1000).
    #[arg(long, default_value_t = 1000)]
    pub eval_episodes: usize,
    /// Seed of the test episodes.
    #[arg(long, default_value_t = 12_345)]
    pub eval_seed: u64,
    /// Change an environment constant for training, e.g. `--set length=0.8` (repeatable).
    #[arg(long = "set", value_parser = eval::parse_set)]
    pub sets: Vec<(String, f64)>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `--terminal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TerminalArg {
    /// V̄(terminal) = 1.
    One,
    /// V̄(terminal) = 0.
    Zero,
}

/// `--sign`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SignArg {
    /// β.
    Beta,
    /// |β| with the authors' negation rule.
    AbsBeta,
}

/// `--critic-space`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SpaceArg {
    /// u = ln V̄.
    Log,
    /// V̄ itself.
    Linear,
}

/// `--critic-loss`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossArg {
    /// (e^τ − e^u)².
    Paper,
    /// (e^{τ−sg(u)} − e^{u−sg(u)})².
    Relative,
}

/// Flags of `eval`.
#[derive(Args, Debug, Clone)]
pub struct EvalArgs {
    /// A run directory (its latest checkpoint) or a checkpoint directory.
    pub path: PathBuf,
    /// Test episodes per agent.
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// Seed of the test episodes [default: the run's --eval-seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Change an environment constant, e.g. `--set length=0.8` (repeatable).
    #[arg(long = "set", value_parser = eval::parse_set)]
    pub sets: Vec<(String, f64)>,
    /// Sweep one constant, e.g. `--perturb length=0.2:0.8:0.1`; one row per value.
    #[arg(long, value_parser = eval::parse_sweep)]
    pub perturb: Option<Sweep>,
    /// Backend to evaluate on [default: the one the run trained on].
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Flags of `resume`.
#[derive(Args, Debug, Clone)]
pub struct ResumeArgs {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Train to this many episodes per agent [default: the run's].
    #[arg(long)]
    pub episodes: Option<u64>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Flags of `info`.
#[derive(Args, Debug, Clone)]
pub struct InfoArgs {
    /// A run directory or a checkpoint directory.
    pub path: PathBuf,
}

/// Parse `--seeds`: `a..b` (end exclusive) or a comma-separated list.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, CliError> {
    let bad = || {
        CliError::Usage(format!(
            "--seeds: expected a range like 0..10 or a list like 0,3,7, got '{s}'"
        ))
    };
    if let Some((a, b)) = s.split_once("..") {
        let a: u64 = a.trim().parse().map_err(|_| bad())?;
        let b: u64 = b.trim().parse().map_err(|_| bad())?;
        if a >= b {
            return Err(bad());
        }
        return Ok((a..b).collect());
    }
    s.split(',')
        .map(|x| x.trim().parse().map_err(|_| bad()))
        .collect()
}

impl TrainArgs {
    /// The resolved run configuration.
    pub fn config(&self) -> Result<RunConfig, CliError> {
        let (mut env, default_hidden) = match self.env {
            EnvName::Cartpole => (EnvSpec::paper_cartpole(), 16),
            EnvName::Acrobot => (EnvSpec::paper_acrobot(), 64),
        };
        if self.max_steps == 0 {
            return Err(CliError::Usage("--max-steps must be at least 1".into()));
        }
        env.set_param("max_episode_steps", f64::from(self.max_steps))
            .map_err(|e| CliError::Usage(e.to_string()))?;
        eval::apply_sets(&mut env, &self.sets)?;
        let mut variant = match self.variant {
            VariantName::Default => Variant::default(),
            VariantName::Authors => Variant::authors(),
        };
        if let Some(t) = self.terminal {
            variant.terminal = match t {
                TerminalArg::One => TerminalValue::One,
                TerminalArg::Zero => TerminalValue::Zero,
            };
        }
        if let Some(s) = self.sign {
            variant.sign = match s {
                SignArg::Beta => SignRule::Beta,
                SignArg::AbsBeta => SignRule::AbsBeta,
            };
        }
        if let Some(w) = self.discount_weighting {
            variant.discount_weighting = w;
        }
        if let Some(c) = self.critic_space {
            variant.critic_space = match c {
                SpaceArg::Log => CriticSpace::Log,
                SpaceArg::Linear => CriticSpace::Linear,
            };
        }
        let seeds = parse_seeds(&self.seeds)?;
        let mut agents = Vec::new();
        for &seed in &seeds {
            for &beta in &self.beta {
                for &lr in &self.lr {
                    agents.push(AgentSpec {
                        lr_actor: self.lr_actor.unwrap_or(lr),
                        lr_critic: self.lr_critic.unwrap_or(lr),
                        ..AgentSpec::new(seed, beta, lr)
                    });
                }
            }
        }
        let config = RunConfig {
            exptd_version: env!("CARGO_PKG_VERSION").to_string(),
            env,
            algo: self.algo,
            agents,
            hidden: self.hidden.clone().unwrap_or(vec![default_hidden]),
            gamma: self.gamma,
            episodes: self.episodes,
            reward_scale: self.reward_scale,
            critic_loss: match self.critic_loss {
                LossArg::Paper => CriticLoss::Paper,
                LossArg::Relative => CriticLoss::Relative,
            },
            variant,
            baseline: self.baseline,
            backend: self.backend,
            checkpoint_every: self.checkpoint_every,
            eval_episodes: self.eval_episodes,
            eval_seed: self.eval_seed,
        };
        config.validate()?;
        Ok(config)
    }
}

/// `YYYYMMDD-HHMMSS` in UTC, from the system clock.
fn timestamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Prepare a fresh run directory, refusing to overwrite anything.
fn new_run_dir(args: &TrainArgs, config: &RunConfig) -> Result<PathBuf, CliError> {
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => {
            let betas: Vec<String> = args.beta.iter().map(|b| b.to_string()).collect();
            let algo = match config.algo {
                Algo::Ac => "ac",
                Algo::Reinforce => "reinforce",
            };
            PathBuf::from("runs").join(format!(
                "{}-{algo}-b{}-{}",
                config.env.name(),
                betas.join("_"),
                timestamp()
            ))
        }
    };
    if dir.exists() {
        let is_run = dir.join("config.json").exists();
        let empty = std::fs::read_dir(&dir)
            .map(|mut d| d.next().is_none())
            .unwrap_or(false);
        if is_run {
            return Err(CliError::Usage(format!(
                "{} is already a run directory; continue it with `rs-train resume {}` or choose another --out",
                dir.display(),
                dir.display()
            )));
        }
        if !empty {
            return Err(CliError::Usage(format!(
                "--out {} exists and is not a run directory; refusing to overwrite it",
                dir.display()
            )));
        }
    }
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", dir.display())))?;
    Ok(dir)
}

fn install_ctrlc() {
    // A second installation (tests calling dispatch twice) is harmless to ignore.
    let _ =
        ctrlc::set_handler(|| train::INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst));
}

fn train_on(
    run_dir: &Path,
    config: &RunConfig,
    resume: Option<&Path>,
    out: Output,
) -> anyhow::Result<()> {
    match config.backend {
        BackendKind::Ndarray => train::run::<Autodiff<NdArray<f32>>>(run_dir, config, resume, out)?,
        BackendKind::Flex => train::run::<Autodiff<Flex>>(run_dir, config, resume, out)?,
        #[cfg(feature = "wgpu")]
        BackendKind::Wgpu => {
            train::run::<Autodiff<burn::backend::Wgpu>>(run_dir, config, resume, out)?
        }
    };
    Ok(())
}

/// Run a parsed command line.
pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => train_cmd(&cli.train),
        Some(Command::Train(args)) => train_cmd(&args),
        Some(Command::Eval(args)) => eval_cmd(&args),
        Some(Command::Resume(args)) => resume_cmd(&args),
        Some(Command::Info(args)) => info_cmd(&args),
        Some(Command::Experiment(args)) => experiment_cmd(&args),
        Some(Command::Report(args)) => crate::report::run(&crate::report::ReportOptions {
            out: args
                .out
                .clone()
                .unwrap_or_else(|| args.dirs[0].join("report")),
            dirs: args.dirs,
            perturb_episodes: args.perturb_episodes,
            quiet: args.quiet,
        }),
    }
}

/// The run configuration of one population of experiment jobs.
fn population_config(
    jobs: &[crate::experiment::Job],
    args: &ExperimentArgs,
) -> Result<RunConfig, CliError> {
    use crate::experiment::ExperimentEnv;
    let s = &jobs[0].setup;
    let (env, hidden) = match s.env {
        ExperimentEnv::Cartpole => (EnvSpec::paper_cartpole(), 16),
        ExperimentEnv::Acrobot => (EnvSpec::paper_acrobot(), 64),
    };
    let config = RunConfig {
        exptd_version: env!("CARGO_PKG_VERSION").to_string(),
        env,
        algo: s.algo,
        // The first job's settings are the run's; an agent whose job differs carries its own.
        agents: jobs
            .iter()
            .map(|j| {
                let t = &j.setup;
                AgentSpec {
                    variant: (t.variant != s.variant).then_some(t.variant),
                    reward_scale: (t.reward_scale != s.reward_scale).then_some(t.reward_scale),
                    episodes: (args.episodes.is_none() && t.episodes != s.episodes)
                        .then_some(t.episodes),
                    ..AgentSpec::new(j.seed, t.beta, j.lr)
                }
            })
            .collect(),
        hidden: vec![hidden],
        gamma: 0.99,
        episodes: args.episodes.unwrap_or(s.episodes),
        reward_scale: s.reward_scale,
        critic_loss: CriticLoss::Paper,
        variant: s.variant,
        baseline: false,
        backend: args.backend,
        checkpoint_every: 500,
        eval_episodes: args.eval_episodes,
        eval_seed: 12_345,
    };
    config.validate()?;
    Ok(config)
}

fn experiment_cmd(args: &ExperimentArgs) -> anyhow::Result<()> {
    use crate::experiment::{self, Manifest, Plan, PopulationEntry, Preset};
    let presets: Vec<Preset> = if args.preset == "all" {
        Preset::ALL.to_vec()
    } else {
        vec![Preset::from_str(&args.preset, true).map_err(|_| {
            CliError::Usage(format!(
                "unknown preset '{}': fig1, fig2, fig3, fig4, ablation or all",
                args.preset
            ))
        })?]
    };
    if args.seeds == 0 || args.lrs.is_empty() {
        return Err(CliError::Usage("--seeds and --lrs must not be empty".into()).into());
    }
    if let Some(bad) = args.lrs.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
        return Err(
            CliError::Usage(format!("--lrs: {bad} is not a positive learning rate")).into(),
        );
    }
    if args.workers == Some(0) {
        return Err(CliError::Usage("--workers must be at least 1".into()).into());
    }
    if args.episodes == Some(0) || args.eval_episodes == 0 {
        return Err(
            CliError::Usage("--episodes and --eval-episodes must be at least 1".into()).into(),
        );
    }
    let plan = Plan {
        presets,
        seeds: (0..args.seeds).collect(),
        lrs: args.lrs.clone(),
        episodes: args.episodes,
        eval_episodes: args.eval_episodes,
        backend: args.backend,
        exptd_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let all = plan.training_jobs();
    let jobs = match args.shard {
        Some(sh) => sh.select(&all),
        None => all.clone(),
    };
    let groups = experiment::populations(&jobs);
    let manifest = Manifest {
        plan,
        shard: args.shard,
        total_jobs: all.len(),
        populations: groups
            .iter()
            .map(|g| PopulationEntry {
                dir: experiment::population_name(g),
                jobs: g.iter().map(|j| j.index).collect(),
            })
            .collect(),
        jobs,
    };
    let manifest_path = args.out.join("jobs.json");
    if manifest_path.exists() {
        // A re-run (a killed shard resuming) must be the same experiment.
        let old: Manifest = serde_json::from_slice(&std::fs::read(&manifest_path)?)
            .with_context(|| format!("reading {}", manifest_path.display()))?;
        if old != manifest {
            return Err(CliError::Usage(format!(
                "{} holds a different experiment (other preset, seeds, rates, shard or \
                 version); use another --out",
                args.out.display()
            ))
            .into());
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    checkpoint::write_atomic(&manifest_path, &serde_json::to_vec_pretty(&manifest)?)?;
    install_ctrlc();
    let start = std::time::Instant::now();
    let n = groups.len();
    let todo: Vec<usize> = (0..n)
        .filter(|&i| {
            // finished earlier (a re-run of a killed shard skips it)
            !args
                .out
                .join(&manifest.populations[i].dir)
                .join("summary.json")
                .exists()
        })
        .collect();
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get()))
        .clamp(1, todo.len().max(1));
    // Each worker takes the next population; the first error stops the others from taking
    // more (an interrupt stops them all, each leaving a checkpoint).
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let errors: Vec<anyhow::Error> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| -> anyhow::Result<()> {
                    use std::sync::atomic::Ordering::SeqCst;
                    while !failed.load(SeqCst) {
                        let Some(&i) = todo.get(next.fetch_add(1, SeqCst)) else {
                            return Ok(());
                        };
                        let run_dir = args.out.join(&manifest.populations[i].dir);
                        if !args.quiet {
                            println!(
                                "[{}/{n}] {} ({} agents)",
                                i + 1,
                                run_dir.display(),
                                groups[i].len()
                            );
                        }
                        let result = population_config(&groups[i], args)
                            .map_err(anyhow::Error::from)
                            .and_then(|config| {
                                train_population(&run_dir, &config, args.quiet, workers)
                            });
                        if let Err(e) = result {
                            failed.store(true, SeqCst);
                            return Err(e);
                        }
                    }
                    Ok(())
                })
            })
            .collect();
        handles
            .into_iter()
            .filter_map(|h| h.join().expect("a worker panicked").err())
            .collect()
    });
    if let Some(e) = errors.into_iter().next() {
        return Err(e);
    }
    if !args.quiet {
        println!(
            "experiment: {} agents in {n} populations, {:.1} s; `rs-train report {}` next",
            manifest.jobs.len(),
            start.elapsed().as_secs_f64(),
            args.out.display()
        );
    }
    Ok(())
}

/// Train one population of an experiment: from its checkpoint if it has one, else afresh.
/// With several workers the populations' own progress output would interleave, so only the
/// experiment's lines are printed.
fn train_population(
    run_dir: &Path,
    config: &RunConfig,
    quiet: bool,
    workers: usize,
) -> anyhow::Result<()> {
    let out = Output {
        quiet: quiet || workers > 1,
        json: false,
    };
    if let Ok((_, ckpt)) = checkpoint::resolve(run_dir) {
        train_on(run_dir, config, Some(&ckpt), out)
    } else {
        std::fs::create_dir_all(run_dir)?;
        checkpoint::write_atomic(
            &run_dir.join("config.json"),
            &serde_json::to_vec_pretty(config)?,
        )?;
        train_on(run_dir, config, None, out)
    }
}

fn train_cmd(args: &TrainArgs) -> anyhow::Result<()> {
    let config = args.config()?;
    let run_dir = new_run_dir(args, &config)?;
    checkpoint::write_atomic(
        &run_dir.join("config.json"),
        &serde_json::to_vec_pretty(&config)?,
    )
    .context("writing config.json")?;
    install_ctrlc();
    train_on(
        &run_dir,
        &config,
        None,
        Output {
            quiet: args.quiet,
            json: args.json,
        },
    )
}

fn resume_cmd(args: &ResumeArgs) -> anyhow::Result<()> {
    let (run_dir, ckpt) = checkpoint::resolve(&args.run_dir)?;
    let mut config = RunConfig::load(&run_dir)?;
    let state = checkpoint::read_state(&ckpt)?;
    if state.config.agents != config.agents || state.config.env != config.env {
        return Err(CliError::BadRun {
            path: ckpt,
            reason: "checkpoint does not belong to this run's config.json".into(),
        }
        .into());
    }
    if let Some(e) = args.episodes {
        if e == 0 {
            return Err(CliError::Usage("--episodes must be at least 1".into()).into());
        }
        config.episodes = e;
        checkpoint::write_atomic(
            &run_dir.join("config.json"),
            &serde_json::to_vec_pretty(&config)?,
        )?;
    }
    install_ctrlc();
    train_on(
        &run_dir,
        &config,
        Some(&ckpt),
        Output {
            quiet: args.quiet,
            json: args.json,
        },
    )
}

fn eval_cmd(args: &EvalArgs) -> anyhow::Result<()> {
    if args.episodes == 0 {
        return Err(CliError::Usage("--episodes must be at least 1".into()).into());
    }
    let (run_dir, _) = checkpoint::resolve(&args.path)?;
    let backend = match args.backend {
        Some(b) => b,
        None => RunConfig::load(&run_dir).map_or(BackendKind::Ndarray, |c| c.backend),
    };
    let sweep = args.perturb.as_ref();
    match backend {
        BackendKind::Ndarray => eval::run::<NdArray<f32>>(
            &args.path,
            args.episodes,
            args.seed,
            &args.sets,
            sweep,
            args.json,
        ),
        #[cfg(feature = "wgpu")]
        BackendKind::Wgpu => eval::run::<burn::backend::Wgpu>(
            &args.path,
            args.episodes,
            args.seed,
            &args.sets,
            sweep,
            args.json,
        ),
        BackendKind::Flex => eval::run::<Flex>(
            &args.path,
            args.episodes,
            args.seed,
            &args.sets,
            sweep,
            args.json,
        ),
    }
}

fn info_cmd(args: &InfoArgs) -> anyhow::Result<()> {
    let (run_dir, ckpt) = checkpoint::resolve(&args.path)?;
    let state = checkpoint::read_state(&ckpt)?;
    let c = &state.config;
    println!("run         {}", run_dir.display());
    println!("checkpoint  {}", ckpt.display());
    println!("exptd       {}", c.exptd_version);
    println!(
        "env         {} (time limit {:?})",
        c.env.name(),
        c.env.max_episode_steps()
    );
    println!(
        "algo        {:?}   backend {:?}   variant {:?}",
        c.algo, c.backend, c.variant
    );
    println!(
        "network     hidden {:?}; actor params {:?}; critic params {:?}",
        c.hidden, state.shapes.0, state.shapes.1
    );
    println!(
        "training    {} episodes per agent, gamma {}, reward scale {}",
        c.episodes, c.gamma, c.reward_scale
    );
    println!(
        "{:>5} {:>6} {:>8} {:>9} {:>9} {:>9} {:>10} {:>10}",
        "agent", "seed", "beta", "lr_actor", "lr_critic", "episodes", "env steps", "adam steps"
    );
    for (k, a) in c.agents.iter().enumerate() {
        let p = &state.driver.progress[k];
        println!(
            "{k:>5} {:>6} {:>8} {:>9.1e} {:>9.1e} {:>9} {:>10} {:>10}",
            a.seed,
            a.beta,
            a.lr_actor,
            a.lr_critic,
            p.episodes_done,
            p.total_steps,
            state.actor_adam.time[k]
        );
    }
    Ok(())
}
