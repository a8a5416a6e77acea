//! The paper's claims, each a paired comparison on the evaluation seeds with a one-sided
//! sign-flip permutation p-value ([`stats::sign_flip_p`]), a verdict, and a Holm-adjusted
//! verdict within its family; the difference's interval is the 90% Student-t interval.
//!
//! A claim "a is better than b" is *supported* when its one-sided p < 0.05, *contradicted*
//! when the opposite one-sided p < 0.05, *not shown* otherwise. A claim of no difference
//! ("learns like") needs the declared equivalence margin M: *supported* only when the
//! difference is shown to lie inside (−M, M) (both one-sided tests, p < 0.05 each),
//! *contradicted* when it is shown to lie beyond it, *not shown* otherwise — an interval that
//! straddles the margin is absence of evidence, not evidence of absence. "Does not improve" is
//! one-sided: shown when the difference is shown to lie below +M, contradicted when shown to
//! lie above it; a large decrease supports it.
//!
//! Holm's adjustment runs over every claim of a family *and* its contrary together (2m
//! hypotheses), so that a directional verdict, either way, holds the family-wise level 0.05.

use super::analysis::*;
use crate::experiment::{ACROBOT_BETAS, CARTPOLE_BETAS, PENALTIES, Preset};
use crate::stats;
use rs_envs::EnvKind;
use serde::{Deserialize, Serialize};

/// The one-sided level of every test (the 90% intervals' 5% tails).
pub const ALPHA: f64 = 0.05;

/// The equivalence margin as a fraction of an environment's return range (200 for both:
/// Cart-Pole returns lie in [0, 200], Acrobot's in [−200, 0]).
pub const MARGIN_FRACTION: f64 = 0.05;

/// The return range of both environments' 200-step episodes.
pub const RETURN_RANGE: f64 = 200.0;

/// The equivalence margin M in return units.
pub const MARGIN: f64 = MARGIN_FRACTION * RETURN_RANGE;

/// A claim and what this run says about it.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Claim {
    /// A stable id: its family, its two sides, its metric and its form (what a sentence about
    /// it cites).
    #[serde(default)]
    pub id: String,
    /// The family its Holm adjustment runs over.
    pub family: String,
    /// The claim.
    pub claim: String,
    /// The learner it is judged under: `default`, `linear`, `authors`, `neutral` or
    /// `published` (the published code's own runs).
    pub learner: String,
    /// β of the risk-sensitive side (0 for the neutral claims).
    pub beta: f64,
    /// The metric.
    pub metric: String,
    /// What it is compared with: `neutral` (its own learner's), `scale` (the value-scale
    /// control) or a named configuration.
    pub baseline: String,
    /// The comparison made: `a − b` by preset and label.
    pub comparison: String,
    /// Mean paired difference (same evaluation seed) and its 90% Student-t interval.
    pub difference: Option<AcrossSeeds>,
    /// The 90% interval of the difference from the claim's own test (the sign-flip test
    /// inverted; the bootstrap's percentile interval for the pooled claims): the interval the
    /// tables print beside the verdict.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval: Option<(f64, f64)>,
    /// Set where the verdict and [`Claim::interval`] still disagree (a tie at the threshold).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interval_disagrees: bool,
    /// The equivalence margin, for claims of no difference.
    pub margin: Option<f64>,
    /// One-sided p-value of the claim.
    pub p: Option<f64>,
    /// One-sided p-value of its contrary (the opposite direction; for a claim of no
    /// difference, that it lies beyond the margin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_contrary: Option<f64>,
    /// The Monte Carlo standard error of `p` (0 where exact).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mc_se: Option<f64>,
    /// The resamples behind `p` (sign vectors, bootstrap resamples; 2ⁿ where enumerated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resamples: Option<u64>,
    /// Whether every sign vector was enumerated (no Monte Carlo error).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub exact: bool,
    /// Holm-adjusted p-value within the family.
    pub p_holm: Option<f64>,
    /// `supported`, `not shown`, `contradicted`, `not run` or
    /// [`super::judge::UNDECIDED`].
    pub verdict: String,
    /// The minimum detectable effect of a claim of a difference: the true mean difference the
    /// one-sided test at level [`ALPHA`] detects with 80% power, (t(0.95, n−1) + t(0.80,
    /// n−1))·s/√n from the paired standard deviation s. A "not shown" below it is no evidence
    /// of no effect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mde: Option<f64>,
    /// For a claim of no difference: the power of its test at a true difference of 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub power: Option<f64>,
    /// For a claim of no difference: the seeds that 80% power at a true difference of 0 needs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds_for_power: Option<u64>,
    /// The declared smallest effect of interest of the metric ([`sesoi`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sesoi: Option<f64>,
    /// Whether the interval rules out an effect of that size in the claim's direction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sesoi_ruled_out: Option<bool>,
    /// The verdict without the one and the two seeds of largest |difference| (which a
    /// collapse drives), unadjusted.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub without_extremes: Vec<String>,
    /// The id of the earlier claim of its family on the same data (same sides, seeds, metric
    /// and form): this one takes its numbers and its family counts it once.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duplicate_of: Option<String>,
    /// The verdict with the Holm-adjusted p-values.
    pub holm_verdict: String,
}

