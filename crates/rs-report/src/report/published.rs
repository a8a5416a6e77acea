//! The published code as the distribution it is: its `train()` run unmodified
//! (`scripts/published-code.sh`, one JSON line per run) on one or more machines, set beside the
//! `authors` variant's agents of the tuning stage at the same β and rate, and judged on the
//! paper's claims by its own runs.
//!
//! The published code does not reproduce per seed across machines (PyTorch's kernels differ by
//! CPU and by build: the same (configuration, seed) gives another run), so nothing here pairs
//! runs by seed. Every run of a configuration, from every machine, is one independent sample of
//! its distribution (the machines pooled, as the samples they are), and the variant's side is
//! every tuning seed of that configuration.
//!
//! Per configuration (environment, β, rate) and side: the runs, the mean and a 90% Student-t
//! interval over runs of each statistic (mean training return over all episodes and over the
//! last 10%, test mean and per-run CVaR10 of the test returns; a run that did not record one
//! is left out of it), the collapsed runs (the report's declared rule: test mean below 20 on
//! Cart-Pole, at most −195 on Acrobot), a two-sided permutation test of each difference in means
//! ([`crate::stats::permutation_p`]) and the difference it detects with 80% power at its n. Per
//! machine: the same statistics, and how many (configuration, seed) pairs that two machines both
//! ran have the same training returns. The published code's own claims (each β against its own
//! neutral learner, as the paper reads them) are registered claims of the learner `published`:
//! one-sided permutation tests of the difference in means, resampled until decided.

use super::analysis::AcrossSeeds;
use super::claims::{ALPHA, Claim, Metric, env_name, sesoi};
use super::collapse::collapsed;
use super::judge::{Decision, Resampled, decide, slug};
use super::resampling::Pse;
use crate::error::CliError;
use crate::experiment::merge::{Agent, Merged};
use crate::stats::{self, cvar, mean, permutation_p, t_interval90};
use rs_envs::EnvKind;
use rs_settings::Variant;
use rs_settings::seeding::SplitMix64;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The statistics compared, in table order.
pub const STATS: [&str; 4] = [
    "train_mean",
    "train_last10_mean",
    "test_mean",
    "test_cvar10",
];

/// The machine of a run whose line does not say.
pub const UNRECORDED: &str = "not recorded";

/// One run's statistics (a published run, or one of the variant's agents).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    /// Its seed.
    pub seed: u64,
    /// [`STATS`], in order (`None`: not recorded by the run).
    pub values: [Option<f64>; 4],
    /// Whether it collapsed (its test mean below the environment's threshold).
    pub collapsed: bool,
    /// The CPU it ran on (the published runs; `this project` for the variant).
    #[serde(default)]
    pub machine: String,
}

/// One side of a configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Side {
    /// Its runs.
    pub runs: Vec<RunStats>,
    /// Per statistic: (mean, low, high) of the 90% Student-t interval over the runs that
    /// recorded it (`None`: none did).
    pub intervals: Vec<Option<(f64, f64, f64)>>,
    /// Collapsed runs.
    pub collapsed: usize,
}

/// The published runs of one configuration on one machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MachineSide {
    /// The CPU.
    pub machine: String,
    /// Its runs' statistics.
    pub side: Side,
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
    /// The published code's runs, every machine's.
    pub published: Side,
    /// The `authors` variant's agents (every tuning seed at this β and rate).
    pub variant: Side,
    /// Per statistic, the two-sided permutation p-value of the difference in means.
    pub p_values: Vec<Option<f64>>,
    /// Per statistic, the difference in means the two-sided test at 0.05 detects with 80%
    /// power at these n: (t(0.975) + t(0.80))·√(s₁²/n₁ + s₂²/n₂), Welch's degrees of freedom.
    #[serde(default)]
    pub mde: Vec<Option<f64>>,
    /// The published runs per machine.
    #[serde(default)]
    pub machines: Vec<MachineSide>,
    /// (configuration, seed) pairs run on two machines: (pairs, pairs with the same mean
    /// training return to 1e-9).
    #[serde(default)]
    pub same_seed_pairs: (usize, usize),
}

/// A configuration: (environment, β, learning rate).
type Key = (String, f64, f64);

