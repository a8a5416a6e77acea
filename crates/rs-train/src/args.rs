//! The command line's flags: every command's arguments, and how `train`'s become a
//! [`RunConfig`].

use crate::checkpoint_eval::{self, Sweep};
use crate::config::{Algo, BackendKind, paper};
use crate::error::CliError;
use clap::{Args, Parser, Subcommand, ValueEnum};
use rs_agent::variant::StopRule;
use rs_agent::{CriticLoss, CriticSpace, EnvKind, SignRule, TerminalValue};
use std::path::PathBuf;

/// Risk-sensitive RL with the exponential criterion: reproduce "Exponential TD Learning"
/// (Noorani, Mavridis, Baras).
///
/// Without a command, `rs-train` trains (`rs-train --env acrobot --beta 0.1`). Every
/// combination of --seeds × --beta × --lr is one agent; all agents train together as one
/// population on one backend.
#[derive(Parser, Debug)]
#[command(
    name = "rs-train",
    version,
    args_conflicts_with_subcommands = true,
    allow_negative_numbers = true
)]
pub struct Cli {
    /// Command (default: train).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Training flags (when no command is given).
    #[command(flatten)]
    pub train: TrainArgs,
    /// Show the libraries' log records on standard error: -v warnings, -vv information,
    /// -vvv debugging (default: none).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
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
#[command(allow_negative_numbers = true)]
pub struct ReportArgs {
    /// Experiment directories: one, or every shard of one experiment.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory (default: `report` inside the first directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The published code's runs (JSON lines of `scripts/published-code.sh`, e.g.
    /// `results/published-code/runs.jsonl`; repeat the flag for the runs of other machines):
    /// their distribution beside the `authors` variant's tuning agents, and the paper's claims
    /// judged on them, in the section "The published code, as a distribution".
    #[arg(long, value_name = "FILE")]
    pub published: Vec<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Mixed into every claim's resampling seed (0, the default: the report's own). Another
    /// value draws other sign vectors and bootstrap resamples; the verdicts must not change
    /// (a check of their Monte Carlo resolution).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub resampler_seed: u64,
    /// Rewrite the generated blocks of FILE (e.g. results/README.md, README.md: the text
    /// between `<!-- BEGIN GENERATED summary … -->` or `glance`, and its END marker) from this
    /// report, once it is written. Repeatable.
    #[arg(long, value_name = "FILE")]
    pub blocks: Vec<PathBuf>,
}

