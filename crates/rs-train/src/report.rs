//! `rs-train report DIR…`: merge an experiment's shards, choose each configuration's learning
//! rate, test the chosen agents under perturbed physics, and write `report.md`,
//! `report.json` and the plots.
//!
//! Merging refuses directories made with different plans, a job given twice, missing jobs
//! and unfinished populations, each with a message that says what to run. Everything the
//! report computes depends only on the agents' results (every agent is independent of its
//! population), so the shards of an experiment give the same report as the unsharded run.
//!
//! Rules, stated again in `report.md`:
//! - the learning rate of a configuration (preset × environment × learner × β × variant ×
//!   reward scale) is the one with the highest mean over seeds of the mean training return
//!   over the last 10% of episodes (ties: the smaller rate);
//! - per seed, the test statistics are those of its 1,000 test episodes (mean, CVaR10, VaR10);
//!   across seeds the report gives the mean with a 90% percentile-bootstrap interval
//!   ([`stats::bootstrap_ci`]) and the interquartile mean;
//! - learning curves: 10-episode averages of the training return, mean over seeds with a
//!   normal-approximation 90% band;
//! - a claim is *supported* when the 90% bootstrap interval of the paired (same seed)
//!   difference lies above zero, *contradicted* when it lies below, and *not shown* otherwise.

use crate::checkpoint;
use crate::config::{BackendKind, RunConfig};
use crate::error::CliError;
use crate::experiment::{ExperimentEnv, Job, Manifest, Plan, Preset, Setup};
use crate::plots::{self, Bar, LineChart, Series};
use crate::stats::{self, Summary};
use anyhow::Context;
use burn::tensor::backend::Backend;
use rs_agent::EnvSpec;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What `report` is asked to do.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The experiment directories (one, or every shard).
    pub dirs: Vec<PathBuf>,
    /// Where the report goes.
    pub out: PathBuf,
    /// Test episodes per agent under each perturbed constant.
    pub perturb_episodes: usize,
    /// No progress output.
    pub quiet: bool,
}

/// One trained agent, as the report sees it.
#[derive(Debug, Clone)]
struct Agent {
    job: Job,
    pop_dir: PathBuf,
    pop_index: usize,
    train: Vec<f64>,
    test: Summary,
}

/// Every agent of a plan, from one or more directories.
#[derive(Debug)]
struct Merged {
    plan: Plan,
    agents: Vec<Agent>,
    train_seconds: f64,
    eval_seconds: f64,
    env_steps: u64,
    shards: Vec<String>,
    populations: Vec<PopulationTiming>,
}

/// One population's size and time, as its `summary.json` has them.
#[derive(Debug, Clone)]
struct PopulationTiming {
    dir: String,
    jobs: Vec<usize>,
    env_steps: u64,
    train_seconds: f64,
    eval_seconds: f64,
}

impl Merged {
    /// The index in `agents` of each agent key.
    fn index_by_key(&self) -> HashMap<String, usize> {
        self.agents
            .iter()
            .enumerate()
            .map(|(i, a)| (a.job.agent_key(), i))
            .collect()
    }
}

