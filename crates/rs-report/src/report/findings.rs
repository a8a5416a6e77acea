//! The summary of findings: one sentence per claim of the paper's family, written from its
//! registered verdict by a template per verdict, so the prose never says more than the test.
//! "Not shown" is never "no effect": it gives the interval and the minimum detectable effect,
//! below which a true difference would probably go unseen.

use super::claims::Claim;
use std::fmt::Write as _;

/// One claim as a sentence.
pub(crate) fn sentence(c: &Claim) -> String {
    let Some(d) = &c.difference else {
        return format!(
            "**{}** — not run (no agents for it in this experiment).",
            c.claim
        );
    };
    let interval = format!(
        "{:+.1} [{:+.1}, {:+.1}] ({} − {})",
        d.mean, d.ci90.0, d.ci90.1, c.learner, c.baseline
    );
    let p = c.p.map_or(String::new(), |p| format!("p = {p:.3}"));
    let holm = match c.holm_verdict.as_str() {
        v if v == c.verdict => "the same with Holm's adjustment".to_string(),
        v => format!("{v} with Holm's adjustment"),
    };
    let mde = c
        .mde
        .map_or(String::new(), |m| format!(" The test detects a difference of {m:.1} with 80% power; a smaller one is neither shown nor ruled out."));
    match (c.verdict.as_str(), c.margin) {
        ("supported", Some(m)) => format!(
            "**{}** — supported: the difference {interval} lies within ±{m:.1} ({p}; {holm}).",
            c.claim
        ),
        ("supported", None) => format!("**{}** — supported: {interval} ({p}; {holm}).", c.claim),
        ("contradicted", _) => format!(
            "**{}** — contradicted: the opposite is shown, {interval} ({holm}).",
            c.claim
        ),
        ("not shown", Some(m)) => format!(
            "**{}** — not shown: {interval} is not within ±{m:.1} ({p}; {holm}).{mde}",
            c.claim
        ),
        (_, _) => format!(
            "**{}** — not shown: {interval} ({p}; {holm}).{mde}",
            c.claim
        ),
    }
}

/// The section: the paper's claims (the first family) and the statements of equivalence as
/// sentences, grouped by learner.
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
         level 0.05, equivalence by two one-sided tests within the margin; intervals are 90% \
         Student-t intervals of the paired difference over the evaluation seeds). \"Not \
         shown\" means the data do not decide, not that there is no effect.\n",
        families
            .iter()
            .map(|f| format!("\"{f}\""))
            .collect::<Vec<_>>()
            .join(" and ")
    );
    for family in families {
        let of: Vec<&Claim> = claims.iter().filter(|c| c.family == family).collect();
        let mut learners: Vec<&str> = of.iter().map(|c| c.learner.as_str()).collect();
        learners.dedup();
        for l in learners {
            let _ = writeln!(s, "Under `{l}` ({family}):\n");
            for c in of.iter().filter(|c| c.learner == l) {
                let _ = writeln!(s, "- {}", sentence(c));
            }
            let _ = writeln!(s);
        }
    }
    s
}