impl Claim {
    /// Whether the family's adjustment counts it (it is not another claim's duplicate).
    pub fn counted(&self) -> bool {
        self.duplicate_of.is_none()
    }
}

/// The declared smallest effect of interest of a metric, in return units: the paper's effect
/// sizes as the published code shows them (its runs on two machines, pooled, rounded down):
/// Cart-Pole 50 on every metric (β = ±0.001 against neutral: +78 training, +57 CVaR10);
/// Acrobot 5 on the training mean and 10 on the test metrics (β = −0.01: +5.4 training, +13.2
/// CVaR10).
pub fn sesoi(env: EnvKind, metric: Metric) -> f64 {
    match (env, metric) {
        (EnvKind::Cartpole, _) => 50.0,
        (EnvKind::Acrobot, Metric::Train) => 5.0,
        (EnvKind::Acrobot, _) => 10.0,
    }
}

/// What a claim compares, per seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Mean training return over all episodes.
    Train,
    /// Test mean.
    Test,
    /// Test CVaR10.
    Cvar,
}

impl Metric {
    pub(crate) fn of(self, seed: &(u64, f64, f64, f64)) -> f64 {
        match self {
            Metric::Train => seed.1,
            Metric::Test => seed.2,
            Metric::Cvar => seed.3,
        }
    }

    /// An agent's value of the metric from its training returns and its test (`None`: an
    /// untested agent's test metric).
    pub(crate) fn of_agent(self, train: &[f64], test: Option<&stats::Summary>) -> Option<f64> {
        match self {
            Metric::Train => Some(stats::mean(train)),
            Metric::Test => test.map(|t| t.mean),
            Metric::Cvar => test.map(|t| t.cvar10),
        }
    }

    pub(crate) fn what(self) -> &'static str {
        match self {
            Metric::Train => "mean training return over all episodes",
            Metric::Test => "test mean",
            Metric::Cvar => "test CVaR10",
        }
    }

    pub(crate) fn short(self) -> &'static str {
        match self {
            Metric::Train => "learns faster",
            Metric::Test => "higher test mean",
            Metric::Cvar => "higher test CVaR10",
        }
    }
}

/// The form of a claim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Kind {
    /// a − b > 0.
    Better,
    /// |a − b| < M.
    Equivalent(f64),
    /// a − b < M (not above by more than the margin).
    NotAbove(f64),
}

/// One row of the claims table.
#[derive(Debug, Clone)]
pub(crate) struct ClaimSpec {
    family: String,
    claim: String,
    learner: &'static str,
    beta: f64,
    baseline: String,
    a: (Preset, String),
    b: (Preset, String),
    metric: Metric,
    kind: Kind,
}

