//! Evaluation of checkpoints: test returns per agent and pooled over agents, under the
//! training physics, changed constants (`--set`) or a sweep of one constant (`--perturb`).

use crate::checkpoint;
use crate::config::RunConfig;
use crate::error::CliError;
use crate::run_files::{AgentEval, EvalReport};
use crate::stats::{Summary, summarize};
use anyhow::Context;
use rs_agent::EnvSpec;
use rs_agent::PopulationOps;
use std::path::Path;

const CI_METHOD: &str = "normal approximation: mean +/- 1.6449 * sd / sqrt(n)";
const RISK_METHOD: &str = "VaR10 = inf{r : F(r) > 0.1} = (floor(0.1 n) + 1)-th smallest return (the paper's definition); CVaR10 = mean of the worst 0.1 n returns with a fractional boundary weight (Rockafellar-Uryasev)";

/// Build the report from per-agent returns.
pub fn report(
    config: &RunConfig,
    returns: &[Vec<f64>],
    episodes: usize,
    seed: u64,
    ckpt: &Path,
) -> EvalReport {
    report_env(config, &config.env, returns, episodes, seed, ckpt)
}

fn report_env(
    config: &RunConfig,
    env: &EnvSpec,
    returns: &[Vec<f64>],
    episodes: usize,
    seed: u64,
    ckpt: &Path,
) -> EvalReport {
    let agents = config
        .agents
        .iter()
        .zip(returns)
        .enumerate()
        .map(|(k, (a, r))| AgentEval {
            agent: k,
            seed: a.seed,
            beta: a.beta,
            lr_actor: a.lr_actor,
            lr_critic: a.lr_critic,
            summary: summarize(r),
            returns: r.clone(),
        })
        .collect();
    let pooled: Vec<f64> = returns.iter().flatten().copied().collect();
    EvalReport {
        checkpoint: ckpt.display().to_string(),
        episodes,
        seed,
        env: env.clone(),
        ci_method: CI_METHOD.to_string(),
        risk_method: RISK_METHOD.to_string(),
        agents,
        pooled: summarize(&pooled),
    }
}

/// Print the per-agent table and the pooled row.
pub fn print_table(agents: &[AgentEval], pooled: &Summary) {
    crate::outln!(
        "{:>5} {:>6} {:>8} {:>9} {:>9} {:>9} {:>21} {:>9} {:>9} {:>9} {:>9}",
        "agent",
        "seed",
        "beta",
        "lr",
        "mean",
        "std",
        "90% CI of mean",
        "CVaR10",
        "VaR10",
        "min",
        "max"
    );
    let row = |label: String, seed: String, beta: String, lr: String, s: &Summary| {
        crate::outln!(
            "{label:>5} {seed:>6} {beta:>8} {lr:>9} {:>9.2} {:>9.2} {:>21} {:>9.2} {:>9.2} {:>9.2} {:>9.2}",
            s.mean,
            s.std,
            format!("[{:.2}, {:.2}]", s.ci90_low, s.ci90_high),
            s.cvar10,
            s.var10,
            s.min,
            s.max
        )
    };
    for a in agents {
        row(
            a.agent.to_string(),
            a.seed.to_string(),
            a.beta.to_string(),
            format!("{:e}", a.lr_actor),
            &a.summary,
        );
    }
    row("all".into(), "-".into(), "-".into(), "-".into(), pooled);
}

/// A `--perturb name=start:stop:step` sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The constant.
    pub name: String,
    /// The values, start to stop inclusive.
    pub values: Vec<f64>,
    /// The text as given (`length=0.2:0.8:0.1`), for the output file's name.
    pub spec: String,
}

/// Parse `name=start:stop:step`, refusing sweeps of more than
/// [`MAX_SWEEP_POINTS`](crate::limits::MAX_SWEEP_POINTS) values.
pub fn parse_sweep(s: &str) -> Result<Sweep, String> {
    let (name, range) = s
        .split_once('=')
        .ok_or_else(|| format!("expected NAME=START:STOP:STEP, got '{s}'"))?;
    let parts: Vec<f64> = range
        .split(':')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{x}' is not a number in '{s}'"))
        })
        .collect::<Result<_, _>>()?;
    let [start, stop, step] = parts[..] else {
        return Err(format!("expected NAME=START:STOP:STEP, got '{s}'"));
    };
    if !(step > 0.0 && step.is_finite() && start.is_finite() && stop.is_finite() && start <= stop) {
        return Err(format!("need START <= STOP and STEP > 0 in '{s}'"));
    }
    // Counted in f64 first: (stop − start) / step may be far beyond any integer type.
    let count = ((stop - start) / step + 1e-9).floor() + 1.0;
    let max = crate::limits::MAX_SWEEP_POINTS;
    if count.is_nan() || count > max as f64 {
        return Err(format!(
            "'{s}' gives {count:.3e} values; at most {max} (use a larger STEP)"
        ));
    }
    let n = count as usize;
    // Values rounded to 12 significant decimals so 0.2 + 3·0.1 prints as 0.5.
    let values = (0..n)
        .map(|i| {
            let v = start + i as f64 * step;
            format!("{v:.12}").parse::<f64>().unwrap_or(v)
        })
        .collect();
    Ok(Sweep {
        name: name.trim().to_string(),
        values,
        spec: s.trim().to_string(),
    })
}

