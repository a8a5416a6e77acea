//! `rs-train [train]`: a new run directory, its config.json, and the training.

use crate::args::{TrainArgs, VariantName, parse_seeds};
use crate::config::{Algo, RunConfig};
use crate::error::CliError;
use crate::run_dir::Output;
use crate::run_dir::train_on;
use anyhow::Context;
use rs_agent::{AgentSpec, EnvSpec, Variant};
use std::path::{Path, PathBuf};

/// Run `train`, with the stop signals routed to the run ([`crate::signals::install`]).
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    crate::signals::install();
    start(args).map(|_| ())
}

/// `train` without installing signal handlers (a host such as the Python package, whose own
/// interrupt handling asks the run to stop with [`crate::signals::request`]): the new run
/// directory, once trained.
pub fn start(args: &TrainArgs) -> anyhow::Result<PathBuf> {
    let config = config(args)?;
    let run_dir = new_run_dir(args, &config)?;
    let _lock = crate::lock::DirLock::acquire(&run_dir)?;
    // Another `train --out` of the same directory may have claimed it in between.
    check_fresh_dir(&run_dir)?;
    crate::files::write_atomic(
        &run_dir.join("config.json"),
        &serde_json::to_vec_pretty(&config)?,
    )
    .context("writing config.json")?;
    train_on(
        &run_dir,
        &config,
        None,
        Output {
            quiet: args.quiet,
            json: args.json,
            shared: None,
        },
    )?;
    Ok(run_dir)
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
        let betas = run_betas(config);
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

/// The β values of the agents actually trained, each once, in the order the agents first give
/// them (the flags' `--beta` list for a run from flags, a `--config` file's agents otherwise).
fn run_betas(config: &RunConfig) -> Vec<String> {
    let mut seen: Vec<u64> = Vec::new();
    let mut out = Vec::new();
    for a in &config.agents {
        if !seen.contains(&a.beta.to_bits()) {
            seen.push(a.beta.to_bits());
            out.push(a.beta.to_string());
        }
    }
    out
}

/// Refuse a `--out` that is a run already, or a file, or a directory with anything in it.
pub(crate) fn check_fresh_dir(dir: &Path) -> Result<(), CliError> {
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
    if !crate::lock::holds_only_lock(dir) {
        return Err(CliError::usage(format!(
            "--out {} exists and is not a run directory; refusing to overwrite it",
            dir.display()
        )));
    }
    Ok(())
}

/// The resolved run configuration: the paper's ([`RunConfig::paper`]) with these flags,
/// or, with `--config`, that file's with the flags given on the command line.
pub fn config(args: &TrainArgs) -> Result<RunConfig, CliError> {
    let flags = config_from_flags(args)?;
    let Some(path) = &args.config else {
        return Ok(flags);
    };
    let bytes = crate::files::read_user_file(path, crate::files::Input::Config, "--config")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| CliError::usage(format!("--config {}: is not UTF-8 text", path.display())))?;
    let mut base: RunConfig = serde_json::from_str(&text).map_err(|e| {
        CliError::usage(format!(
            "--config {}: not a run's config.json ({e})",
            path.display()
        ))
    })?;
    crate::config::check_version(&base.exptd_version)
        .map_err(|e| CliError::usage(format!("--config {}: {e}", path.display())))?;
    let given = |id: &str| args.explicit.iter().any(|e| e == id);
    base.exptd_version = flags.exptd_version.clone();
    if ["seeds", "beta", "lr", "lr_actor", "lr_critic"]
        .iter()
        .any(|id| given(id))
    {
        base.agents = flags.agents.clone();
    }
    if given("env") {
        base.env = flags.env.clone();
    } else {
        apply_env_flags(args, &mut base.env, given("max_steps"))?;
    }
    if given("variant") {
        base.variant = flags.variant;
    } else {
        apply_switches(args, &mut base.variant);
    }
    macro_rules! take {
        ($($field:ident),*) => {
            $(if given(stringify!($field)) {
                base.$field = flags.$field.clone();
            })*
        };
    }
    take!(
        algo,
        hidden,
        gamma,
        episodes,
        reward_scale,
        terminal_value,
        critic_loss,
        baseline,
        backend,
        checkpoint_every,
        eval_episodes,
        eval_seed,
        keep_checkpoints,
        keep_every
    );
    base.validate()?;
    Ok(base)
}

/// The configuration these flags give on their own.
fn config_from_flags(args: &TrainArgs) -> Result<RunConfig, CliError> {
    if args.max_steps == 0 {
        return Err(CliError::Usage("--max-steps must be at least 1".into()));
    }
    let seeds = parse_seeds(&args.seeds)?;
    let count = (seeds.len() as u128) * (args.beta.len() as u128) * (args.lr.len() as u128);
    if count > crate::limits::MAX_AGENTS as u128 {
        return Err(CliError::usage(format!(
            "--seeds × --beta × --lr gives {count} agents; at most {} in one run",
            crate::limits::MAX_AGENTS
        )));
    }
    let mut agents = Vec::new();
    for &seed in &seeds {
        for &beta in &args.beta {
            for &lr in &args.lr {
                agents.push(AgentSpec {
                    lr_actor: args.lr_actor.unwrap_or(lr),
                    lr_critic: args.lr_critic.unwrap_or(lr),
                    ..AgentSpec::new(seed, beta, lr)
                });
            }
        }
    }
    let mut config = RunConfig::paper(args.env, agents);
    apply_env_flags(args, &mut config.env, true)?;
    let mut variant = match args.variant {
        VariantName::Default => Variant::default(),
        VariantName::Authors => Variant::authors(),
    };
    apply_switches(args, &mut variant);
    config.algo = args.algo;
    if let Some(h) = &args.hidden {
        config.hidden.clone_from(h);
    }
    config.gamma = args.gamma;
    config.episodes = args.episodes;
    config.reward_scale = args.reward_scale;
    config.critic_loss = args.critic_loss;
    config.variant = variant;
    config.terminal_value = args.terminal_value;
    config.baseline = args.baseline;
    config.backend = args.backend;
    config.checkpoint_every = args.checkpoint_every;
    config.eval_episodes = args.eval_episodes;
    config.eval_seed = args.eval_seed;
    config.keep_checkpoints = args.keep_checkpoints;
    config.keep_every = args.keep_every;
    config.validate()?;
    Ok(config)
}

/// The variant switches given on the command line (`--terminal`, `--sign`,
/// `--discount-weighting`, `--critic-space`, `--stop-rule`) over `variant`.
fn apply_switches(args: &TrainArgs, variant: &mut Variant) {
    variant.terminal = args.terminal.unwrap_or(variant.terminal);
    variant.sign = args.sign.unwrap_or(variant.sign);
    variant.discount_weighting = args
        .discount_weighting
        .unwrap_or(variant.discount_weighting);
    variant.critic_space = args.critic_space.unwrap_or(variant.critic_space);
    variant.stop_rule = args.stop_rule.unwrap_or(variant.stop_rule);
}

/// `--max-steps` (where `max_steps`) and every `--set` over `env`.
fn apply_env_flags(args: &TrainArgs, env: &mut EnvSpec, max_steps: bool) -> Result<(), CliError> {
    if max_steps {
        env.set_param("max_episode_steps", f64::from(args.max_steps))
            .map_err(|e| CliError::Usage(e.to_string()))?;
    }
    crate::checkpoint_eval::apply_sets(env, &args.sets)
}