/// The p-values of a claim and of its contrary from the paired differences `d`, by sign-flip
/// tests seeded with `seed`.
pub(crate) fn p_values(d: &[f64], kind: Kind, seed: u64) -> (f64, f64) {
    kind_p_values(kind, |shift| stats::sign_flip_p(d, shift, seed))
}

/// A claim's and its contrary's p-values from `tails(shift)`, the one-sided p-values (above,
/// below) of the difference against `shift`; each shift is tested once.
fn kind_p_values(kind: Kind, tails: impl Fn(f64) -> (f64, f64)) -> (f64, f64) {
    match kind {
        Kind::Better => tails(0.0),
        Kind::Equivalent(m) => {
            let ((above_lo, below_lo), (above_hi, below_hi)) = (tails(-m), tails(m));
            // inside: above −M and below +M, both shown; beyond: above +M or below −M, either
            // of two (Bonferroni)
            (
                above_lo.max(below_hi),
                (2.0 * above_hi.min(below_lo)).min(1.0),
            )
        }
        Kind::NotAbove(m) => {
            let (above, below) = tails(m);
            (below, above)
        }
    }
}

impl ClaimSpec {
    pub(crate) fn family(&self) -> &str {
        &self.family
    }

    pub(crate) fn claim(&self) -> &str {
        &self.claim
    }

    pub(crate) fn learner(&self) -> &str {
        self.learner
    }

    /// The two sides, a − b, by preset and label.
    pub(crate) fn a(&self) -> &(Preset, String) {
        &self.a
    }

    pub(crate) fn b(&self) -> &(Preset, String) {
        &self.b
    }

    pub(crate) fn metric(&self) -> Metric {
        self.metric
    }

    pub(crate) fn kind(&self) -> Kind {
        self.kind
    }

    pub(crate) fn beta(&self) -> f64 {
        self.beta
    }

    pub(crate) fn baseline(&self) -> &str {
        &self.baseline
    }

    /// The sign-flip seed of a comparison: FNV-1a of its two configurations and its metric.
    pub(crate) fn comparison_seed(&self) -> u64 {
        let key = format!(
            "{}|{}|{}|{}|{:?}",
            self.a.0.name(),
            self.a.1,
            self.b.0.name(),
            self.b.1,
            self.metric
        );
        key.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    }
}

/// The verdict of a claim from its p-value and its contrary's.
pub(crate) fn verdict(p_claim: f64, p_contrary: f64) -> &'static str {
    if p_claim < ALPHA {
        "supported"
    } else if p_contrary < ALPHA {
        "contradicted"
    } else {
        "not shown"
    }
}

pub(crate) fn env_name(env: EnvKind) -> &'static str {
    match env {
        EnvKind::Cartpole => "Cart-Pole",
        EnvKind::Acrobot => "Acrobot",
    }
}

fn env_id(env: EnvKind) -> &'static str {
    match env {
        EnvKind::Cartpole => "cartpole",
        EnvKind::Acrobot => "acrobot",
    }
}

/// The configuration of `learner` at `beta` on `env` (Figs 3 and 4 for the mathematics,
/// the ablation's rows for the others; β = 0 of `linear` is the neutral learner).
pub(crate) fn config_of(env: EnvKind, learner: &str, beta: f64) -> (Preset, String) {
    let fig = match env {
        EnvKind::Cartpole => Preset::Fig3,
        EnvKind::Acrobot => Preset::Fig4,
    };
    match learner {
        "default" => (fig, format!("b{beta}")),
        "linear" if beta == 0.0 => (fig, "b0".into()),
        _ => (
            Preset::Ablation,
            format!("{}-{learner}-b{beta}", env_id(env)),
        ),
    }
}

fn scale_of(env: EnvKind, beta: f64) -> (Preset, String) {
    (
        Preset::Ablation,
        format!("{}-scale{}", env_id(env), beta.abs()),
    )
}