fn bad(path: &Path, reason: impl Into<String>) -> CliError {
    CliError::BadRun {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn plan_difference(a: &Plan, b: &Plan) -> String {
    let mut d = Vec::new();
    if a.presets != b.presets {
        d.push(format!("presets {:?} vs {:?}", a.presets, b.presets));
    }
    if a.seeds != b.seeds {
        d.push(format!("{} seeds vs {}", a.seeds.len(), b.seeds.len()));
    }
    if a.lrs != b.lrs {
        d.push(format!("rates {:?} vs {:?}", a.lrs, b.lrs));
    }
    if a.episodes != b.episodes {
        d.push(format!("--episodes {:?} vs {:?}", a.episodes, b.episodes));
    }
    if a.eval_episodes != b.eval_episodes {
        d.push(format!(
            "--eval-episodes {} vs {}",
            a.eval_episodes, b.eval_episodes
        ));
    }
    if a.backend != b.backend {
        d.push(format!("backend {:?} vs {:?}", a.backend, b.backend));
    }
    if a.exptd_version != b.exptd_version {
        d.push(format!("exptd {} vs {}", a.exptd_version, b.exptd_version));
    }
    d.join(", ")
}

fn describe(j: &Job) -> String {
    format!(
        "{} {} lr {:e} seed {}",
        j.setup.preset.name(),
        j.setup.label,
        j.lr,
        j.seed
    )
}

/// Read and check every directory, and load every agent.
fn merge(dirs: &[PathBuf]) -> Result<Merged, CliError> {
    let mut manifests: Vec<(PathBuf, Manifest)> = Vec::new();
    for d in dirs {
        let path = d.join("jobs.json");
        let bytes = std::fs::read(&path).map_err(|_| {
            bad(
                d,
                "not an experiment directory (no jobs.json); make one with `rs-train experiment`",
            )
        })?;
        let m: Manifest =
            serde_json::from_slice(&bytes).map_err(|e| bad(&path, format!("unreadable: {e}")))?;
        manifests.push((d.clone(), m));
    }
    let (first_dir, first) = &manifests[0];
    for (d, m) in &manifests[1..] {
        if m.plan != first.plan {
            return Err(bad(
                d,
                format!(
                    "made with a different plan than {} ({}); only shards of one experiment merge",
                    first_dir.display(),
                    plan_difference(&first.plan, &m.plan)
                ),
            ));
        }
    }
    let plan = first.plan.clone();
    let expected = plan.training_jobs();
    // slot[job] = (directory, population entry, position in the population)
    let mut slots: Vec<Option<(usize, usize, usize)>> = vec![None; expected.len()];
    for (mi, (d, m)) in manifests.iter().enumerate() {
        if m.total_jobs != expected.len() {
            return Err(bad(d, "jobs.json does not match its own plan"));
        }
        for j in &m.jobs {
            if expected.get(j.index) != Some(j) {
                return Err(bad(
                    d,
                    format!("job {} does not match the plan's job list", j.index),
                ));
            }
        }
        for (pi, pop) in m.populations.iter().enumerate() {
            for (pos, &ji) in pop.jobs.iter().enumerate() {
                if ji >= expected.len() {
                    return Err(bad(d, format!("job {ji} is not in the plan")));
                }
                if let Some((other, _, _)) = slots[ji] {
                    return Err(bad(
                        d,
                        format!(
                            "job {ji} ({}) is also in {}: the same shard given twice?",
                            describe(&expected[ji]),
                            manifests[other].0.display()
                        ),
                    ));
                }
                slots[ji] = Some((mi, pi, pos));
            }
        }
    }
    let shards: Vec<String> = manifests
        .iter()
        .map(|(_, m)| {
            m.shard
                .map_or("all".to_string(), |s| format!("{}/{}", s.index, s.count))
        })
        .collect();
    let missing: Vec<usize> = (0..expected.len())
        .filter(|&i| slots[i].is_none())
        .collect();
    if let Some(&m) = missing.first() {
        return Err(CliError::Usage(format!(
            "incomplete experiment: {} of {} jobs are in none of the given directories \
             (first: job {m}, {}); given shards: {}. Run the missing shards with the same \
             flags and report all their directories together",
            missing.len(),
            expected.len(),
            describe(&expected[m]),
            shards.join(", ")
        )));
    }

    let mut agents: Vec<Option<Agent>> = vec![None; expected.len()];
    let (mut train_seconds, mut eval_seconds, mut env_steps) = (0.0, 0.0, 0u64);
    let mut populations = Vec::new();
    for (d, m) in &manifests {
        for pop in &m.populations {
            let dir = d.join(&pop.dir);
            let rerun = format!(
                "re-run `rs-train experiment` for this directory (same flags{}) to finish it",
                m.shard.map_or(String::new(), |s| format!(
                    ", --shard {}/{}",
                    s.index, s.count
                ))
            );
            if !dir.is_dir() {
                return Err(bad(
                    &dir,
                    format!(
                        "missing: the jobs {:?} were never trained; {rerun}",
                        pop.jobs
                    ),
                ));
            }
            let summary_path = dir.join("summary.json");
            let summary: serde_json::Value = std::fs::read(&summary_path)
                .ok()
                .and_then(|b| serde_json::from_slice(&b).ok())
                .ok_or_else(|| bad(&dir, format!("unfinished (no summary.json); {rerun}")))?;
            let timing = PopulationTiming {
                dir: pop.dir.clone(),
                jobs: pop.jobs.clone(),
                env_steps: summary["env_steps"].as_u64().unwrap_or(0),
                train_seconds: summary["train_seconds"].as_f64().unwrap_or(0.0),
                eval_seconds: summary["eval_seconds"].as_f64().unwrap_or(0.0),
            };
            train_seconds += timing.train_seconds;
            eval_seconds += timing.eval_seconds;
            env_steps += timing.env_steps;
            populations.push(timing);
            let config = RunConfig::load(&dir)?;
            if config.agents.len() != pop.jobs.len() {
                return Err(bad(
                    &dir,
                    "config.json does not hold this population's agents",
                ));
            }
            for (k, (a, &ji)) in config.agents.iter().zip(&pop.jobs).enumerate() {
                let j = &expected[ji];
                if a.seed != j.seed
                    || a.beta != j.setup.beta
                    || a.lr_actor != j.lr
                    || config.variant_of(k) != j.setup.variant
                    || config.reward_scale_of(k) != j.setup.reward_scale
                {
                    return Err(bad(
                        &dir,
                        format!("agent for job {ji} ({}) differs from the plan", describe(j)),
                    ));
                }
            }
            let train = read_training_returns(&dir, &config.budgets())?;
            let test = read_test_summaries(&dir, pop.jobs.len(), m.plan.eval_episodes)?;
            for (pos, ((&ji, train), test)) in pop.jobs.iter().zip(train).zip(test).enumerate() {
                agents[ji] = Some(Agent {
                    job: expected[ji].clone(),
                    pop_dir: dir.clone(),
                    pop_index: pos,
                    train,
                    test,
                });
            }
        }
    }
    let agents = agents
        .into_iter()
        .enumerate()
        .map(|(i, a)| a.ok_or_else(|| CliError::Usage(format!("job {i} has no results"))))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Merged {
        plan,
        agents,
        train_seconds,
        eval_seconds,
        env_steps,
        shards,
        populations,
    })
}

/// Training returns per agent from `metrics.csv` (every episode, in order).
fn read_training_returns(dir: &Path, episodes: &[u64]) -> Result<Vec<Vec<f64>>, CliError> {
    let agents = episodes.len();
    let path = dir.join("metrics.csv");
    let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(&path, e.to_string()))?;
    let headers = reader
        .headers()
        .map_err(|e| bad(&path, e.to_string()))?
        .clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(&path, format!("no column '{name}'")))
    };
    let (c_agent, c_episode, c_return) = (col("agent")?, col("episode")?, col("return")?);
    let mut out: Vec<Vec<f64>> = episodes
        .iter()
        .map(|&e| Vec::with_capacity(e as usize))
        .collect();
    for row in reader.records() {
        let row = row.map_err(|e| bad(&path, e.to_string()))?;
        let field = |c: usize| row.get(c).unwrap_or("");
        let parse_err = || bad(&path, format!("bad row: {row:?}"));
        let k: usize = field(c_agent).parse().map_err(|_| parse_err())?;
        let e: usize = field(c_episode).parse().map_err(|_| parse_err())?;
        let r: f64 = field(c_return).parse().map_err(|_| parse_err())?;
        if k >= agents || e != out[k].len() {
            return Err(parse_err());
        }
        out[k].push(r);
    }
    if let Some(k) = (0..agents).find(|&k| out[k].len() as u64 != episodes[k]) {
        return Err(bad(
            &path,
            format!(
                "incomplete: agent {k} has not all its {} episodes",
                episodes[k]
            ),
        ));
    }
    Ok(out)
}

