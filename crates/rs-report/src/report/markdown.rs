//! `report.md`: rules, claims, tables, seeds, rates, time and machine.

use super::analysis::*;
use super::claims::*;
use super::judge::{POOLED_LEVELS, UNDECIDED};
use super::perturb::*;
use super::pooled::POOLED_FAMILY;
use super::resampling::LEVELS;
use crate::experiment::Preset;
use crate::experiment::merge::*;
use crate::experiment::rates::LR_RULE;
use crate::stats::{self};
use std::fmt::Write as _;

mod configurations;
use configurations::configurations;

pub(crate) fn f2(x: f64) -> String {
    format!("{x:.2}")
}

pub(crate) fn stat(s: &AcrossSeeds) -> String {
    format!("{:.2} [{:.2}, {:.2}]", s.mean, s.ci90.0, s.ci90.1)
}

/// What the `authors` variant reproduces of the published code, and what it does not.
pub(crate) const AUTHORS_SCOPE: &str = "\
- Reproduced (`--variant authors`): V̄(terminal) = 0 through ln(1e-15 + relu(V̄')), the |β| actor \
  sign rule (negated for β < 0 on Acrobot's negative rewards), γ^t weights on both losses \
  (β = 0 included), a critic that outputs V̄ itself, and the stopping rules of `rsrl.py` with \
  its run scripts (ea1378e, the same at ae02430): learning stops for good once more than 60 \
  ten-episode loops are done and the last 20 loop means span less than 4 (both environments), \
  and on Acrobot (`cut_lr = 1`) also once more than 20 loops are done and the last 10 loop \
  means are all at least −100. A stopped agent keeps playing its episodes.
