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
        allow_hyphen_values = true,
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
        allow_hyphen_values = true,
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
        allow_hyphen_values = true,
        default_value = "7e-4"
    )]
    pub lr: Vec<f64>,
    /// Actor learning rate (overrides --lr).
    #[arg(long, allow_hyphen_values = true)]
    pub lr_actor: Option<f64>,
    /// Critic learning rate (overrides --lr).
    #[arg(long, allow_hyphen_values = true)]
    pub lr_critic: Option<f64>,
    /// Discount factor γ, in (0, 1].
    #[arg(long, default_value_t = 0.99, allow_hyphen_values = true)]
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
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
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
    ///
    /// Cart-Pole: gravity, masscart, masspole, length, polemass_length, force_mag, tau,
    /// theta_threshold_radians, x_threshold, max_episode_steps. Acrobot: dt, link_length_1,
    /// link_length_2, link_mass_1, link_mass_2, link_com_pos_1, link_com_pos_2, link_moi,
    /// max_vel_1, max_vel_2, torque_noise_max, gravity, max_episode_steps. Values must be
    /// physical: finite, at most 1e6 in magnitude, positive ones at least 1e-6.
    #[arg(long = "set", value_parser = eval::parse_set)]
    pub sets: Vec<(String, f64)>,
    /// Keep the newest N checkpoints, deleting older ones as new ones are written (0: keep
    /// all). A checkpoint directory holding other files (an `eval` sweep) is always kept.
    #[arg(long, default_value_t = crate::config::DEFAULT_KEEP_CHECKPOINTS)]
    pub keep_checkpoints: usize,
    /// Also keep every checkpoint whose episode count is a multiple of K (e.g. 1000).
    #[arg(long, value_name = "K")]
    pub keep_every: Option<u64>,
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
    /// Change an environment constant, e.g. `--set length=0.8` (repeatable; the names are
    /// listed in `rs-train train --help`).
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
    /// Train to this many episodes per agent [default: the run's]; not fewer than trained.
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Keep the newest N checkpoints from now on [default: the run's setting].
    #[arg(long)]
    pub keep_checkpoints: Option<usize>,
    /// Also keep every checkpoint whose episode count is a multiple of K [default: the run's].
    #[arg(long, value_name = "K")]
    pub keep_every: Option<u64>,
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
        if b - a > crate::limits::MAX_AGENTS as u64 {
            return Err(CliError::usage(format!(
                "--seeds {s} is {} seeds; at most {} agents in one run",
                b - a,
                crate::limits::MAX_AGENTS
            )));
        }
        return Ok((a..b).collect());
    }
    let seeds: Vec<u64> = s
        .split(',')
        .map(|x| x.trim().parse().map_err(|_| bad()))
        .collect::<Result<_, _>>()?;
    if seeds.len() > crate::limits::MAX_AGENTS {
        return Err(CliError::usage(format!(
            "--seeds lists {} seeds; at most {} agents in one run",
            seeds.len(),
            crate::limits::MAX_AGENTS
        )));
    }
    Ok(seeds)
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
        let count = (seeds.len() as u128) * (self.beta.len() as u128) * (self.lr.len() as u128);
        if count > crate::limits::MAX_AGENTS as u128 {
            return Err(CliError::usage(format!(
                "--seeds × --beta × --lr gives {count} agents; at most {} in one run",
                crate::limits::MAX_AGENTS
            )));
        }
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
            keep_checkpoints: self.keep_checkpoints,
            keep_every: self.keep_every,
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

