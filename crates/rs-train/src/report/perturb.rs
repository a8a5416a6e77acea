//! The chosen agents of Figs 1 and 4 tested under perturbed physics.

use super::analysis::*;
use super::merge::*;
use crate::checkpoint;
use crate::experiment::Preset;
use crate::stats::{self};
use anyhow::Context;
use rs_agent::PopulationOps;
use rs_agent::{EnvKind, EnvSpec};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::PathBuf;

/// Test results under one perturbed constant.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PerturbPoint {
    /// Value of the constant.
    pub value: f64,
    /// Test mean return across seeds.
    pub mean: AcrossSeeds,
    /// Test CVaR10 across seeds.
    pub cvar10: AcrossSeeds,
}

/// One configuration tested under one kind of perturbation.
#[derive(Debug, Clone, Serialize, Deserialize)]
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
pub(crate) fn perturbations(env: EnvKind) -> Vec<(&'static str, Vec<f64>)> {
    let grid = |a: f64, n: usize| {
        (0..n)
            .map(|i| ((a + 0.1 * i as f64) * 10.0).round() / 10.0)
            .collect()
    };
    match env {
        EnvKind::Cartpole => vec![("length", grid(0.2, 7)), ("length-only", grid(0.2, 7))],
        EnvKind::Acrobot => vec![("link_length_1", grid(0.7, 7))],
    }
}

pub(crate) fn perturbed(base: &EnvSpec, kind: &str, value: f64) -> EnvSpec {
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

/// [`perturb`] on the backend a name picks.
pub(crate) struct Perturb<'a> {
    pub merged: &'a Merged,
    pub configs: &'a [ConfigResult],
    pub episodes: usize,
}

impl rs_agent::WithBackend for Perturb<'_> {
    type Output = anyhow::Result<Vec<PerturbResult>>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        perturb::<B>(self.merged, self.configs, self.episodes)
    }
}

/// Test the chosen agents of Figs 1 and 4 under every perturbation, one batch per population.
pub(crate) fn perturb<B: PopulationOps>(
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
                            envs.push(perturbed(&state.payload.config.env, kind, v));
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
        let stop = || crate::signals::token().is_cancelled();
        let returns = rs_agent::runner::evaluation::evaluate_each_until(
            &actor.select(&sel),
            &envs,
            &seeds,
            episodes,
            state.payload.config.eval_seed,
            &stop,
        )
        .with_context(|| format!("testing {} under perturbations", pop.display()))?
        .ok_or_else(|| crate::error::CliError::stopped("the perturbation tests"))?;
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
