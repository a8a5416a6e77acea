//! The report's plots: learning curves, test bars, CVaR against β, perturbation curves.

use super::analysis::*;
use super::perturb::*;
use super::plots::{self, Bar, LineChart, Series};
use crate::experiment::Preset;
use rs_agent::EnvKind;
use std::path::Path;

/// Draw every plot; returns (file stem, caption) of each.
pub(crate) fn draw(
    out: &Path,
    configs: &[ConfigResult],
    perturbs: &[PerturbResult],
) -> anyhow::Result<Vec<(String, String)>> {
    let mut figures = Vec::new();
    let mut presets: Vec<Preset> = configs.iter().map(|c| c.preset).collect();
    presets.dedup();
    for &preset in &presets {
        let of: Vec<&ConfigResult> = configs.iter().filter(|c| c.preset == preset).collect();
        let envs: Vec<EnvKind> = {
            let mut e: Vec<EnvKind> = of.iter().map(|c| c.env).collect();
            e.dedup();
            e
        };
        for env in envs {
            let cs: Vec<&&ConfigResult> = of.iter().filter(|c| c.env == env).collect();
            let env_name = match env {
                EnvKind::Cartpole => "Cart-Pole",
                EnvKind::Acrobot => "Acrobot",
            };
            let suffix = if preset == Preset::Ablation {
                format!("-{}", env_name.to_lowercase().replace('-', ""))
            } else {
                String::new()
            };
            let stem = format!("{}-learning{suffix}", preset.name());
            plots::line_chart(
                out,
                &stem,
                &LineChart {
                    title: format!(
                        "{} {env_name}: training return (10-episode average), mean of {} seeds, 90% band",
                        preset.name(),
                        cs[0].per_seed.len()
                    ),
                    x_label: "episode".into(),
                    y_label: "return".into(),
                    series: cs
                        .iter()
                        .map(|c| Series {
                            label: format!("{} (lr {:e})", c.label, c.lr),
                            points: c.curve.clone(),
                        })
                        .collect(),
                },
            )?;
            figures.push((
                stem,
                format!("{} {env_name}: learning curves", preset.name()),
            ));
            let stem = format!("{}-test{suffix}", preset.name());
            plots::bar_chart(
                out,
                &stem,
                &format!(
                    "{} {env_name}: test mean and CVaR10 over seeds (90% bootstrap intervals)",
                    preset.name()
                ),
                "return",
                &cs.iter()
                    .map(|c| Bar {
                        label: c.label.clone(),
                        values: vec![
                            ("mean".into(), c.test_mean.mean, c.test_mean.ci90),
                            ("CVaR10".into(), c.test_cvar10.mean, c.test_cvar10.ci90),
                        ],
                    })
                    .collect::<Vec<_>>(),
            )?;
            figures.push((
                stem,
                format!("{} {env_name}: test mean and CVaR10", preset.name()),
            ));
        }
    }
    let fig3: Vec<&ConfigResult> = configs
        .iter()
        .filter(|c| c.preset == Preset::Fig3)
        .collect();
    if !fig3.is_empty() {
        let mut pts: Vec<&ConfigResult> = fig3.clone();
        pts.sort_by(|a, b| a.beta.total_cmp(&b.beta));
        let line = |f: &dyn Fn(&ConfigResult) -> AcrossSeeds| -> Vec<(f64, f64, f64, f64)> {
            pts.iter()
                .map(|c| {
                    let s = f(c);
                    (c.beta, s.mean, s.ci90.0, s.ci90.1)
                })
                .collect()
        };
        plots::line_chart(
            out,
            "fig3-cvar-beta",
            &LineChart {
                title: "fig3 Cart-Pole: test CVaR10 and mean against β (90% bootstrap intervals)"
                    .into(),
                x_label: "β".into(),
                y_label: "return".into(),
                series: vec![
                    Series {
                        label: "CVaR10".into(),
                        points: line(&|c| c.test_cvar10),
                    },
                    Series {
                        label: "mean".into(),
                        points: line(&|c| c.test_mean),
                    },
                ],
            },
        )?;
        figures.push(("fig3-cvar-beta".into(), "fig3: CVaR10 against β".into()));
    }
    let mut kinds: Vec<(Preset, String)> = perturbs
        .iter()
        .map(|p| (p.preset, p.kind.clone()))
        .collect();
    kinds.dedup();
    for (preset, kind) in kinds {
        let rs: Vec<&PerturbResult> = perturbs
            .iter()
            .filter(|p| p.preset == preset && p.kind == kind)
            .collect();
        let stem = format!("{}-perturb-{kind}", preset.name());
        let what = match kind.as_str() {
            "length" => "pole length (physically consistent: polemass_length follows)",
            "length-only" => "pole length only (the authors' way: polemass_length stays 0.05)",
            _ => "link_length_1",
        };
        plots::line_chart(
            out,
            &stem,
            &LineChart {
                title: format!(
                    "{}: test return against {what}, mean over seeds",
                    preset.name()
                ),
                x_label: kind.clone(),
                y_label: "test mean return".into(),
                series: rs
                    .iter()
                    .map(|p| Series {
                        label: p.label.clone(),
                        points: p
                            .points
                            .iter()
                            .map(|q| (q.value, q.mean.mean, q.mean.ci90.0, q.mean.ci90.1))
                            .collect(),
                    })
                    .collect(),
            },
        )?;
        figures.push((
            stem,
            format!("{}: test return against {what}", preset.name()),
        ));
    }
    Ok(figures)
}