/// Parse `name=value`.
pub fn parse_set(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("expected NAME=VALUE, got '{s}'"))?;
    let v = value
        .trim()
        .parse::<f64>()
        .map_err(|_| format!("'{value}' is not a number in '{s}'"))?;
    Ok((name.trim().to_string(), v))
}

/// Apply `--set` pairs to an environment, as usage errors when refused.
pub fn apply_sets(env: &mut EnvSpec, sets: &[(String, f64)]) -> Result<(), CliError> {
    for (name, value) in sets {
        env.set_param(name, *value).map_err(|e| {
            CliError::Usage(format!(
                "--set {name}={}: {e}",
                rs_envs::short_number(*value)
            ))
        })?;
    }
    Ok(())
}

/// What `eval` was asked for.
#[derive(Debug, Clone)]
pub struct EvalOptions<'a> {
    /// Test episodes per agent.
    pub episodes: usize,
    /// Seed of the test episodes (default: the run's).
    pub seed: Option<u64>,
    /// `--set` changes.
    pub sets: &'a [(String, f64)],
    /// `--perturb` sweep.
    pub sweep: Option<&'a Sweep>,
    /// Print JSON.
    pub json: bool,
    /// The backend evaluated on.
    pub backend: crate::config::BackendKind,
}

/// A backend's name as `--backend` and `config.json` spell it (`ndarray`, `flex`).
pub fn backend_name(backend: crate::config::BackendKind) -> String {
    clap::ValueEnum::to_possible_value(&backend)
        .map_or_else(|| "backend".to_string(), |v| v.get_name().to_string())
}

/// The stem of an evaluation's output files, named by everything that determines its
/// numbers, so that evaluations with other settings never overwrite each other:
/// `eval-ep-000030-n1000-s12345-ndarray[-length=0.8…][-perturb-length=0.2:0.8:0.1]`.
pub fn output_stem(ckpt: &Path, opts: &EvalOptions<'_>, seed: u64) -> String {
    let ckpt_name = ckpt
        .file_name()
        .map_or_else(|| "checkpoint".into(), |n| n.to_string_lossy().into_owned());
    let backend = backend_name(opts.backend);
    let mut stem = format!("eval-{ckpt_name}-n{}-s{seed}-{backend}", opts.episodes);
    for (name, value) in opts.sets {
        stem.push_str(&format!("-{name}={value}"));
    }
    if let Some(sw) = opts.sweep {
        stem.push_str(&format!("-perturb-{}", sw.spec));
    }
    // Only characters that are safe in a file name on every system.
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.=:,+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    // A name stays well within every file system's 255 bytes (with `.json`): many or long
    // settings are replaced by a hash of them; the file itself holds every constant used.
    if safe.len() <= MAX_STEM {
        return safe;
    }
    let cut = safe
        .char_indices()
        .nth(MAX_STEM - 24)
        .map_or(safe.len(), |(i, _)| i);
    format!("{}-h{:016x}", &safe[..cut], fnv1a(safe.as_bytes()))
}

/// The longest [`output_stem`] before the settings are replaced by their hash.
pub const MAX_STEM: usize = 160;

