//! The report's "learners against the exact optimum" ([`crate::experiment::truth`]): the registered claims,
//! the plot per MDP and the section of `report.md`, all from `truth.json`.
//!
//! Claim "`L` finds the β-optimal policy of M at every clear β of the grid": at each clear
//! point, with k of n seeds finding it, the one-sided exact binomial p of "more than half of
//! the seeds find it" is P(X ≥ k | n, ½). The claim holds only where every point's does, so
//! its p is the largest of them (an intersection–union test, which needs no multiplicity
//! correction). Its contrary, "at some clear β at most half find it", has the smallest point
//! p of P(X ≤ k | n, ½), Bonferroni-corrected over the clear points. Verdicts as every
//! claim's ([`super::claims::verdict`]), Holm over the family.

use super::claims::{ALPHA, Claim, holm_both_ways, verdict};
use super::plots::{self, CategoryChart, CategorySeries};
use crate::run_files::{TruthCase, TruthFile, TruthLearner};
use crate::stats;
use std::fmt::Write;
use std::path::Path;

/// The claims' family.
pub(crate) const FAMILY: &str = "the learners against the exact optimum";

/// Every learner × MDP claim, with verdicts and Holm-adjusted verdicts.
pub(crate) fn truth_claims(file: &TruthFile) -> Vec<Claim> {
    let mut out: Vec<(Claim, f64, f64)> = Vec::new();
    let mut gated: Vec<Claim> = Vec::new();
    let n = file.seeds.len();
    for case in &file.cases {
        for learner in TruthLearner::ALL {
            let Some((mut claim, p, p_contrary)) = learner_claim(file, case, learner) else {
                continue;
            };
            // the β = 0 gate: a learner that does not solve the risk-neutral problem here on a
            // majority of seeds has its risk claim not judged (and out of the family)
            let neutral = case
                .points
                .iter()
                .find(|p| p.multiple == 0.0)
                .and_then(|p| p.cells.iter().find(|c| c.learner == learner));
            if let Some(cell) = neutral.filter(|c| 2 * c.found() <= n) {
                claim.comparison = format!(
                    "found at β = 0 on {} of {n} seeds: the risk-neutral optimum is not learnt \
                     on a majority",
                    cell.found()
                );
                claim.p = None;
                claim.p_contrary = None;
                claim.power = None;
                claim.verdict = NOT_JUDGED.into();
                claim.holm_verdict = NOT_JUDGED.into();
                gated.push(claim);
                continue;
            }
            out.push((claim, p, p_contrary));
        }
    }
    // Holm over the family's judged claims and their contraries together, as every family
    let pairs: Vec<(f64, f64)> = out.iter().map(|c| (c.1, c.2)).collect();
    let mut judged: Vec<Claim> = out
        .into_iter()
        .zip(holm_both_ways(&pairs))
        .map(|((mut c, _, _), (p_holm, holm_verdict))| {
            c.p_holm = Some(p_holm);
            c.holm_verdict = holm_verdict;
            c
        })
        .collect();
    judged.extend(gated);
    // in the order of the MDPs and learners
    let order = |c: &Claim| {
        let mdp = file
            .cases
            .iter()
            .position(|m| c.id.ends_with(&format!("/{}/found", m.mdp)));
        let learner = TruthLearner::ALL.iter().position(|l| l.name() == c.learner);
        (mdp, learner)
    };
    judged.sort_by_key(order);
    judged
}