/// Per-agent test summaries from `eval.json`.
fn read_test_summaries(
    dir: &Path,
    agents: usize,
    episodes: usize,
) -> Result<Vec<Summary>, CliError> {
    let path = dir.join("eval.json");
    let v: serde_json::Value = std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .ok_or_else(|| bad(&path, "missing or unreadable"))?;
    if v["episodes"].as_u64() != Some(episodes as u64) {
        return Err(bad(
            &path,
            format!("not {episodes} test episodes per agent"),
        ));
    }
    let list = v["agents"]
        .as_array()
        .filter(|a| a.len() == agents)
        .ok_or_else(|| bad(&path, "not one entry per agent"))?;
    list.iter()
        .map(|a| {
            serde_json::from_value(a["summary"].clone())
                .map_err(|e| bad(&path, format!("bad summary: {e}")))
        })
        .collect()
}

/// A statistic across seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AcrossSeeds {
    /// Mean over seeds.
    pub mean: f64,
    /// Interquartile mean over seeds.
    pub iqm: f64,
    /// 90% percentile-bootstrap interval of the mean.
    pub ci90: (f64, f64),
}

fn across(x: &[f64], seed: u64) -> AcrossSeeds {
    AcrossSeeds {
        mean: stats::mean(x),
        iqm: stats::iqm(x),
        ci90: stats::bootstrap_ci(x, stats::mean, seed),
    }
}

/// One configuration of a preset with its chosen learning rate.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigResult {
    /// Preset.
    pub preset: Preset,
    /// Label within the preset.
    pub label: String,
    /// Environment.
    pub env: ExperimentEnv,
    /// β.
    pub beta: f64,
    /// The setup.
    #[serde(skip)]
    pub setup: Setup,
    /// Mean over seeds of the last-10% training return, per learning rate of the grid.
    pub lr_scores: Vec<(f64, f64)>,
    /// The chosen learning rate.
    pub lr: f64,
    /// Training episodes.
    pub episodes: u64,
    /// Mean training return over all episodes (area under the learning curve).
    pub train_mean: AcrossSeeds,
    /// Mean training return over the last 10% of episodes.
    pub train_last: AcrossSeeds,
    /// Test mean return.
    pub test_mean: AcrossSeeds,
    /// Test CVaR10.
    pub test_cvar10: AcrossSeeds,
    /// Test VaR10.
    pub test_var10: AcrossSeeds,
    /// Per seed: (seed, train mean, test mean, test CVaR10).
    pub per_seed: Vec<(u64, f64, f64, f64)>,
    /// The learning curve: (episode at the block's end, mean, band low, band high).
    pub curve: Vec<(f64, f64, f64, f64)>,
    /// Indices of the chosen agents (by seed) in the merged list.
    #[serde(skip)]
    agents: Vec<usize>,
}

fn last_tenth(r: &[f64]) -> f64 {
    let k = r.len().div_ceil(10).max(1);
    stats::mean(&r[r.len() - k..])
}

/// 10-episode block means, mean over agents with a normal 90% band.
fn curve(agents: &[&Agent]) -> Vec<(f64, f64, f64, f64)> {
    let episodes = agents[0].train.len();
    let blocks = episodes / 10;
    (0..blocks.max(1))
        .map(|b| {
            let (lo, hi) = if blocks == 0 {
                (0, episodes)
            } else {
                (b * 10, b * 10 + 10)
            };
            let per: Vec<f64> = agents
                .iter()
                .map(|a| stats::mean(&a.train[lo..hi]))
                .collect();
            let s = stats::summarize(&per);
            (hi as f64, s.mean, s.ci90_low, s.ci90_high)
        })
        .collect()
}

fn analyse(m: &Merged) -> Vec<ConfigResult> {
    let by_key = m.index_by_key();
    let all = m.plan.jobs();
    let mut out = Vec::new();
    for &preset in &m.plan.presets {
        let mut setups: Vec<Setup> = Vec::new();
        for j in all.iter().filter(|j| j.setup.preset == preset) {
            if !setups.iter().any(|s| s.label == j.setup.label) {
                setups.push(j.setup.clone());
            }
        }
        for setup in setups {
            let agents_for = |lr: f64| -> Vec<usize> {
                m.plan
                    .seeds
                    .iter()
                    .map(|&seed| {
                        let job = Job {
                            index: 0,
                            setup: setup.clone(),
                            lr,
                            seed,
                        };
                        by_key[&job.agent_key()]
                    })
                    .collect()
            };
            let lr_scores: Vec<(f64, f64)> = m
                .plan
                .lrs
                .iter()
                .map(|&lr| {
                    let scores: Vec<f64> = agents_for(lr)
                        .iter()
                        .map(|&i| last_tenth(&m.agents[i].train))
                        .collect();
                    (lr, stats::mean(&scores))
                })
                .collect();
            let mut sorted = lr_scores.clone();
            sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (lr, _) =
                sorted
                    .iter()
                    .copied()
                    .fold((f64::NAN, f64::NEG_INFINITY), |best, (lr, s)| {
                        if s > best.1 { (lr, s) } else { best }
                    });
            let idx = agents_for(lr);
            let chosen: Vec<&Agent> = idx.iter().map(|&i| &m.agents[i]).collect();
            let seed = 0x5EED ^ out.len() as u64;
            let col =
                |f: &dyn Fn(&Agent) -> f64| -> Vec<f64> { chosen.iter().map(|a| f(a)).collect() };
            out.push(ConfigResult {
                preset,
                label: setup.label.clone(),
                env: setup.env,
                beta: setup.beta,
                lr_scores,
                lr,
                episodes: setup.episodes,
                train_mean: across(&col(&|a| stats::mean(&a.train)), seed),
                train_last: across(&col(&|a| last_tenth(&a.train)), seed),
                test_mean: across(&col(&|a| a.test.mean), seed),
                test_cvar10: across(&col(&|a| a.test.cvar10), seed),
                test_var10: across(&col(&|a| a.test.var10), seed),
                per_seed: chosen
                    .iter()
                    .map(|a| {
                        (
                            a.job.seed,
                            stats::mean(&a.train),
                            a.test.mean,
                            a.test.cvar10,
                        )
                    })
                    .collect(),
                curve: curve(&chosen),
                setup,
                agents: idx,
            });
        }
    }
    out
}

