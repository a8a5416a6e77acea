//! Per configuration: the learning-rate rule, statistics across seeds, learning curves.

use super::merge::*;
use crate::experiment::{Job, Preset, Setup};
use crate::stats::{self};
use rs_agent::EnvKind;
use serde::Serialize;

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

pub(crate) fn across(x: &[f64], seed: u64) -> AcrossSeeds {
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
    pub env: EnvKind,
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
    pub(crate) agents: Vec<usize>,
}

/// The learning-rate rule, as `report.md` states it.
pub const LR_RULE: &str = "per configuration, the learning rate with the highest mean over seeds of the mean training return over the last 10% of episodes (ties: the smaller rate)";

pub(crate) fn last_tenth(r: &[f64]) -> f64 {
    let k = r.len().div_ceil(10).max(1);
    stats::mean(&r[r.len() - k..])
}

/// 10-episode block means, mean over agents with a normal 90% band.
pub(crate) fn curve(agents: &[&Agent]) -> Vec<(f64, f64, f64, f64)> {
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

pub(crate) fn analyse(m: &Merged) -> Vec<ConfigResult> {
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