/// The published runs of every file, keyed by configuration in file order. A line needs
/// `game`, `beta`, `lr`, `seed` and `test_mean`; the other statistics are read where present
/// (early runs of another machine recorded the test mean alone).
pub(crate) fn read_runs(paths: &[PathBuf]) -> Result<Vec<(Key, RunStats)>, CliError> {
    let mut out = Vec::new();
    for path in paths {
        out.extend(read_file(path)?);
    }
    Ok(out)
}

fn read_file(path: &Path) -> Result<Vec<(Key, RunStats)>, CliError> {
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
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(i + 1, format!("no number `{k}`")))
        };
        let optional = |k: &str| -> Result<Option<f64>, CliError> {
            match &v[k] {
                serde_json::Value::Null => Ok(None),
                x => x
                    .as_f64()
                    .filter(|x| x.is_finite())
                    .map(Some)
                    .ok_or_else(|| bad(i + 1, format!("`{k}` is not a number"))),
            }
        };
        let env = v["game"]
            .as_str()
            .ok_or_else(|| bad(i + 1, "no `game`".into()))?
            .to_string();
        let kind = env_kind(&env).ok_or_else(|| bad(i + 1, format!("unknown game `{env}`")))?;
        let test_mean = num("test_mean")?;
        let machine = v["machine"]["cpu"]
            .as_str()
            .unwrap_or(UNRECORDED)
            .to_string();
        out.push((
            (env, num("beta")?, num("lr")?),
            RunStats {
                seed: num("seed")? as u64,
                values: [
                    optional("train_mean")?,
                    optional("train_last10_mean")?,
                    Some(test_mean),
                    optional("test_cvar10")?,
                ],
                collapsed: collapsed(kind, test_mean),
                machine,
            },
        ));
    }
    Ok(out)
}

fn env_kind(game: &str) -> Option<EnvKind> {
    match game {
        "cartpole" => Some(EnvKind::Cartpole),
        "acrobot" => Some(EnvKind::Acrobot),
        _ => None,
    }
}

/// The values of statistic `i` that the runs recorded.
fn column(runs: &[RunStats], i: usize) -> Vec<f64> {
    runs.iter().filter_map(|r| r.values[i]).collect()
}

fn side(runs: Vec<RunStats>) -> Side {
    let intervals = (0..STATS.len())
        .map(|i| {
            let x = column(&runs, i);
            (!x.is_empty()).then(|| t_interval90(&x))
        })
        .collect();
    Side {
        collapsed: runs.iter().filter(|r| r.collapsed).count(),
        intervals,
        runs,
    }
}

/// The variant's statistics of one tuning agent (tested), or `None` without a test.
fn agent_stats(env: EnvKind, a: &Agent) -> Option<RunStats> {
    let n = a.train.len();
    if n < 10 || a.test_returns.is_empty() {
        return None;
    }
    let test_mean = mean(&a.test_returns);
    Some(RunStats {
        seed: a.job.seed,
        values: [
            Some(mean(&a.train)),
            Some(mean(&a.train[n - n / 10..])),
            Some(test_mean),
            Some(cvar(&a.test_returns, 0.1)),
        ],
        collapsed: collapsed(env, test_mean),
        machine: "this project".into(),
    })
}

/// (mean(a) − mean(b), its standard error, Welch's degrees of freedom); `None` below two
/// values a side.
fn welch(a: &[f64], b: &[f64]) -> Option<(f64, f64, f64)> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (sa, sb) = (stats::summarize(a), stats::summarize(b));
    let (va, vb) = (
        sa.std.powi(2) / a.len() as f64,
        sb.std.powi(2) / b.len() as f64,
    );
    let se = (va + vb).sqrt();
    let df = if se > 0.0 {
        (va + vb).powi(2) / (va.powi(2) / (a.len() - 1) as f64 + vb.powi(2) / (b.len() - 1) as f64)
    } else {
        (a.len() + b.len() - 2) as f64
    };
    Some((sa.mean - sb.mean, se, df))
}

