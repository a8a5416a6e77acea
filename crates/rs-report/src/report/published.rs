//! The `authors` variant beside the published code: the published `train()` run unmodified
//! (`scripts/published-code.sh`, one JSON line per run) against the variant's agents of the
//! tuning stage at the same β, rate and seeds, trained and tested by this project.
//!
//! Per configuration (environment, β, rate) and side: the runs, the mean and a 90% Student-t
//! interval over runs of each statistic (mean training return over all episodes and over the
//! last 10%, test mean and per-run CVaR10 of the test returns), the fraction of collapsed runs
//! (Cart-Pole: last-10% training return below 20; Acrobot: no ten-episode loop mean ever at
//! −100 or above), and a two-sided permutation test of each difference in means
//! ([`crate::stats::permutation_p`]). PyTorch's initialisation and floats are not Burn's, so
//! equal bits are not expected: equal behaviour is what is tested.

use crate::error::CliError;
use crate::experiment::merge::{Agent, Merged};
use crate::stats::{cvar, mean, permutation_p, t_interval90};
use rs_settings::Variant;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The statistics compared, in table order.
pub const STATS: [&str; 4] = [
    "train_mean",
    "train_last10_mean",
    "test_mean",
    "test_cvar10",
];

/// One run's statistics (a published run, or one of the variant's agents).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    /// Its seed.
    pub seed: u64,
    /// [`STATS`], in order.
    pub values: [f64; 4],
    /// Whether it collapsed.
    pub collapsed: bool,
}

/// One side of a configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Side {
    /// Its runs.
    pub runs: Vec<RunStats>,
    /// Per statistic: (mean, low, high) of the 90% Student-t interval over runs.
    pub intervals: Vec<(f64, f64, f64)>,
    /// Collapsed runs.
    pub collapsed: usize,
}

/// One configuration, both sides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PublishedRow {
    /// `cartpole` or `acrobot`.
    pub env: String,
    /// β.
    pub beta: f64,
    /// Learning rate.
    pub lr: f64,
    /// The published code's runs.
    pub published: Side,
    /// The `authors` variant's agents (tuning stage, same seeds).
    pub variant: Side,
    /// Per statistic, the two-sided permutation p-value of the difference in means.
    pub p_values: Vec<f64>,
}

/// The collapse rule, from the last-10% training return and the ten-episode loop means.
fn collapsed(env: &str, last10: f64, mut loop_means: impl Iterator<Item = f64>) -> bool {
    if env == "cartpole" {
        return last10 < 20.0;
    }
    !loop_means.any(|m| m >= -100.0)
}

fn side(runs: Vec<RunStats>) -> Side {
    let intervals = (0..STATS.len())
        .map(|i| t_interval90(&runs.iter().map(|r| r.values[i]).collect::<Vec<_>>()))
        .collect();
    Side {
        collapsed: runs.iter().filter(|r| r.collapsed).count(),
        intervals,
        runs,
    }
}

/// A configuration: (environment, β, learning rate).
type Key = (String, f64, f64);

/// The published runs of `path` (JSON lines), keyed by configuration in file order.
fn read_runs(path: &Path) -> Result<Vec<(Key, RunStats)>, CliError> {
    let bad = |line: usize, r: String| CliError::bad_run(path, format!("line {line}: {r}"));
    let bytes = crate::files::read_user_file(path, crate::files::Input::Published, "--published")?;
    let text =
        String::from_utf8(bytes).map_err(|_| CliError::bad_run(path, "is not UTF-8 text"))?;
    let mut out = Vec::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| bad(i + 1, e.to_string()))?;
        let num = |k: &str| {
            v[k].as_f64()
                .ok_or_else(|| bad(i + 1, format!("no number `{k}`")))
        };
        let env = v["game"]
            .as_str()
            .ok_or_else(|| bad(i + 1, "no `game`".into()))?
            .to_string();
        let loops: Vec<f64> = v["loop_means"]
            .as_array()
            .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default();
        let last10 = num("train_last10_mean")?;
        let collapsed = collapsed(&env, last10, loops.iter().copied());
        out.push((
            (env, num("beta")?, num("lr")?),
            RunStats {
                seed: num("seed")? as u64,
                values: [
                    num("train_mean")?,
                    last10,
                    num("test_mean")?,
                    num("test_cvar10")?,
                ],
                collapsed,
            },
        ));
    }
    Ok(out)
}

/// The variant's statistics of one tuning agent (tested), or `None` without a test.
fn agent_stats(env: &str, a: &Agent) -> Option<RunStats> {
    let n = a.train.len();
    if n < 10 || a.test_returns.is_empty() {
        return None;
    }
    let last10 = mean(&a.train[n - n / 10..]);
    Some(RunStats {
        seed: a.job.seed,
        values: [
            mean(&a.train),
            last10,
            mean(&a.test_returns),
            cvar(&a.test_returns, 0.1),
        ],
        collapsed: collapsed(env, last10, a.train.chunks_exact(10).map(mean)),
    })
}