/// 64-bit FNV-1a: a hash that is the same on every machine and in every version.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The `eval` command on backend B. Results go to their own files in the run directory (or
/// the checkpoint directory, when a checkpoint was named), named by [`output_stem`]; the
/// `eval.json` that training wrote is never overwritten.
pub fn run<B: PopulationOps>(
    path: &Path,
    checked: &checkpoint::Checked,
    opts: &EvalOptions<'_>,
) -> anyhow::Result<()> {
    let (episodes, json, sets) = (opts.episodes, opts.json, opts.sets);
    let checkpoint::Checked {
        run_dir,
        ckpt,
        state,
        ..
    } = checked;
    let config = &state.payload.config;
    let seed = opts.seed.unwrap_or(config.eval_seed);
    let device = B::Device::default();
    let actor = checkpoint::load_actor::<B>(ckpt, state, &device)?;
    let seeds: Vec<u64> = config.agents.iter().map(|a| a.seed).collect();
    let mut env = config.env.clone();
    apply_sets(&mut env, sets)?;
    let out_dir = if path == run_dir { run_dir } else { ckpt };
    let stem = output_stem(ckpt, opts, seed);
    let stop = || crate::signals::token().is_cancelled();

    match opts.sweep {
        None => {
            let returns = rs_agent::runner::evaluation::evaluate_until(
                &actor, &env, &seeds, episodes, seed, &stop,
            )?
            .ok_or_else(|| CliError::stopped("the test"))?;
            let rep = report_env(config, &env, &returns, episodes, seed, ckpt);
            let file = out_dir.join(format!("{stem}.json"));
            // The results first: a file that cannot be written loses nothing shown.
            if json {
                crate::outln!("{}", serde_json::to_string_pretty(&rep)?);
            } else {
                crate::outln!(
                    "{} test episodes per agent, seed {seed}, {}",
                    episodes,
                    ckpt.display()
                );
                print_table(&rep.agents, &rep.pooled);
            }
            crate::files::write_atomic(&file, &serde_json::to_vec_pretty(&rep)?)?;
            if !json {
                crate::outln!("wrote {}", file.display());
            }
        }
        Some(sw) => {
            // Every value's environment is made (and checked) before any is tested.
            let envs = sweep_envs(&env, sw)?;
            let mut rows = Vec::new();
            for (v, e) in &envs {
                let returns = rs_agent::runner::evaluation::evaluate_until(
                    &actor, e, &seeds, episodes, seed, &stop,
                )?
                .ok_or_else(|| CliError::stopped("the sweep"))?;
                rows.push((*v, report_env(config, e, &returns, episodes, seed, ckpt)));
            }
            write_sweep(&rows, sw, episodes, json, (out_dir, &stem))?;
        }
    }
    Ok(())
}

/// The environment at each value of a sweep, every one checked.
fn sweep_envs(env: &EnvSpec, sw: &Sweep) -> Result<Vec<(f64, EnvSpec)>, CliError> {
    sw.values
        .iter()
        .map(|&v| {
            let mut e = env.clone();
            e.set_param(&sw.name, v).map(|()| (v, e)).map_err(|err| {
                CliError::Usage(format!(
                    "--perturb {}={}: {err}",
                    sw.name,
                    rs_envs::short_number(v)
                ))
            })
        })
        .collect()
}

/// A sweep's table (or JSON) printed, then written as `stem.csv` and `stem.json`.
fn write_sweep(
    rows: &[(f64, EvalReport)],
    sw: &Sweep,
    episodes: usize,
    json: bool,
    (out_dir, stem): (&Path, &str),
) -> anyhow::Result<()> {
    let mut csv = String::from("value,mean,ci90_low,ci90_high,cvar10,var10,min,max\n");
    for (v, r) in rows {
        let s = &r.pooled;
        csv.push_str(&format!(
            "{v},{},{},{},{},{},{},{}\n",
            s.mean, s.ci90_low, s.ci90_high, s.cvar10, s.var10, s.min, s.max
        ));
    }
    let json_rows: Vec<_> = rows
        .iter()
        .map(|(v, r)| serde_json::json!({ "value": v, "report": r }))
        .collect();
    let body = serde_json::json!({ "parameter": sw.name, "rows": json_rows });
    // The results first: a file that cannot be written loses nothing shown.
    if json {
        crate::outln!("{}", serde_json::to_string_pretty(&body)?);
    } else {
        crate::outln!(
            "{:>10} {:>9} {:>9}   (all agents pooled, {episodes} episodes each)",
            sw.name,
            "mean",
            "CVaR10"
        );
        for (v, r) in rows {
            crate::outln!("{v:>10} {:>9.2} {:>9.2}", r.pooled.mean, r.pooled.cvar10);
        }
    }
    let csv_file = out_dir.join(format!("{stem}.csv"));
    crate::files::write_atomic(&csv_file, csv.as_bytes())?;
    crate::files::write_atomic(
        &out_dir.join(format!("{stem}.json")),
        &serde_json::to_vec_pretty(&body)?,
    )
    .context("writing the sweep")?;
    if !json {
        crate::outln!("wrote {}", csv_file.display());
    }
    Ok(())
}
