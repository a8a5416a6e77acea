//! The paper's headline claims at every rate of the grid, from the tuning seeds: both sides
//! trained at the same rate, paired by tuning seed, the same one-sided test as the claims. A
//! claim whose verdict changes with the rate is *rate-dependent*: its verdict at the chosen
//! rates says as much about the rate rule as about β.

use super::claims::{ClaimSpec, Kind, claim_table, p_values, verdict};
use crate::experiment::Setup;
use crate::experiment::merge::Merged;
use crate::experiment::rates::agent_index;
use crate::stats;
use serde::{Deserialize, Serialize};

/// The family of claims the table covers (the paper's: Figs 1, 2 and 4).
const PAPER: &str = "paper (Figs 1, 2, 4)";

/// One claim at one rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AtRate {
    /// The learning rate of both sides.
    pub lr: f64,
    /// Mean paired difference over the tuning seeds (`None`: not run or not tested).
    pub difference: Option<f64>,
    /// One-sided p-value of the claim.
    pub p: Option<f64>,
    /// `supported`, `not shown`, `contradicted`, `not run`, or `diverged` (a tuning seed of
    /// either side).
    pub verdict: String,
}

/// One claim across the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateRobustness {
    /// The claim.
    pub claim: String,
    /// Its learner.
    pub learner: String,
    /// The claim at each rate of the grid.
    pub rates: Vec<AtRate>,
    /// Whether the verdict differs between rates (of those run).
    pub rate_dependent: bool,
}

/// The setup of the plan named (preset, label), if the tuning stage trained it.
fn setup_of<'a>(
    setups: &'a [Setup],
    side: &(crate::experiment::Preset, String),
) -> Option<&'a Setup> {
    setups
        .iter()
        .find(|s| s.preset == side.0 && s.label == side.1 && s.tuned_by.is_none())
}

/// Every paper claim of the "better than" form whose two sides are tuned at every rate of
/// `tune`'s grid (not Fig. 2's same agents at 2,000 episodes, which train at the 5,000-episode
/// rate).
pub(crate) fn robustness(tune: &Merged) -> Vec<RateRobustness> {
    let by_key = tune.index_by_key();
    let setups = crate::experiment::rates::plan_setups(&tune.plan);
    let seeds = &tune.plan.seeds;
    // Per tuning seed, the claim's metric of `setup`'s agent at `lr` (None: not trained or
    // not tested).
    let metric_at = |spec: &ClaimSpec, setup: &Setup, lr: f64| -> Option<Vec<f64>> {
        seeds
            .iter()
            .map(|&seed| {
                let agent = &tune.agents[agent_index(&by_key, setup, lr, seed)?];
                spec.metric().of_agent(&agent.train, agent.test.as_ref())
            })
            .collect()
    };
    claim_table()
        .iter()
        .filter(|c| c.family() == PAPER && matches!(c.kind(), Kind::Better))
        .filter_map(|spec| {
            let (a, b) = (setup_of(&setups, spec.a())?, setup_of(&setups, spec.b())?);
            let rates: Vec<AtRate> = tune
                .plan
                .lrs
                .iter()
                .enumerate()
                .map(|(i, &lr)| {
                    let diverged = [a, b].iter().any(|setup| {
                        seeds.iter().any(|&seed| {
                            agent_index(&by_key, setup, lr, seed)
                                .is_some_and(|k| tune.agents[k].diverged.is_some())
                        })
                    });
                    if diverged {
                        return AtRate {
                            lr,
                            difference: None,
                            p: None,
                            verdict: "diverged".into(),
                        };
                    }
                    let pair = metric_at(spec, a, lr).zip(metric_at(spec, b, lr));
                    match pair {
                        Some((x, y)) if !x.is_empty() => {
                            let d: Vec<f64> = x.iter().zip(&y).map(|(x, y)| x - y).collect();
                            let (p, p_contrary) = p_values(&d, Kind::Better, 0xA7E ^ i as u64);
                            AtRate {
                                lr,
                                difference: Some(stats::mean(&d)),
                                p: Some(p),
                                verdict: verdict(p, p_contrary).into(),
                            }
                        }
                        _ => AtRate {
                            lr,
                            difference: None,
                            p: None,
                            verdict: "not run".into(),
                        },
                    }
                })
                .collect();
            let run: Vec<&str> = rates
                .iter()
                .filter(|r| r.difference.is_some())
                .map(|r| r.verdict.as_str())
                .collect();
            let rate_dependent = run.windows(2).any(|w| w[0] != w[1]);
            Some(RateRobustness {
                claim: spec.claim().to_string(),
                learner: spec.learner().to_string(),
                rates,
                rate_dependent,
            })
        })
        .collect()
}