/// Test results under one perturbed constant.
#[derive(Debug, Clone, Serialize)]
pub struct PerturbPoint {
    /// Value of the constant.
    pub value: f64,
    /// Test mean return across seeds.
    pub mean: AcrossSeeds,
    /// Test CVaR10 across seeds.
    pub cvar10: AcrossSeeds,
}

/// One configuration tested under one kind of perturbation.
#[derive(Debug, Clone, Serialize)]
pub struct PerturbResult {
    /// Preset.
    pub preset: Preset,
    /// Configuration label.
    pub label: String,
    /// What is changed: `length` (consistent: `polemass_length` follows), `length-only` (the
    /// authors' way: `polemass_length` stays 0.05) or `link_length_1`.
    pub kind: String,
    /// The points.
    pub points: Vec<PerturbPoint>,
}

/// The perturbations of an environment: (kind, values, how to set one value).
fn perturbations(env: ExperimentEnv) -> Vec<(&'static str, Vec<f64>)> {
    let grid = |a: f64, n: usize| {
        (0..n)
            .map(|i| ((a + 0.1 * i as f64) * 10.0).round() / 10.0)
            .collect()
    };
    match env {
        ExperimentEnv::Cartpole => vec![("length", grid(0.2, 7)), ("length-only", grid(0.2, 7))],
        ExperimentEnv::Acrobot => vec![("link_length_1", grid(0.7, 7))],
    }
}

fn perturbed(base: &EnvSpec, kind: &str, value: f64) -> EnvSpec {
    let mut e = base.clone();
    let set = |e: &mut EnvSpec, n: &str, v: f64| {
        e.set_param(n, v)
            .expect("the perturbation grid holds physical values")
    };
    match kind {
        "length" => set(&mut e, "length", value),
        "length-only" => {
            set(&mut e, "length", value);
            set(&mut e, "polemass_length", 0.05);
        }
        other => set(&mut e, other, value),
    }
    e
}

/// Test the chosen agents of Figs 1 and 4 under every perturbation, one batch per population.
fn perturb<B: Backend>(
    m: &Merged,
    configs: &[ConfigResult],
    episodes: usize,
) -> anyhow::Result<Vec<PerturbResult>> {
    let device = B::Device::default();
    let chosen: Vec<&ConfigResult> = configs
        .iter()
        .filter(|c| matches!(c.preset, Preset::Fig1 | Preset::Fig4))
        .collect();
    // (config, kind, value bits) -> per seed: (seed, mean, CVaR10)
    type Point = (usize, String, u64);
    let mut results: HashMap<Point, Vec<(u64, f64, f64)>> = HashMap::new();
    let mut pops: Vec<PathBuf> = chosen
        .iter()
        .flat_map(|c| c.agents.iter().map(|&i| m.agents[i].pop_dir.clone()))
        .collect();
    pops.sort();
    pops.dedup();
    for pop in pops {
        let (_, ckpt) = checkpoint::resolve(&pop)?;
        let state = checkpoint::read_state(&ckpt)?;
        let actor = checkpoint::load_actor::<B>(&ckpt, &state, &device)?;
        let (mut sel, mut envs, mut seeds, mut tags) = (vec![], vec![], vec![], vec![]);
        for (ci, c) in chosen.iter().enumerate() {
            for (kind, values) in perturbations(c.env) {
                for &v in &values {
                    for &i in &c.agents {
                        let a = &m.agents[i];
                        if a.pop_dir == pop {
                            sel.push(a.pop_index);
                            envs.push(perturbed(&state.config.env, kind, v));
                            seeds.push(a.job.seed);
                            tags.push(((ci, kind.to_string(), v.to_bits()), a.job.seed));
                        }
                    }
                }
            }
        }
        if sel.is_empty() {
            continue;
        }
        let returns = rs_agent::evaluation::evaluate_each(
            &actor.select(&sel),
            &envs,
            &seeds,
            episodes,
            state.config.eval_seed,
        )
        .with_context(|| format!("testing {} under perturbations", pop.display()))?;
        for ((tag, seed), r) in tags.into_iter().zip(returns) {
            let s = stats::summarize(&r);
            results
                .entry(tag)
                .or_default()
                .push((seed, s.mean, s.cvar10));
        }
    }
    let mut out = Vec::new();
    for (ci, c) in chosen.iter().enumerate() {
        for (kind, values) in perturbations(c.env) {
            let points = values
                .iter()
                .map(|&v| {
                    // In seed order, whichever populations the seeds trained in (the
                    // bootstrap resamples by position).
                    let mut r = results[&(ci, kind.to_string(), v.to_bits())].clone();
                    r.sort_by_key(|x| x.0);
                    let means: Vec<f64> = r.iter().map(|x| x.1).collect();
                    let cvars: Vec<f64> = r.iter().map(|x| x.2).collect();
                    PerturbPoint {
                        value: v,
                        mean: across(&means, 0xBEEF ^ ci as u64),
                        cvar10: across(&cvars, 0xBEEF ^ ci as u64),
                    }
                })
                .collect();
            out.push(PerturbResult {
                preset: c.preset,
                label: c.label.clone(),
                kind: kind.to_string(),
                points,
            });
        }
    }
    Ok(out)
}

/// A claim of the paper and what this run says about it.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    /// The claim.
    pub claim: String,
    /// Which mathematics: `default` or `authors`.
    pub variant: String,
    /// The comparison made.
    pub comparison: String,
    /// Mean paired difference and its 90% bootstrap interval.
    pub difference: Option<AcrossSeeds>,
    /// `supported`, `not shown`, `contradicted` or `not run`.
    pub verdict: String,
}