/// `learner`'s claim on `case` with its p-value and its contrary's (the intersection–union
/// test over the clear points: found on more than half the seeds at every one); `None` where
/// the case has no clear point.
fn learner_claim(
    file: &TruthFile,
    case: &TruthCase,
    learner: TruthLearner,
) -> Option<(Claim, f64, f64)> {
    let clear: Vec<(f64, usize, usize)> = case
        .points
        .iter()
        .filter(|p| p.clear)
        .filter_map(|p| {
            let c = p.cells.iter().find(|c| c.learner == learner)?;
            Some((p.beta, c.found(), file.seeds.len()))
        })
        .collect();
    if clear.is_empty() {
        return None;
    }
    let p = clear
        .iter()
        .map(|&(_, k, n)| stats::binomial_at_least(n, k, 0.5))
        .fold(0.0, f64::max);
    let p_contrary = clear
        .iter()
        .map(|&(_, k, n)| stats::binomial_at_most(n, k, 0.5))
        .fold(1.0, f64::min)
        * clear.len() as f64;
    let p_contrary = p_contrary.min(1.0);
    let worst = clear
        .iter()
        .min_by(|a, b| (a.1 * b.2).cmp(&(b.1 * a.2)))
        .expect("non-empty");
    let n = file.seeds.len();
    let (power_high, power_low) = (power(n, clear.len(), 0.9), power(n, clear.len(), 0.7));
    let claim = Claim {
        id: format!(
            "{}/{}/{}/found",
            super::judge::slug(FAMILY),
            learner.name(),
            case.mdp
        ),
        family: FAMILY.into(),
        claim: format!(
            "`{}` finds the β-optimal policy of {} at every clear β of the grid",
            learner.name(),
            case.mdp
        ),
        learner: learner.name().into(),
        beta: worst.0,
        metric: "seeds that find the β-optimal policy".into(),
        baseline: "exact optimum".into(),
        comparison: format!(
            "{} of {} at β = {:.3} ({} clear points; the test's power {:.2} at a true \
             rate of 0.9 at every point, {:.2} at 0.7)",
            worst.1,
            worst.2,
            worst.0,
            clear.len(),
            power_high,
            power_low
        ),
        p: Some(p),
        p_contrary: Some(p_contrary),
        mc_se: Some(0.0),
        exact: true,
        power: Some(power_high),
        verdict: verdict(p, p_contrary).into(),
        ..Claim::default()
    };
    Some((claim, p, p_contrary))
}

/// The verdict of a claim whose learner fails the β = 0 gate.
pub const NOT_JUDGED: &str = "not judged";

/// The probability that the claim's test passes at level [`ALPHA`] (unadjusted) when the true
/// rate of finding the optimum is `rate` at each of `points` clear points with `n` seeds each:
/// P(X ≥ k)^points, k the least count with P(X ≥ k | n, ½) < α.
pub(crate) fn power(n: usize, points: usize, rate: f64) -> f64 {
    let Some(k) = (0..=n).find(|&k| stats::binomial_at_least(n, k, 0.5) < ALPHA) else {
        return 0.0;
    };
    stats::binomial_at_least(n, k, rate).powi(points as i32)
}

fn stem(case: &TruthCase) -> String {
    format!("truth-{}", case.mdp)
}

/// Per MDP, the fraction of agents taking the risky action in the decision state against β,
/// one series per learner (90% Wilson interval, each agent's π(risky) a dot) and the DP's
/// optimal choice; returns (stem, caption) per plot.
pub(crate) fn truth_figures(out: &Path, file: &TruthFile) -> anyhow::Result<Vec<(String, String)>> {
    let mut figures = Vec::new();
    for case in &file.cases {
        let mut series: Vec<CategorySeries> = TruthLearner::ALL
            .iter()
            .map(|&l| CategorySeries {
                label: format!("{} (share taking '{}')", l.name(), case.actions.1),
                values: case
                    .points
                    .iter()
                    .map(|p| {
                        let c = p.cells.iter().find(|c| c.learner == l);
                        // a diverged cell: no agents, the whole interval
                        let (k, n) = c.map_or((0, 0), |c| (c.risky(), c.agents.len()));
                        let (lo, hi) = stats::wilson90(k, n);
                        let dots = c.map_or_else(Vec::new, |c| {
                            c.agents.iter().map(|a| a.p_risky).collect()
                        });
                        (k as f64 / n.max(1) as f64, lo, hi, dots)
                    })
                    .collect(),
            })
            .collect();
        series.push(CategorySeries {
            label: format!("DP optimum (switches at β* = {:.3})", case.beta_star),
            values: case
                .points
                .iter()
                .map(|p| {
                    let v = f64::from(u8::from(p.optimal_risky));
                    (v, v, v, Vec::new())
                })
                .collect(),
        });
        let stem = stem(case);
        plots::category_chart(
            out,
            &stem,
            &CategoryChart {
                title: format!(
                    "{}: share of agents taking '{}' against β (90% Wilson interval; dots: each agent's probability)",
                    case.mdp, case.actions.1
                ),
                x_label: "β (categorical; multiples of β*)".into(),
                y_label: format!("share taking '{}'", case.actions.1),
                categories: case
                    .points
                    .iter()
                    .map(|p| format!("{:.3}", p.beta))
                    .collect(),
                series,
            },
        )?;
        figures.push((
            stem,
            format!(
                "{}: the risky choice against β, per learner and the DP",
                case.mdp
            ),
        ));
    }
    Ok(figures)
}

