//! The report's "learners against the exact optimum" (rs-train's `experiment::truth`): the
//! registered claims, the plots per MDP and the section of `report.md`, all from `truth.json`.
//!
//! Claim "`L` finds the optimum of its objective on M": over the clear points of its grid
//! (k_i of n seeds finding it at point i, K of N pooled), (i) more than [`RATE`] of the seeds
//! pooled, one-sided exact binomial P(X ≥ K | N, 0.8) — valid for unequal rates across points
//! (Hoeffding 1956: a sum of independent Bernoulli variables of mean rate p̄ has tails no
//! heavier than Binomial(N, p̄)'s beyond its mean) — and (ii) more than half at every clear
//! point, P(X ≥ k_i | n, ½) each; the claim holds where every part does, so its p is the
//! largest (an intersection–union test). Its contrary, "the pooled rate is at most 0.8 or at
//! some clear point at most half find it", takes the smallest of the lower tails,
//! Bonferroni-corrected over the parts. Verdicts as every claim's ([`super::claims::verdict`]),
//! Holm over the family's claims and contraries together; each claim states its power at a
//! true rate of 0.9 and of 0.7 at every clear point (exact, [`power`]).

use super::claims::{ALPHA, Claim, holm_both_ways, verdict};
use super::plots::{self, CategoryChart, CategorySeries};
use crate::run_files::{TruthCase, TruthCell, TruthFile, TruthLearner, TruthTrack};
use crate::stats;
use std::fmt::Write;
use std::path::Path;

/// The claims' family.
pub(crate) const FAMILY: &str = "the learners against the exact optimum";

/// The pooled rate a claim must show it exceeds.
pub(crate) const RATE: f64 = 0.8;

/// The verdict of a claim whose learner fails the β = 0 gate.
pub const NOT_JUDGED: &str = "not judged";

