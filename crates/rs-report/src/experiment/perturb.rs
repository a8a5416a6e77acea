//! The perturbation grid: which agents the evaluation stage tests under perturbed physics
//! (those of Figs 1 and 4), and which physical constants at which values. The tests themselves
//! run in rs-train's `experiment::stages` and land in each population's `perturb.json`
//! ([`crate::run_files::PerturbFile`]).

use crate::experiment::Preset;
use rs_envs::{EnvKind, EnvSpec};

/// The perturbations of an environment: (kind, values). Cart-Pole: the pole's `length`
/// (consistent: `polemass_length` follows) and `length-only` (the authors' way:
/// `polemass_length` stays 0.05), 0.2 … 0.8; Acrobot: `link_length_1`, 0.7 … 1.3.
pub fn perturbations(env: EnvKind) -> Vec<(&'static str, Vec<f64>)> {
    let grid = |a: f64, n: usize| {
        (0..n)
            .map(|i| ((a + 0.1 * i as f64) * 10.0).round() / 10.0)
            .collect()
    };
    match env {
        EnvKind::Cartpole => vec![("length", grid(0.2, 7)), ("length-only", grid(0.2, 7))],
        EnvKind::Acrobot => vec![("link_length_1", grid(0.7, 7))],
    }
}

/// `base` with one perturbation applied.
pub fn perturbed(base: &EnvSpec, kind: &str, value: f64) -> EnvSpec {
    let mut e = base.clone();
    let set = |e: &mut EnvSpec, n: &str, v: f64| {
        e.set_param(n, v)
            .expect("the perturbation grid holds physical values")
    };
    match kind {
        "length" => set(&mut e, "length", value),
        "length-only" => {
            set(&mut e, "length", value);
            set(&mut e, "polemass_length", 0.05);
        }
        other => set(&mut e, other, value),
    }
    e
}

/// Whether a preset's evaluation agents are tested under perturbations (Figs 1 and 4).
pub fn is_tested(preset: Preset) -> bool {
    matches!(preset, Preset::Fig1 | Preset::Fig4)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perturbation_grids() {
        let cp = perturbations(EnvKind::Cartpole);
        assert_eq!(cp[0].1, vec![0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]);
        let base = EnvSpec::paper_cartpole();
        let pml = |e: EnvSpec| match e {
            EnvSpec::Cartpole(c) => (c.length, c.polemass_length()),
            EnvSpec::Acrobot(_) => unreachable!(),
        };
        // at the nominal length both kinds are the training physics
        assert_eq!(pml(perturbed(&base, "length", 0.5)), (0.5, 0.05));
        assert_eq!(pml(perturbed(&base, "length-only", 0.5)), (0.5, 0.05));
        // a consistent longer pole is heavier at its centre of mass; the authors' is not
        assert_eq!(pml(perturbed(&base, "length", 0.8)), (0.8, 0.1 * 0.8));
        assert_eq!(pml(perturbed(&base, "length-only", 0.8)), (0.8, 0.05));
        let ac = perturbations(EnvKind::Acrobot);
        assert_eq!(ac[0].1, vec![0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]);
    }
}