/// Every configuration of the published runs beside the tuning stage's `authors` agents of the
/// same environment, β and rate (configurations without such agents are left out).
pub(crate) fn compare(paths: &[PathBuf], tuned: &Merged) -> Result<Vec<PublishedRow>, CliError> {
    let runs = read_runs(paths)?;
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
        let kind = env_kind(env).expect("read_runs checked the game");
        let published: Vec<RunStats> = runs
            .iter()
            .filter(|(k, _)| k == &key)
            .map(|(_, r)| r.clone())
            .collect();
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
            .filter_map(|a| agent_stats(kind, a))
            .collect();
        if variant.is_empty() {
            continue;
        }
        let (p_values, mde) = (0..STATS.len())
            .map(|i| {
                let (a, b) = (column(&published, i), column(&variant, i));
                if a.is_empty() {
                    return (None, None);
                }
                let p = permutation_p(&a, &b, 0);
                let mde = welch(&a, &b).map(|(_, se, df)| {
                    (stats::t_quantile(0.975, df) + stats::t_quantile(0.80, df)) * se
                });
                (Some(p), mde)
            })
            .unzip();
        let mut machines: Vec<String> = Vec::new();
        for r in &published {
            if !machines.contains(&r.machine) {
                machines.push(r.machine.clone());
            }
        }
        let same_seed_pairs = same_seed_pairs(&published);
        rows.push(PublishedRow {
            env: env.clone(),
            beta: *beta,
            lr: *lr,
            machines: machines
                .into_iter()
                .map(|m| MachineSide {
                    side: side(
                        published
                            .iter()
                            .filter(|r| r.machine == m)
                            .cloned()
                            .collect(),
                    ),
                    machine: m,
                })
                .collect(),
            published: side(published),
            variant: side(variant),
            p_values,
            mde,
            same_seed_pairs,
        });
    }
    rows.sort_by(|a, b| {
        (a.env.as_str(), a.beta.to_bits()).cmp(&(b.env.as_str(), b.beta.to_bits()))
    });
    Ok(rows)
}

/// Of the seeds run on two different machines: how many pairs, and how many with the same mean
/// training return (to 1e-9; runs without one are left out).
fn same_seed_pairs(runs: &[RunStats]) -> (usize, usize) {
    let (mut pairs, mut same) = (0, 0);
    for (i, a) in runs.iter().enumerate() {
        for b in &runs[i + 1..] {
            if a.seed != b.seed || a.machine == b.machine {
                continue;
            }
            if let (Some(x), Some(y)) = (a.values[0], b.values[0]) {
                pairs += 1;
                same += usize::from((x - y).abs() <= 1e-9);
            }
        }
    }
    (pairs, same)
}

/// The family of the published code's own claims.
pub(crate) const FAMILY: &str =
    "the published code's own claims (its runs, every machine, unpaired)";

/// The published code's rate in its run scripts' sweep of this comparison.
const PUBLISHED_LR: f64 = 7e-4;

/// Relabelling counts of the published claims' permutation tests, stepped through while a
/// p-value is within Monte Carlo error of the level.
pub const PERMUTATION_LEVELS: [usize; 3] = [19_999, 199_999, 999_999];

/// The one-sided permutation test of mean(a) − mean(b) > 0 (two independent samples):
/// p_above = (1 + #{relabelled difference ≥ observed}) / (B + 1), p_below likewise.
struct PermutationTest {
    pooled: Vec<f64>,
    n_a: usize,
    observed: f64,
    rng: SplitMix64,
    above: usize,
    below: usize,
    drawn: usize,
}

impl PermutationTest {
    fn new(a: &[f64], b: &[f64], seed: u64) -> Self {
        let mut t = PermutationTest {
            pooled: a.iter().chain(b).copied().collect(),
            n_a: a.len(),
            observed: mean(a) - mean(b),
            rng: SplitMix64::new(seed),
            above: 0,
            below: 0,
            drawn: 0,
        };
        t.extend_to(PERMUTATION_LEVELS[0]);
        t
    }

    fn p(&self, hits: usize) -> Pse {
        let b = self.drawn as f64;
        let p = (1 + hits) as f64 / (b + 1.0);
        Pse {
            p,
            se: (p * (1.0 - p) / b).sqrt(),
        }
    }
}

impl Resampled for PermutationTest {
    fn pair(&self) -> (Pse, Pse) {
        (self.p(self.above), self.p(self.below))
    }

    fn next_level(&self) -> Option<usize> {
        PERMUTATION_LEVELS.iter().copied().find(|&b| b > self.drawn)
    }

