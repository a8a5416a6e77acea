//! Every sentence about a result, written from a registered verdict by a template per verdict,
//! so the prose never says more than the test: the report's "Summary of findings", the
//! generated `summary.md`, and the blocks that `rs-train report --blocks FILE` rewrites between
//! their markers in other files (results/README.md, README.md).
//!
//! A sentence gives the verdict with and without Holm's adjustment, the interval of the
//! claim's own test, and ends with the claim's id in brackets, so that a reader (and the test
//! that compares the committed files with `results/report.json`) can find it. "Not shown" is
//! never "no effect": it gives the interval, the minimum detectable effect and whether the
//! declared smallest effect of interest is ruled out (or, for a claim of no difference, the
//! test's power).

use super::ReportFile;
use super::claims::Claim;
use super::markdown::counts_table;
use std::fmt::Write as _;

/// One claim as a sentence.
pub(crate) fn sentence(c: &Claim) -> String {
    if c.p.is_none() {
        if c.verdict != "not run" {
            // judged not at all, for a stated reason (the truth family's β = 0 gate)
            return format!(
                "**{}** — {}: {}. [`{}`]",
                c.claim, c.verdict, c.comparison, c.id
            );
        }
        return format!(
            "**{}** — not run (no data for it in this experiment). [`{}`]",
            c.claim, c.id
        );
    }
    // a difference with its test's interval; a count (the claims against the exact optimum)
    // by what was compared
    let interval = match &c.difference {
        Some(d) => {
            let (lo, hi) = c.interval.unwrap_or(d.ci90);
            // fractions (the collapse claims) to 3 decimals, returns to 1
            let k = if c.metric.starts_with("collapsed fraction") {
                3
            } else {
                1
            };
            format!(
                "{:+.k$} [{lo:+.k$}, {hi:+.k$}] ({} − {})",
                d.mean, c.learner, c.baseline
            )
        }
        None => c.comparison.clone(),
    };
    let p = match (c.verdict.as_str(), c.p, c.p_contrary, c.p_holm) {
        ("contradicted", _, Some(q), _) => format!("p of the opposite = {}", p3(q)),
        (_, Some(p), _, Some(h)) => format!("p = {}, Holm {}", p3(p), p3(h)),
        (_, Some(p), _, None) => format!("p = {}", p3(p)),
        _ => String::new(),
    };
    let verdicts = if c.verdict == c.holm_verdict {
        format!("{}, also with Holm's adjustment", c.verdict)
    } else {
        format!(
            "{} without Holm's adjustment, {} with it",
            c.verdict, c.holm_verdict
        )
    };
    let body = match (c.verdict.as_str(), c.margin) {
        ("supported", Some(m)) => format!("the difference {interval} lies within ±{m:.0}"),
        ("contradicted", _) => format!("the opposite is shown, {interval}"),
        ("not shown", Some(m)) => format!("{interval} is not shown within ±{m:.0}"),
        _ => interval,
    };
    let mut extra = String::new();
    if c.verdict == "not shown" {
        if let Some(m) = c.mde {
            let _ = write!(
                extra,
                " The test detects a difference of {m:.1} with 80% power; a smaller one is \
                 neither shown nor ruled out."
            );
        }
        match (c.sesoi, c.sesoi_ruled_out) {
            (Some(s), Some(true)) => {
                let _ = write!(
                    extra,
                    " An effect of the paper's size, +{s:.0}, is ruled out."
                );
            }
            (Some(s), Some(false)) => {
                let _ = write!(
                    extra,
                    " An effect of the paper's size, +{s:.0}, is not ruled out."
                );
            }
            _ => {}
        }
        if let (Some(power), Some(n)) = (c.power, c.seeds_for_power) {
            let _ = write!(
                extra,
                " At a true difference of 0 this test shows it with probability {power:.2}; \
                 80% would need about {n} seeds."
            );
        }
    }
    if c.without_extremes.first().is_some_and(|v| *v != c.verdict) {
        let _ = write!(
            extra,
            " Without its most extreme seed the verdict is {}.",
            c.without_extremes[0]
        );
    }
    if let Some(first) = &c.duplicate_of {
        let _ = write!(extra, " The same data as `{first}`, counted once.");
    }
    format!(
        "**{}** — {verdicts}: {body} ({p}).{extra} [`{}`]",
        c.claim, c.id
    )
}