fn verdict(d: &AcrossSeeds, want_positive: bool) -> &'static str {
    let (lo, hi) = d.ci90;
    match (want_positive, lo > 0.0, hi < 0.0) {
        (true, true, _) => "supported",
        (true, _, true) => "contradicted",
        (false, true, _) => "contradicted",
        (false, _, _) => "supported",
        _ => "not shown",
    }
}

/// The claims of section IV, under the default mathematics and the `authors` variant.
fn claims(configs: &[ConfigResult]) -> Vec<Claim> {
    let find = |preset: Preset, label: &str| {
        configs
            .iter()
            .find(|c| c.preset == preset && c.label == label)
    };
    // per-seed metric of a config
    type Metric = fn(&(u64, f64, f64, f64)) -> f64;
    let train: Metric = |s| s.1;
    let test: Metric = |s| s.2;
    let cvar: Metric = |s| s.3;
    let diff = |a: &ConfigResult, b: &ConfigResult, f: Metric| -> AcrossSeeds {
        let d: Vec<f64> = a
            .per_seed
            .iter()
            .zip(&b.per_seed)
            .map(|(x, y)| f(x) - f(y))
            .collect();
        across(&d, 0xC1A1)
    };
    let mut out = Vec::new();
    let mut push = |claim: &str,
                    variant: &str,
                    a: Option<&ConfigResult>,
                    b: Option<&ConfigResult>,
                    f: Metric,
                    what: &str,
                    want_positive: bool| {
        let (comparison, difference, v) = match (a, b) {
            (Some(a), Some(b)) => {
                let d = diff(a, b, f);
                (
                    format!(
                        "{what}: {} {} − {} {}",
                        a.preset.name(),
                        a.label,
                        b.preset.name(),
                        b.label
                    ),
                    Some(d),
                    verdict(&d, want_positive).to_string(),
                )
            }
            _ => (what.to_string(), None, "not run".to_string()),
        };
        out.push(Claim {
            claim: claim.to_string(),
            variant: variant.to_string(),
            comparison,
            difference,
            verdict: v,
        });
    };
    let cp0 = find(Preset::Fig1, "b0");
    let ac0 = find(Preset::Fig4, "b0");
    for (variant, cp_pos, cp_neg, ac_pos, ac_neg) in [
        (
            "default",
            find(Preset::Fig1, "b0.001"),
            find(Preset::Fig1, "b-0.001"),
            find(Preset::Fig4, "b0.1"),
            find(Preset::Fig4, "b-0.01"),
        ),
        (
            "authors",
            find(Preset::Ablation, "cartpole-authors-b0.001"),
            find(Preset::Ablation, "cartpole-authors-b-0.001"),
            find(Preset::Ablation, "acrobot-authors-b0.1"),
            find(Preset::Ablation, "acrobot-authors-b-0.01"),
        ),
    ] {
        for (beta, c) in [("+0.001", cp_pos), ("−0.001", cp_neg)] {
            push(
                &format!("Cart-Pole: β = {beta} learns faster than neutral (Fig. 1)"),
                variant,
                c,
                cp0,
                train,
                "mean training return over all episodes",
                true,
            );
            push(
                &format!("Cart-Pole: β = {beta} has a higher test mean than neutral (Fig. 1)"),
                variant,
                c,
                cp0,
                test,
                "test mean",
                true,
            );
            push(
                &format!("Cart-Pole: β = {beta} has a higher test CVaR10 than neutral (Fig. 1)"),
                variant,
                c,
                cp0,
                cvar,
                "test CVaR10",
                true,
            );
        }
        push(
            "Acrobot: risk-averse β = −0.01 has a higher test CVaR10 than neutral (Fig. 4)",
            variant,
            ac_neg,
            ac0,
            cvar,
            "test CVaR10",
            true,
        );
        push(
            "Acrobot: β = −0.01 learns faster than neutral (Fig. 4)",
            variant,
            ac_neg,
            ac0,
            train,
            "mean training return over all episodes",
            true,
        );
        push(
            "Acrobot: β = +0.1 learns faster than neutral (Fig. 4)",
            variant,
            ac_pos,
            ac0,
            train,
            "mean training return over all episodes",
            true,
        );
    }
    let fig2 = find(Preset::Fig2, "b0");
    push(
        "Cart-Pole: neutral trained 5,000 episodes has a higher test mean than at 2,000 (Fig. 2)",
        "neutral",
        fig2,
        cp0,
        test,
        "test mean",
        true,
    );
    push(
        "Cart-Pole: neutral test CVaR10 does not improve from 2,000 to 5,000 episodes (Fig. 2)",
        "neutral",
        fig2,
        cp0,
        cvar,
        "test CVaR10",
        false,
    );
    // The value-scale control: does a neutral learner with rewards × |β| learn as fast?
    for (exp, ctrl) in [
        (
            find(Preset::Ablation, "cartpole-default-b0.001"),
            find(Preset::Ablation, "cartpole-scale0.001"),
        ),
        (
            find(Preset::Ablation, "acrobot-default-b0.1"),
            find(Preset::Ablation, "acrobot-scale0.1"),
        ),
        (
            find(Preset::Ablation, "acrobot-default-b-0.01"),
            find(Preset::Ablation, "acrobot-scale0.01"),
        ),
    ] {
        let name = exp.map_or("?".to_string(), |e| e.label.clone());
        push(
            &format!(
                "Value-scale control: {name} learns faster than the neutral learner with rewards × |β|"
            ),
            "default",
            exp,
            ctrl,
            train,
            "mean training return over all episodes",
            true,
        );
    }
    out
}

/// Everything the report computed (without timings, so shards and the unsharded run give
/// equal files).
#[derive(Debug, Serialize)]
struct ReportData<'a> {
    plan: &'a Plan,
    lr_rule: &'static str,
    configurations: &'a [ConfigResult],
    perturbations: &'a [PerturbResult],
    claims: &'a [Claim],
}

