//! `report.md`'s tables of configurations: each one's rate and test statistics, the rate grid
//! with every rate's tuning score, the per-seed numbers of both seed sets, the learning curves.

use super::*;

/// Every configuration, the rate grid, per-seed numbers and learning curves.
pub(super) fn configurations(
    s: &mut String,
    p: &crate::experiment::Plan,
    configs: &[ConfigResult],
) {
    let _ = writeln!(s, "## Configurations\n");
    let _ = writeln!(
        s,
        "Every configuration at its chosen learning rate, on the evaluation seeds. Returns: mean over seeds [90% bootstrap CI]; IQM in parentheses.\n"
    );
    let _ = writeln!(
        s,
        "| preset | configuration | episodes | lr | train, all episodes | train, last 10% | test mean | test CVaR10 | test VaR10 | pooled CVaR10 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for c in configs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:e} | {} | {} ({}) | {} ({}) | {} ({}) | {} | {:.2} |",
            c.preset.name(),
            c.label,
            c.episodes,
            c.lr,
            stat(&c.train_mean),
            stat(&c.train_last),
            f2(c.train_last.iqm),
            stat(&c.test_mean),
            f2(c.test_mean.iqm),
            stat(&c.test_cvar10),
            f2(c.test_cvar10.iqm),
            stat(&c.test_var10),
            c.pooled_cvar10
        );
    }
    rate_grid(s, p, configs);
    per_seed(s, configs);
    learning_curves(s, configs);
}

/// The learning-rate grid: the criterion per rate, the edges, the diverged rates.
fn rate_grid(s: &mut String, p: &crate::experiment::Plan, configs: &[ConfigResult]) {
    let _ = writeln!(s, "\n### Learning-rate grid\n");
    let _ = writeln!(
        s,
        "Mean over the tuning seeds of the mean training return over all episodes (the rate rule's criterion), per rate (the chosen one in bold; a configuration that takes another's rate names it).\n"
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
        if c.lr_scores.is_empty() {
            let _ = writeln!(
                s,
                "| {} | {} | the rate of {} ({:e}) |",
                c.preset.name(),
                c.label,
                c.tuned_by,
                c.lr
            );
            continue;
        }
        let cells: Vec<String> = p
            .lrs
            .iter()
            .map(|lr| match c.lr_scores.iter().find(|(l, _)| l == lr) {
                Some((_, v)) if *lr == c.lr => format!("**{v:.2}**"),
                Some((_, v)) => format!("{v:.2}"),
                // every rate of the grid is scored unless a tuning seed diverged there
                None => "diverged".into(),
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
    // A rate at an edge of the grid may be held below the configuration's best.
    let (lo, hi) = p
        .lrs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &l| {
            (a.min(l), b.max(l))
        });
    let edge: Vec<String> = configs
        .iter()
        .filter(|c| !c.lr_scores.is_empty() && p.lrs.len() > 1 && (c.lr == lo || c.lr == hi))
        .map(|c| format!("{} {} ({:e})", c.preset.name(), c.label, c.lr))
        .collect();
    let tuned = configs.iter().filter(|c| !c.lr_scores.is_empty()).count();
    let _ = writeln!(
        s,
        "\n{} of {tuned} tuned configurations chose a rate at an edge of the grid, where their \
         best may lie beyond it{}{}",
        edge.len(),
        if edge.is_empty() { "." } else { ": " },
        edge.join("; ")
    );
    let diverged: Vec<String> = configs
        .iter()
        .filter(|c| !c.diverged_rates.is_empty())
        .map(|c| {
            let rates: Vec<String> = c.diverged_rates.iter().map(|l| format!("{l:e}")).collect();
            format!("{} {} ({})", c.preset.name(), c.label, rates.join(", "))
        })
        .collect();
    if !diverged.is_empty() {
        let _ = writeln!(
            s,
            "\nAt some rate, a tuning seed's loss of {} configurations became non-finite; the \
             rate rule does not choose such a rate (the population's `diverged.json` names the \
             seed and the step): {}.",
            diverged.len(),
            diverged.join("; ")
        );
    }
}

/// Each configuration's seeds: tuning seeds at the chosen rate, and evaluation seeds.
fn per_seed(s: &mut String, configs: &[ConfigResult]) {
    let _ = writeln!(s, "\n### Per seed\n");
    let _ = writeln!(
        s,
        "| preset | configuration | tuning seeds at the chosen rate: training mean / last 10% | evaluation seeds: training mean / test mean / test CVaR10 |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for c in configs {
        let tuning: Vec<String> = c
            .tune_per_seed
            .iter()
            .map(|(seed, tr, last)| format!("{seed}: {tr:.1} / {last:.1}"))
            .collect();
        let cells: Vec<String> = c
            .per_seed
            .iter()
            .map(|(seed, tr, te, cv)| format!("{seed}: {tr:.1} / {te:.1} / {cv:.1}"))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            c.preset.name(),
            c.label,
            if tuning.is_empty() {
                "-".to_string()
            } else {
                tuning.join("; ")
            },
            cells.join("; ")
        );
    }
}

/// The learning curves as numbers.
fn learning_curves(s: &mut String, configs: &[ConfigResult]) {
    let _ = writeln!(s, "\n### Learning curves\n");
    let _ = writeln!(
        s,
        "Mean over evaluation seeds of the 10-episode average training return at every tenth of \
         training (the plots have every block).\n"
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
}