- Not reproduced: their pooled CVaR estimator as the only one (it is reported beside the \
  per-seed one, column *pooled CVaR10*, and the paper's CVaR claims are judged on it in a \
  family of their own); their ±1 sd bands (the report draws 90% \
  Student-t bands of the mean); their 4-rate grid (this protocol tunes on the plan's grid, \
  on tuning seeds only); their test seeding (one `env.reset(seed=rs)` then unseeded resets per agent; here \
  every agent tests on the same test seed's episodes); PyTorch's initialisation and float \
  arithmetic (Burn's, bit for bit reproducible here). The published code itself, run \
  unmodified, is compared with the variant in the section \"The published code, as a \
  distribution\".";

fn pct(x: f64) -> String {
    if x < 1e-3 {
        format!("{x:.1e}")
    } else {
        format!("{x:.3}")
    }
}

/// A claim's cells: difference [its test's 90% interval] | p | verdict with what weighs it |
/// Holm verdict.
fn claim_cells(c: &Claim) -> String {
    let (Some(d), Some(p)) = (&c.difference, c.p) else {
        return "- | - | not run | not run".into();
    };
    let (lo, hi) = c.interval.unwrap_or(d.ci90);
    format!(
        "{:.2} [{lo:.2}, {hi:.2}] | {} | **{}**{} | {}",
        d.mean,
        pct(p),
        c.verdict,
        weights(c),
        c.holm_verdict
    )
}

/// What weighs a verdict, after it in the table: the same data as another claim; a "not shown"
/// difference's MDE and whether an effect of the declared size is ruled out; an equivalence
/// test's power; a verdict that goes without the most extreme seeds; an interval that
/// disagrees.
pub(crate) fn weights(c: &Claim) -> String {
    let mut w = Vec::new();
    if let Some(first) = &c.duplicate_of {
        w.push(format!("the same data as `{first}`, counted once"));
    }
    if c.verdict == "not shown" {
        if let Some(m) = c.mde {
            w.push(format!("MDE {m:.1}"));
        }
        if let (Some(s), Some(out)) = (c.sesoi, c.sesoi_ruled_out) {
            w.push(if out {
                format!("+{s:.0} ruled out")
            } else {
                format!("+{s:.0} not ruled out")
            });
        }
        if let (Some(p), Some(n)) = (c.power, c.seeds_for_power) {
            w.push(format!("power {p:.2}; 80% needs {n} seeds"));
        }
    }
    let changed: Vec<&str> = c
        .without_extremes
        .iter()
        .map(String::as_str)
        .filter(|v| *v != c.verdict)
        .collect();
    if let Some(first) = c.without_extremes.first()
        && !changed.is_empty()
    {
        w.push(format!(
            "⚠ without the most extreme seed: {first}; without two: {}",
            c.without_extremes.get(1).map_or("-", String::as_str)
        ));
    }
    if c.interval_disagrees {
        w.push("⚠ interval and verdict disagree".into());
    }
    if w.is_empty() {
        String::new()
    } else {
        format!(" ({})", w.join("; "))
    }
}

/// A table of claims: claim, learner, comparison and the verdict cells, then a blank line.
fn claims_table<'a>(s: &mut String, claims: impl Iterator<Item = &'a Claim>) {
    let _ = writeln!(
        s,
        "| claim | learner | comparison | difference [90% interval] | p | verdict | Holm |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for c in claims {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            c.claim,
            c.learner,
            c.comparison,
            claim_cells(c)
        );
    }
    let _ = writeln!(s);
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn markdown(
    tune: &Merged,
    m: &Merged,
    configs: &[ConfigResult],
    perturbs: &[PerturbResult],
    claims: &[Claim],
    figures: &[(String, String)],
    truth: &str,
    report_seconds: f64,
) -> String {
    let mut s = String::new();
    header(&mut s, &m.plan, m);
    verdict_counts(&mut s, claims);
    s.push_str(&super::findings::section(claims));
    time_and_machine(&mut s, tune, m, report_seconds);
    rules(&mut s, &m.plan);
    claim_sections(&mut s, claims);
    configurations(&mut s, &m.plan, configs);
    perturbations(&mut s, perturbs);
    s.push_str(truth);
    plots(&mut s, figures);
    s
}

/// The evaluation seeds, with each environment's own where they differ:
/// `30 (10..40); Cart-Pole: 120 (10..130)`.
fn eval_seed_ranges(p: &crate::experiment::Plan) -> String {
    let mut out = seed_range(&p.eval_seeds);
    for e in &p.eval_seeds_by_env {
        out.push_str(&format!("; {}: {}", e.env.title(), seed_range(&e.seeds)));
    }
    out
}

/// `N (first..end)` of a seed list.
fn seed_range(x: &[u64]) -> String {
    format!(
        "{} ({}..{})",
        x.len(),
        x.first().copied().unwrap_or(0),
        x.last().map_or(0, |v| v + 1)
    )
}

/// The title and the plan.
fn header(s: &mut String, p: &crate::experiment::Plan, m: &Merged) {
    let _ = writeln!(s, "# exptd experiment report\n");
    let _ = writeln!(
        s,
        "Presets: {}. Tuning seeds: {}. Evaluation seeds: {}. Learning-rate grid: {}. Test \
         episodes per agent: {}; under each perturbation: {}. Backend: {:?}. exptd {}. Shards \
         merged: {}.\n",
        p.presets
            .iter()
            .map(|x| x.name())
            .collect::<Vec<_>>()
            .join(", "),
        seed_range(&p.seeds),
        eval_seed_ranges(p),
        p.lrs
            .iter()
            .map(|l| format!("{l:e}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.eval_episodes,
        m.perturb_episodes
            .map_or_else(|| "none tested".to_string(), |e| e.to_string()),
        p.backend,
        p.exptd_version,
        m.shards.join(", ")
    );
    if let Some(e) = p.episodes {
        let _ = writeln!(
            s,
            "**Every preset's training episodes were overridden to {e} (`--episodes`): a quick trial, not the paper's protocol.**\n"
        );
    }
}

/// Verdict counts per family (each distinct comparison once).
fn verdict_counts(s: &mut String, claims: &[Claim]) {
    let _ = writeln!(s, "## Verdicts at a glance\n");
    let _ = writeln!(
        s,
        "Claims per family: supported / not shown / contradicted, each without and with \
         Holm's adjustment over the family; a claim on the same data as another of its family \
         is counted once; *undecided*: within Monte Carlo error of the level after the most \
         resamples; *not judged*: a learner that fails the truth family's β = 0 gate.\n"
    );
    s.push_str(&counts_table(claims));
    let _ = writeln!(s);
}

/// The verdict counts as a markdown table.
pub(crate) fn counts_table(claims: &[Claim]) -> String {
    let mut s = String::from(
        "| family | claims | supported | not shown | contradicted | Holm: supported | not shown | contradicted | undecided | not judged |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut families: Vec<&str> = claims.iter().map(|c| c.family.as_str()).collect();
    families.dedup();
    for f in &families {
        let of: Vec<&Claim> = claims
            .iter()
            .filter(|c| c.family == *f && c.counted())
            .collect();
        let count = |v: &str, holm: bool| {
            of.iter()
                .filter(|c| (if holm { &c.holm_verdict } else { &c.verdict }) == v)
                .count()
        };
        let undecided = of
            .iter()
            .filter(|c| c.verdict == UNDECIDED || c.holm_verdict == UNDECIDED)
            .count();
        let not_judged = count(super::truth::NOT_JUDGED, false);
        let _ = writeln!(
            s,
            "| {f} | {} | {} | {} | {} | {} | {} | {} | {undecided} | {not_judged} |",
            of.len(),
            count("supported", false),
            count("not shown", false),
            count("contradicted", false),
            count("supported", true),
            count("not shown", true),
            count("contradicted", true)
        );
    }
    s
}

/// Where the time went, and on what machine.
fn time_and_machine(s: &mut String, tune: &Merged, m: &Merged, report_seconds: f64) {
    let _ = writeln!(s, "## Time and machine\n");
    let _ = writeln!(
        s,
        "{} tuning agents and {} evaluation agents ({} environment steps) trained in {:.0} s \
         and tested in {:.0} s (sums over populations of the last invocation of each: \
         populations trained side by side, by `--workers` threads or shards on other machines, \
         add up; both stages test their agents, and the rate rule reads training returns), \
         this report in {:.0} s. Machine: {}.\n",
        tune.agents.len(),
        m.agents.len(),
        tune.env_steps + m.env_steps,
        tune.train_seconds + m.train_seconds,
        tune.eval_seconds + m.eval_seconds,
        report_seconds,
        machine()
    );
    let _ = writeln!(
        s,
        "| population | agents | env steps | train s | test s |\n|---|---|---|---|---|"
    );
    for pop in tune.populations.iter().chain(&m.populations) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0} | {:.0} |",
            pop.dir,
            pop.jobs.len(),
            pop.env_steps,
            pop.train_seconds,
            pop.eval_seconds
        );
    }
    let _ = writeln!(s);
}

/// The rules every number follows.
fn rules(s: &mut String, p: &crate::experiment::Plan) {
    let _ = writeln!(s, "## Rules\n");
    let _ = writeln!(s, "- Learning rate: {LR_RULE}.");
    let _ = writeln!(
        s,
        "- Seeds: tuning seeds {} (× the rate grid) choose the rates; evaluation seeds {} \
         (disjoint) are trained at the chosen rates and give every number below except the \
         rate grid and the tuning column of the per-seed table.",
        seed_range(&p.seeds),
        eval_seed_ranges(p)
    );
    let _ = writeln!(
        s,
        "- Test statistics per evaluation seed from its {} test episodes (stochastic policy, \
         resets from the test seed): mean; CVaR10 by the Rockafellar–Uryasev estimator (mean of \
         the worst 10% with a fractional boundary weight); VaR10 as the paper defines it, \
         inf{{r : F(r) > 0.1}} (for 1,000 returns the 101st smallest). *Pooled CVaR10*: the \
         published code's estimator, every seed's test returns together, the mean of those at \
         or below their 10% quantile (ties included) — given so the paper's figures can be \
         compared, and the paper's CVaR claims are judged on it too, in a family of their own \
         (it mixes seeds, so it is not a per-agent risk; the per-seed verdicts stay the main ones).",
        p.eval_episodes
    );
    let _ = writeln!(
        s,
        "- Across seeds: mean with a 90% percentile-bootstrap interval ({} resamples) \
         `mean [low, high]`, and the interquartile mean (IQM).",
        stats::BOOTSTRAP_RESAMPLES
    );
    let _ = writeln!(
        s,
        "- Learning curves: 10-episode averages, mean over evaluation seeds with a 90% \
         Student-t band (n − 1 degrees of freedom)."
    );
    let _ = writeln!(
        s,
        "- Claims: the paired (same evaluation seed, same test episodes) difference a − b and a \
         one-sided sign-flip permutation p-value, (1 + #sign vectors whose flipped sum is at \
         least as far on the claim's side) / (B + 1) (a level that holds at n = 30 where the \
         percentile bootstrap's does not; every sign vector enumerated, p = #/2ⁿ, where \
         2ⁿ ≤ {}). B = {} first; a p-value within three Monte Carlo standard errors \
         √(p(1 − p)/B) of {ALPHA}, raw or as its Holm multiple, is resampled further (the same \
         stream continued) to B = {} and {}; a verdict still that close is *{UNDECIDED}*. Each \
         claim records B and the standard error (`resamples`, `mc_se` in report.json). The \
         interval printed is the test's own: the shifts δ that neither one-sided sign-flip \
         test of the differences minus δ rejects at {ALPHA} (an order statistic of the flipped \
         sets' means), so an interval and its verdict agree; one that does not (a tie at the \
         threshold) is flagged. report.json also gives the 90% Student-t interval \
         (`difference.ci90`). \"a is better than b\" is *supported* when p < {ALPHA}, \
         *contradicted* when the opposite one-sided p < {ALPHA}, else *not shown*.",
        super::resampling::EXACT_MAX,
        LEVELS[0],
        LEVELS[1],
        LEVELS[2]
    );
    let _ = writeln!(
        s,
        "- A claim of no difference (\"learns like\") uses the equivalence margin M = {:.0}% of \
         the return range = {:.0} return units: *supported* only when both one-sided tests put \
         the difference inside (−M, M), *contradicted* when it is shown beyond the margin (the \
         smaller of the two one-sided p-values, doubled), else *not shown*. \"Does not \
         improve\" is one-sided: supported when the difference is shown below +M (a large \
         decrease included), contradicted when shown above it. Beside a *not shown* claim of no \
         difference: its test's power at a true difference of 0 and the seeds 80% power would \
         need.",
        MARGIN_FRACTION * 100.0,
        MARGIN
    );
    let _ = writeln!(
        s,
        "- Beside a *not shown* claim of a difference: the minimum detectable effect (MDE), \
         the difference the test detects with 80% power, (t(0.95, n−1) + t(0.80, n−1))·s/√n \
         from the paired standard deviation s; and whether the interval rules out the declared \
         smallest effect of interest (Cart-Pole 50 on every metric; Acrobot 5 on the training \
         mean, 10 on the test metrics: the paper's effects as the published code shows them, \
         rounded down). ⚠ marks a verdict that changes without the seed, or the two seeds, of \
         largest |difference| (a collapse)."
    );
    let _ = writeln!(
        s,
        "- Each comparison once: a claim on the same data as an earlier claim of its family \
         (same two sides, same seeds, same metric, same form) takes that claim's numbers and is \
         counted once by its family."
    );
    let _ = writeln!(
        s,
        "- Multiplicity: beside each verdict, the verdict with Holm-adjusted p-values over the \
         claim's family (the paper's headline claims; each environment × learner's claims at \
         every β; the controls; the collapses; the published code's own claims; the learners \
         against the exact optimum), its claims and their contraries adjusted together, so \
         that a directional verdict either way holds the family-wise error rate at {ALPHA}.\n"
    );
    let _ = writeln!(
        s,
        "### What the `authors` variant reproduces\n\n{AUTHORS_SCOPE}\n"
    );
}

/// The claims of the paper, their pooled-CVaR twins, the statements of equivalence, the
/// claims at every β and the controls.
fn claim_sections(s: &mut String, claims: &[Claim]) {
    let mut families: Vec<&str> = claims.iter().map(|c| c.family.as_str()).collect();
    families.dedup();
    let _ = writeln!(s, "## Claims of the paper\n");
    let _ = writeln!(
        s,
        "Each learner against its own neutral learner (`default`: log-space critic with the \
         corrections; `linear`: the paper's eq. 19 critic outputting V̄, with the corrections; \
         `authors`: the published code, stopping rule included, against the published code's \
         neutral learner). Fig. 2 compares the same agents at 5,000 and 2,000 episodes (the \
         2,000-episode agents trained at the 5,000-episode rate), and the 5,000-episode agents \
         with the tuned 2,000-episode neutral learner (Fig. 1's, at its own rate).\n"
    );
    claims_table(s, claims.iter().filter(|c| c.family == families[0]));
    let pooled: Vec<&Claim> = claims
        .iter()
        .filter(|c| c.family == POOLED_FAMILY)
        .collect();
    if !pooled.is_empty() {
        let _ = writeln!(
            s,
            "The same CVaR claims on the paper's own estimand, the pooled CVaR10 (every seed's \
             test returns together): the difference of the two sides' pooled CVaR10 with a 90% \
             percentile interval and one-sided p-values from a paired bootstrap over evaluation \
             seeds ({} resamples first, up to {} where a p-value is near the level; both \
             pooled CVaRs recomputed on each), Holm over these claims and their contraries.\n",
            POOLED_LEVELS[0],
            POOLED_LEVELS[POOLED_LEVELS.len() - 1]
        );
        claims_table(s, pooled.into_iter());
    }
    let equivalences: Vec<&Claim> = claims
        .iter()
        .filter(|c| c.family.starts_with("equivalence:"))
        .collect();
    if let Some(first) = equivalences.first() {
        let _ = writeln!(s, "## Statements of equivalence\n");
        let _ = writeln!(
            s,
            "Family \"{}\": what the summary would otherwise say in words, each a claim of no \
             difference within the margin (supported only when the 90% interval lies inside \
             it).\n",
            first.family
        );
        claims_table(s, equivalences.into_iter());
    }
    let _ = writeln!(s, "## Claims at every β\n");
    let _ = writeln!(
        s,
        "Per environment and learner, each β of Figs 3 and 4 against the learner's own neutral \
         learner and against the value-scale control (the neutral learner with rewards × |β|, \
         whose critic targets have the size of the exponential critic's): a speed-up that the \
         control matches is value scale, not risk sensitivity. Cells: difference [90% CI] | p | \
         verdict | Holm verdict.\n"
    );
    for f in families.iter().filter(|f| f.contains("every β")) {
        let _ = writeln!(s, "### {f}\n");
        let _ = writeln!(
            s,
            "| β | claim | vs own neutral: difference | p | verdict | Holm | vs value-scale control: difference | p | verdict | Holm |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        let of: Vec<&Claim> = claims.iter().filter(|c| c.family == *f).collect();
        for pair in of.chunks(2) {
            let _ = writeln!(
                s,
                "| {:+} | {} | {} | {} |",
                pair[0].beta,
                pair[0].metric,
                claim_cells(pair[0]),
                pair.get(1).map_or("-".into(), |c| claim_cells(c))
            );
        }
        let _ = writeln!(s);
    }
    for f in families.iter().filter(|f| f.starts_with("controls")) {
        let _ = writeln!(s, "## {f}\n");
        let _ = writeln!(
            s,
            "Whether the `terminal` departure (V̄(terminal) = 0) acts as a failure penalty: a \
             neutral learner with V(terminal) = −K (`--terminal-value`, reported returns \
             unchanged); and what the published code's γ^t weights and stopping rule do to its \
             neutral learner.\n"
        );
        let _ = writeln!(
            s,
            "| claim | comparison | difference [90% interval] | p | verdict | Holm |\n|---|---|---|---|---|---|"
        );
        for c in claims.iter().filter(|c| c.family == *f) {
            let _ = writeln!(s, "| {} | {} | {} |", c.claim, c.comparison, claim_cells(c));
        }
        let _ = writeln!(s);
    }
}

/// The chosen agents under perturbed physics.
fn perturbations(s: &mut String, perturbs: &[PerturbResult]) {
    if !perturbs.is_empty() {
        let _ = writeln!(s, "\n## Perturbed physics\n");
        let _ = writeln!(
            s,
            "Test mean (CVaR10) over seeds of the chosen agents of Figs 1 and 4. `length`: the pole's length with `polemass_length` = masspole·length (physically consistent); `length-only`: the authors' perturbation, `polemass_length` left at 0.05.\n"
        );
        for r in perturbs {
            let _ = writeln!(
                s,
                "- {} {} under {}: {}",
                r.preset.name(),
                r.label,
                r.kind,
                r.points
                    .iter()
                    .map(|q| format!("{}: {:.1} ({:.1})", q.value, q.mean.mean, q.cvar10.mean))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
}

/// The list of plots.
fn plots(s: &mut String, figures: &[(String, String)]) {
    let _ = writeln!(s, "\n## Plots\n");
    for (stem, caption) in figures {
        let _ = writeln!(
            s,
            "- {caption}: [{stem}.svg]({stem}.svg), [{stem}.png]({stem}.png)"
        );
    }
}

/// The machine, in words: CPU model, cores, memory (Linux), OS and architecture (the report's
/// "Time and machine" section, and the golden runs' failure message).
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or("unknown memory".into(), |kb| {
            format!("{:.0} GiB", kb / 1024.0 / 1024.0)
        });
    format!(
        "{cpu}, {cores} logical CPUs, {mem}, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}