    fn extend_to(&mut self, b: usize) {
        let tol = 1e-12 * self.observed.abs().max(1.0);
        while self.drawn < b {
            for i in (1..self.pooled.len()).rev() {
                let j = (self.rng.next_u64() % (i as u64 + 1)) as usize;
                self.pooled.swap(i, j);
            }
            let d = mean(&self.pooled[..self.n_a]) - mean(&self.pooled[self.n_a..]);
            self.above += usize::from(d >= self.observed - tol);
            self.below += usize::from(d <= self.observed + tol);
            self.drawn += 1;
        }
    }

    fn resamples(&self) -> usize {
        self.drawn
    }
}

/// The paper's six headline claims, judged on the published code's own runs (every machine's,
/// at its rate 7e-4): each β against the published code's neutral learner, unpaired, Holm over
/// the family's claims and contraries together.
pub(crate) fn published_claims(
    paths: &[PathBuf],
    resampler_seed: u64,
) -> Result<Vec<Claim>, CliError> {
    let runs = read_runs(paths)?;
    let of = |env: &str, beta: f64, i: usize| -> Vec<f64> {
        runs.iter()
            .filter(|(k, _)| k.0 == env && k.1 == beta && k.2 == PUBLISHED_LR)
            .filter_map(|(_, r)| r.values[i])
            .collect()
    };
    let mut out: Vec<Claim> = Vec::new();
    let mut tests: Vec<(usize, PermutationTest, Vec<f64>, Vec<f64>)> = Vec::new();
    for (env, beta, metric, fig) in super::claims::PAPER_ROWS {
        let game = if env == EnvKind::Cartpole {
            "cartpole"
        } else {
            "acrobot"
        };
        let i = match metric {
            Metric::Train => 0,
            Metric::Test => 2,
            Metric::Cvar => 3,
        };
        let mut claim = Claim {
            id: format!(
                "{}/published.{game}-b{beta}-vs-published.{game}-b0/{}/better",
                slug(FAMILY),
                slug(&format!("{metric:?}"))
            ),
            family: FAMILY.into(),
            claim: format!(
                "{}: β = {beta:+} {} than neutral ({fig}), the published code's own runs",
                env_name(env),
                metric.short()
            ),
            learner: "published".into(),
            beta,
            metric: metric.what().into(),
            baseline: "neutral".into(),
            comparison: format!(
                "{}: published {game} β={beta} − published {game} β=0 (unpaired)",
                metric.what()
            ),
            verdict: "not run".into(),
            holm_verdict: "not run".into(),
            ..Claim::default()
        };
        let (a, b) = (of(game, beta, i), of(game, 0.0, i));
        if a.len() < 2 || b.len() < 2 {
            out.push(claim);
            continue;
        }
        let (d, se, df) = welch(&a, &b).expect("two values a side");
        let half = stats::t_quantile(1.0 - ALPHA, df) * se;
        claim.difference = Some(AcrossSeeds {
            mean: d,
            iqm: d,
            ci90: (d - half, d + half),
        });
        claim.mde = Some((stats::t_quantile(1.0 - ALPHA, df) + stats::t_quantile(0.80, df)) * se);
        claim.sesoi = Some(sesoi(env, metric));
        claim.sesoi_ruled_out = claim.sesoi.map(|s| d + half < s);
        claim.comparison = format!(
            "{} ({} runs against {})",
            claim.comparison,
            a.len(),
            b.len()
        );
        let seed = slug(&claim.id)
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
                (h ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3)
            });
        let seed = seed ^ super::judge::resampler_mix(resampler_seed);
        tests.push((out.len(), PermutationTest::new(&a, &b, seed), a, b));
        out.push(claim);
    }
    let mut refs: Vec<&mut dyn Resampled> = tests
        .iter_mut()
        .map(|(_, t, _, _)| t as &mut dyn Resampled)
        .collect();
    let decisions: Vec<Decision> = decide(&mut refs);
    for ((i, _, _, _), decision) in tests.iter().zip(decisions) {
        let c = &mut out[*i];
        decision.record(c);
        c.interval_disagrees = c.difference.as_ref().is_some_and(|d| {
            super::judge::disagrees(&c.verdict, super::claims::Kind::Better, d.ci90)
        });
    }
    Ok(out)
}

mod section;
pub use section::section;

#[cfg(test)]
mod tests;
