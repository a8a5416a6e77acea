//! The paper's claims, each a paired-seed comparison with a verdict.

use super::analysis::*;
use crate::experiment::Preset;
use serde::Serialize;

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

pub(crate) fn verdict(d: &AcrossSeeds, want_positive: bool) -> &'static str {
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

    fn what(self) -> &'static str {
        match self {
            Metric::Train => "mean training return over all episodes",
            Metric::Test => "test mean",
            Metric::Cvar => "test CVaR10",
        }
    }
}

/// One row of the claims table: the claim, the mathematics it is judged under, and the
/// paired comparison `a − b` (configurations named by preset and label) on `metric`.
#[derive(Debug, Clone)]
pub(crate) struct ClaimSpec {
    claim: String,
    variant: &'static str,
    a: (Preset, &'static str),
    b: (Preset, &'static str),
    metric: Metric,
    /// Supported when the difference is positive (else: when it is not).
    want_positive: bool,
}

/// The paper's claims that the report judges, in the order it lists them.
pub(crate) fn claim_table() -> Vec<ClaimSpec> {
    use Metric::{Cvar, Test, Train};
    let row = |claim: String, variant, a, b, metric, want_positive| ClaimSpec {
        claim,
        variant,
        a,
        b,
        metric,
        want_positive,
    };
    let mut t = Vec::new();
    let (cp0, ac0) = ((Preset::Fig1, "b0"), (Preset::Fig4, "b0"));
    for (variant, cp_pos, cp_neg, ac_pos, ac_neg) in [
        (
            "default",
            (Preset::Fig1, "b0.001"),
            (Preset::Fig1, "b-0.001"),
            (Preset::Fig4, "b0.1"),
            (Preset::Fig4, "b-0.01"),
        ),
        (
            "authors",
            (Preset::Ablation, "cartpole-authors-b0.001"),
            (Preset::Ablation, "cartpole-authors-b-0.001"),
            (Preset::Ablation, "acrobot-authors-b0.1"),
            (Preset::Ablation, "acrobot-authors-b-0.01"),
        ),
    ] {
        for (beta, c) in [("+0.001", cp_pos), ("−0.001", cp_neg)] {
            let cp = |what: &str| format!("Cart-Pole: β = {beta} {what} (Fig. 1)");
            t.push(row(
                cp("learns faster than neutral"),
                variant,
                c,
                cp0,
                Train,
                true,
            ));
            t.push(row(
                cp("has a higher test mean than neutral"),
                variant,
                c,
                cp0,
                Test,
                true,
            ));
            t.push(row(
                cp("has a higher test CVaR10 than neutral"),
                variant,
                c,
                cp0,
                Cvar,
                true,
            ));
        }
        let claim = |s: &str| s.to_string();
        t.push(row(
            claim("Acrobot: risk-averse β = −0.01 has a higher test CVaR10 than neutral (Fig. 4)"),
            variant,
            ac_neg,
            ac0,
            Cvar,
            true,
        ));
        t.push(row(
            claim("Acrobot: β = −0.01 learns faster than neutral (Fig. 4)"),
            variant,
            ac_neg,
            ac0,
            Train,
            true,
        ));
        t.push(row(
            claim("Acrobot: β = +0.1 learns faster than neutral (Fig. 4)"),
            variant,
            ac_pos,
            ac0,
            Train,
            true,
        ));
    }
    let fig2 = (Preset::Fig2, "b0");
    t.push(row(
        "Cart-Pole: neutral trained 5,000 episodes has a higher test mean than at 2,000 (Fig. 2)"
            .into(),
        "neutral",
        fig2,
        cp0,
        Test,
        true,
    ));
    t.push(row(
        "Cart-Pole: neutral test CVaR10 does not improve from 2,000 to 5,000 episodes (Fig. 2)"
            .into(),
        "neutral",
        fig2,
        cp0,
        Cvar,
        false,
    ));
    // The value-scale control: does a neutral learner with rewards × |β| learn as fast?
    for (exp, ctrl) in [
        ("cartpole-default-b0.001", "cartpole-scale0.001"),
        ("acrobot-default-b0.1", "acrobot-scale0.1"),
        ("acrobot-default-b-0.01", "acrobot-scale0.01"),
    ] {
        t.push(row(
            format!(
                "Value-scale control: {exp} learns faster than the neutral learner with rewards × |β|"
            ),
            "default",
            (Preset::Ablation, exp),
            (Preset::Ablation, ctrl),
            Train,
            true,
        ));
    }
    t
}

/// Judge every row of [`claim_table`] on `configs`: the paired (same seed) difference across
/// seeds and its verdict, or "not run" when a configuration is missing.
pub(crate) fn claims(configs: &[ConfigResult]) -> Vec<Claim> {
    let find = |(preset, label): (Preset, &str)| {
        configs
            .iter()
            .find(|c| c.preset == preset && c.label == label)
    };
    claim_table()
        .into_iter()
        .map(|spec| {
            let what = spec.metric.what();
            let (comparison, difference, verdict_text) = match (find(spec.a), find(spec.b)) {
                (Some(a), Some(b)) => {
                    let d: Vec<f64> = a
                        .per_seed
                        .iter()
                        .zip(&b.per_seed)
                        .map(|(x, y)| spec.metric.of(x) - spec.metric.of(y))
                        .collect();
                    let d = across(&d, 0xC1A1);
                    (
                        format!(
                            "{what}: {} {} − {} {}",
                            a.preset.name(),
                            a.label,
                            b.preset.name(),
                            b.label
                        ),
                        Some(d),
                        verdict(&d, spec.want_positive).to_string(),
                    )
                }
                _ => (what.to_string(), None, "not run".to_string()),
            };
            Claim {
                claim: spec.claim,
                variant: spec.variant.to_string(),
                comparison,
                difference,
                verdict: verdict_text,
            }
        })
        .collect()
}
