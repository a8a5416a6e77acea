//! The published code's section of `report.md`: its runs beside the variant's, per machine,
//! and the paper's claims by its own runs beside the variant's and the mathematics'.

use super::{FAMILY, PublishedRow, STATS};
use crate::report::claims::Claim;
use crate::stats;
use std::fmt::Write as _;
use std::path::PathBuf;

/// "m [lo, hi]" of an interval, "-" without one.
fn cell(iv: Option<(f64, f64, f64)>) -> String {
    iv.map_or("-".into(), |(m, lo, hi)| {
        format!("{m:.1} [{lo:.1}, {hi:.1}]")
    })
}

/// The report's section (a line saying so without published runs).
pub fn section(rows: &[PublishedRow], sources: &[PathBuf], claims: &[Claim]) -> String {
    let mut md = String::from("## The published code, as a distribution\n\n");
    if sources.is_empty() {
        md.push_str(
            "No published runs given (`rs-train report … --published \
             results/published-code/runs.jsonl`, made by `scripts/published-code.sh`).\n\n",
        );
        return md;
    }
    let _ = writeln!(
        md,
        "The published `train()` run unmodified with its run scripts' arguments (`{}`, by \
         `scripts/published-code.sh`). It does not reproduce per seed across machines \
         (PyTorch's kernels differ by CPU and build), so nothing is paired by seed: every run \
         of a configuration, from every machine, is one independent sample of its \
         distribution, and the `authors` variant's side is every tuning seed of the same β and \
         rate, trained and tested by this project. Per side: runs, the mean and 90% Student-t \
         interval over runs of each statistic (a run that did not record a statistic is left \
         out of it), the collapsed runs (test mean < 20 on Cart-Pole, ≤ −195 on Acrobot); `p`: \
         a two-sided permutation test of the difference in means ({} relabellings); `MDE`: \
         the difference that test detects with 80% power at these n. PyTorch's \
         initialisation and floats are not Burn's, so the two are compared as behaviour, not \
         bits.\n",
        sources
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join("`, `"),
        stats::RELABELLINGS
    );
    if rows.is_empty() {
        md.push_str(
            "No configuration of the published runs is in this experiment's tuning stage.\n\n",
        );
    } else {
        md.push_str("| configuration | side | runs |");
        for s in STATS {
            md.push_str(&format!(" {s} |"));
        }
        md.push_str(" collapsed |\n|---|---|---|---|---|---|---|---|\n");
        for r in rows {
            let name = format!("{} β={} lr={}", r.env, r.beta, r.lr);
            for (label, s) in [("published", &r.published), ("`authors`", &r.variant)] {
                md.push_str(&format!("| {name} | {label} | {} |", s.runs.len()));
                for iv in &s.intervals {
                    md.push_str(&format!(" {} |", cell(*iv)));
                }
                md.push_str(&format!(" {}/{} |\n", s.collapsed, s.runs.len()));
            }
            md.push_str(&format!("| {name} | p (two-sided) · MDE | |"));
            for (p, m) in r.p_values.iter().zip(&r.mde) {
                match p {
                    Some(p) => {
                        let mark = if *p < 0.05 { "**" } else { "" };
                        md.push_str(&format!(" {mark}{p:.3}{mark}"));
                    }
                    None => md.push_str(" -"),
                }
                md.push_str(&m.map_or(" |".into(), |m| format!(" · {m:.1} |")));
            }
            md.push_str(" |\n");
        }
        md.push('\n');
        machines_table(&mut md, rows);
    }
    own_claims_table(&mut md, claims);
    md
}

/// "Same code, two machines": each configuration's published runs per machine.
fn machines_table(md: &mut String, rows: &[PublishedRow]) {
    if !rows.iter().any(|r| r.machines.len() > 1) {
        return;
    }
    let _ = writeln!(
        md,
        "### Same code, two machines\n\nThe published runs of each configuration per machine \
         (CPU as the run recorded it). *Same seed*: of the (configuration, seed) pairs run on \
         two machines, how many gave the same mean training return.\n\n| configuration | \
         machine | runs | train_mean | test_mean | collapsed | same seed |\n|---|---|---|---|---|---|---|"
    );
    for r in rows {
        let name = format!("{} β={} lr={}", r.env, r.beta, r.lr);
        for (k, m) in r.machines.iter().enumerate() {
            let same = if k == 0 {
                format!("{} of {}", r.same_seed_pairs.1, r.same_seed_pairs.0)
            } else {
                String::new()
            };
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {} | {}/{} | {same} |",
                m.machine,
                m.side.runs.len(),
                cell(m.side.intervals[0]),
                cell(m.side.intervals[2]),
                m.side.collapsed,
                m.side.runs.len()
            );
        }
    }
    md.push('\n');
}

/// The paper's claims in one table: the published code's own verdicts beside the variant's
/// and the mathematics' (Holm verdicts of their families).
fn own_claims_table(md: &mut String, claims: &[Claim]) {
    let own: Vec<&Claim> = claims.iter().filter(|c| c.family == FAMILY).collect();
    if own.is_empty() {
        return;
    }
    let paper = |learner: &str, c: &Claim| -> String {
        claims
            .iter()
            .find(|p| {
                p.learner == learner
                    && p.beta == c.beta
                    && p.metric == c.metric
                    && p.baseline == "neutral"
                    && p.family.starts_with("paper (")
                    && p.claim
                        .starts_with(c.claim.split(':').next().unwrap_or_default())
            })
            .map_or("-".into(), |p| {
                p.difference.as_ref().map_or(p.holm_verdict.clone(), |d| {
                    format!("{:+.1}: {}", d.mean, p.holm_verdict)
                })
            })
    };
    let _ = writeln!(
        md,
        "### The paper's claims by the published code's own runs\n\nFamily \"{FAMILY}\": each \
         β against the published code's neutral learner at its rate 7e-4, every machine's runs \
         pooled, unpaired (one-sided permutation test of the difference in means, resampled \
         until decided; 90% Welch interval), Holm over the family's claims and contraries. \
         Beside it, the same claim under the `authors` variant and under the mathematics \
         (`default`), each against its own neutral learner on the evaluation seeds (Holm \
         verdicts of the paper family).\n\n| claim | published: difference [90% CI] | p | \
         verdict | Holm | `authors` | `default` |\n|---|---|---|---|---|---|---|"
    );
    for c in own {
        let cells = match (&c.difference, c.p) {
            (Some(d), Some(p)) => format!(
                "{:+.1} [{:+.1}, {:+.1}] | {p:.4} | {}{} | {}",
                d.mean,
                d.ci90.0,
                d.ci90.1,
                c.verdict,
                crate::report::markdown::weights(c),
                c.holm_verdict
            ),
            _ => "- | - | not run | not run".into(),
        };
        let _ = writeln!(
            md,
            "| {} | {cells} | {} | {} |",
            c.claim,
            paper("authors", c),
            paper("default", c)
        );
    }
    md.push('\n');
}