/// The section of `report.md`.
pub(crate) fn truth_section(file: &TruthFile, claims: &[Claim]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## The learners against the exact optimum\n");
    let _ = writeln!(
        s,
        "Small MDPs of `rs_envs::tabular` (one-hot observations), solved exactly by value \
         iteration on u*(s) = ext_a ln Σ p(s′|s,a) exp(β·r + γ·u*(s′)) (max for β > 0, min for \
         β < 0; Bellman's equation at β = 0). Each learner trains {} seeds ({}–{}, disjoint from \
         the seeds 0–9 its rates and budgets were chosen on) at every β = c·β* of a grid of \
         {} multiples c of the MDP's switching point β*. An agent *finds* the β-optimal policy \
         when it puts at least {} on the optimal actions in every state the optimal policy \
         reaches. *Value gap*: CE*(start) − CE^π(start), the certainty equivalents u/β (V at \
         β = 0) of the optimum and of the exact evaluation of the learned policy, in reward \
         units. *Clear* points (|c − 1| ≥ ½, marked ✓) are those the claims are judged on; the \
         others lie close to the switch, where the two actions' values nearly tie. `authors` \
         is the published code's variant without its stopping rules (those are for Cart-Pole's \
         and Acrobot's returns); `reinforce` is risk-sensitive REINFORCE (eq. 14). Claims: \
         one-sided exact binomial tests of \"more than half the seeds find it\" at every clear \
         point (intersection–union; the contrary Bonferroni-corrected over the points), level \
         {ALPHA}, Holm over the family's claims and contraries together; each claim states its \
         power at a true rate of 0.9 and of 0.7 at every clear point. A learner that finds the \
         β = 0 optimum on at most half the seeds of an MDP is *not judged* there (its risk \
         claim is left out of the family): it does not solve the risk-neutral problem.\n",
        file.seeds.len(),
        file.seeds.first().copied().unwrap_or(0),
        file.seeds.last().copied().unwrap_or(0),
        file.cases.first().map_or(0, |c| c.points.len()),
        file.found
    );
    let _ = writeln!(
        s,
        "| claim | fewest seeds | p | verdict | Holm |\n|---|---|---|---|---|"
    );
    for c in claims.iter().filter(|c| c.family == FAMILY) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | **{}** | {} |",
            c.claim,
            c.comparison,
            c.p.map_or("-".into(), |p| if p < 1e-3 {
                format!("{p:.1e}")
            } else {
                format!("{p:.3}")
            }),
            c.verdict,
            c.holm_verdict
        );
    }
    let _ = writeln!(s);
    for case in &file.cases {
        case_table(&mut s, case);
    }
    s
}

