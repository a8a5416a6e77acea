//! Merging an experiment's shards into one set of agents, refusing sets that do not make
//! one experiment, and reading each agent's training returns and test summaries.

use crate::config::RunConfig;
use crate::error::CliError;
use crate::experiment::{ChosenRate, Job, Manifest, Plan, Stage};
use crate::run_files::{PerturbFile, PerturbTest};
use crate::stats::Summary;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// One trained agent, as the report sees it.
#[derive(Debug, Clone)]
pub(crate) struct Agent {
    pub(crate) job: Job,
    pub(crate) pop_dir: PathBuf,
    pub(crate) train: Vec<f64>,
    /// The final test (evaluation agents only).
    pub(crate) test: Option<Summary>,
    /// The test returns (evaluation agents only).
    pub(crate) test_returns: Vec<f64>,
    /// Where its loss became non-finite, for a tuning agent that diverged (its `train` is then
    /// empty, and it has no test).
    pub(crate) diverged: Option<String>,
    /// Its tests under perturbed physics (evaluation agents of Figs 1 and 4: `perturb.json`).
    pub(crate) perturbed: Vec<PerturbTest>,
}

/// Every agent of a plan, from one or more directories.
#[derive(Debug)]
pub(crate) struct Merged {
    pub(crate) plan: Plan,
    pub(crate) agents: Vec<Agent>,
    pub(crate) train_seconds: f64,
    pub(crate) eval_seconds: f64,
    pub(crate) env_steps: u64,
    pub(crate) shards: Vec<String>,
    pub(crate) populations: Vec<PopulationTiming>,
    /// The evaluation stage's rates (empty for the tuning stage).
    pub(crate) chosen: Vec<ChosenRate>,
    /// Test episodes per perturbation test (`None`: no population has a `perturb.json`).
    pub(crate) perturb_episodes: Option<usize>,
}

/// One population's size and time, as its `summary.json` has them.
#[derive(Debug, Clone)]
pub(crate) struct PopulationTiming {
    pub(crate) dir: String,
    pub(crate) jobs: Vec<usize>,
    pub(crate) env_steps: u64,
    pub(crate) train_seconds: f64,
    pub(crate) eval_seconds: f64,
}

impl Merged {
    /// The index in `agents` of each agent key.
    pub(crate) fn index_by_key(&self) -> HashMap<String, usize> {
        self.agents
            .iter()
            .enumerate()
            .map(|(i, a)| (a.job.agent_key(), i))
            .collect()
    }
}