const LR_RULE: &str = "per configuration, the learning rate with the highest mean over seeds of the mean training return over the last 10% of episodes (ties: the smaller rate)";

/// The `report` command.
pub fn run(opts: &ReportOptions) -> anyhow::Result<()> {
    if opts.dirs.is_empty() {
        return Err(
            CliError::Usage("report: give at least one experiment directory".into()).into(),
        );
    }
    if opts.perturb_episodes == 0 {
        return Err(CliError::Usage("--perturb-episodes must be at least 1".into()).into());
    }
    crate::limits::check_eval("--perturb-episodes", 1, opts.perturb_episodes)?;
    // The output directory first: a bad --out is refused before minutes of testing.
    crate::cli::prepare_out_dir(&opts.out, "--out")?;
    let start = std::time::Instant::now();
    let merged = merge(&opts.dirs)?;
    let configs = analyse(&merged);
    let perturbs = match merged.plan.backend {
        BackendKind::Ndarray => {
            perturb::<burn::backend::NdArray<f32>>(&merged, &configs, opts.perturb_episodes)?
        }
        BackendKind::Flex => {
            perturb::<burn::backend::Flex>(&merged, &configs, opts.perturb_episodes)?
        }
        #[cfg(feature = "wgpu")]
        BackendKind::Wgpu => {
            perturb::<burn::backend::Wgpu>(&merged, &configs, opts.perturb_episodes)?
        }
    };
    let claims = claims(&configs);
    let figures = draw(&opts.out, &configs, &perturbs)?;
    let data = ReportData {
        plan: &merged.plan,
        lr_rule: LR_RULE,
        configurations: &configs,
        perturbations: &perturbs,
        claims: &claims,
    };
    checkpoint::write_atomic(
        &opts.out.join("report.json"),
        &serde_json::to_vec_pretty(&data)?,
    )?;
    let md = markdown(
        &merged,
        &configs,
        &perturbs,
        &claims,
        &figures,
        start.elapsed().as_secs_f64(),
        opts,
    );
    checkpoint::write_atomic(&opts.out.join("report.md"), md.as_bytes())?;
    if !opts.quiet {
        crate::outln!(
            "report of {} agents ({} configurations) in {}",
            merged.agents.len(),
            configs.len(),
            opts.out.display()
        );
    }
    Ok(())
}

/// Draw every plot; returns (file stem, caption) of each.
fn draw(
    out: &Path,
    configs: &[ConfigResult],
    perturbs: &[PerturbResult],
) -> anyhow::Result<Vec<(String, String)>> {
    let mut figures = Vec::new();
    let mut presets: Vec<Preset> = configs.iter().map(|c| c.preset).collect();
    presets.dedup();
    for &preset in &presets {
        let of: Vec<&ConfigResult> = configs.iter().filter(|c| c.preset == preset).collect();
        let envs: Vec<ExperimentEnv> = {
            let mut e: Vec<ExperimentEnv> = of.iter().map(|c| c.env).collect();
            e.dedup();
            e
        };
        for env in envs {
            let cs: Vec<&&ConfigResult> = of.iter().filter(|c| c.env == env).collect();
            let env_name = match env {
                ExperimentEnv::Cartpole => "Cart-Pole",
                ExperimentEnv::Acrobot => "Acrobot",
            };
            let suffix = if preset == Preset::Ablation {
                format!("-{}", env_name.to_lowercase().replace('-', ""))
            } else {
                String::new()
            };
            let stem = format!("{}-learning{suffix}", preset.name());
            plots::line_chart(
                out,
                &stem,
                &LineChart {
                    title: format!(
                        "{} {env_name}: training return (10-episode average), mean of {} seeds, 90% band",
                        preset.name(),
                        cs[0].per_seed.len()
                    ),
                    x_label: "episode".into(),
                    y_label: "return".into(),
                    series: cs
                        .iter()
                        .map(|c| Series {
                            label: format!("{} (lr {:e})", c.label, c.lr),
                            points: c.curve.clone(),
                        })
                        .collect(),
                },
            )?;
            figures.push((
                stem,
                format!("{} {env_name}: learning curves", preset.name()),
            ));
            let stem = format!("{}-test{suffix}", preset.name());
            plots::bar_chart(
                out,
                &stem,
                &format!(
                    "{} {env_name}: test mean and CVaR10 over seeds (90% bootstrap intervals)",
                    preset.name()
                ),
                "return",
                &cs.iter()
                    .map(|c| Bar {
                        label: c.label.clone(),
                        values: vec![
                            ("mean".into(), c.test_mean.mean, c.test_mean.ci90),
                            ("CVaR10".into(), c.test_cvar10.mean, c.test_cvar10.ci90),
                        ],
                    })
                    .collect::<Vec<_>>(),
            )?;
            figures.push((
                stem,
                format!("{} {env_name}: test mean and CVaR10", preset.name()),
            ));
        }
    }
    let fig3: Vec<&ConfigResult> = configs
        .iter()
        .filter(|c| c.preset == Preset::Fig3)
        .collect();
    if !fig3.is_empty() {
        let mut pts: Vec<&ConfigResult> = fig3.clone();
        pts.sort_by(|a, b| a.beta.total_cmp(&b.beta));
        let line = |f: &dyn Fn(&ConfigResult) -> AcrossSeeds| -> Vec<(f64, f64, f64, f64)> {
            pts.iter()
                .map(|c| {
                    let s = f(c);
                    (c.beta, s.mean, s.ci90.0, s.ci90.1)
                })
                .collect()
        };
        plots::line_chart(
            out,
            "fig3-cvar-beta",
            &LineChart {
                title: "fig3 Cart-Pole: test CVaR10 and mean against β (90% bootstrap intervals)"
                    .into(),
                x_label: "β".into(),
                y_label: "return".into(),
                series: vec![
                    Series {
                        label: "CVaR10".into(),
                        points: line(&|c| c.test_cvar10),
                    },
                    Series {
                        label: "mean".into(),
                        points: line(&|c| c.test_mean),
                    },
                ],
            },
        )?;
        figures.push(("fig3-cvar-beta".into(), "fig3: CVaR10 against β".into()));
    }
    let mut kinds: Vec<(Preset, String)> = perturbs
        .iter()
        .map(|p| (p.preset, p.kind.clone()))
        .collect();
    kinds.dedup();
    for (preset, kind) in kinds {
        let rs: Vec<&PerturbResult> = perturbs
            .iter()
            .filter(|p| p.preset == preset && p.kind == kind)
            .collect();
        let stem = format!("{}-perturb-{kind}", preset.name());
        let what = match kind.as_str() {
            "length" => "pole length (physically consistent: polemass_length follows)",
            "length-only" => "pole length only (the authors' way: polemass_length stays 0.05)",
            _ => "link_length_1",
        };
        plots::line_chart(
            out,
            &stem,
            &LineChart {
                title: format!(
                    "{}: test return against {what}, mean over seeds",
                    preset.name()
                ),
                x_label: kind.clone(),
                y_label: "test mean return".into(),
                series: rs
                    .iter()
                    .map(|p| Series {
                        label: p.label.clone(),
                        points: p
                            .points
                            .iter()
                            .map(|q| (q.value, q.mean.mean, q.mean.ci90.0, q.mean.ci90.1))
                            .collect(),
                    })
                    .collect(),
            },
        )?;
        figures.push((
            stem,
            format!("{}: test return against {what}", preset.name()),
        ));
    }
    Ok(figures)
}