/// Prepare a fresh run directory, refusing to overwrite anything. A default name that is
/// taken (two runs started in the same second) gets a suffix `-2`, `-3`, …: the directory is
/// created with `create_dir`, which fails if it exists, so no two runs ever share one.
fn new_run_dir(args: &TrainArgs, config: &RunConfig) -> Result<PathBuf, CliError> {
    let cannot = |d: &Path, e: std::io::Error| {
        CliError::usage(format!(
            "cannot create the run directory {}: {e}",
            d.display()
        ))
    };
    let Some(dir) = &args.out else {
        let betas: Vec<String> = args.beta.iter().map(|b| b.to_string()).collect();
        let algo = match config.algo {
            Algo::Ac => "ac",
            Algo::Reinforce => "reinforce",
        };
        let base = format!(
            "{}-{algo}-b{}-{}",
            config.env.name(),
            betas.join("_"),
            timestamp()
        );
        let parent = PathBuf::from("runs");
        std::fs::create_dir_all(&parent).map_err(|e| cannot(&parent, e))?;
        for k in 1u32.. {
            let dir = parent.join(if k == 1 {
                base.clone()
            } else {
                format!("{base}-{k}")
            });
            match std::fs::create_dir(&dir) {
                Ok(()) => return Ok(dir),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(cannot(&dir, e)),
            }
        }
        unreachable!("some suffix is free");
    };
    check_fresh_dir(dir)?;
    std::fs::create_dir_all(dir).map_err(|e| cannot(dir, e))?;
    Ok(dir.clone())
}

/// Refuse a `--out` that is a run already, or a file, or a directory with anything in it.
fn check_fresh_dir(dir: &Path) -> Result<(), CliError> {
    if dir.join("config.json").exists() {
        return Err(CliError::usage(format!(
            "{} is already a run directory; continue it with `rs-train resume {}` or choose another --out",
            dir.display(),
            dir.display()
        )));
    }
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::usage(format!(
            "--out {} is a file, not a directory",
            dir.display()
        )));
    }
    let empty = std::fs::read_dir(dir).map_or(true, |mut d| {
        d.all(|e| e.is_ok_and(|e| e.file_name() == crate::lock::LOCK_FILE))
    });
    if !empty {
        return Err(CliError::usage(format!(
            "--out {} exists and is not a run directory; refusing to overwrite it",
            dir.display()
        )));
    }
    Ok(())
}

/// Make an output directory (`experiment --out`, `report --out`), as a usage error when it
/// cannot be: a path that is a file, or one that cannot be created.
pub(crate) fn prepare_out_dir(dir: &Path, flag: &str) -> Result<(), CliError> {
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::usage(format!(
            "{flag} {} is a file, not a directory",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::usage(format!("cannot create {flag} {}: {e}", dir.display())))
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
        Some(Command::Report(args)) => report_cmd(args),
    }
}

fn report_cmd(args: ReportArgs) -> anyhow::Result<()> {
    crate::report::run(&crate::report::ReportOptions {
        out: args
            .out
            .clone()
            .unwrap_or_else(|| args.dirs[0].join("report")),
        dirs: args.dirs,
        perturb_episodes: args.perturb_episodes,
        quiet: args.quiet,
    })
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
        keep_checkpoints: crate::config::DEFAULT_KEEP_CHECKPOINTS,
        keep_every: None,
    };
    config.validate()?;
    Ok(config)
}

