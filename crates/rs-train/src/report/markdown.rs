//! `report.md`: rules, claims, tables, seeds, rates, time and machine.

use super::analysis::*;
use super::claims::*;
use super::merge::*;
use super::options::ReportOptions;
use super::perturb::*;
use crate::experiment::Preset;
use crate::stats::{self};
use std::fmt::Write as _;

pub(crate) fn f2(x: f64) -> String {
    format!("{x:.2}")
}

pub(crate) fn stat(s: &AcrossSeeds) -> String {
    format!("{:.2} [{:.2}, {:.2}]", s.mean, s.ci90.0, s.ci90.1)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn markdown(
    m: &Merged,
    configs: &[ConfigResult],
    perturbs: &[PerturbResult],
    claims: &[Claim],
    figures: &[(String, String)],
    report_seconds: f64,
    opts: &ReportOptions,
) -> String {
    let mut s = String::new();
    let p = &m.plan;
    let _ = writeln!(s, "# exptd experiment report\n");
    let _ = writeln!(
        s,
        "Presets: {}. Seeds: {} ({}..{}). Learning-rate grid: {}. Test episodes per agent: {}; \
         under each perturbation: {}. Backend: {:?}. exptd {}. Shards merged: {}.\n",
        p.presets
            .iter()
            .map(|x| x.name())
            .collect::<Vec<_>>()
            .join(", "),
        p.seeds.len(),
        p.seeds.first().copied().unwrap_or(0),
        p.seeds.last().map_or(0, |x| x + 1),
        p.lrs
            .iter()
            .map(|l| format!("{l:e}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.eval_episodes,
        opts.perturb_episodes,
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
    let _ = writeln!(s, "## Time and machine\n");
    let _ = writeln!(
        s,
        "{} distinct agents ({} environment steps) trained in {:.0} s and tested in {:.0} s \
         (sum over populations of the last invocation of each: populations trained side by \
         side, by `--workers` threads or shards on other machines, add up), this report in \
         {:.0} s. Machine: {}.\n",
        m.agents.len(),
        m.env_steps,
        m.train_seconds,
        m.eval_seconds,
        report_seconds,
        machine()
    );
    // Which presets each population serves (a population trains every preset's copy of its
    // agents once).
    let index_of = m.index_by_key();
    let mut served: Vec<Vec<&str>> = vec![Vec::new(); m.agents.len()];
    for j in p.jobs() {
        let list = &mut served[index_of[&j.agent_key()]];
        if !list.contains(&j.setup.preset.name()) {
            list.push(j.setup.preset.name());
        }
    }
    let _ = writeln!(
        s,
        "| population | agents | presets served | env steps | train s | test s |\n|---|---|---|---|---|---|"
    );
    for pop in &m.populations {
        let mut presets: Vec<&str> = pop.jobs.iter().flat_map(|&j| served[j].clone()).collect();
        presets.sort_unstable();
        presets.dedup();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} | {:.0} |",
            pop.dir,
            pop.jobs.len(),
            presets.join(", "),
            pop.env_steps,
            pop.train_seconds,
            pop.eval_seconds
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "## Rules\n");
    let _ = writeln!(s, "- Learning rate: {LR_RULE}.");
    let _ = writeln!(
        s,
        "- Test statistics per seed from its {} test episodes (stochastic policy, resets from the test seed); CVaR10 is the Rockafellar–Uryasev estimator of the mean of the worst 10%.",
        p.eval_episodes
    );
    let _ = writeln!(
        s,
        "- Across seeds: mean with a 90% percentile-bootstrap interval ({} resamples) `mean [low, high]`, and the interquartile mean (IQM).",
        stats::BOOTSTRAP_RESAMPLES
    );
    let _ = writeln!(
        s,
        "- Learning curves: 10-episode averages, mean over seeds with a normal-approximation 90% band."
    );
    let _ = writeln!(
        s,
        "- Claims: the paired (same seed) difference; *supported* when its 90% bootstrap interval lies above 0 (for \"does not improve\": when it does not lie above 0), *contradicted* when it lies on the other side, *not shown* otherwise.\n"
    );

    let _ = writeln!(s, "## Claims of the paper\n");
    let _ = writeln!(
        s,
        "| claim | mathematics | comparison | difference [90% CI] | verdict |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in claims {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | **{}** |",
            c.claim,
            c.variant,
            c.comparison,
            c.difference.as_ref().map_or("-".into(), stat),
            c.verdict
        );
    }
    let _ = writeln!(s);

    let _ = writeln!(s, "## Configurations\n");
    let _ = writeln!(
        s,
        "Every configuration at its chosen learning rate. Returns: mean over seeds [90% bootstrap CI]; IQM in parentheses.\n"
    );
    let _ = writeln!(
        s,
        "| preset | configuration | episodes | lr | train, last 10% | test mean | test CVaR10 | test VaR10 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for c in configs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:e} | {} ({}) | {} ({}) | {} ({}) | {} |",
            c.preset.name(),
            c.label,
            c.episodes,
            c.lr,
            stat(&c.train_last),
            f2(c.train_last.iqm),
            stat(&c.test_mean),
            f2(c.test_mean.iqm),
            stat(&c.test_cvar10),
            f2(c.test_cvar10.iqm),
            stat(&c.test_var10)
        );
    }
    let _ = writeln!(s, "\n### Learning-rate grid\n");
    let _ = writeln!(
        s,
        "Mean over seeds of the last-10% training return, per rate (the chosen one in bold).\n"
    );
    let _ = writeln!(
        s,
        "| preset | configuration | {} |",
        p.lrs
            .iter()
            .map(|l| format!("{l:e}"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(p.lrs.len()));
    for c in configs {
        let cells: Vec<String> = c
            .lr_scores
            .iter()
            .map(|(lr, v)| {
                if *lr == c.lr {
                    format!("**{v:.2}**")
                } else {
                    format!("{v:.2}")
                }
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.preset.name(),
            c.label,
            cells.join(" | ")
        );
    }
    let _ = writeln!(s, "\n### Per seed\n");
    let _ = writeln!(
        s,
        "| preset | configuration | seed: training mean / test mean / test CVaR10 |"
    );
    let _ = writeln!(s, "|---|---|---|");
    for c in configs {
        let cells: Vec<String> = c
            .per_seed
            .iter()
            .map(|(seed, tr, te, cv)| format!("{seed}: {tr:.1} / {te:.1} / {cv:.1}"))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.preset.name(),
            c.label,
            cells.join("; ")
        );
    }
    let _ = writeln!(s, "\n### Learning curves\n");
    let _ = writeln!(
        s,
        "Mean over seeds of the 10-episode average training return at every tenth of training \
         (the plots have every block).\n"
    );
    let mut presets: Vec<Preset> = configs.iter().map(|c| c.preset).collect();
    presets.dedup();
    for preset in presets {
        let of: Vec<&ConfigResult> = configs.iter().filter(|c| c.preset == preset).collect();
        let mut marks: Vec<usize> = (1..=10)
            .map(|t| (of[0].curve.len() * t).div_ceil(10).max(1) - 1)
            .collect();
        marks.dedup();
        let _ = writeln!(
            s,
            "| {} | {} |",
            preset.name(),
            marks
                .iter()
                .map(|&i| format!("ep {}", of[0].curve[i].0))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(s, "|---|{}", "---|".repeat(marks.len()));
        for c in of {
            let _ = writeln!(
                s,
                "| {} | {} |",
                c.label,
                marks
                    .iter()
                    .map(|&i| format!("{:.1}", c.curve[i.min(c.curve.len() - 1)].1))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
        let _ = writeln!(s);
    }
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
    let _ = writeln!(s, "\n## Plots\n");
    for (stem, caption) in figures {
        let _ = writeln!(
            s,
            "- {caption}: [{stem}.svg]({stem}.svg), [{stem}.png]({stem}.png)"
        );
    }
    s
}

/// The machine, in words: CPU model, cores, memory (Linux), OS and architecture.
pub(crate) fn machine() -> String {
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