/// Flags of `experiment`.
#[derive(Args, Debug, Clone)]
#[command(allow_negative_numbers = true)]
pub struct ExperimentArgs {
    /// Preset: fig1, fig2, fig3, fig4, ablation, truth, or all.
    pub preset: String,
    /// Number of tuning seeds (0..N): each configuration's rate is chosen on them.
    #[arg(long, default_value_t = paper::SEEDS)]
    pub seeds: u64,
    /// Number of evaluation seeds (N..N+M, disjoint from the tuning seeds), trained at each
    /// configuration's chosen rate: every number of the report comes from them. `M` for every
    /// environment, `ENV=M` for one (`30,cartpole=120`: Cart-Pole's claims need more seeds for
    /// the same power).
    #[arg(long, default_value_t = crate::experiment::EvalSeeds::paper())]
    pub eval_seeds: crate::experiment::EvalSeeds,
    /// Which stage to run: both (default: tuning, then evaluation), tune, or eval. A sharded
    /// experiment runs `--stage tune` on every shard first, then `--stage eval --tuned` with
    /// every shard's directory.
    #[arg(long, value_enum)]
    pub stage: Option<crate::experiment::Stage>,
    /// The tuning stage's directories (every shard's) that the evaluation stage chooses its
    /// rates from [default: --out].
    #[arg(long, num_args = 1..)]
    pub tuned: Vec<PathBuf>,
    /// Learning-rate grid.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_values_t = paper::LR_GRID
    )]
    pub lrs: Vec<f64>,
    /// Output directory (one run directory per population inside).
    #[arg(long, default_value = "runs/experiment")]
    pub out: PathBuf,
    /// Run only shard I of N of the job list (e.g. `--shard 2/8` in a Slurm array).
    #[arg(long)]
    pub shard: Option<crate::experiment::Shard>,
    /// Burn backend, of those compiled in (flex: the fastest CPU backend for these small
    /// networks).
    #[arg(long, value_enum, default_value_t = BackendKind::fastest_cpu())]
    pub backend: BackendKind,
    /// Override every preset's training episodes (for quick trials).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Test episodes per agent.
    #[arg(long, default_value_t = paper::EVAL_EPISODES)]
    pub eval_episodes: usize,
    /// Test episodes per agent of Figs 1 and 4 under each perturbed physical constant (the
    /// evaluation stage's robustness tests, in each population's `perturb.json`).
    #[arg(long, default_value_t = paper::EVAL_EPISODES)]
    pub perturb_episodes: usize,
    /// Populations trained at once (default: the machine's CPUs), in both stages and in the
    /// truth preset. With more than one, each population trains in a worker process of its own
    /// (the truth preset's tasks in threads). Results do not depend on it: every population is
    /// its own computation.
    #[arg(long)]
    pub workers: Option<usize>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Internal: train one population of a stage in this process and report its progress on
    /// standard output (`tune:DIR` or `eval:DIR`, DIR a population's directory name). An
    /// experiment with several workers runs each population so, in a process of its own:
    /// Burn's autodiff serialises the threads of one process on one lock.
    #[arg(long, hide = true, value_name = "STAGE:DIR")]
    pub worker_population: Option<String>,
    /// Internal: train the truth preset's task T (an index into its (MDP, learner) pairs) in
    /// this process, into the experiment's `truth-tasks/` directory. An experiment with
    /// several workers runs each task so, for the same reason as `--worker-population`.
    #[arg(
        long,
        hide = true,
        value_name = "T",
        conflicts_with = "worker_population"
    )]
    pub worker_truth: Option<usize>,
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
#[command(allow_negative_numbers = true)]
pub struct TrainArgs {
    /// Start from the `config.json` a run wrote (to repeat or edit a run); the flags given on
    /// the command line override it. Giving any of --seeds, --beta, --lr, --lr-actor or
    /// --lr-critic rebuilds the population from those flags (the others at their defaults).
    #[arg(long, value_name = "CONFIG_JSON")]
    pub config: Option<PathBuf>,
    /// The ids of the flags given on the command line (filled in by [`Cli::parse_args`]).
    #[arg(skip)]
    pub explicit: Vec<String>,
    /// Environment (episodes capped by --max-steps, 200 in the paper).
    #[arg(long, value_enum, default_value = "cartpole")]
    pub env: EnvKind,
    /// Learner: TD actor-critic (eq. 19; eq. 9 when β = 0) or risk-sensitive REINFORCE (eq. 14).
    #[arg(long, value_enum, default_value = "ac")]
    pub algo: Algo,
    /// Risk parameter(s) β, comma-separated for a population (β < 0 risk-averse, 0 neutral).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        action = clap::ArgAction::Set,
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
        action = clap::ArgAction::Set,
        default_values_t = [paper::LR]
    )]
    pub lr: Vec<f64>,
    /// Actor learning rate (overrides --lr).
    #[arg(long, allow_hyphen_values = true)]
    pub lr_actor: Option<f64>,
    /// Critic learning rate (overrides --lr).
    #[arg(long, allow_hyphen_values = true)]
    pub lr_critic: Option<f64>,
    /// Discount factor γ, in (0, 1].
    #[arg(long, default_value_t = paper::GAMMA, allow_hyphen_values = true)]
    pub gamma: f64,
    /// Hidden layer sizes, e.g. `64` or `64,64` [default: 16 for Cart-Pole, 64 for Acrobot].
    #[arg(long, value_delimiter = ',', action = clap::ArgAction::Set)]
    pub hidden: Option<Vec<usize>>,
    /// Training episodes per agent (paper §IV: 2000).
    #[arg(long, default_value_t = paper::EPISODES)]
    pub episodes: u64,
    /// Episode time limit in steps (paper §IV: 200).
    #[arg(long, default_value_t = paper::MAX_STEPS)]
    pub max_steps: u32,
    /// Variant of the learner: the mathematics or the published code's behaviour.
    #[arg(long, value_enum, default_value = "default")]
    pub variant: VariantName,
    /// Override the variant's terminal value V̄(terminal): one (mathematics) or zero (authors).
    #[arg(long, value_enum)]
    pub terminal: Option<TerminalValue>,
    /// Override the variant's actor sign rule: beta (mathematics) or abs-beta (authors).
    #[arg(long, value_enum)]
    pub sign: Option<SignRule>,
    /// Override the variant's γ^t loss weighting (true: authors).
    #[arg(long)]
    pub discount_weighting: Option<bool>,
    /// Override the variant's critic space: log (mathematics) or linear (authors).
    #[arg(long, value_enum)]
    pub critic_space: Option<CriticSpace>,
    /// Override the variant's stopping rule: none (mathematics) or authors (the published
    /// code's: learning stops once the ten-episode means are flat, and on Acrobot also once
    /// the last ten of more than twenty are at the goal).
    #[arg(long, value_enum)]
    pub stop_rule: Option<StopRule>,
    /// V(terminal) of the neutral learner (β = 0), e.g. `--terminal-value -100` for a failure
    /// penalty; reported returns are unchanged.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub terminal_value: f64,
    /// Exponential critic loss: the paper's J_r or the relative form for large |β|·|R|.
    #[arg(long, value_enum, default_value = "paper")]
    pub critic_loss: CriticLoss,
    /// Multiply rewards by this before learning (reported returns are unscaled).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub reward_scale: f64,
    /// REINFORCE: subtract a learned critic baseline.
    #[arg(long)]
    pub baseline: bool,
    /// Burn backend, of those compiled in.
    #[arg(long, value_enum, default_value_t = BackendKind::cpu_default())]
    pub backend: BackendKind,
    /// Run directory [default: runs/ENV-ALGO-bBETA-TIMESTAMP].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write a checkpoint every N episodes (of the slowest agent); 0 = only the final one.
    #[arg(long, default_value_t = paper::CHECKPOINT_EVERY)]
    pub checkpoint_every: u64,
    /// Test episodes after training (paper §IV: 1000).
    #[arg(long, default_value_t = paper::EVAL_EPISODES)]
    pub eval_episodes: usize,
    /// Seed of the test episodes.
    #[arg(long, default_value_t = paper::EVAL_SEED)]
    pub eval_seed: u64,
    /// Change an environment constant for training, e.g. `--set length=0.8` (repeatable).
    ///
    /// Cart-Pole: gravity, masscart, masspole, length, polemass_length, force_mag, tau,
    /// theta_threshold_radians, x_threshold, max_episode_steps. Acrobot: dt, link_length_1,
    /// link_length_2, link_mass_1, link_mass_2, link_com_pos_1, link_com_pos_2, link_moi,
    /// max_vel_1, max_vel_2, torque_noise_max, gravity, max_episode_steps. Values must be
    /// physical: finite, at most 1e6 in magnitude, positive ones at least 1e-6.
    #[arg(long = "set", value_parser = checkpoint_eval::parse_set)]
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

