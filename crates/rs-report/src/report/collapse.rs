//! Collapses: Cart-Pole's and Acrobot's outcomes are bimodal (a seed learns, or its test mean
//! stays near the floor), so the fraction of collapsed seeds is what can differ most between two
//! learners. A seed *collapses* when its test mean is below [`threshold`] (Cart-Pole: < 20 of
//! 200; Acrobot: ≤ −195, the pendulum almost never swung up). Per configuration the report gives
//! the collapsed fraction with a 90% Wilson interval; per environment × learner × β of Figs 3
//! and 4 a claim "collapses less often than its neutral learner", paired by evaluation seed and
//! judged by the exact McNemar test (the discordant seeds, Binomial(k, ½)), Holm over the
//! family's claims and contraries together. The tests are exact: no Monte Carlo error.

use super::analysis::{AcrossSeeds, ConfigResult};
use super::claims::{Claim, config_of, env_name, holm_both_ways, verdict};
use super::judge::slug;
use crate::experiment::{ACROBOT_BETAS, CARTPOLE_BETAS, Preset};
use crate::stats;
use rs_envs::EnvKind;
use std::fmt::Write as _;

/// The family of the collapse claims.
pub(crate) const FAMILY: &str = "collapse: every β against its neutral learner (exact McNemar)";

/// The declared collapse rule of an environment: (threshold, whether a test mean at the
/// threshold collapses too, the rule in words).
pub fn threshold(env: EnvKind) -> (f64, bool, &'static str) {
    match env {
        EnvKind::Cartpole => (20.0, false, "test mean < 20"),
        EnvKind::Acrobot => (-195.0, true, "test mean ≤ −195"),
    }
}

/// Whether a seed with test mean `test_mean` collapsed.
pub fn collapsed(env: EnvKind, test_mean: f64) -> bool {
    let (t, inclusive, _) = threshold(env);
    test_mean < t || (inclusive && test_mean == t)
}

/// Per evaluation seed of `c`: whether it collapsed.
fn collapses(c: &ConfigResult) -> Vec<(u64, bool)> {
    c.per_seed
        .iter()
        .map(|s| (s.0, collapsed(c.env, s.2)))
        .collect()
}

/// The collapse claims, judged.
pub(crate) fn collapse_claims(configs: &[ConfigResult]) -> Vec<Claim> {
    let find = |(preset, label): &(Preset, String)| {
        configs
            .iter()
            .find(|c| c.preset == *preset && c.label == *label)
    };
    let mut out: Vec<(Claim, Option<(f64, f64)>)> = Vec::new();
    for (env, betas) in [
        (EnvKind::Cartpole, &CARTPOLE_BETAS),
        (EnvKind::Acrobot, &ACROBOT_BETAS),
    ] {
        let rule = threshold(env).2;
        for learner in ["default", "linear", "authors"] {
            for &beta in betas.iter().filter(|b| **b != 0.0) {
                let (a, b) = (config_of(env, learner, beta), config_of(env, learner, 0.0));
                let mut claim = Claim {
                    id: format!(
                        "{}/{}.{}-vs-{}.{}/collapsed/fewer",
                        slug(FAMILY),
                        a.0.name(),
                        a.1,
                        b.0.name(),
                        b.1
                    ),
                    family: FAMILY.into(),
                    claim: format!(
                        "{}: {learner} β = {beta:+} collapses less often than its neutral \
                         learner ({rule})",
                        env_name(env)
                    ),
                    learner: learner.into(),
                    beta,
                    metric: format!("collapsed fraction ({rule})"),
                    baseline: "neutral".into(),
                    comparison: format!("collapsed fraction: {} − {}", a.1, b.1),
                    verdict: "not run".into(),
                    holm_verdict: "not run".into(),
                    ..Claim::default()
                };
                let (Some(ca), Some(cb)) = (find(&a), find(&b)) else {
                    out.push((claim, None));
                    continue;
                };
                let (xa, xb) = (collapses(ca), collapses(cb));
                let n = xa.len().min(xb.len());
                if n == 0 {
                    out.push((claim, None));
                    continue;
                }
                // discordant seeds: only a collapsed, only b collapsed
                let (mut only_a, mut only_b) = (0usize, 0usize);
                for (x, y) in xa.iter().zip(&xb).take(n) {
                    assert_eq!(x.0, y.0, "paired by seed");
                    only_a += usize::from(x.1 && !y.1);
                    only_b += usize::from(y.1 && !x.1);
                }
                let (p, p_contrary) = mcnemar(only_a, only_b);
                let diff = (only_a as f64 - only_b as f64) / n as f64;
                // the Wald interval of a paired difference of proportions
                let var = ((only_a + only_b) as f64
                    - (only_a as f64 - only_b as f64).powi(2) / n as f64)
                    .max(0.0);
                let half = stats::Z90 * var.sqrt() / n as f64;
                claim.difference = Some(AcrossSeeds {
                    mean: diff,
                    iqm: diff,
                    ci90: (diff - half, diff + half),
                });
                claim.comparison = format!(
                    "collapsed fraction: {} {} − {} {} ({only_a} seeds collapse only under the \
                     first, {only_b} only under the second, of {n})",
                    ca.preset.name(),
                    ca.label,
                    cb.preset.name(),
                    cb.label
                );
                claim.p = Some(p);
                claim.p_contrary = Some(p_contrary);
                claim.mc_se = Some(0.0);
                claim.exact = true;
                claim.verdict = verdict(p, p_contrary).into();
                out.push((claim, Some((p, p_contrary))));
            }
        }
    }
    let members: Vec<usize> = (0..out.len()).filter(|&i| out[i].1.is_some()).collect();
    let pairs: Vec<(f64, f64)> = members.iter().map(|&i| out[i].1.expect("judged")).collect();
    for (j, (p_holm, holm_verdict)) in holm_both_ways(&pairs).into_iter().enumerate() {
        out[members[j]].0.p_holm = Some(p_holm);
        out[members[j]].0.holm_verdict = holm_verdict;
    }
    out.into_iter().map(|(c, _)| c).collect()
}

