//! The report's plots: learning curves, test bars, CVaR against β (categorical axis, every
//! seed drawn), forest plots of the claims, perturbation curves.

use super::analysis::*;
use super::claims::{Claim, MARGIN_FRACTION};
use super::perturb::*;
use super::plots::{self, Bar, CategoryChart, CategorySeries, ForestRow, LineChart, Series};
use crate::experiment::Preset;
use rs_envs::EnvKind;
use std::path::Path;

/// Draw every plot; returns (file stem, caption) of each.
pub(crate) fn draw(
    out: &Path,
    configs: &[ConfigResult],
    perturbs: &[PerturbResult],
    claims: &[Claim],
) -> anyhow::Result<Vec<(String, String)>> {
    let mut figures = Vec::new();
    preset_figures(out, configs, &mut figures)?;
    cvar_beta_figures(out, configs, &mut figures)?;
    forest_figures(out, claims, &mut figures)?;
    perturbation_figures(out, perturbs, &mut figures)?;
    Ok(figures)
}

/// Per preset and environment: the learning curves (per group) and the test bars.
fn preset_figures(
    out: &Path,
    configs: &[ConfigResult],
    figures: &mut Vec<(String, String)>,
) -> anyhow::Result<()> {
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
            let groups = groups_of(preset, env_name, &cs);
            for (group, members) in groups {
                let stem = format!("{}-learning{suffix}{group}", preset.name());
                plots::line_chart(
                    out,
                    &stem,
                    &LineChart {
                        title: format!(
                            "{} {env_name}{group}: training return (10-episode average), mean of {} seeds, 90% t band",
                            preset.name(),
                            members[0].per_seed.len()
                        ),
                        x_label: "episode".into(),
                        y_label: "return".into(),
                        series: members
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
                    format!("{} {env_name}{group}: learning curves", preset.name()),
                ));
            }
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
    Ok(())
}

/// A preset's configurations of one environment in the groups its learning curves are drawn
/// in (suffix, members): the ablation's in groups a reader can tell apart (each learner at
/// every β, and the controls with the single departures), any other preset's in one.
fn groups_of<'a>(
    preset: Preset,
    env_name: &str,
    cs: &[&&'a ConfigResult],
) -> Vec<(String, Vec<&'a ConfigResult>)> {
    if preset == Preset::Ablation {
        let env_id = env_name.to_lowercase().replace('-', "");
        let mut g: Vec<(String, Vec<&ConfigResult>)> = ["default", "linear", "authors"]
            .iter()
            .map(|l| {
                let prefix = format!("{env_id}-{l}-");
                (
                    format!("-{l}"),
                    cs.iter()
                        .filter(|c| c.label.starts_with(&prefix))
                        .map(|c| **c)
                        .collect(),
                )
            })
            .collect();
        let rest: Vec<&ConfigResult> = cs
            .iter()
            .filter(|c| !g.iter().any(|(_, v)| v.iter().any(|x| x.label == c.label)))
            .map(|c| **c)
            .collect();
        g.push(("-controls".into(), rest));
        g.into_iter().filter(|(_, v)| !v.is_empty()).collect()
    } else {
        vec![(String::new(), cs.iter().map(|c| **c).collect())]
    }
}

/// CVaR10 against β on a categorical axis: per learner, a marker with its interval at every β
/// and each evaluation seed's value.
fn cvar_beta_figures(
    out: &Path,
    configs: &[ConfigResult],
    figures: &mut Vec<(String, String)>,
) -> anyhow::Result<()> {
    for (fig, env_id, env_name) in [
        (Preset::Fig3, "cartpole", "Cart-Pole"),
        (Preset::Fig4, "acrobot", "Acrobot"),
    ] {
        let mut betas: Vec<f64> = configs
            .iter()
            .filter(|c| c.preset == fig)
            .map(|c| c.beta)
            .collect();
        if betas.is_empty() {
            continue;
        }
        betas.sort_by(f64::total_cmp);
        let find = |preset: Preset, label: String| {
            configs
                .iter()
                .find(|c| c.preset == preset && c.label == label)
        };
        let series: Vec<CategorySeries> = ["default", "linear", "authors"]
            .iter()
            .filter_map(|&learner| {
                let values: Option<Vec<_>> = betas
                    .iter()
                    .map(|&b| {
                        let c = match learner {
                            "default" => find(fig, format!("b{b}")),
                            "linear" if b == 0.0 => find(fig, "b0".into()),
                            _ => find(Preset::Ablation, format!("{env_id}-{learner}-b{b}")),
                        }?;
                        let s = c.test_cvar10;
                        Some((
                            s.mean,
                            s.ci90.0,
                            s.ci90.1,
                            c.per_seed.iter().map(|p| p.3).collect(),
                        ))
                    })
                    .collect();
                values.map(|values| CategorySeries {
                    label: learner.to_string(),
                    values,
                })
            })
            .collect();
        let stem = format!("{}-cvar-beta", fig.name());
        plots::category_chart(
            out,
            &stem,
            &CategoryChart {
                title: format!(
                    "{env_name}: test CVaR10 against β, per learner (mean over seeds, 90% bootstrap interval, each seed a dot)"
                ),
                x_label: "β (categorical)".into(),
                y_label: "test CVaR10".into(),
                categories: betas.iter().map(|b| format!("{b}")).collect(),
                series,
                spread: 0.25,
            },
        )?;
        figures.push((stem, format!("{env_name}: CVaR10 against β, per learner")));
    }
    Ok(())
}

/// A forest plot per claims family.
fn forest_figures(
    out: &Path,
    claims: &[Claim],
    figures: &mut Vec<(String, String)>,
) -> anyhow::Result<()> {
    let mut families: Vec<&str> = claims.iter().map(|c| c.family.as_str()).collect();
    families.dedup();
    for (fi, family) in families.iter().enumerate() {
        let of: Vec<&Claim> = claims
            .iter()
            .filter(|c| c.family == *family && c.difference.is_some())
            .collect();
        if of.is_empty() {
            continue;
        }
        let mut groups: Vec<String> = of.iter().map(|c| c.baseline.clone()).collect();
        groups.sort();
        groups.dedup();
        let rows: Vec<ForestRow> = of
            .iter()
            .map(|c| {
                let d = c.difference.expect("filtered");
                ForestRow {
                    label: if family.contains("every β") {
                        let metric = c
                            .metric
                            .replace("mean training return over all episodes", "training mean");
                        format!("β {:+} {metric} vs {}", c.beta, c.baseline)
                    } else {
                        c.claim.chars().take(70).collect()
                    },
                    estimate: d.mean,
                    interval: d.ci90,
                    group: groups.iter().position(|g| *g == c.baseline).unwrap_or(0),
                }
            })
            .collect();
        let stem = format!("claims-{fi}");
        let margin = of.iter().find_map(|c| c.margin);
        plots::forest_plot(
            out,
            &stem,
            &format!("{family}: paired differences, 90% Student-t intervals"),
            "difference (a − b), return units",
            &rows,
            &groups,
            margin,
        )?;
        figures.push((
            stem,
            format!(
                "claims, {family}: forest plot{}",
                if margin.is_some() {
                    format!(
                        " (grey lines: the equivalence margin, {:.0}% of the return range)",
                        MARGIN_FRACTION * 100.0
                    )
                } else {
                    String::new()
                }
            ),
        ));
    }
    Ok(())
}

/// Per perturbation: test return against the changed constant.
fn perturbation_figures(
    out: &Path,
    perturbs: &[PerturbResult],
    figures: &mut Vec<(String, String)>,
) -> anyhow::Result<()> {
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
    Ok(())
}