pub(crate) fn bad(path: &Path, reason: impl Into<String>) -> CliError {
    CliError::BadRun {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

pub(crate) fn plan_difference(a: &Plan, b: &Plan) -> String {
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

/// Read and check every directory, and load every agent of one stage.
pub(crate) fn merge(dirs: &[PathBuf], stage: Stage) -> Result<Merged, CliError> {
    let manifests = read_manifests(dirs, stage)?;
    let (first_dir, first) = &manifests[0];
    let plan = first.plan.clone();
    let chosen = first.chosen.clone();
    let expected = match stage {
        Stage::Tune => plan.training_jobs(),
        Stage::Eval => plan.eval_jobs(&chosen).map_err(|e| bad(first_dir, e))?,
    };
    let shards = check_coverage(&manifests, &expected)?;
    let mut agents: Vec<Option<Agent>> = vec![None; expected.len()];
    let (mut train_seconds, mut eval_seconds, mut env_steps) = (0.0, 0.0, 0u64);
    let mut populations = Vec::new();
    let mut perturb_episodes = None;
    for (d, m) in &manifests {
        for pop in &m.populations {
            let loaded = load_population(d, m, pop, stage, &expected, &mut agents)?;
            if let Some(file) = PerturbFile::read(&d.join(&pop.dir)) {
                match perturb_episodes {
                    Some(e) if e != file.episodes => {
                        return Err(bad(
                            &d.join(&pop.dir).join(PerturbFile::NAME),
                            format!(
                                "tested with {} episodes per perturbation, others with {e}; \
                                 re-run `rs-train experiment … --stage eval` with one \
                                 --perturb-episodes for every shard",
                                file.episodes
                            ),
                        ));
                    }
                    _ => perturb_episodes = Some(file.episodes),
                }
                for t in file.tests {
                    let job = pop.jobs.get(t.agent).copied();
                    match job.and_then(|j| agents[j].as_mut()) {
                        Some(a) => a.perturbed.push(t),
                        None => {
                            return Err(bad(
                                &d.join(&pop.dir).join(PerturbFile::NAME),
                                format!("agent {} is not one of the population's", t.agent),
                            ));
                        }
                    }
                }
            }
            if let Some(timing) = loaded {
                train_seconds += timing.train_seconds;
                eval_seconds += timing.eval_seconds;
                env_steps = env_steps.checked_add(timing.env_steps).ok_or_else(|| {
                    bad(
                        &d.join(&timing.dir).join("summary.json"),
                        "env_steps out of range: the experiment's steps overflow a 64-bit count",
                    )
                })?;
                populations.push(timing);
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
        chosen,
        perturb_episodes,
    })
}

/// Every directory's manifest of `stage`, refused unless they make one experiment (one plan,
/// one set of chosen rates).
fn read_manifests(dirs: &[PathBuf], stage: Stage) -> Result<Vec<(PathBuf, Manifest)>, CliError> {
    let mut manifests: Vec<(PathBuf, Manifest)> = Vec::new();
    for d in dirs {
        let path = d.join(stage.manifest());
        let Some(bytes) = crate::files::read_input_if_any(&path, crate::files::Input::Manifest)?
        else {
            return Err(match stage {
                Stage::Tune => bad(
                    d,
                    "not an experiment directory (no jobs.json); make one with `rs-train experiment`",
                ),
                Stage::Eval => bad(
                    d,
                    "its evaluation stage has not run (no jobs-eval.json); run `rs-train experiment \
                     … --stage eval` for it",
                ),
            });
        };
        let m: Manifest =
            serde_json::from_slice(&bytes).map_err(|e| bad(&path, format!("unreadable: {e}")))?;
        m.check(stage).map_err(|e| bad(&path, e))?;
        manifests.push((d.clone(), m));
    }
    let (first_dir, first) = &manifests[0];
    for (d, m) in &manifests[1..] {
        if m.chosen != first.chosen {
            return Err(bad(
                d,
                format!(
                    "its evaluation stage was trained at other rates than {}'s (tuned on \
                     other shards?)",
                    first_dir.display()
                ),
            ));
        }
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
    Ok(manifests)
}

/// Check that the directories' jobs are the plan's (`expected`) and that every job is in
/// exactly one of them; returns each directory's shard (`all`, or `I/N`).
fn check_coverage(
    manifests: &[(PathBuf, Manifest)],
    expected: &[Job],
) -> Result<Vec<String>, CliError> {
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
                            expected[ji].describe(),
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
            expected[m].describe(),
            shards.join(", ")
        )));
    }
    Ok(shards)
}

/// Load the agents of one population of directory `d` (manifest `m`) into `agents`; returns
/// its size and time (none when every agent of it diverged).
fn load_population(
    d: &Path,
    m: &Manifest,
    pop: &crate::experiment::PopulationEntry,
    stage: Stage,
    expected: &[Job],
    agents: &mut [Option<Agent>],
) -> Result<Option<PopulationTiming>, CliError> {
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
    // Tuning agents that diverged: the population trained again without them.
    let diverged = crate::run_files::DivergedFile::read(&dir)?;
    if stage == Stage::Eval && !diverged.agents.is_empty() {
        return Err(bad(&dir, "an evaluation population lists diverged agents"));
    }
    for d in &diverged.agents {
        if !pop.jobs.contains(&d.job) {
            return Err(bad(&dir, format!("diverged job {} is not its own", d.job)));
        }
        agents[d.job] = Some(Agent {
            job: expected[d.job].clone(),
            pop_dir: dir.clone(),
            train: Vec::new(),
            test: None,
            test_returns: Vec::new(),
            diverged: Some(d.message.clone()),
            perturbed: Vec::new(),
        });
    }
    let live: Vec<usize> = pop
        .jobs
        .iter()
        .copied()
        .filter(|&j| !diverged.holds(j))
        .collect();
    if live.is_empty() {
        return Ok(None);
    }
    let summary_path = dir.join("summary.json");
    let summary: crate::run_files::TrainSummary =
        match crate::files::read_input_if_any(&summary_path, crate::files::Input::Summary)? {
            None => return Err(bad(&dir, format!("unfinished (no summary.json); {rerun}"))),
            Some(b) => serde_json::from_slice(&b)
                .map_err(|e| bad(&summary_path, format!("not a run's summary.json: {e}")))?,
        };
    let timing = PopulationTiming {
        dir: pop.dir.clone(),
        jobs: live.clone(),
        env_steps: summary.env_steps,
        train_seconds: summary.train_seconds,
        eval_seconds: summary.eval_seconds,
    };
    let config = RunConfig::load(&dir)?;
    if config.agents.len() != live.len() {
        return Err(bad(
            &dir,
            "config.json does not hold this population's agents",
        ));
    }
    check_agents(&dir, &config, &live, expected)?;
    let train = read_training_returns(&dir, &config.budgets())?;
    // The tuning stage is tested too (its tests are compared with the published
    // code's); one trained before that has no eval.json.
    let tested = stage == Stage::Eval || dir.join("eval.json").exists();
    let test = if tested {
        read_test_summaries(&dir, live.len(), m.plan.eval_episodes)?
            .into_iter()
            .map(|(s, r)| (Some(s), r))
            .collect()
    } else {
        vec![(None, Vec::new()); live.len()]
    };
    for ((&ji, train), (test, test_returns)) in live.iter().zip(train).zip(test) {
        agents[ji] = Some(Agent {
            job: expected[ji].clone(),
            pop_dir: dir.clone(),
            train,
            test,
            test_returns,
            diverged: None,
            perturbed: Vec::new(),
        });
    }
    Ok(Some(timing))
}

/// Refuse a population whose `config.json` agents are not its jobs' (`live`).
fn check_agents(
    dir: &Path,
    config: &RunConfig,
    live: &[usize],
    expected: &[Job],
) -> Result<(), CliError> {
    for (k, (a, &ji)) in config.agents.iter().zip(live).enumerate() {
        let j = &expected[ji];
        if a.seed != j.seed
            || a.beta != j.setup.beta
            || a.lr_actor != j.lr
            || config.variant_of(k) != j.setup.variant
            || config.reward_scale_of(k) != j.setup.reward_scale
            || a.terminal_value.unwrap_or(config.terminal_value) != j.setup.terminal_value
        {
            return Err(bad(
                dir,
                format!(
                    "agent for job {ji} ({}) differs from the plan",
                    j.describe()
                ),
            ));
        }
    }
    Ok(())
}

/// Training returns per agent from `metrics.csv` (every episode, in order).
pub(crate) fn read_training_returns(
    dir: &Path,
    episodes: &[u64],
) -> Result<Vec<Vec<f64>>, CliError> {
    let agents = episodes.len();
    let path = dir.join("metrics.csv");
    let bytes = crate::files::read_input(&path, crate::files::Input::Metrics)?;
    let mut reader = csv::Reader::from_reader(&bytes[..]);
    // capacity from the file's size, not from a budget a config may overstate
    let rows_at_most = bytes.len() / 8 + 1;
    let mut out: Vec<Vec<f64>> = episodes
        .iter()
        .map(|&e| Vec::with_capacity((e as usize).min(rows_at_most)))
        .collect();
    for row in reader.deserialize::<crate::run_files::MetricsRow>() {
        let row = row.map_err(|e| bad(&path, format!("bad row: {e}")))?;
        let (k, e) = (row.agent, row.episode as usize);
        if k >= agents || e != out[k].len() {
            return Err(bad(&path, format!("bad row: {row:?}")));
        }
        out[k].push(row.episode_return);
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

/// Per-agent test summaries and returns from `eval.json`.
pub(crate) fn read_test_summaries(
    dir: &Path,
    agents: usize,
    episodes: usize,
) -> Result<Vec<(Summary, Vec<f64>)>, CliError> {
    let path = dir.join("eval.json");
    let bytes = match crate::files::read_input_if_any(&path, crate::files::Input::Summary)? {
        Some(b) => b,
        None => return Err(bad(&path, "missing")),
    };
    let v: crate::run_files::EvalReport = serde_json::from_slice(&bytes)
        .map_err(|e| bad(&path, format!("not a run's eval.json: {e}")))?;
    if v.episodes != episodes {
        return Err(bad(
            &path,
            format!("not {episodes} test episodes per agent"),
        ));
    }
    if v.agents.len() != agents {
        return Err(bad(&path, "not one entry per agent"));
    }
    if let Some((k, a)) = v.agents.iter().enumerate().find(|(k, a)| a.agent != *k) {
        return Err(bad(
            &path,
            format!(
                "entry {k} is agent {}: one entry per agent, in order (duplicated or out of range)",
                a.agent
            ),
        ));
    }
    v.agents
        .into_iter()
        .map(|a| {
            if a.returns.len() != episodes {
                return Err(bad(&path, "no test returns per agent"));
            }
            Ok((a.summary, a.returns))
        })
        .collect()
}
