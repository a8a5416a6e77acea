//! Per configuration: statistics across seeds, learning curves, and the rate rule's scores.

use crate::experiment::merge::*;
use crate::experiment::rates::{agents_of, choose_rate, plan_setups};
use crate::experiment::{Preset, Setup};
use crate::stats::{self};
use rs_envs::EnvKind;
use serde::{Deserialize, Serialize};

/// A statistic across seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ConfigResult {
    /// Preset.
    pub preset: Preset,
    /// Label within the preset.
    pub label: String,
    /// Environment.
    pub env: EnvKind,
    /// β.
    pub beta: f64,
    /// The setup (variant, reward scale, terminal value…).
    pub setup: Setup,
    /// Mean over tuning seeds of the mean training return over all episodes, per learning rate
    /// of the grid (empty for a setup that takes another's rate): [`LR_RULE`]'s criterion.
    pub lr_scores: Vec<(f64, f64)>,
    /// The rates of the grid at which a tuning seed's loss diverged: not in `lr_scores`, and
    /// never chosen.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub diverged_rates: Vec<f64>,
    /// The chosen learning rate.
    pub lr: f64,
    /// The setup whose tuning chose the rate (this one, or its `tuned_by`).
    pub tuned_by: String,
    /// Training episodes.
    pub episodes: u64,
    /// Mean training return over all episodes (area under the learning curve).
    pub train_mean: AcrossSeeds,
    /// Mean training return over the last 10% of episodes.
    pub train_last: AcrossSeeds,
    /// Test mean return.
    pub test_mean: AcrossSeeds,
    /// Test CVaR10 (per seed, then across seeds).
    pub test_cvar10: AcrossSeeds,
    /// Test VaR10 (per seed, then across seeds).
    pub test_var10: AcrossSeeds,
    /// The published code's pooled CVaR10: every evaluation seed's test returns together.
    pub pooled_cvar10: f64,
    /// Per evaluation seed: (seed, train mean, test mean, test CVaR10).
    pub per_seed: Vec<(u64, f64, f64, f64)>,
    /// Per tuning seed at the chosen rate: (seed, train mean, last-10% train mean).
    pub tune_per_seed: Vec<(u64, f64, f64)>,
    /// The learning curve of the evaluation seeds: (episode at the block's end, mean, band
    /// low, band high), a 90% Student-t band.
    pub curve: Vec<(f64, f64, f64, f64)>,
    /// Indices of the evaluation agents (by seed) in the evaluation stage's merged list
    /// (not saved: empty when read back from `report.json`).
    #[serde(skip)]
    pub(crate) agents: Vec<usize>,
}

pub(crate) fn last_tenth(r: &[f64]) -> f64 {
    let k = r.len().div_ceil(10).max(1);
    stats::mean(&r[r.len() - k..])
}

/// 10-episode block means, mean over agents with a 90% Student-t band (n − 1 degrees of
/// freedom).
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
            let (mean, low, high) = stats::t_interval90(&per);
            (hi as f64, mean, low, high)
        })
        .collect()
}

pub(crate) fn analyse(tune: &Merged, eval: &Merged) -> Vec<ConfigResult> {
    let tune_keys = tune.index_by_key();
    let eval_keys = eval.index_by_key();
    let mut out = Vec::new();
    for setup in plan_setups(&eval.plan) {
        let tuned_by = setup
            .tuned_by
            .clone()
            .unwrap_or_else(|| setup.label.clone());
        let lr = eval
            .chosen
            .iter()
            .find(|c| c.preset == setup.preset && c.label == tuned_by)
            .map_or(f64::NAN, |c| c.lr);
        let (lr_scores, diverged_rates) = if setup.tuned_by.is_none() {
            let c = choose_rate(tune, &tune_keys, &setup);
            (c.scores, c.diverged)
        } else {
            (Vec::new(), Vec::new())
        };
        let tune_per_seed = if setup.tuned_by.is_none() {
            agents_of(&tune_keys, &setup, lr, &tune.plan.seeds)
                .iter()
                .map(|&i| {
                    let a = &tune.agents[i];
                    (a.job.seed, stats::mean(&a.train), last_tenth(&a.train))
                })
                .collect()
        } else {
            Vec::new()
        };
        let idx = agents_of(&eval_keys, &setup, lr, eval.plan.eval_seeds_of(setup.env));
        let chosen: Vec<&Agent> = idx.iter().map(|&i| &eval.agents[i]).collect();
        let seed = 0x5EED ^ out.len() as u64;
        let col = |f: &dyn Fn(&Agent) -> f64| -> Vec<f64> { chosen.iter().map(|a| f(a)).collect() };
        let test = |a: &Agent| a.test.expect("evaluation agents are tested");
        let pooled: Vec<f64> = chosen
            .iter()
            .flat_map(|a| a.test_returns.iter().copied())
            .collect();
        out.push(ConfigResult {
            preset: setup.preset,
            label: setup.label.clone(),
            env: setup.env,
            beta: setup.beta,
            lr_scores,
            diverged_rates,
            lr,
            tuned_by,
            episodes: setup.episodes,
            train_mean: across(&col(&|a| stats::mean(&a.train)), seed),
            train_last: across(&col(&|a| last_tenth(&a.train)), seed),
            test_mean: across(&col(&|a| test(a).mean), seed),
            test_cvar10: across(&col(&|a| test(a).cvar10), seed),
            test_var10: across(&col(&|a| test(a).var10), seed),
            pooled_cvar10: stats::pooled_cvar(&pooled, 0.1),
            per_seed: chosen
                .iter()
                .map(|a| {
                    (
                        a.job.seed,
                        stats::mean(&a.train),
                        test(a).mean,
                        test(a).cvar10,
                    )
                })
                .collect(),
            tune_per_seed,
            curve: curve(&chosen),
            setup,
            agents: idx,
        });
    }
    out
}
