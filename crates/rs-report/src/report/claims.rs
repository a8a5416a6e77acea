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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Claim {
    /// The family its Holm adjustment runs over.
    pub family: String,
    /// The claim.
    pub claim: String,
    /// The learner it is judged under: `default`, `linear`, `authors` or `neutral`.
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
    /// The equivalence margin, for claims of no difference.
    pub margin: Option<f64>,
    /// One-sided bootstrap p-value of the claim.
    pub p: Option<f64>,
    /// Holm-adjusted p-value within the family.
    pub p_holm: Option<f64>,
    /// `supported`, `not shown`, `contradicted` or `not run`.
    pub verdict: String,
    /// The minimum detectable effect: the true mean difference the one-sided test at level
    /// [`ALPHA`] detects with 80% power, (t(0.95, n−1) + t(0.80, n−1))·s/√n from the paired
    /// standard deviation s ([`mde`]). A "not shown" below it is no evidence of no effect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mde: Option<f64>,
    /// The verdict with the Holm-adjusted p-values.
    pub holm_verdict: String,
}

/// What a claim compares, per seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Metric {
    /// Mean training return over all episodes.
    Train,
    /// Test mean.
    Test,
    /// Test CVaR10.
    Cvar,
}

impl Metric {
    fn of(self, seed: &(u64, f64, f64, f64)) -> f64 {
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

    fn short(self) -> &'static str {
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
            // inside: above −M and below +M, both shown; beyond: above +M or below −M
            (above_lo.max(below_hi), above_hi.min(below_lo))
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
}

/// "preset label − preset label", the comparison a claim makes.
fn compared(a: &ConfigResult, b: &ConfigResult) -> String {
    format!(
        "{} {} − {} {}",
        a.preset.name(),
        a.label,
        b.preset.name(),
        b.label
    )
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

fn env_name(env: EnvKind) -> &'static str {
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
fn config_of(env: EnvKind, learner: &str, beta: f64) -> (Preset, String) {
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

/// The claims the report judges, family by family.
pub(crate) fn claim_table() -> Vec<ClaimSpec> {
    use Metric::{Cvar, Test, Train};
    let mut t = Vec::new();
    // The paper's headline claims (Figs 1, 2 and 4) under each learner, against its own
    // neutral learner.
    let paper = "paper (Figs 1, 2, 4)".to_string();
    for learner in ["default", "linear", "authors"] {
        for (env, beta, metric, fig) in [
            (EnvKind::Cartpole, 0.001, Train, "Fig. 1"),
            (EnvKind::Cartpole, -0.001, Train, "Fig. 1"),
            (EnvKind::Cartpole, -0.001, Cvar, "Fig. 1"),
            (EnvKind::Acrobot, -0.01, Cvar, "Fig. 4"),
            (EnvKind::Acrobot, -0.01, Train, "Fig. 4"),
            (EnvKind::Acrobot, 0.1, Train, "Fig. 4"),
        ] {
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

/// Judge every row of [`claim_table`] on `configs`: the paired (same evaluation seed)
/// difference, its p-values and verdicts, Holm within each family; "not run" when a
/// configuration is missing.
pub(crate) fn claims(configs: &[ConfigResult]) -> Vec<Claim> {
    let find = |(preset, label): &(Preset, String)| {
        configs
            .iter()
            .find(|c| c.preset == *preset && c.label == *label)
    };
    let mut out: Vec<(Claim, Option<(f64, f64)>)> = claim_table()
        .into_iter()
        .map(|spec| {
            let what = spec.metric.what();
            let margin = match spec.kind {
                Kind::Equivalent(m) | Kind::NotAbove(m) => Some(m),
                Kind::Better => None,
            };
            let mut claim = Claim {
                family: spec.family.clone(),
                claim: spec.claim.clone(),
                learner: spec.learner.to_string(),
                beta: spec.beta,
                metric: what.to_string(),
                baseline: spec.baseline.clone(),
                comparison: what.to_string(),
                difference: None,
                margin,
                p: None,
                p_holm: None,
                verdict: "not run".into(),
                mde: None,
                holm_verdict: "not run".into(),
            };
            let (Some(a), Some(b)) = (find(&spec.a), find(&spec.b)) else {
                return (claim, None);
            };
            let d = paired(a, b, spec.metric);
            // Seeded by what is compared, so one comparison in two tables has one p-value.
            let seed = comparison_seed(&spec);
            let (p, p_contrary) = p_values(&d, spec.kind, seed);
            let (mean, lo, hi) = stats::t_interval90(&d);
            claim.comparison = format!("{what}: {}", compared(a, b));
            claim.difference = Some(AcrossSeeds {
                mean,
                iqm: stats::iqm(&d),
                ci90: (lo, hi),
            });
            claim.p = Some(p);
            claim.mde = mde(&d);
            claim.verdict = verdict(p, p_contrary).to_string();
            (claim, Some((p, p_contrary)))
        })
        .collect();
    // Holm within each family, over the claims and their contraries together.
    let mut families: Vec<String> = out.iter().map(|(c, _)| c.family.clone()).collect();
    families.dedup();
    for family in families {
        let members: Vec<usize> = (0..out.len())
            .filter(|&i| out[i].0.family == family && out[i].1.is_some())
            .collect();
        let pairs: Vec<(f64, f64)> = members.iter().map(|&i| out[i].1.unwrap()).collect();
        for (j, (p_holm, holm_verdict)) in holm_both_ways(&pairs).into_iter().enumerate() {
            out[members[j]].0.p_holm = Some(p_holm);
            out[members[j]].0.holm_verdict = holm_verdict;
        }
    }
    out.into_iter().map(|(c, _)| c).collect()
}

/// The family of the paper's CVaR claims judged on its own estimand, the pooled CVaR10.
pub(crate) const POOLED_FAMILY: &str = "paper, pooled CVaR10 (the paper's estimand)";

/// Bootstrap resamples (of evaluation seeds) behind each pooled-CVaR10 verdict.
pub const POOLED_RESAMPLES: usize = 1_000;

/// The paper's CVaR claims on the published code's estimand, the pooled CVaR10 (every seed's
/// test returns together, [`stats::pooled_cvar`]): the difference of the two sides' pooled
/// CVaR10, its 90% percentile interval and one-sided p-values from a paired bootstrap over
/// evaluation seeds that recomputes both pooled CVaRs on each resample
/// ([`POOLED_RESAMPLES`]), Holm over the family's claims and contraries together.
pub(crate) fn pooled_claims(
    configs: &[ConfigResult],
    returns: &dyn Fn(usize) -> Vec<f64>,
) -> Vec<Claim> {
    let find = |(preset, label): &(Preset, String)| {
        configs
            .iter()
            .find(|c| c.preset == *preset && c.label == *label)
    };
    let paper = claim_table()
        .first()
        .map(|c| c.family.clone())
        .unwrap_or_default();
    let mut out: Vec<(Claim, Option<(f64, f64)>)> = Vec::new();
    for spec in claim_table()
        .into_iter()
        .filter(|c| c.family == paper && c.metric == Metric::Cvar)
    {
        let mut claim = Claim {
            family: POOLED_FAMILY.into(),
            claim: format!("{} (pooled CVaR10)", spec.claim),
            learner: spec.learner.to_string(),
            beta: spec.beta,
            metric: "pooled test CVaR10".into(),
            baseline: spec.baseline.clone(),
            comparison: "pooled test CVaR10".into(),
            difference: None,
            margin: match spec.kind {
                Kind::Equivalent(m) | Kind::NotAbove(m) => Some(m),
                Kind::Better => None,
            },
            p: None,
            p_holm: None,
            verdict: "not run".into(),
            mde: None,
            holm_verdict: "not run".into(),
        };
        let (Some(a), Some(b)) = (find(&spec.a), find(&spec.b)) else {
            out.push((claim, None));
            continue;
        };
        let side =
            |c: &ConfigResult| -> Vec<Vec<f64>> { c.agents.iter().map(|&i| returns(i)).collect() };
        let (ra, rb) = (side(a), side(b));
        let n = ra.len().min(rb.len());
        if n == 0 || ra.iter().chain(&rb).any(|r| r.is_empty()) {
            out.push((claim, None));
            continue;
        }
        let pooled = |r: &[Vec<f64>], idx: &[usize]| -> f64 {
            let all: Vec<f64> = idx.iter().flat_map(|&i| r[i].iter().copied()).collect();
            stats::pooled_cvar(&all, 0.1)
        };
        let every: Vec<usize> = (0..n).collect();
        let observed = pooled(&ra, &every) - pooled(&rb, &every);
        let mut rng = rs_settings::seeding::SplitMix64::new(comparison_seed(&spec) ^ 0x9001);
        let mut idx = vec![0usize; n];
        let mut dist: Vec<f64> = (0..POOLED_RESAMPLES)
            .map(|_| {
                for i in idx.iter_mut() {
                    *i = (rng.next_u64() % n as u64) as usize;
                }
                pooled(&ra, &idx) - pooled(&rb, &idx)
            })
            .collect();
        dist.sort_by(f64::total_cmp);
        let (p, p_contrary) = kind_p_values(spec.kind, |shift| {
            (stats::p_above(&dist, shift), stats::p_below(&dist, shift))
        });
        claim.comparison = format!("pooled test CVaR10: {}", compared(a, b));
        claim.difference = Some(AcrossSeeds {
            mean: observed,
            iqm: observed,
            ci90: stats::interval90(&dist),
        });
        claim.p = Some(p);
        claim.verdict = verdict(p, p_contrary).to_string();
        out.push((claim, Some((p, p_contrary))));
    }
    let members: Vec<usize> = (0..out.len()).filter(|&i| out[i].1.is_some()).collect();
    let pairs: Vec<(f64, f64)> = members.iter().map(|&i| out[i].1.unwrap()).collect();
    for (j, (p_holm, holm_verdict)) in holm_both_ways(&pairs).into_iter().enumerate() {
        out[members[j]].0.p_holm = Some(p_holm);
        out[members[j]].0.holm_verdict = holm_verdict;
    }
    out.into_iter().map(|(c, _)| c).collect()
}

/// The minimum detectable effect of a paired sample `d` (80% power, one-sided level
/// [`ALPHA`]): (t(1 − α, n − 1) + t(0.80, n − 1))·s/√n; `None` below two seeds.
pub(crate) fn mde(d: &[f64]) -> Option<f64> {
    let s = stats::summarize(d);
    if s.n < 2 {
        return None;
    }
    let df = (s.n - 1) as f64;
    Some(
        (stats::t_quantile(1.0 - ALPHA, df) + stats::t_quantile(0.80, df)) * s.std
            / (s.n as f64).sqrt(),
    )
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

/// The sign-flip seed of a comparison: FNV-1a of its two configurations and its metric.
fn comparison_seed(spec: &ClaimSpec) -> u64 {
    let key = format!(
        "{}|{}|{}|{}|{:?}",
        spec.a.0.name(),
        spec.a.1,
        spec.b.0.name(),
        spec.b.1,
        spec.metric
    );
    key.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The paired differences a − b on `metric`, seed by seed (both on the evaluation seeds).
fn paired(a: &ConfigResult, b: &ConfigResult, metric: Metric) -> Vec<f64> {
    a.per_seed
        .iter()
        .zip(&b.per_seed)
        .map(|(x, y)| {
            assert_eq!(x.0, y.0, "paired by seed");
            metric.of(x) - metric.of(y)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn better_claims() {
        let up: Vec<f64> = (0..30).map(|i| 5.0 + f64::from(i % 3)).collect();
        let (p, c) = p_values(&up, Kind::Better, 1);
        assert_eq!(verdict(p, c), "supported");
        let down: Vec<f64> = up.iter().map(|x| -x).collect();
        let (p, c) = p_values(&down, Kind::Better, 1);
        assert_eq!(verdict(p, c), "contradicted");
        let noise: Vec<f64> = (0..30)
            .map(|i| if i % 2 == 0 { 3.0 } else { -3.0 })
            .collect();
        let (p, c) = p_values(&noise, Kind::Better, 1);
        assert_eq!(verdict(p, c), "not shown");
        assert!(p > 0.2 && c > 0.2);
    }

    #[test]
    fn equivalence_needs_the_interval_inside_the_margin() {
        // Small differences around 0: shown inside ±10.
        let small: Vec<f64> = (0..30).map(|i| f64::from(i % 5) - 2.0).collect();
        let (p, c) = p_values(&small, Kind::Equivalent(10.0), 1);
        assert_eq!(verdict(p, c), "supported");
        // The report's old case: a wide interval around 0 (≈ [−50, 45]) is not evidence of
        // no difference.
        let wide: Vec<f64> = (0..10)
            .map(|i| if i % 2 == 0 { 120.0 } else { -125.0 })
            .collect();
        let (p, c) = p_values(&wide, Kind::Equivalent(10.0), 1);
        assert_eq!(verdict(p, c), "not shown");
        // A difference well beyond the margin contradicts it.
        let big: Vec<f64> = (0..30).map(|i| 40.0 + f64::from(i % 3)).collect();
        let (p, c) = p_values(&big, Kind::Equivalent(10.0), 1);
        assert_eq!(verdict(p, c), "contradicted");
    }

    #[test]
    fn minimum_detectable_effect_by_hand() {
        // n = 30, s = 40 (Cart-Pole's paired sd of the training mean): t(0.95, 29) = 1.6991,
        // t(0.80, 29) = 0.8542, so (1.6991 + 0.8542)·40/√30 = 18.65.
        let d: Vec<f64> = (0..30)
            .map(|i| if i % 2 == 0 { 40.0 } else { -40.0 })
            .collect();
        let s = stats::summarize(&d).std;
        let want = (1.699_127 + 0.854_192) * s / 30f64.sqrt();
        assert!(
            (mde(&d).unwrap() - want).abs() < 1e-3,
            "{:?} {want}",
            mde(&d)
        );
        assert!((s - 40.68).abs() < 0.01, "{s}");
        assert_eq!(mde(&[1.0]), None);
    }

    #[test]
    fn does_not_improve_is_one_sided() {
        // A large decrease is no improvement: supported, not contradicted.
        let down: Vec<f64> = (0..30).map(|i| -40.0 - f64::from(i % 3)).collect();
        let (p, c) = p_values(&down, Kind::NotAbove(10.0), 1);
        assert_eq!(verdict(p, c), "supported");
        // An increase well beyond the margin contradicts it.
        let up: Vec<f64> = (0..30).map(|i| 40.0 + f64::from(i % 3)).collect();
        let (p, c) = p_values(&up, Kind::NotAbove(10.0), 1);
        assert_eq!(verdict(p, c), "contradicted");
    }

    /// The level and power of a "better" verdict, by simulation: 2,000 paired samples of
    /// n = 30 with zero mean difference, normal and bimodal like Cart-Pole's "200 or
    /// collapse" (the difference of two independent such returns); "supported" at α = 0.05
    /// must be declared at a rate in [0.035, 0.065]. Under a shift of half a standard
    /// deviation the power must be within 4 points of the one-sided t-test's, 0.85 (the
    /// normal approximation Φ(0.5·√30 − 1.645) gives 0.863).
    #[test]
    fn the_level_holds_and_the_power_is_the_tests() {
        let mut rng = rs_settings::seeding::SplitMix64::new(2024);
        let mut uniform = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let normal = |u: &mut dyn FnMut() -> f64| {
            // Box–Muller
            let (a, b) = (u().max(1e-300), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let rate = |make: &mut dyn FnMut() -> f64| -> f64 {
            let sims = 2000;
            let mut supported = 0;
            for k in 0..sims {
                let d: Vec<f64> = (0..30).map(|_| make()).collect();
                let (p, c) = p_values(&d, Kind::Better, 100 + k);
                supported += usize::from(verdict(p, c) == "supported");
            }
            supported as f64 / sims as f64
        };
        let cartpole = |u: &mut dyn FnMut() -> f64| {
            if u() < 0.7 { 200.0 } else { 10.0 + 20.0 * u() }
        };
        let level_normal = rate(&mut || normal(&mut uniform));
        let level_bimodal = rate(&mut || cartpole(&mut uniform) - cartpole(&mut uniform));
        let power = rate(&mut || 0.5 + normal(&mut uniform));
        println!("level: normal {level_normal}, bimodal {level_bimodal}; power {power}");
        assert!((0.035..=0.065).contains(&level_normal), "{level_normal}");
        assert!((0.035..=0.065).contains(&level_bimodal), "{level_bimodal}");
        assert!((power - 0.85).abs() <= 0.04, "{power}");
    }

    #[test]
    fn holm_runs_over_both_directions() {
        // Two claims, p 0.02 and contrary 0.98; 0.03 and 0.97. Separately each direction's
        // family of two gives 0.04 and 0.04; in one family of four the smallest becomes
        // 4·0.02 = 0.08: not shown.
        let out = holm_both_ways(&[(0.02, 0.98), (0.03, 0.97)]);
        assert!((out[0].0 - 0.08).abs() < 1e-12, "{out:?}");
        assert_eq!(out[0].1, "not shown");
        // A very small p survives 2m = 4 (4·0.001 < 0.05).
        let out = holm_both_ways(&[(0.001, 0.999), (0.5, 0.5)]);
        assert_eq!(out[0].1, "supported");
    }

    #[test]
    fn holm_can_withdraw_a_supported_verdict() {
        // p = 0.03 alone is supported; in a family of three with 0.03, 0.04, 0.2 its Holm
        // value is 3·0.03 = 0.09: not shown.
        assert_eq!(verdict(0.03, 0.97), "supported");
        let adj = stats::holm(&[0.03, 0.04, 0.2]);
        assert_eq!(verdict(adj[0], 1.0), "not shown");
        // while 0.001 in the same family survives (3·0.001 < 0.05)
        let adj = stats::holm(&[0.001, 0.04, 0.2]);
        assert_eq!(verdict(adj[0], 1.0), "supported");
    }

    #[test]
    fn every_claim_names_configurations_of_the_presets() {
        let setups: Vec<_> = Preset::ALL
            .iter()
            .flat_map(|&p| crate::experiment::setups(p))
            .map(|s| (s.preset, s.label))
            .collect();
        let table = claim_table();
        for c in &table {
            assert!(setups.contains(&c.a), "{:?}", c.a);
            assert!(setups.contains(&c.b), "{:?}", c.b);
        }
        // 3 learners × 6 headline rows + 4 Fig. 2 rows (the same agents, and the tuned
        // 2,000-episode learner); 2 envs × 3 metrics of equivalence; 2 envs × 3 learners × 6 β
        // × 3 metrics × 2 baselines; 4 + 2 + 2 controls.
        assert_eq!(table.len(), 18 + 4 + 6 + 216 + 8);
    }
}