/// The command line as typed, quoted for a POSIX shell: what re-runs an interrupted experiment.
fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if !a.is_empty()
                && a.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b))
            {
                a
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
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
    if let Some(e) = args.episodes {
        crate::limits::check_episodes("--episodes", e)?;
    }
    // Count the jobs before making them: a mistyped --seeds must not build a huge list.
    let setups: u128 = presets
        .iter()
        .map(|&p| experiment::setups(p).len() as u128)
        .sum();
    let jobs_wanted = u128::from(args.seeds) * args.lrs.len() as u128 * setups;
    if jobs_wanted > crate::limits::MAX_AGENTS as u128 {
        return Err(CliError::usage(format!(
            "--seeds {} × {} rates × {setups} configurations is {jobs_wanted} agents; at most {} \
             in one experiment (split it with --shard, or fewer seeds)",
            args.seeds,
            args.lrs.len(),
            crate::limits::MAX_AGENTS
        ))
        .into());
    }
    crate::limits::check_eval("--eval-episodes", 1, args.eval_episodes)?;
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
    // Every population's config is checked before anything is written.
    let configs: Vec<RunConfig> = groups
        .iter()
        .map(|g| population_config(g, args))
        .collect::<Result<_, _>>()?;
    let manifest_path = args.out.join("jobs.json");
    if manifest_path.exists() {
        // A re-run (a killed shard resuming) must be the same experiment.
        let old: Manifest = serde_json::from_slice(
            &std::fs::read(&manifest_path)
                .with_context(|| format!("reading {}", manifest_path.display()))?,
        )
        .map_err(|e| {
            CliError::bad_run(
                &manifest_path,
                format!("not the jobs.json of an rs-train experiment ({e}); use another --out"),
            )
        })?;
        if old != manifest {
            return Err(CliError::Usage(format!(
                "{} holds a different experiment (other preset, seeds, rates, shard or \
                 version); use another --out",
                args.out.display()
            ))
            .into());
        }
    } else if args.out.is_dir()
        && std::fs::read_dir(&args.out)
            .map(|mut d| d.any(|e| e.is_ok_and(|e| e.file_name() != crate::lock::LOCK_FILE)))
            .unwrap_or(false)
    {
        return Err(CliError::usage(format!(
            "--out {} exists and is not an experiment directory (no jobs.json); refusing to \
             write into it",
            args.out.display()
        ))
        .into());
    }
    prepare_out_dir(&args.out, "--out")?;
    let _lock = crate::lock::DirLock::acquire(&args.out)?;
    checkpoint::write_atomic(&manifest_path, &serde_json::to_vec_pretty(&manifest)?)?;
    crate::signals::install();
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
    let shared = std::sync::Arc::new(train::SharedProgress::default());
    let total_episodes: u64 = todo
        .iter()
        .map(|&i| configs[i].budgets().iter().sum::<u64>())
        .sum();
    let total_agents: usize = todo.iter().map(|&i| configs[i].agents.len()).sum();
    // Each worker takes the next population; the first error stops the others from taking
    // more (a signal stops them all, each leaving a checkpoint).
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let running = std::sync::atomic::AtomicUsize::new(workers);
    let errors: Vec<anyhow::Error> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| -> anyhow::Result<()> {
                    use std::sync::atomic::Ordering::SeqCst;
                    let result = (|| {
                        while !failed.load(SeqCst) {
                            let Some(&i) = todo.get(next.fetch_add(1, SeqCst)) else {
                                return Ok(());
                            };
                            let run_dir = args.out.join(&manifest.populations[i].dir);
                            if !args.quiet {
                                crate::errln!(
                                    "[{}/{n}] {} ({} agents)",
                                    i + 1,
                                    run_dir.display(),
                                    groups[i].len()
                                );
                            }
                            let out = Output {
                                quiet: args.quiet || workers > 1,
                                json: false,
                                shared: Some(shared.clone()),
                            };
                            if let Err(e) = train_population(&run_dir, &configs[i], out) {
                                failed.store(true, SeqCst);
                                return Err(e);
                            }
                        }
                        Ok(())
                    })();
                    running.fetch_sub(1, SeqCst);
                    result
                })
            })
            .collect();
        if !args.quiet {
            experiment_progress(&shared, &running, total_episodes, total_agents);
        }
        handles
            .into_iter()
            .filter_map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a worker thread panicked")))
                    .err()
            })
            .collect()
    });
    // A signal stops every worker; what continues is the experiment, not one population.
    if let Some(signal) = errors
        .iter()
        .find_map(|e| match e.downcast_ref::<CliError>() {
            Some(CliError::Interrupted { signal, .. }) => Some(*signal),
            _ => None,
        })
    {
        return Err(CliError::Interrupted {
            signal,
            resume: command_line(),
        }
        .into());
    }
    if let Some(e) = errors.into_iter().next() {
        return Err(e);
    }
    if !args.quiet {
        crate::outln!(
            "experiment: {} agents in {n} populations, {:.1} s; `rs-train report {}` next",
            manifest.jobs.len(),
            start.elapsed().as_secs_f64(),
            args.out.display()
        );
    }
    Ok(())
}

