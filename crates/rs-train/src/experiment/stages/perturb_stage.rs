//! The evaluation stage's perturbation tests: each chosen agent tested under the perturbed
//! physical constants of [`crate::experiment::perturb`], written to its population's
//! `perturb.json`.

use crate::checkpoint;
use crate::error::CliError;
use crate::experiment::Job;
use crate::experiment::perturb::{is_tested, perturbations, perturbed};
use crate::run_files::{PerturbFile, PerturbTest};
use anyhow::Context;
use rs_agent::{PopulationOps, WithBackend};
use std::path::Path;

/// Whether the population in `dir` still needs its `perturb.json` at `episodes` per test.
pub(super) fn needs_tests(dir: &Path, jobs: &[Job], episodes: usize) -> bool {
    jobs.iter().any(|j| is_tested(j.setup.preset))
        && PerturbFile::read(dir).is_none_or(|f| f.episodes != episodes)
}

/// The perturbation tests of one finished evaluation population (its jobs `jobs`, in its
/// agents' order) on the backend a name picks, written to its `perturb.json`.
pub(super) struct TestPopulation<'a> {
    /// The population's run directory.
    pub(super) dir: &'a Path,
    /// Its jobs, in the order of its agents.
    pub(super) jobs: &'a [Job],
    /// Test episodes per agent and perturbation.
    pub(super) episodes: usize,
}

impl WithBackend for TestPopulation<'_> {
    type Output = anyhow::Result<()>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        let file = test_population::<B>(self.dir, self.jobs, self.episodes)?;
        file.write(self.dir)?;
        Ok(())
    }
}

/// Test every agent of `jobs` that [`is_tested`] under every perturbation, one batch.
pub(super) fn test_population<B: PopulationOps>(
    dir: &Path,
    jobs: &[Job],
    episodes: usize,
) -> anyhow::Result<PerturbFile> {
    let device = B::Device::default();
    let (_, ckpt) = checkpoint::resolve(dir)?;
    let state = checkpoint::read_state(&ckpt)?;
    let config = &state.payload.config;
    if config.agents.len() != jobs.len() {
        return Err(
            CliError::bad_run(dir, "config.json does not hold this population's agents").into(),
        );
    }
    let actor = checkpoint::load_actor::<B>(&ckpt, &state, &device)?;
    let (mut sel, mut envs, mut seeds, mut tests) = (vec![], vec![], vec![], vec![]);
    for (k, job) in jobs
        .iter()
        .enumerate()
        .filter(|(_, j)| is_tested(j.setup.preset))
    {
        for (kind, values) in perturbations(config.env.kind()) {
            for &value in &values {
                sel.push(k);
                envs.push(perturbed(&config.env, kind, value));
                seeds.push(job.seed);
                tests.push((k, kind, value));
            }
        }
    }
    let stop = || crate::signals::token().is_cancelled();
    let returns = rs_agent::runner::evaluation::evaluate_each_until(
        &actor.select(&sel),
        &envs,
        &seeds,
        episodes,
        config.eval_seed,
        &stop,
    )
    .with_context(|| format!("testing {} under perturbations", dir.display()))?
    .ok_or_else(|| CliError::stopped("the perturbation tests"))?;
    let tests = tests
        .into_iter()
        .zip(returns)
        .map(|((agent, kind, value), r)| {
            let s = rs_agent::stats::summarize(&r);
            PerturbTest {
                agent,
                kind: kind.to_string(),
                value,
                mean: s.mean,
                cvar10: s.cvar10,
            }
        })
        .collect();
    Ok(PerturbFile { episodes, tests })
}