/// One MDP's table: per grid point, each learner's seeds that find the optimum and its mean
/// value gap; then `default`'s critic against the exact value of its own policy.
fn case_table(s: &mut String, case: &TruthCase) {
    let _ = writeln!(
        s,
        "### {} (γ = {}, {} episodes, rate {:e}, β* = {:.4}; risky action '{}')\n",
        case.mdp, case.gamma, case.episodes, case.lr, case.beta_star, case.actions.1
    );
    let _ = writeln!(
        s,
        "Cells: seeds that find the β-optimal policy / seeds; mean value gap.\n"
    );
    let _ = writeln!(
        s,
        "| β | c | clear | DP takes '{}' | {} |",
        case.actions.1,
        TruthLearner::ALL
            .iter()
            .map(|l| format!("`{}`", l.name()))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|{}",
        "---|".repeat(TruthLearner::ALL.len())
    );
    for p in &case.points {
        let cells: Vec<String> = TruthLearner::ALL
            .iter()
            .map(|&l| {
                p.cells
                    .iter()
                    .find(|c| c.learner == l)
                    .map_or("-".into(), |c| {
                        if let Some(why) = &c.diverged {
                            return format!("diverged: {why}");
                        }
                        let gaps: Vec<f64> = c.agents.iter().map(|a| a.value_gap).collect();
                        format!(
                            "{}/{}; {:.3}",
                            c.found(),
                            c.agents.len(),
                            stats::mean(&gaps)
                        )
                    })
            })
            .collect();
        let _ = writeln!(
            s,
            "| {:.3} | {} | {} | {} | {} |",
            p.beta,
            p.multiple,
            if p.clear { "✓" } else { "" },
            if p.optimal_risky { "yes" } else { "no" },
            cells.join(" | ")
        );
    }
    let critic: Vec<f64> = case
        .points
        .iter()
        .flat_map(|p| p.cells.iter())
        .filter(|c| c.learner == TruthLearner::Default)
        .flat_map(|c| c.agents.iter().filter_map(|a| a.critic_gap))
        .collect();
    if !critic.is_empty() {
        let _ = writeln!(
            s,
            "\n`default`'s critic at the start against the exact value of its own policy, \
             |u − u^π| / max(1, |u^π|): mean {:.3}, largest {:.3}.\n",
            stats::mean(&critic),
            critic.iter().copied().fold(0.0, f64::max)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One MDP, one clear point, 10 seeds: `default` finds it on 9 (p = P(X ≥ 9 | 10, ½) =
    /// 11/1024), `linear` on 8 (56/1024), `authors` on 1 and `reinforce` on 0 (contraries
    /// 11/1024 and 1/1024). Holm over the 8 hypotheses together: the sorted p 1/1024, 11/1024,
    /// 11/1024, 56/1024, … give 8/1024 = 0.0078 (reinforce contradicted), max(7·11, 8)/1024 =
    /// 0.0752 for `default` and `authors`: not shown. Split into two families of 4 (claims,
    /// contraries), `default` would be 4·11/1024 = 0.043: supported — the split this test
    /// forbids.
    #[test]
    fn the_truth_family_adjusts_claims_and_contraries_together() {
        use crate::run_files::{TruthAgent, TruthCase, TruthCell, TruthLearner, TruthPoint};
        let cell = |learner, k: usize| TruthCell {
            learner,
            agents: (0..10)
                .map(|i| TruthAgent {
                    seed: i,
                    p_risky: 0.0,
                    p_optimal: if (i as usize) < k { 1.0 } else { 0.0 },
                    optimal: (i as usize) < k,
                    value_gap: 0.0,
                    critic_gap: None,
                })
                .collect(),
            diverged: None,
        };
        let file = TruthFile {
            found: 0.9,
            seeds: (0..10).collect(),
            cases: vec![TruthCase {
                mdp: "gamble".into(),
                actions: ("sure".into(), "lottery".into()),
                gamma: 0.99,
                episodes: 10,
                lr: 1e-2,
                beta_star: -0.405,
                points: vec![TruthPoint {
                    beta: -1.0,
                    multiple: 2.47,
                    clear: true,
                    optimal_risky: false,
                    optimal_value: 1.0,
                    cells: vec![
                        cell(TruthLearner::Default, 9),
                        cell(TruthLearner::Linear, 8),
                        cell(TruthLearner::Authors, 1),
                        cell(TruthLearner::Reinforce, 0),
                    ],
                }],
            }],
        };
        let claims = truth_claims(&file);
        let by = |l: &str| claims.iter().find(|c| c.learner == l).unwrap();
        let d = by("default");
        assert!((d.p.unwrap() - 11.0 / 1024.0).abs() < 1e-12);
        assert_eq!(d.verdict, "supported");
        assert!(
            (d.p_holm.unwrap() - 7.0 * 11.0 / 1024.0).abs() < 1e-12,
            "{d:?}"
        );
        assert_eq!(d.holm_verdict, "not shown");
        assert_eq!(by("reinforce").holm_verdict, "contradicted");
        assert_eq!(by("authors").holm_verdict, "not shown");
        assert_eq!(by("linear").holm_verdict, "not shown");
        // power: with 10 seeds the test needs 9 (P(X ≥ 9 | ½) = 0.0107; ≥ 8 is 0.0547), so at
        // a true 0.9 one point passes with P(X ≥ 9 | 0.9) = 0.7361
        assert!((d.power.unwrap() - 0.736_098_69).abs() < 1e-6, "{d:?}");
        // the β = 0 gate: a neutral point where `default` finds it on 5 of 10 seeds (at most
        // half) leaves its claim not judged, out of the family; `linear` (6 of 10) is judged
        let mut gated = file.clone();
        let mut zero = gated.cases[0].points[0].clone();
        zero.beta = 0.0;
        zero.multiple = 0.0;
        zero.cells = vec![
            cell(TruthLearner::Default, 5),
            cell(TruthLearner::Linear, 6),
        ];
        gated.cases[0].points.push(zero);
        let claims = truth_claims(&gated);
        let by = |l: &str| claims.iter().find(|c| c.learner == l).unwrap();
        assert_eq!(by("default").verdict, NOT_JUDGED);
        assert_eq!(by("default").p, None);
        assert_eq!(by("linear").verdict, "not shown");
        // three hypotheses pairs left: reinforce's contrary 1/1024 × 6
        assert!((by("reinforce").p_holm.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(by("reinforce").holm_verdict, "contradicted");
        assert_eq!(
            claims
                .iter()
                .map(|c| c.learner.as_str())
                .collect::<Vec<_>>(),
            ["default", "linear", "authors", "reinforce"]
        );
        assert!(
            (power(30, 9, 0.7) - 0.0588).abs() < 2e-3,
            "{}",
            power(30, 9, 0.7)
        );
    }
}