/// Flags of `eval`.
#[derive(Args, Debug, Clone)]
#[command(allow_negative_numbers = true)]
pub struct EvalArgs {
    /// A run directory (its latest checkpoint) or a checkpoint directory.
    pub path: PathBuf,
    /// Test episodes per agent.
    #[arg(long, default_value_t = paper::EVAL_EPISODES)]
    pub episodes: usize,
    /// Seed of the test episodes [default: the run's --eval-seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Change an environment constant, e.g. `--set length=0.8` (repeatable; the names are
    /// listed in `rs-train train --help`).
    #[arg(long = "set", value_parser = checkpoint_eval::parse_set)]
    pub sets: Vec<(String, f64)>,
    /// Sweep one constant, e.g. `--perturb length=0.2:0.8:0.1`; one row per value.
    #[arg(long, value_parser = checkpoint_eval::parse_sweep)]
    pub perturb: Option<Sweep>,
    /// Backend to evaluate on [default: the one the run trained on].
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Instead of the test, draw `--render-episodes` episodes of the agents side by side into
    /// this GIF (e.g. `--render play.gif`): one agent per β by default, or `--render-agents`.
    #[arg(long, value_name = "FILE.gif")]
    pub render: Option<PathBuf>,
    /// The agents `--render` draws, by index (e.g. `0,3`; at most 8) [default: the first agent
    /// of each β, at most 8].
    #[arg(long, value_delimiter = ',', action = clap::ArgAction::Set, requires = "render")]
    pub render_agents: Option<Vec<usize>>,
    /// Episodes per agent `--render` draws, one after another.
    #[arg(long, default_value_t = 1, requires = "render")]
    pub render_episodes: usize,
}