/// The exact McNemar test of "a collapses less often than b" from the discordant seeds
/// (`only_a` collapse only under a, `only_b` only under b): (P(X ≥ only_b), P(X ≥ only_a)) for
/// X ~ Binomial(only_a + only_b, ½); (1, 1) without discordant seeds.
pub(crate) fn mcnemar(only_a: usize, only_b: usize) -> (f64, f64) {
    let k = only_a + only_b;
    if k == 0 {
        return (1.0, 1.0);
    }
    (
        stats::binomial_at_least(k, only_b, 0.5),
        stats::binomial_at_least(k, only_a, 0.5),
    )
}

/// The report's section: the rule, each configuration's collapsed fraction, the claims.
pub(crate) fn section(configs: &[ConfigResult], claims: &[Claim]) -> String {
    let mut s = String::from("## Collapses\n\n");
    let _ = writeln!(
        s,
        "A seed collapses when its test mean is below the environment's declared threshold \
         (Cart-Pole: {}; Acrobot: {}). Per configuration: the collapsed evaluation seeds with \
         a 90% Wilson interval of the fraction. The claims below compare each β with its own \
         neutral learner seed by seed (exact McNemar test on the discordant seeds; the \
         difference is the paired difference of fractions with its 90% Wald interval), Holm \
         over the family's claims and contraries together.\n",
        threshold(EnvKind::Cartpole).2,
        threshold(EnvKind::Acrobot).2
    );
    let _ = writeln!(
        s,
        "| configuration | collapsed | fraction [90% Wilson] |\n|---|---|---|"
    );
    for c in configs {
        let x = collapses(c);
        if x.is_empty() {
            continue;
        }
        let k = x.iter().filter(|s| s.1).count();
        let (lo, hi) = stats::wilson90(k, x.len());
        let _ = writeln!(
            s,
            "| {} {} | {k}/{} | {:.2} [{lo:.2}, {hi:.2}] |",
            c.preset.name(),
            c.label,
            x.len(),
            k as f64 / x.len() as f64
        );
    }
    let _ = writeln!(
        s,
        "\n| claim | difference [90% CI] | p | verdict | Holm |\n|---|---|---|---|---|"
    );
    for c in claims.iter().filter(|c| c.family == FAMILY) {
        let cells = match (&c.difference, c.p) {
            (Some(d), Some(p)) => format!(
                "{:+.3} [{:+.3}, {:+.3}] | {p:.4} | {} | {}",
                d.mean, d.ci90.0, d.ci90.1, c.verdict, c.holm_verdict
            ),
            _ => "- | - | not run | not run".into(),
        };
        let _ = writeln!(s, "| {} | {cells} |", c.claim);
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_by_hand() {
        // 1 seed collapses only under a, 9 only under b: "a collapses less" p = P(X ≥ 9 | 10,
        // ½) = 11/1024; the contrary P(X ≥ 1) = 1023/1024.
        let (p, c) = mcnemar(1, 9);
        assert!((p - 11.0 / 1024.0).abs() < 1e-12 && (c - 1023.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar(0, 0), (1.0, 1.0));
        assert_eq!(verdict(mcnemar(1, 9).0, mcnemar(1, 9).1), "supported");
        assert_eq!(verdict(mcnemar(9, 1).0, mcnemar(9, 1).1), "contradicted");
    }

    #[test]
    fn the_thresholds_as_declared() {
        assert!(collapsed(EnvKind::Cartpole, 19.9) && !collapsed(EnvKind::Cartpole, 20.0));
        assert!(collapsed(EnvKind::Acrobot, -195.0) && !collapsed(EnvKind::Acrobot, -194.9));
    }
}