/// The paper's headline claims: (environment, β, metric, figure), each "β is better than
/// neutral".
pub(crate) const PAPER_ROWS: [(EnvKind, f64, Metric, &str); 6] = [
    (EnvKind::Cartpole, 0.001, Metric::Train, "Fig. 1"),
    (EnvKind::Cartpole, -0.001, Metric::Train, "Fig. 1"),
    (EnvKind::Cartpole, -0.001, Metric::Cvar, "Fig. 1"),
    (EnvKind::Acrobot, -0.01, Metric::Cvar, "Fig. 4"),
    (EnvKind::Acrobot, -0.01, Metric::Train, "Fig. 4"),
    (EnvKind::Acrobot, 0.1, Metric::Train, "Fig. 4"),
];

/// The claims the report judges, family by family.
pub(crate) fn claim_table() -> Vec<ClaimSpec> {
    use Metric::{Cvar, Test, Train};
    let mut t = Vec::new();
    // The paper's headline claims (Figs 1, 2 and 4) under each learner, against its own
    // neutral learner.
    let paper = "paper (Figs 1, 2, 4)".to_string();
    for learner in ["default", "linear", "authors"] {
        for (env, beta, metric, fig) in PAPER_ROWS {
            t.push(ClaimSpec {
                family: paper.clone(),
                claim: format!(
                    "{}: β = {beta:+} {} than neutral ({fig})",
                    env_name(env),
                    metric.short()
                ),
                learner,
                beta,
                baseline: "neutral".into(),
                a: config_of(env, learner, beta),
                b: config_of(env, learner, 0.0),
                metric,
                kind: Kind::Better,
            });
        }
    }
    let cp = EnvKind::Cartpole;
    let fig2 = |label: &str| (Preset::Fig2, label.to_string());
    // Fig. 2: the same agents at 5,000 and at 2,000 episodes (trained at the 5,000-episode
    // rate), and against the tuned 2,000-episode neutral learner (Fig. 1's, at its own rate).
    let same = (fig2("b0-at2000"), "same agents at 2,000");
    let tuned = ((Preset::Fig1, "b0".to_string()), "tuned at 2,000");
    for (claim, (b, baseline), metric, kind) in [
        (
            "Cart-Pole: neutral trained 5,000 episodes has a higher test mean than the same \
             agents at 2,000 (Fig. 2)",
            same.clone(),
            Test,
            Kind::Better,
        ),
        (
            "Cart-Pole: neutral trained 5,000 episodes has a higher test mean than the tuned \
             2,000-episode neutral learner (Fig. 2)",
            tuned.clone(),
            Test,
            Kind::Better,
        ),
        (
            "Cart-Pole: neutral test CVaR10 does not improve from the tuned 2,000-episode \
             neutral learner to 5,000 episodes (Fig. 2)",
            tuned,
            Cvar,
            Kind::NotAbove(MARGIN),
        ),
        (
            "Cart-Pole: neutral test CVaR10 does not improve from 2,000 to 5,000 episodes \
             (Fig. 2)",
            same,
            Cvar,
            Kind::NotAbove(MARGIN),
        ),
    ] {
        t.push(ClaimSpec {
            family: paper.clone(),
            claim: claim.into(),
            learner: "neutral",
            beta: 0.0,
            baseline: baseline.into(),
            a: fig2("b0"),
            b,
            metric,
            kind,
        });
    }
    // The statements of equivalence the summary makes, each a registered claim: the
    // published code's neutral learner (`authors` at β = 0) trains and tests like the
    // mathematics' (`default` at β = 0), within the margin.
    let equivalences =
        "equivalence: the published code's neutral learner and the mathematics'".to_string();
    for env in [EnvKind::Cartpole, EnvKind::Acrobot] {
        for metric in [Train, Test, Cvar] {
            t.push(ClaimSpec {
                family: equivalences.clone(),
                claim: format!(
                    "{}: the published code's neutral learner (`authors`, β = 0) has the \
                     {} of the mathematics' (`default`, β = 0), within ±{MARGIN}",
                    env_name(env),
                    metric.what()
                ),
                learner: "authors",
                beta: 0.0,
                baseline: "default".into(),
                a: config_of(env, "authors", 0.0),
                b: config_of(env, "default", 0.0),
                metric,
                kind: Kind::Equivalent(MARGIN),
            });
        }
    }
    // Every β of Figs 3 and 4, per environment and learner: each metric against the
    // learner's own neutral and against the value-scale control.
    for (env, betas) in [
        (EnvKind::Cartpole, &CARTPOLE_BETAS),
        (EnvKind::Acrobot, &ACROBOT_BETAS),
    ] {
        for learner in ["default", "linear", "authors"] {
            let family = format!("{} · {learner} · every β", env_name(env));
            for &beta in betas.iter().filter(|b| **b != 0.0) {
                for metric in [Train, Test, Cvar] {
                    for (baseline, b) in [
                        ("neutral", config_of(env, learner, 0.0)),
                        ("scale", scale_of(env, beta)),
                    ] {
                        t.push(ClaimSpec {
                            family: family.clone(),
                            claim: format!(
                                "{}: {learner} β = {beta:+} {} than {}",
                                env_name(env),
                                metric.short(),
                                if baseline == "neutral" {
                                    "its neutral learner".to_string()
                                } else {
                                    format!("the value-scale control (rewards × {})", beta.abs())
                                }
                            ),
                            learner,
                            beta,
                            baseline: baseline.into(),
                            a: config_of(env, learner, beta),
                            b,
                            metric,
                            kind: Kind::Better,
                        });
                    }
                }
            }
        }
    }
    // Controls: is the `terminal` departure a failure penalty; what do γ^t and the stopping
    // rule do to the neutral learner.
    let controls = "controls (Cart-Pole)".to_string();
    for beta in [0.001, -0.001] {
        for k in PENALTIES {
            t.push(ClaimSpec {
                family: controls.clone(),
                claim: format!(
                    "the `terminal` departure at β = {beta:+} learns like a neutral learner with \
                     V(terminal) = −{k}"
                ),
                learner: "default",
                beta,
                baseline: format!("penalty{k}"),
                a: (Preset::Ablation, format!("cartpole-terminal-b{beta}")),
                b: (Preset::Ablation, format!("cartpole-penalty{k}")),
                metric: Train,
                kind: Kind::Equivalent(MARGIN),
            });
        }
    }
    for k in PENALTIES {
        t.push(ClaimSpec {
            family: controls.clone(),
            claim: format!(
                "a failure penalty V(terminal) = −{k} makes the neutral learner learn faster"
            ),
            learner: "neutral",
            beta: 0.0,
            baseline: "neutral".into(),
            a: (Preset::Ablation, format!("cartpole-penalty{k}")),
            b: config_of(cp, "default", 0.0),
            metric: Train,
            kind: Kind::Better,
        });
    }
    for env in [EnvKind::Cartpole, EnvKind::Acrobot] {
        t.push(ClaimSpec {
            family: controls.clone(),
            claim: format!(
                "{}: the published code's neutral learner (γ^t weights, stopping rule) learns \
                 faster than the mathematics' neutral learner",
                env_name(env)
            ),
            learner: "authors",
            beta: 0.0,
            baseline: "neutral".into(),
            a: config_of(env, "authors", 0.0),
            b: config_of(env, "default", 0.0),
            metric: Train,
            kind: Kind::Better,
        });
    }
    t
}

/// Holm over a family's claims and their contraries as one family of 2m hypotheses: per
/// claim, its adjusted p and its verdict from the adjusted pair.
pub(crate) fn holm_both_ways(pairs: &[(f64, f64)]) -> Vec<(f64, String)> {
    let m = pairs.len();
    let all: Vec<f64> = pairs
        .iter()
        .map(|p| p.0)
        .chain(pairs.iter().map(|p| p.1))
        .collect();
    let adj = stats::holm(&all);
    (0..m)
        .map(|j| (adj[j], verdict(adj[j], adj[m + j]).to_string()))
        .collect()
}

#[cfg(test)]
mod tests;