/// Every configuration of the published runs in `path` beside the tuning stage's `authors`
/// agents of the same environment, β, rate and seeds (configurations without such agents, or
/// without a test, are left out).
pub(crate) fn compare(path: &Path, tuned: &Merged) -> Result<Vec<PublishedRow>, CliError> {
    let runs = read_runs(path)?;
    let mut keys: Vec<Key> = Vec::new();
    for (k, _) in &runs {
        if !keys.contains(k) {
            keys.push(k.clone());
        }
    }
    let authors = Variant::authors();
    let mut rows = Vec::new();
    for key in keys {
        let (env, beta, lr) = &key;
        let published: Vec<RunStats> = runs
            .iter()
            .filter(|(k, _)| k == &key)
            .map(|(_, r)| r.clone())
            .collect();
        let seeds: Vec<u64> = published.iter().map(|r| r.seed).collect();
        // The first setup (in job order) of the plain `authors` learner at this point.
        let matching = |a: &&Agent| {
            let s = &a.job.setup;
            s.env.name() == env
                && s.beta == *beta
                && a.job.lr == *lr
                && s.variant == authors
                && s.algo == crate::config::Algo::Ac
                && s.reward_scale == 1.0
                && s.terminal_value == 0.0
                && s.tuned_by.is_none()
        };
        let Some(label) = tuned
            .agents
            .iter()
            .find(matching)
            .map(|a| (a.job.setup.preset, a.job.setup.label.clone()))
        else {
            continue;
        };
        let variant: Vec<RunStats> = tuned
            .agents
            .iter()
            .filter(matching)
            .filter(|a| (a.job.setup.preset, a.job.setup.label.clone()) == label)
            .filter(|a| seeds.contains(&a.job.seed))
            .filter_map(|a| agent_stats(env, a))
            .collect();
        if variant.is_empty() {
            continue;
        }
        let p_values = (0..STATS.len())
            .map(|i| {
                let a: Vec<f64> = published.iter().map(|r| r.values[i]).collect();
                let b: Vec<f64> = variant.iter().map(|r| r.values[i]).collect();
                permutation_p(&a, &b, 0)
            })
            .collect();
        rows.push(PublishedRow {
            env: env.clone(),
            beta: *beta,
            lr: *lr,
            published: side(published),
            variant: side(variant),
            p_values,
        });
    }
    rows.sort_by(|a, b| {
        (a.env.as_str(), a.beta.to_bits()).cmp(&(b.env.as_str(), b.beta.to_bits()))
    });
    Ok(rows)
}

/// The report's section (empty without published runs).
pub fn section(rows: &[PublishedRow], source: Option<&Path>) -> String {
    let mut md = String::from("## The `authors` variant beside the published code\n\n");
    let Some(source) = source else {
        md.push_str(
            "No published runs given (`rs-train report … --published \
             results/published-code/runs.jsonl`, made by `scripts/published-code.sh`).\n\n",
        );
        return md;
    };
    md.push_str(&format!(
        "The published `train()` run unmodified with its run scripts' arguments \
         (`{}`, by `scripts/published-code.sh`) beside the `authors` variant's agents of the \
         tuning stage at the same β, rate and seeds, trained and tested by this project. Per \
         side: runs, the mean and 90% Student-t interval over runs of each statistic, and the \
         runs that collapsed (Cart-Pole: last-10% training return below 20; Acrobot: no \
         ten-episode loop mean ever at −100 or above); `p`: a two-sided permutation test of \
         the difference in means ({} relabellings). PyTorch's initialisation and floats are \
         not Burn's, so the two are compared as behaviour, not bits; a row with p < 0.05 is a \
         difference to explain (`results/README.md`).\n\n",
        source.display(),
        crate::stats::RELABELLINGS
    ));
    if rows.is_empty() {
        md.push_str(
            "No configuration of the published runs is in this experiment's tuning stage.\n\n",
        );
        return md;
    }
    md.push_str("| configuration | side | runs |");
    for s in STATS {
        md.push_str(&format!(" {s} |"));
    }
    md.push_str(" collapsed |\n|---|---|---|---|---|---|---|---|\n");
    let fmt = |(m, lo, hi): (f64, f64, f64)| format!("{m:.1} [{lo:.1}, {hi:.1}]");
    for r in rows {
        let name = format!("{} β={} lr={}", r.env, r.beta, r.lr);
        for (label, s) in [("published", &r.published), ("`authors`", &r.variant)] {
            md.push_str(&format!("| {name} | {label} | {} |", s.runs.len()));
            for iv in &s.intervals {
                md.push_str(&format!(" {} |", fmt(*iv)));
            }
            md.push_str(&format!(" {}/{} |\n", s.collapsed, s.runs.len()));
        }
        md.push_str(&format!("| {name} | p (two-sided) | |"));
        for p in &r.p_values {
            let mark = if *p < 0.05 { "**" } else { "" };
            md.push_str(&format!(" {mark}{p:.3}{mark} |"));
        }
        md.push_str(" |\n");
    }
    md.push('\n');
    md
}
