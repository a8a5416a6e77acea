//! The chosen agents of Figs 1 and 4 under perturbed physics, across seeds (the tests are the
//! evaluation stage's, [`crate::experiment::perturb`]).

use super::analysis::*;
use crate::error::CliError;
use crate::experiment::Preset;
use crate::experiment::merge::*;
use crate::experiment::perturb::{is_tested, perturbations};
use crate::run_files::PerturbFile;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Test results under one perturbed constant.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PerturbPoint {
    /// Value of the constant.
    pub value: f64,
    /// Test mean return across seeds.
    pub mean: AcrossSeeds,
    /// Test CVaR10 across seeds.
    pub cvar10: AcrossSeeds,
}

/// One configuration tested under one kind of perturbation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PerturbResult {
    /// Preset.
    pub preset: Preset,
    /// Configuration label.
    pub label: String,
    /// What is changed: `length` (consistent: `polemass_length` follows), `length-only` (the
    /// authors' way: `polemass_length` stays 0.05) or `link_length_1`.
    pub kind: String,
    /// The points.
    pub points: Vec<PerturbPoint>,
}

/// The results of the chosen agents of Figs 1 and 4 under every perturbation, from their
/// populations' `perturb.json` (the evaluation stage's tests).
pub(crate) fn perturb_results(
    m: &Merged,
    configs: &[ConfigResult],
) -> Result<Vec<PerturbResult>, CliError> {
    let chosen: Vec<&ConfigResult> = configs.iter().filter(|c| is_tested(c.preset)).collect();
    // (config, kind, value bits) -> per seed: (seed, mean, CVaR10)
    type Point = (usize, String, u64);
    let mut results: HashMap<Point, Vec<(u64, f64, f64)>> = HashMap::new();
    for (ci, c) in chosen.iter().enumerate() {
        for &i in &c.agents {
            let a = &m.agents[i];
            for t in &a.perturbed {
                results
                    .entry((ci, t.kind.clone(), t.value.to_bits()))
                    .or_default()
                    .push((a.job.seed, t.mean, t.cvar10));
            }
        }
    }
    let untested = |c: &ConfigResult| {
        CliError::bad_run(
            &m.agents[c.agents[0]].pop_dir,
            format!(
                "{} {}: its agents have no tests under perturbed physics ({}); re-run \
                 `rs-train experiment … --stage eval` for this directory (same flags) to test them",
                c.preset.name(),
                c.label,
                PerturbFile::NAME
            ),
        )
    };
    let mut out = Vec::new();
    for (ci, c) in chosen.iter().enumerate() {
        for (kind, values) in perturbations(c.env) {
            let points = values
                .iter()
                .map(|&v| {
                    // In seed order, whichever populations the seeds trained in (the
                    // bootstrap resamples by position).
                    let mut r = results
                        .get(&(ci, kind.to_string(), v.to_bits()))
                        .filter(|r| r.len() == c.agents.len())
                        .cloned()
                        .ok_or_else(|| untested(c))?;
                    r.sort_by_key(|x| x.0);
                    let means: Vec<f64> = r.iter().map(|x| x.1).collect();
                    let cvars: Vec<f64> = r.iter().map(|x| x.2).collect();
                    Ok(PerturbPoint {
                        value: v,
                        mean: across(&means, 0xBEEF ^ ci as u64),
                        cvar10: across(&cvars, 0xBEEF ^ ci as u64),
                    })
                })
                .collect::<Result<_, CliError>>()?;
            out.push(PerturbResult {
                preset: c.preset,
                label: c.label.clone(),
                kind: kind.to_string(),
                points,
            });
        }
    }
    Ok(out)
}