/// One progress display for the whole experiment (every population's episodes, the agents,
/// the populations in their final test, an ETA from the recent rate), until the workers end.
fn experiment_progress(
    shared: &train::SharedProgress,
    running: &std::sync::atomic::AtomicUsize,
    total_episodes: u64,
    total_agents: usize,
) {
    use std::io::IsTerminal;
    use std::sync::atomic::Ordering::Relaxed;
    let tty = std::io::stderr().is_terminal();
    let bar = if tty {
        let b = indicatif::ProgressBar::new(total_episodes);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} episodes  {msg}  [{elapsed_precise}]",
            )
            .expect("valid template"),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut eta = train::Eta::default();
    let started = std::time::Instant::now();
    let mut last_line = std::time::Instant::now();
    while running.load(Relaxed) > 0 {
        std::thread::sleep(std::time::Duration::from_millis(250));
        let done = shared.episodes.load(Relaxed);
        let left = eta
            .update(done, total_episodes)
            .map_or_else(|| "?".into(), train::format_duration);
        let testing = shared.testing.load(Relaxed);
        let steps = shared.steps.load(Relaxed);
        let rate = steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
        let msg = format!(
            "{total_agents} agents  {rate:9.0} steps/s  ETA {left}{}",
            if testing > 0 {
                format!("  ({testing} populations testing)")
            } else {
                String::new()
            }
        );
        bar.set_position(done);
        bar.set_message(msg.clone());
        if !tty && last_line.elapsed().as_secs() >= 30 {
            crate::errln!("episodes {done}/{total_episodes}  {msg}");
            last_line = std::time::Instant::now();
        }
    }
    bar.finish_and_clear();
}

/// Train one population of an experiment: from its checkpoint if it has one, else afresh.
/// With several workers the populations' own progress output would interleave, so only the
/// experiment's display is shown.
fn train_population(run_dir: &Path, config: &RunConfig, out: Output) -> anyhow::Result<()> {
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let _lock = crate::lock::DirLock::acquire(run_dir)?;
    match checkpoint::resolve_run(run_dir) {
        Ok(checkpoint::Resolved::Checkpoint(_, ckpt)) => {
            let state = checkpoint::read_state(&ckpt)?;
            checkpoint::check_belongs(&ckpt, &state, config)?;
            train_on(run_dir, config, Some(&ckpt), out)
        }
        _ => {
            checkpoint::write_atomic(
                &run_dir.join("config.json"),
                &serde_json::to_vec_pretty(config)?,
            )?;
            train_on(run_dir, config, None, out)
        }
    }
}

fn train_cmd(args: &TrainArgs) -> anyhow::Result<()> {
    let config = args.config()?;
    let run_dir = new_run_dir(args, &config)?;
    let _lock = crate::lock::DirLock::acquire(&run_dir)?;
    // Another `train --out` of the same directory may have claimed it in between.
    check_fresh_dir(&run_dir)?;
    checkpoint::write_atomic(
        &run_dir.join("config.json"),
        &serde_json::to_vec_pretty(&config)?,
    )
    .context("writing config.json")?;
    crate::signals::install();
    train_on(
        &run_dir,
        &config,
        None,
        Output {
            quiet: args.quiet,
            json: args.json,
            shared: None,
        },
    )
}