/// Flags of `resume`.
#[derive(Args, Debug, Clone)]
#[command(allow_negative_numbers = true)]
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
    /// Continue on this backend [default: the run's]. Another backend than the checkpoint's
    /// continues the run, but not bit for bit with the run left on its own (a warning says so).
    #[arg(long)]
    pub backend: Option<BackendKind>,
    /// Train again from the start when every checkpoint of the run is damaged (incomplete),
    /// instead of refusing.
    #[arg(long)]
    pub restart: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Flags of `info`.
#[derive(Args, Debug, Clone)]
#[command(allow_negative_numbers = true)]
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

/// End the process for a parse result that is not a command: `--help` and `--version` print
/// to standard output and exit 0, or 1 with a message when standard output cannot take them
/// (a full disk; a closed pipe is fine); anything else is clap's usage error (exit 2).
fn exit_with(e: &clap::Error) -> ! {
    use clap::error::ErrorKind;
    use std::io::Write;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        let text = e.render().to_string();
        let mut out = std::io::stdout().lock();
        match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
            Err(err) if err.kind() != std::io::ErrorKind::BrokenPipe => {
                let _ = writeln!(std::io::stderr(), "error: writing standard output: {err}");
                std::process::exit(1);
            }
            _ => std::process::exit(0),
        }
    }
    e.exit()
}

impl Cli {
    /// Parse the process's arguments, remembering which `train` flags were given.
    pub fn parse_args() -> Self {
        Self::parse_from(std::env::args_os()).unwrap_or_else(|e| exit_with(&e))
    }

    /// Parse `args` (the program's name first) as the command line, remembering which `train`
    /// flags were given: what a host of rs-train's commands (the Python package) calls, with
    /// clap's error (a usage error, or help) returned instead of exiting.
    pub fn parse_from<I, T>(args: I) -> Result<Self, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        use clap::{CommandFactory, FromArgMatches};
        let matches = Cli::command().try_get_matches_from(args)?;
        let mut cli = Cli::from_arg_matches(&matches)?;
        let given = |m: &clap::ArgMatches| -> Vec<String> {
            m.ids()
                .filter(|id| {
                    m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
                })
                .map(|id| id.as_str().to_string())
                .collect()
        };
        match (&mut cli.command, matches.subcommand()) {
            (Some(Command::Train(args)), Some(("train", m))) => args.explicit = given(m),
            (None, _) => cli.train.explicit = given(&matches),
            _ => {}
        }
        Ok(cli)
    }
}