fn p3(p: f64) -> String {
    if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

/// The sentences of one family's claims, grouped by learner, each line a bullet.
fn family_sentences(s: &mut String, claims: &[Claim], family: &str, only_decided: bool) {
    let of: Vec<&Claim> = claims.iter().filter(|c| c.family == family).collect();
    // each learner once, in the order of its first claim
    let mut learners: Vec<&str> = Vec::new();
    for c in &of {
        if !learners.contains(&c.learner.as_str()) {
            learners.push(c.learner.as_str());
        }
    }
    let decided = |c: &&&Claim| {
        !only_decided || matches!(c.holm_verdict.as_str(), "supported" | "contradicted")
    };
    for l in learners {
        let mine: Vec<&&Claim> = of.iter().filter(|c| c.learner == l).collect();
        let shown: Vec<&&Claim> = mine.iter().copied().filter(decided).collect();
        let _ = writeln!(s, "Under `{l}`:\n");
        for c in &shown {
            let _ = writeln!(s, "- {}", sentence(c));
        }
        if only_decided {
            let _ = writeln!(
                s,
                "- {} of its {} claims here are neither supported nor contradicted after Holm's \
                 adjustment (report.md lists each).",
                mine.len() - shown.len(),
                mine.len()
            );
        }
        let _ = writeln!(s);
    }
}

/// The report's section: the paper's claims (the first family) and the statements of
/// equivalence as sentences, grouped by learner.
pub(crate) fn section(claims: &[Claim]) -> String {
    let mut s = String::from("## Summary of findings\n\n");
    let Some(first) = claims.first() else {
        return s;
    };
    let mut families = vec![first.family.as_str()];
    families.extend(
        claims
            .iter()
            .map(|c| c.family.as_str())
            .find(|f| f.starts_with("equivalence:")),
    );
    let _ = writeln!(
        s,
        "Written from the registered verdicts of the families {} (one-sided sign-flip tests at \
         level 0.05, equivalence by two one-sided tests within the margin; intervals are the \
         tests' own 90% intervals of the paired difference over the evaluation seeds). \"Not \
         shown\" means the data do not decide, not that there is no effect. Every family's \
         sentences are in `summary.md`.\n",
        families
            .iter()
            .map(|f| format!("\"{f}\""))
            .collect::<Vec<_>>()
            .join(" and ")
    );
    for family in families {
        let _ = writeln!(s, "### {family}\n");
        family_sentences(&mut s, claims, family, false);
    }
    s
}

/// `summary.md`: every family's verdict counts, then its sentences (the families of claims at
/// every β, and the collapses, by their decided claims; the rest counted).
pub fn summary(file: &ReportFile) -> String {
    let mut s = String::from("# Summary of the verdicts\n\n");
    s.push_str(&summary_block(file));
    s
}

/// The body of `summary.md`, also the `summary` block of results/README.md.
pub fn summary_block(file: &ReportFile) -> String {
    let claims = &file.claims;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Written by `rs-train report` from `report.json`, each sentence from a registered claim \
         (its id in brackets) by a template per verdict. Verdicts are one-sided at level \
         {}; Holm's adjustment runs over each family's claims and contraries together; each \
         distinct comparison counts once.\n",
        file.alpha
    );
    s.push_str(&counts_table(claims));
    s.push('\n');
    let mut families: Vec<&str> = claims.iter().map(|c| c.family.as_str()).collect();
    families.dedup();
    for family in families {
        let many = family.contains("every β") || family.starts_with("collapse");
        let _ = writeln!(s, "## {family}\n");
        family_sentences(&mut s, claims, family, many);
    }
    s
}

/// The `glance` block of README.md: the verdict counts and the paper's headline claims under
/// the mathematics (`default`).
pub fn glance_block(file: &ReportFile) -> String {
    let claims = &file.claims;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Verdict counts per family (one-sided at level {}, Holm over each family's claims and \
         contraries; written by `rs-train report` from `results/report.json`):\n",
        file.alpha
    );
    s.push_str(&counts_table(claims));
    s.push('\n');
    if let Some(first) = claims.first() {
        let _ = writeln!(
            s,
            "The paper's headline claims under the mathematics (`default`), each against its \
             own neutral learner:\n"
        );
        for c in claims
            .iter()
            .filter(|c| c.family == first.family && c.learner == "default")
        {
            let _ = writeln!(s, "- {}", sentence(c));
        }
        s.push('\n');
    }
    s
}

/// The blocks a file may hold, by name.
pub fn block(name: &str, file: &ReportFile) -> Option<String> {
    match name {
        "summary" => Some(summary_block(file)),
        "glance" => Some(glance_block(file)),
        _ => None,
    }
}

/// The markers of block `name`.
pub fn markers(name: &str) -> (String, String) {
    (
        format!(
            "<!-- BEGIN GENERATED {name}: `rs-train report --blocks` writes this block from \
             report.json; do not edit -->"
        ),
        format!("<!-- END GENERATED {name} -->"),
    )
}

/// `text` with every generated block it holds rewritten from `file`; `Err` names a block that
/// is unknown or not closed. `Ok(None)`: the text holds no block.
pub fn rewrite_blocks(text: &str, file: &ReportFile) -> Result<Option<String>, String> {
    let mut out = String::new();
    let mut rest = text;
    let mut found = false;
    while let Some(at) = rest.find("<!-- BEGIN GENERATED ") {
        let after = &rest[at + "<!-- BEGIN GENERATED ".len()..];
        let name: String = after
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        let content = block(&name, file).ok_or_else(|| format!("unknown block `{name}`"))?;
        let (begin, end) = markers(&name);
        let close = rest[at..]
            .find(&end)
            .ok_or_else(|| format!("block `{name}` has no `{end}`"))?;
        out.push_str(&rest[..at]);
        out.push_str(&begin);
        out.push('\n');
        out.push_str(&content);
        out.push_str(&end);
        rest = &rest[at + close + end.len()..];
        found = true;
    }
    out.push_str(rest);
    Ok(found.then_some(out))
}

/// The content of block `name` in `text`, if it holds one.
pub fn block_in<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let (begin, end) = markers(name);
    let start = text.find(&begin)? + begin.len() + 1;
    let stop = text[start..].find(&end)? + start;
    Some(&text[start..stop])
}