fn resume_cmd(args: &ResumeArgs) -> anyhow::Result<()> {
    let resolved = checkpoint::resolve_run(&args.run_dir)?;
    let run_dir = match &resolved {
        checkpoint::Resolved::Checkpoint(run, _) | checkpoint::Resolved::NotStarted(run) => {
            run.clone()
        }
    };
    let _lock = crate::lock::DirLock::acquire(&run_dir)?;
    let mut config = RunConfig::load(&run_dir)?;
    crate::config::check_version(&config.exptd_version)
        .map_err(|r| CliError::bad_run(run_dir.join("config.json"), r))?;
    let state = match &resolved {
        checkpoint::Resolved::Checkpoint(_, ckpt) => {
            let state = checkpoint::read_state(ckpt)?;
            checkpoint::check_belongs(ckpt, &state, &config)?;
            Some((ckpt.clone(), state))
        }
        checkpoint::Resolved::NotStarted(_) => None,
    };
    let mut changed = false;
    if let Some(e) = args.episodes {
        if e == 0 {
            return Err(CliError::Usage("--episodes must be at least 1".into()).into());
        }
        crate::limits::check_episodes("--episodes", e)?;
        if let Some((_, state)) = &state {
            // Agents with their own budget keep it; the others must not lose episodes.
            let trained = config
                .agents
                .iter()
                .zip(&state.driver.progress)
                .filter(|(a, _)| a.episodes.is_none())
                .map(|(_, p)| p.episodes_done)
                .max()
                .unwrap_or(0);
            if e < trained {
                return Err(CliError::usage(format!(
                    "--episodes {e} is below what the run has trained ({trained} episodes); a \
                     run can only be extended"
                ))
                .into());
            }
        }
        changed |= config.episodes != e;
        config.episodes = e;
    }
    if let Some(k) = args.keep_checkpoints {
        changed |= config.keep_checkpoints != k;
        config.keep_checkpoints = k;
    }
    if let Some(k) = args.keep_every {
        if k == 0 {
            return Err(CliError::usage("--keep-every must be at least 1").into());
        }
        changed |= config.keep_every != Some(k);
        config.keep_every = Some(k);
    }
    if changed {
        checkpoint::write_atomic(
            &run_dir.join("config.json"),
            &serde_json::to_vec_pretty(&config)?,
        )?;
    }
    crate::signals::install();
    let out = Output {
        quiet: args.quiet,
        json: args.json,
        shared: None,
    };
    match &state {
        Some((ckpt, _)) => train_on(&run_dir, &config, Some(ckpt), out),
        None => {
            if !args.quiet {
                crate::errln!(
                    "{}: no checkpoint yet; starting the run from its config.json",
                    run_dir.display()
                );
            }
            train_on(&run_dir, &config, None, out)
        }
    }
}

/// A checkpoint's state, checked against its run's `config.json` when the run has one.
fn checked_state(path: &Path) -> anyhow::Result<(PathBuf, PathBuf, checkpoint::CheckpointState)> {
    let (run_dir, ckpt) = checkpoint::resolve(path)?;
    let state = checkpoint::read_state(&ckpt)?;
    let run = RunConfig::load(&run_dir)?;
    checkpoint::check_belongs(&ckpt, &state, &run)?;
    Ok((run_dir, ckpt, state))
}

fn eval_cmd(args: &EvalArgs) -> anyhow::Result<()> {
    if args.episodes == 0 {
        return Err(CliError::Usage("--episodes must be at least 1".into()).into());
    }
    let (run_dir, _, state) = checked_state(&args.path)?;
    crate::limits::check_eval("--episodes", state.config.agents.len(), args.episodes)?;
    let backend = match args.backend {
        Some(b) => b,
        None => RunConfig::load(&run_dir).map_or(BackendKind::Ndarray, |c| c.backend),
    };
    let sweep = args.perturb.as_ref();
    let opts = eval::EvalOptions {
        episodes: args.episodes,
        seed: args.seed,
        sets: &args.sets,
        sweep,
        json: args.json,
        backend,
    };
    match backend {
        BackendKind::Ndarray => eval::run::<NdArray<f32>>(&args.path, &opts),
        #[cfg(feature = "wgpu")]
        BackendKind::Wgpu => eval::run::<burn::backend::Wgpu>(&args.path, &opts),
        BackendKind::Flex => eval::run::<Flex>(&args.path, &opts),
    }
}