/// The report's section: one row per claim, one column per rate.
pub(crate) fn section(rows: &[RateRobustness], seeds: usize) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let Some(first) = rows.first() else {
        return s;
    };
    let _ = writeln!(s, "## The paper's claims at every rate of the grid\n");
    let _ = writeln!(
        s,
        "Each headline claim of the form \"better than\" (Figs 1, 2 and 4) with both sides \
         trained at the same rate, from the \
         {seeds} tuning seeds (paired by seed; the same one-sided sign-flip test at level 0.05, \
         no Holm adjustment). Each cell is the mean paired difference and its verdict. A claim is \
         **rate-dependent** when its verdict changes with the rate: its verdict at the chosen \
         rates then depends on the rate rule as much as on β. These are tuning seeds, so this \
         table checks robustness; the verdicts above come from the evaluation seeds.\n"
    );
    let _ = write!(s, "| claim | learner |");
    for r in &first.rates {
        let _ = write!(s, " lr {:e} |", r.lr);
    }
    let _ = writeln!(s, " across rates |");
    let _ = writeln!(s, "|---|---|{}---|", "---|".repeat(first.rates.len()));
    let mut dependent = 0;
    for row in rows {
        let _ = write!(s, "| {} | {} |", row.claim, row.learner);
        for r in &row.rates {
            match r.difference {
                Some(d) => {
                    let _ = write!(s, " {d:+.1} {} |", r.verdict);
                }
                None => {
                    let _ = write!(s, " {} |", r.verdict);
                }
            }
        }
        dependent += usize::from(row.rate_dependent);
        let _ = writeln!(
            s,
            " {} |",
            if row.rate_dependent {
                "**rate-dependent**"
            } else {
                "the same at every rate"
            }
        );
    }
    let _ = writeln!(
        s,
        "\n{dependent} of {} claims are rate-dependent.\n",
        rows.len()
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(lr: f64, d: Option<f64>, verdict: &str) -> AtRate {
        AtRate {
            lr,
            difference: d,
            p: d.map(|_| 0.5),
            verdict: verdict.into(),
        }
    }

    #[test]
    fn the_section_marks_rate_dependent_claims() {
        let rows = vec![
            RateRobustness {
                claim: "a".into(),
                learner: "default".into(),
                rates: vec![
                    at(1e-4, Some(1.0), "not shown"),
                    at(1e-3, Some(30.0), "supported"),
                ],
                rate_dependent: true,
            },
            RateRobustness {
                claim: "b".into(),
                learner: "linear".into(),
                rates: vec![at(1e-4, None, "not run"), at(1e-3, Some(-2.0), "not shown")],
                rate_dependent: false,
            },
        ];
        let s = section(&rows, 10);
        assert!(
            s.contains("| claim | learner | lr 1e-4 | lr 1e-3 | across rates |"),
            "{s}"
        );
        assert!(
            s.contains("| a | default | +1.0 not shown | +30.0 supported | **rate-dependent** |"),
            "{s}"
        );
        assert!(
            s.contains("| b | linear | not run | -2.0 not shown | the same at every rate |"),
            "{s}"
        );
        assert!(s.contains("1 of 2 claims are rate-dependent."), "{s}");
        assert!(section(&[], 10).is_empty());
    }
}