fn f2(x: f64) -> String {
    format!("{x:.2}")
}

fn stat(s: &AcrossSeeds) -> String {
    format!("{:.2} [{:.2}, {:.2}]", s.mean, s.ci90.0, s.ci90.1)
}

#[allow(clippy::too_many_arguments)]
fn markdown(
    m: &Merged,
    configs: &[ConfigResult],
    perturbs: &[PerturbResult],
    claims: &[Claim],
    figures: &[(String, String)],
    report_seconds: f64,
    opts: &ReportOptions,
) -> String {
    let mut s = String::new();
    let p = &m.plan;
    let _ = writeln!(s, "# exptd experiment report\n");
    let _ = writeln!(
        s,
        "Presets: {}. Seeds: {} ({}..{}). Learning-rate grid: {}. Test episodes per agent: {}; \
         under each perturbation: {}. Backend: {:?}. exptd {}. Shards merged: {}.\n",
        p.presets
            .iter()
            .map(|x| x.name())
            .collect::<Vec<_>>()
            .join(", "),
        p.seeds.len(),
        p.seeds.first().copied().unwrap_or(0),
        p.seeds.last().map_or(0, |x| x + 1),
        p.lrs
            .iter()
            .map(|l| format!("{l:e}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.eval_episodes,
        opts.perturb_episodes,
        p.backend,
        p.exptd_version,
        m.shards.join(", ")
    );
    if let Some(e) = p.episodes {
        let _ = writeln!(
            s,
            "**Every preset's training episodes were overridden to {e} (`--episodes`): a quick trial, not the paper's protocol.**\n"
        );
    }
    let _ = writeln!(s, "## Time and machine\n");
    let _ = writeln!(
        s,
        "{} distinct agents ({} environment steps) trained in {:.0} s and tested in {:.0} s \
         (sum over populations of the last invocation of each: populations trained side by \
         side, by `--workers` threads or shards on other machines, add up), this report in \
         {:.0} s. Machine: {}.\n",
        m.agents.len(),
        m.env_steps,
        m.train_seconds,
        m.eval_seconds,
        report_seconds,
        machine()
    );
    // Which presets each population serves (a population trains every preset's copy of its
    // agents once).
    let index_of = m.index_by_key();
    let mut served: Vec<Vec<&str>> = vec![Vec::new(); m.agents.len()];
    for j in p.jobs() {
        let list = &mut served[index_of[&j.agent_key()]];
        if !list.contains(&j.setup.preset.name()) {
            list.push(j.setup.preset.name());
        }
    }
    let _ = writeln!(
        s,
        "| population | agents | presets served | env steps | train s | test s |\n|---|---|---|---|---|---|"
    );
    for pop in &m.populations {
        let mut presets: Vec<&str> = pop.jobs.iter().flat_map(|&j| served[j].clone()).collect();
        presets.sort_unstable();
        presets.dedup();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} | {:.0} |",
            pop.dir,
            pop.jobs.len(),
            presets.join(", "),
            pop.env_steps,
            pop.train_seconds,
            pop.eval_seconds
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "## Rules\n");
    let _ = writeln!(s, "- Learning rate: {LR_RULE}.");
    let _ = writeln!(
        s,
        "- Test statistics per seed from its {} test episodes (stochastic policy, resets from the test seed); CVaR10 is the Rockafellar–Uryasev estimator of the mean of the worst 10%.",
        p.eval_episodes
    );
    let _ = writeln!(
        s,
        "- Across seeds: mean with a 90% percentile-bootstrap interval ({} resamples) `mean [low, high]`, and the interquartile mean (IQM).",
        stats::BOOTSTRAP_RESAMPLES
    );
    let _ = writeln!(
        s,
        "- Learning curves: 10-episode averages, mean over seeds with a normal-approximation 90% band."
    );
    let _ = writeln!(
        s,
        "- Claims: the paired (same seed) difference; *supported* when its 90% bootstrap interval lies above 0 (for \"does not improve\": when it does not lie above 0), *contradicted* when it lies on the other side, *not shown* otherwise.\n"
    );

    let _ = writeln!(s, "## Claims of the paper\n");
    let _ = writeln!(
        s,
        "| claim | mathematics | comparison | difference [90% CI] | verdict |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in claims {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | **{}** |",
            c.claim,
            c.variant,
            c.comparison,
            c.difference.as_ref().map_or("-".into(), stat),
            c.verdict
        );
    }
    let _ = writeln!(s);

    let _ = writeln!(s, "## Configurations\n");
    let _ = writeln!(
        s,
        "Every configuration at its chosen learning rate. Returns: mean over seeds [90% bootstrap CI]; IQM in parentheses.\n"
    );
    let _ = writeln!(
        s,
        "| preset | configuration | episodes | lr | train, last 10% | test mean | test CVaR10 | test VaR10 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for c in configs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:e} | {} ({}) | {} ({}) | {} ({}) | {} |",
            c.preset.name(),
            c.label,
            c.episodes,
            c.lr,
            stat(&c.train_last),
            f2(c.train_last.iqm),
            stat(&c.test_mean),
            f2(c.test_mean.iqm),
            stat(&c.test_cvar10),
            f2(c.test_cvar10.iqm),
            stat(&c.test_var10)
        );
    }
    let _ = writeln!(s, "\n### Learning-rate grid\n");
    let _ = writeln!(
        s,
        "Mean over seeds of the last-10% training return, per rate (the chosen one in bold).\n"
    );
    let _ = writeln!(
        s,
        "| preset | configuration | {} |",
        p.lrs
            .iter()
            .map(|l| format!("{l:e}"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(p.lrs.len()));
    for c in configs {
        let cells: Vec<String> = c
            .lr_scores
            .iter()
            .map(|(lr, v)| {
                if *lr == c.lr {
                    format!("**{v:.2}**")
                } else {
                    format!("{v:.2}")
                }
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.preset.name(),
            c.label,
            cells.join(" | ")
        );
    }
    let _ = writeln!(s, "\n### Per seed\n");
    let _ = writeln!(
        s,
        "| preset | configuration | seed: training mean / test mean / test CVaR10 |"
    );
    let _ = writeln!(s, "|---|---|---|");
    for c in configs {
        let cells: Vec<String> = c
            .per_seed
            .iter()
            .map(|(seed, tr, te, cv)| format!("{seed}: {tr:.1} / {te:.1} / {cv:.1}"))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.preset.name(),
            c.label,
            cells.join("; ")
        );
    }
    let _ = writeln!(s, "\n### Learning curves\n");
    let _ = writeln!(
        s,
        "Mean over seeds of the 10-episode average training return at every tenth of training \
         (the plots have every block).\n"
    );
    let mut presets: Vec<Preset> = configs.iter().map(|c| c.preset).collect();
    presets.dedup();
    for preset in presets {
        let of: Vec<&ConfigResult> = configs.iter().filter(|c| c.preset == preset).collect();
        let mut marks: Vec<usize> = (1..=10)
            .map(|t| (of[0].curve.len() * t).div_ceil(10).max(1) - 1)
            .collect();
        marks.dedup();
        let _ = writeln!(
            s,
            "| {} | {} |",
            preset.name(),
            marks
                .iter()
                .map(|&i| format!("ep {}", of[0].curve[i].0))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(s, "|---|{}", "---|".repeat(marks.len()));
        for c in of {
            let _ = writeln!(
                s,
                "| {} | {} |",
                c.label,
                marks
                    .iter()
                    .map(|&i| format!("{:.1}", c.curve[i.min(c.curve.len() - 1)].1))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
        let _ = writeln!(s);
    }
    if !perturbs.is_empty() {
        let _ = writeln!(s, "\n## Perturbed physics\n");
        let _ = writeln!(
            s,
            "Test mean (CVaR10) over seeds of the chosen agents of Figs 1 and 4. `length`: the pole's length with `polemass_length` = masspole·length (physically consistent); `length-only`: the authors' perturbation, `polemass_length` left at 0.05.\n"
        );
        for r in perturbs {
            let _ = writeln!(
                s,
                "- {} {} under {}: {}",
                r.preset.name(),
                r.label,
                r.kind,
                r.points
                    .iter()
                    .map(|q| format!("{}: {:.1} ({:.1})", q.value, q.mean.mean, q.cvar10.mean))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let _ = writeln!(s, "\n## Plots\n");
    for (stem, caption) in figures {
        let _ = writeln!(
            s,
            "- {caption}: [{stem}.svg]({stem}.svg), [{stem}.png]({stem}.png)"
        );
    }
    s
}

/// The machine, in words: CPU model, cores, memory (Linux), OS and architecture.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or("unknown memory".into(), |kb| {
            format!("{:.0} GiB", kb / 1024.0 / 1024.0)
        });
    format!(
        "{cpu}, {cores} logical CPUs, {mem}, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts() {
        let d = |lo, hi| AcrossSeeds {
            mean: 0.0,
            iqm: 0.0,
            ci90: (lo, hi),
        };
        assert_eq!(verdict(&d(1.0, 2.0), true), "supported");
        assert_eq!(verdict(&d(-1.0, 2.0), true), "not shown");
        assert_eq!(verdict(&d(-2.0, -1.0), true), "contradicted");
        assert_eq!(verdict(&d(-1.0, 2.0), false), "supported");
        assert_eq!(verdict(&d(1.0, 2.0), false), "contradicted");
    }

    #[test]
    fn perturbation_grids() {
        let cp = perturbations(ExperimentEnv::Cartpole);
        assert_eq!(cp[0].1, vec![0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]);
        let base = EnvSpec::paper_cartpole();
        let pml = |e: EnvSpec| match e {
            EnvSpec::Cartpole(c) => (c.length, c.polemass_length()),
            EnvSpec::Acrobot(_) => unreachable!(),
        };
        // at the nominal length both kinds are the training physics
        assert_eq!(pml(perturbed(&base, "length", 0.5)), (0.5, 0.05));
        assert_eq!(pml(perturbed(&base, "length-only", 0.5)), (0.5, 0.05));
        // a consistent longer pole is heavier at its centre of mass; the authors' is not
        assert_eq!(pml(perturbed(&base, "length", 0.8)), (0.8, 0.1 * 0.8));
        assert_eq!(pml(perturbed(&base, "length-only", 0.8)), (0.8, 0.05));
        let ac = perturbations(ExperimentEnv::Acrobot);
        assert_eq!(ac[0].1, vec![0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]);
    }
}