fn info_cmd(args: &InfoArgs) -> anyhow::Result<()> {
    let (run_dir, ckpt, state) = checked_state(&args.path)?;
    let c = &state.config;
    let v = &c.variant;
    crate::outln!("run         {}", run_dir.display());
    crate::outln!("checkpoint  {} (format {})", ckpt.display(), state.format);
    crate::outln!("exptd       {}", c.exptd_version);
    crate::outln!(
        "env         {} (time limit {})",
        c.env.name(),
        c.env
            .max_episode_steps()
            .map_or_else(|| "none".to_string(), |m| format!("{m} steps"))
    );
    crate::outln!(
        "algo        {}   backend {}",
        match c.algo {
            Algo::Ac => "TD actor-critic",
            Algo::Reinforce => "REINFORCE",
        },
        c.backend
            .to_possible_value()
            .map_or("?".into(), |p| p.get_name().to_string())
    );
    crate::outln!(
        "variant     terminal value {}, actor sign {}, gamma^t weights {}, critic {}",
        match v.terminal {
            TerminalValue::One => "1 (mathematics)",
            TerminalValue::Zero => "0 (authors)",
        },
        match v.sign {
            SignRule::Beta => "beta (mathematics)",
            SignRule::AbsBeta => "|beta| (authors)",
        },
        if v.discount_weighting {
            "on (authors)"
        } else {
            "off"
        },
        match v.critic_space {
            CriticSpace::Log => "log-space",
            CriticSpace::Linear => "linear (authors)",
        }
    );
    let hidden: Vec<String> = c.hidden.iter().map(|h| h.to_string()).collect();
    let per_agent = |shapes: &[[usize; 3]]| -> usize { shapes.iter().map(|d| d[1] * d[2]).sum() };
    crate::outln!(
        "network     hidden {}; {} actor and {} critic parameters per agent",
        hidden.join(","),
        per_agent(&state.shapes.0),
        per_agent(&state.shapes.1)
    );
    crate::outln!(
        "training    {} episodes per agent, gamma {}, reward scale {}",
        c.episodes,
        c.gamma,
        c.reward_scale
    );
    crate::outln!(
        "checkpoints every {} episodes, keeping {}",
        c.checkpoint_every,
        match (c.keep_checkpoints, c.keep_every) {
            (0, _) => "all".to_string(),
            (n, None) => format!("the newest {n}"),
            (n, Some(k)) => format!("the newest {n} and every multiple of {k} episodes"),
        }
    );
    crate::outln!(
        "{:>5} {:>6} {:>8} {:>9} {:>9} {:>9} {:>10} {:>10}  {}",
        "agent",
        "seed",
        "beta",
        "lr_actor",
        "lr_critic",
        "episodes",
        "env steps",
        "adam steps",
        "own settings"
    );
    for (k, a) in c.agents.iter().enumerate() {
        let p = &state.driver.progress[k];
        let mut own = Vec::new();
        if let Some(e) = a.episodes {
            own.push(format!("{e} episodes"));
        }
        if let Some(s) = a.reward_scale {
            own.push(format!("reward scale {s}"));
        }
        if let Some(av) = a.variant
            && av != c.variant
        {
            own.push(format!(
                "variant: terminal {:?}, sign {:?}, gamma^t {}, critic {:?}",
                av.terminal, av.sign, av.discount_weighting, av.critic_space
            ));
        }
        crate::outln!(
            "{k:>5} {:>6} {:>8} {:>9.1e} {:>9.1e} {:>9} {:>10} {:>10}  {}",
            a.seed,
            a.beta,
            a.lr_actor,
            a.lr_critic,
            p.episodes_done,
            p.total_steps,
            state.actor_adam.time[k],
            if own.is_empty() {
                "-".to_string()
            } else {
                own.join("; ")
            }
        );
    }
    Ok(())
}