/// Every learner × MDP claim, with verdicts and Holm-adjusted verdicts.
pub(crate) fn truth_claims(file: &TruthFile) -> Vec<Claim> {
    let mut out: Vec<(Claim, f64, f64)> = Vec::new();
    let mut gated: Vec<Claim> = Vec::new();
    let n = file.seeds.len();
    for case in &file.cases {
        for track in &case.tracks {
            let Some((mut claim, p, p_contrary)) = learner_claim(file, case, track) else {
                continue;
            };
            // the β = 0 gate: a learner that does not solve the risk-neutral problem here on a
            // majority of seeds has its risk claim not judged (and out of the family)
            let neutral = track.cells.iter().find(|c| c.multiple == 0.0);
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

/// The clear points' (β, seeds that found it, seeds) of a track (a diverged cell counts every
/// seed as not finding it).
fn clear_counts(file: &TruthFile, track: &TruthTrack) -> Vec<(f64, usize, usize)> {
    (track.cells.iter())
        .filter(|c| c.clear)
        .map(|c| (c.beta, c.found(), file.seeds.len()))
        .collect()
}

/// `learner`'s claim on `case` with its p-value and its contrary's; `None` where the track
/// has no clear point.
fn learner_claim(
    file: &TruthFile,
    case: &TruthCase,
    track: &TruthTrack,
) -> Option<(Claim, f64, f64)> {
    let clear = clear_counts(file, track);
    if clear.is_empty() {
        return None;
    }
    let (k_all, n_all) = clear.iter().fold((0, 0), |(k, n), c| (k + c.1, n + c.2));
    let pooled = stats::binomial_at_least(n_all, k_all, RATE);
    let per_point = (clear.iter())
        .map(|&(_, k, n)| stats::binomial_at_least(n, k, 0.5))
        .fold(0.0, f64::max);
    let p = pooled.max(per_point);
    let contrary = (clear.iter())
        .map(|&(_, k, n)| stats::binomial_at_most(n, k, 0.5))
        .fold(stats::binomial_at_most(n_all, k_all, RATE), f64::min);
    let p_contrary = ((clear.len() + 1) as f64 * contrary).min(1.0);
    let worst = clear
        .iter()
        .min_by(|a, b| (a.1 * b.2).cmp(&(b.1 * a.2)))
        .expect("non-empty");
    let n = file.seeds.len();
    let (power_high, power_low) = (power(n, clear.len(), 0.9), power(n, clear.len(), 0.7));
    let learner = track.learner.name();
    let claim = Claim {
        id: format!(
            "{}/{learner}/{}/found",
            super::judge::slug(FAMILY),
            case.mdp
        ),
        family: FAMILY.into(),
        claim: format!(
            "`{learner}` finds the optimum of its objective ({}) on {}: on more than {:.0}% of \
             the seeds over the clear points and on a majority at each",
            objective_name(track),
            case.mdp,
            100.0 * RATE
        ),
        learner: learner.into(),
        beta: worst.0,
        metric: "seeds that find the optimum of the learner's objective".into(),
        baseline: "exact optimum".into(),
        comparison: format!(
            "{k_all} of {n_all} over {} clear points, fewest {} of {} at β = {:.3} (the \
             test's power {power_high:.2} at a true rate of 0.9 at every clear point, \
             {power_low:.2} at 0.7)",
            clear.len(),
            worst.1,
            worst.2,
            worst.0,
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

/// The objective's short name (the word before its colon).
fn objective_name(track: &TruthTrack) -> &str {
    track
        .objective
        .split(':')
        .next()
        .unwrap_or(&track.objective)
}

/// The probability that the claim's test passes at level [`ALPHA`] (unadjusted) when the true
/// rate of finding the optimum is `rate` at each of `points` clear points with `n` seeds each:
/// every point's count at least k (the least with P(X ≥ k | n, ½) < α) and the pooled count at
/// least K (the least with P(X ≥ K | n·points, 0.8) < α), summed exactly over the points'
/// counts.
pub(crate) fn power(n: usize, points: usize, rate: f64) -> f64 {
    let least = |n: usize, p: f64| (0..=n).find(|&k| stats::binomial_at_least(n, k, p) < ALPHA);
    let (Some(k_point), Some(k_pool)) = (least(n, 0.5), least(n * points, RATE)) else {
        return 0.0;
    };
    // the distribution of the pooled count, every point at least k_point
    let mut pooled = vec![1.0f64];
    for _ in 0..points {
        let mut next = vec![0.0; pooled.len() + n];
        for (sum, &w) in pooled.iter().enumerate() {
            for k in k_point..=n {
                next[sum + k] += w * stats::binomial_pmf(n, k, rate);
            }
        }
        pooled = next;
    }
    pooled.iter().skip(k_pool).sum::<f64>().min(1.0)
}

fn stem(case: &TruthCase) -> String {
    format!("truth-{}", case.mdp)
}

/// The grid's categories ("c = 3", …).
fn categories(case: &TruthCase) -> Vec<String> {
    case.multiples()
        .iter()
        .map(|c| format!("c = {c}"))
        .collect()
}

/// Per MDP two plots against the grid's multiples c of each learner's β*: the share of agents
/// taking the risky action in the decision state (90% Wilson interval, each agent's π(risky)
/// a dot, and each objective's optimum), and each agent's value gap over δ (log10; below 0:
/// within δ); returns (stem, caption) per plot.
pub(crate) fn truth_figures(out: &Path, file: &TruthFile) -> anyhow::Result<Vec<(String, String)>> {
    let mut figures = Vec::new();
    for case in &file.cases {
        let share = |c: &TruthCell| {
            let (k, n) = (c.risky(), c.agents.len());
            let (lo, hi) = stats::wilson90(k, n);
            let dots = c.agents.iter().map(|a| a.p_risky).collect();
            (k as f64 / n.max(1) as f64, lo, hi, dots)
        };
        let mut series: Vec<CategorySeries> = (case.tracks.iter())
            .map(|t| CategorySeries {
                label: format!("{} (share taking '{}')", t.learner.name(), case.actions.1),
                values: t.cells.iter().map(share).collect(),
            })
            .collect();
        // each objective's optimum once, named by the learners it is the optimum of
        let mut optima: Vec<(Vec<bool>, Vec<&str>)> = Vec::new();
        for t in &case.tracks {
            let choice: Vec<bool> = t.cells.iter().map(|c| c.optimal_risky).collect();
            match optima.iter_mut().find(|o| o.0 == choice) {
                Some(o) => o.1.push(t.learner.name()),
                None => optima.push((choice, vec![t.learner.name()])),
            }
        }
        for (choice, learners) in optima {
            series.push(CategorySeries {
                label: format!("optimum of {}'s objective", learners.join(", ")),
                values: (choice.iter())
                    .map(|&r| {
                        let v = f64::from(u8::from(r));
                        (v, v, v, Vec::new())
                    })
                    .collect(),
            });
        }
        let spread = 0.8 / series.len() as f64;
        let stem = stem(case);
        plots::category_chart(
            out,
            &stem,
            &CategoryChart {
                title: format!(
                    "{}: share of agents taking '{}' against c = β/β* (90% Wilson interval; dots: each agent's probability)",
                    case.mdp, case.actions.1
                ),
                x_label: "c = β / β* (each learner's own β*)".into(),
                y_label: format!("share taking '{}'", case.actions.1),
                categories: categories(case),
                series,
                spread,
            },
        )?;
        figures.push((
            stem.clone(),
            format!(
                "{}: the risky choice against β, per learner and optimum",
                case.mdp
            ),
        ));
        let gap_stem = format!("{stem}-gap");
        plots::category_chart(out, &gap_stem, &gap_chart(case))?;
        figures.push((
            gap_stem,
            format!("{}: each agent's value gap over δ, per learner", case.mdp),
        ));
    }
    Ok(figures)
}

/// The value-gap chart of one MDP: per learner and grid point the median of log10(gap / δ)
/// with its quartiles, each agent a dot (gaps below 1e-9 drawn at 1e-9).
fn gap_chart(case: &TruthCase) -> CategoryChart {
    let ratio = |gap: f64, delta: f64| (gap.max(1e-9) / delta.max(1e-12)).log10();
    let series = (case.tracks.iter())
        .map(|t| CategorySeries {
            label: t.learner.name().to_string(),
            values: (t.cells.iter())
                .map(|c| {
                    let mut r: Vec<f64> = c
                        .agents
                        .iter()
                        .map(|a| ratio(a.value_gap, c.delta))
                        .collect();
                    r.sort_by(f64::total_cmp);
                    let q = |f: f64| r.get(((r.len() as f64 - 1.0) * f).round() as usize);
                    match (q(0.25), q(0.5), q(0.75)) {
                        (Some(&lo), Some(&mid), Some(&hi)) => (mid, lo, hi, r.clone()),
                        // a diverged cell: nothing to draw, a marker at δ itself
                        _ => (0.0, 0.0, 0.0, Vec::new()),
                    }
                })
                .collect(),
        })
        .collect();
    CategoryChart {
        title: format!(
            "{}: value gap over δ, log10 (median and quartiles; dots: each agent; below 0: within δ)",
            case.mdp
        ),
        x_label: "c = β / β* (each learner's own β*)".into(),
        y_label: "log10(value gap / δ)".into(),
        categories: categories(case),
        spread: 0.2,
        series,
    }
}

/// The section of `report.md`.
pub(crate) fn truth_section(file: &TruthFile, claims: &[Claim]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## The learners against the exact optimum\n");
    let _ = writeln!(
        s,
        "Small layered MDPs of `rs_envs::tabular` (one-hot observations; each state occurs at \
         one step only and every episode ends before the cap, so each optimum is a stationary \
         policy and every value below is exact). Each learner is judged against the optimum of \
         its own objective: `default` and `linear` against the nested recursion their critic \
         learns, u(s) = ext_a ln Σ p(s′|s,a) exp(β·r + γ·u(s′)) (max for β > 0, min for β < 0, \
         Bellman's equation at β = 0); `reinforce` (risk-sensitive REINFORCE, eq. 14) against \
         the certainty equivalent of the episode's discounted return, ln E exp(β·G); \
         `authors` (the published code's variant without its stopping rules) against what its \
         losses target, the nested recursion with V̄ = 0 at an end under its ε = 1e-15 floor, \
         maximised or minimised as its sign rule says. Each learner trains {} seeds ({}–{}, \
         disjoint from the seeds 0–9 its rates and budgets were chosen on) at every β = c·β* \
         of {} multiples c, β* the decision state's switch of its objective (the nested one for \
         `authors`, whose own switches at β = 0). An agent *finds* the optimum when (a) its \
         *value gap*, the exact shortfall of its policy's certainty equivalent at the start, is \
         at most δ = {} of the difference between the optimum and the best policy of the other \
         class (the other choice in the decision state), and (b) it puts at least {} on the \
         optimal actions in every state the optimum reaches with probability ≥ {}. A grid point \
         is *clear* (✓) when it lies at least 25% (in β) from every switch of every state the \
         optimum reaches with probability ≥ {}; the claims are judged on clear points only. \
         Claims: more than {:.0}% of the seeds pooled over the clear points (exact binomial, \
         valid for unequal rates by Hoeffding's bound) and a majority at each clear point \
         (exact binomial), an intersection–union test whose contrary is Bonferroni-corrected \
         over its parts, level {ALPHA}, Holm over the family's claims and contraries together; \
         each claim states its power at a true rate of 0.9 and of 0.7 at every clear point. A \
         learner that finds the β = 0 optimum on at most half the seeds of an MDP is *not \
         judged* there (its risk claim is left out of the family): it does not solve the \
         risk-neutral problem.\n",
        file.seeds.len(),
        file.seeds.first().copied().unwrap_or(0),
        file.seeds.last().copied().unwrap_or(0),
        file.cases.first().map_or(0, |c| c.multiples().len()),
        file.delta_fraction,
        file.found,
        file.reached,
        file.reached,
        100.0 * RATE,
    );
    let _ = writeln!(
        s,
        "| claim | seeds that find it | p | verdict | Holm |\n|---|---|---|---|---|"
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

/// One MDP's objectives with their switches, then a table: per grid point c, each learner's
/// β, clear mark, the optimum's choice, seeds that find it ((a) and (b) apart) and the
/// median value gap; then `default`'s critic against the exact value of its own policy.
fn case_table(s: &mut String, case: &TruthCase) {
    let _ = writeln!(
        s,
        "### {} (γ = {}, {} episodes, rate {:e}; risky action '{}')\n",
        case.mdp, case.gamma, case.episodes, case.lr, case.actions.1
    );
    for t in &case.tracks {
        let switches: Vec<String> = (t.switches.iter())
            .map(|w| {
                // a switch at β → 0 (where `authors`' sign rule turns) in full, not as ±0.0000
                let text = |b: &f64| match b.abs() < 1e-4 {
                    true => format!("{b:.1e}"),
                    false => format!("{b:.4}"),
                };
                let b: Vec<String> = w.betas.iter().map(text).collect();
                format!("{} {}", w.state, b.join(", "))
            })
            .collect();
        let _ = writeln!(
            s,
            "- `{}`: {}; β* = {:.4}; switches: {}.",
            t.learner.name(),
            t.objective,
            t.beta_star,
            if switches.is_empty() {
                "none in the grid's range".into()
            } else {
                switches.join("; ")
            }
        );
    }
    let _ = writeln!(
        s,
        "\nCells: β (✓ clear), the optimum's choice (R: '{}', S: '{}'), seeds that find it / \
         seeds (within δ, acting optimally), median value gap / δ.\n",
        case.actions.1, case.actions.0
    );
    let names: Vec<String> = (case.tracks.iter())
        .map(|t| format!("`{}`", t.learner.name()))
        .collect();
    let _ = writeln!(
        s,
        "| c | {} |\n|---|{}",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for (i, c) in case.multiples().iter().enumerate() {
        let cells: Vec<String> = (case.tracks.iter())
            .map(|t| t.cells.get(i).map_or("-".into(), cell_text))
            .collect();
        let _ = writeln!(s, "| {c} | {} |", cells.join(" | "));
    }
    let critic: Vec<f64> = (case.track(TruthLearner::Default).into_iter())
        .flat_map(|t| t.cells.iter())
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

/// One learner's cell of [`case_table`].
fn cell_text(c: &TruthCell) -> String {
    let head = format!(
        "{:.3}{} {}",
        c.beta,
        if c.clear { " ✓" } else { "" },
        if c.optimal_risky { "R" } else { "S" }
    );
    if let Some(why) = &c.diverged {
        return format!("{head}; diverged: {why}");
    }
    let mut gaps: Vec<f64> = c.agents.iter().map(|a| a.value_gap).collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps.get(gaps.len() / 2).copied().unwrap_or(f64::NAN);
    let over = if c.delta > 0.0 {
        format!("{:.2}", median / c.delta)
    } else {
        "-".into()
    };
    format!(
        "{head}; {}/{} ({}, {}); {over}",
        c.found(),
        c.agents.len(),
        c.within_delta(),
        c.acts_optimally()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_files::{TruthAgent, TruthCell, TruthTrack};

    fn cell(multiple: f64, clear: bool, k: usize) -> TruthCell {
        TruthCell {
            multiple,
            beta: multiple * -0.4,
            clear,
            optimal_risky: false,
            optimal_value: 1.0,
            other_value: 0.9,
            delta: 0.01,
            reached: vec!["start".into()],
            agents: (0..10)
                .map(|i| TruthAgent {
                    seed: i,
                    p_risky: 0.0,
                    p_optimal: if (i as usize) < k { 1.0 } else { 0.0 },
                    acts_optimally: (i as usize) < k,
                    within_delta: true,
                    optimal: (i as usize) < k,
                    value_gap: 0.0,
                    critic_gap: None,
                })
                .collect(),
            diverged: None,
        }
    }

    fn track(learner: TruthLearner, counts: [usize; 2]) -> TruthTrack {
        TruthTrack {
            learner,
            objective: "nested: …".into(),
            beta_star: -0.4,
            switches: Vec::new(),
            cells: vec![cell(2.0, true, counts[0]), cell(-1.0, true, counts[1])],
        }
    }

    /// One MDP, two clear points of 10 seeds each (N = 20), the hypotheses by hand:
    /// `default` finds it 10 + 10 times: pooled P(X ≥ 20 | 20, 0.8) = 0.8^20 = 0.011529, per
    /// point 1/1024, so p = 0.011529; `linear` 9 + 10: pooled 0.8^20 + 20·0.8^19·0.2 =
    /// 0.069175; `authors` 1 + 0: its contrary 3·P(X ≤ 1 | 20, 0.8) = 3·(0.2^20 + 16·0.2^19)
    /// = 2.516e-12; `reinforce` 8 + 8: pooled 0.6296, contrary 3·0.5886 capped at 1. Holm over
    /// the 8 hypotheses together: 2.5e-12 × 8 (authors contradicted), then `default`'s
    /// 0.011529 × 7 = 0.0807: not shown. Split into two families of 4 (claims, contraries),
    /// `default` would be 4 × 0.011529 = 0.046: supported — the split this test forbids.
    #[test]
    fn the_truth_family_adjusts_claims_and_contraries_together() {
        let file = TruthFile {
            found: 0.9,
            delta_fraction: 0.1,
            reached: 0.01,
            seeds: (0..10).collect(),
            cases: vec![TruthCase {
                mdp: "gamble".into(),
                actions: ("sure".into(), "lottery".into()),
                gamma: 0.99,
                episodes: 10,
                lr: 1e-2,
                tracks: vec![
                    track(TruthLearner::Default, [10, 10]),
                    track(TruthLearner::Linear, [9, 10]),
                    track(TruthLearner::Authors, [1, 0]),
                    track(TruthLearner::Reinforce, [8, 8]),
                ],
            }],
        };
        let claims = truth_claims(&file);
        let by = |l: &str| claims.iter().find(|c| c.learner == l).unwrap().clone();
        let d = by("default");
        assert!((d.p.unwrap() - 0.8f64.powi(20)).abs() < 1e-12, "{d:?}");
        assert_eq!(d.verdict, "supported");
        assert!((d.p_holm.unwrap() - 7.0 * 0.8f64.powi(20)).abs() < 1e-12);
        assert_eq!(d.holm_verdict, "not shown");
        let l = by("linear");
        let want = 0.8f64.powi(20) + 20.0 * 0.8f64.powi(19) * 0.2;
        assert!((l.p.unwrap() - want).abs() < 1e-12, "{l:?}");
        let a = by("authors");
        let want = 3.0 * (0.2f64.powi(20) + 16.0 * 0.2f64.powi(19));
        assert!((a.p_contrary.unwrap() - want).abs() < 1e-20, "{a:?}");
        assert_eq!(a.holm_verdict, "contradicted");
        assert_eq!(by("reinforce").holm_verdict, "not shown");
        assert_eq!(by("reinforce").p_contrary, Some(1.0));
        // power: with 10 seeds a point needs 9 (P(X ≥ 9 | ½) = 0.0107; ≥ 8 is 0.0547) and the
        // pool of 20 needs all 20 (P(X ≥ 19 | 0.8) = 0.069): 0.9^20 at a true 0.9
        assert!((d.power.unwrap() - 0.9f64.powi(20)).abs() < 1e-12, "{d:?}");
        assert!((power(10, 2, 0.7) - 0.7f64.powi(20)).abs() < 1e-12);
        // the β = 0 gate: a neutral point where `default` finds it on 5 of 10 seeds (at most
        // half) leaves its claim not judged, out of the family
        let mut gated = file.clone();
        gated.cases[0].tracks[0].cells.push(cell(0.0, false, 5));
        let claims = truth_claims(&gated);
        let by = |l: &str| claims.iter().find(|c| c.learner == l).unwrap().clone();
        assert_eq!(by("default").verdict, NOT_JUDGED);
        assert_eq!(by("default").p, None);
        // six hypotheses left: linear's 0.069175 × 5
        let l = by("linear");
        assert!(
            (l.p_holm.unwrap() - 5.0 * l.p.unwrap()).abs() < 1e-12,
            "{l:?}"
        );
        assert_eq!(
            claims
                .iter()
                .map(|c| c.learner.as_str())
                .collect::<Vec<_>>(),
            ["default", "linear", "authors", "reinforce"]
        );
    }
}
