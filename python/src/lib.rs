//! `exptd._exptd`, the Rust half of the Python package `exptd` (python/exptd holds the
//! Python half: the Gymnasium classes, their registration, `train`, `load`).
//!
//! - [`envs::NativeEnv`], [`vector::NativeVectorEnv`]: rs-envs' Cart-Pole and Acrobot, one or
//!   many, stepped without a Python call per environment;
//! - [`training`]: `rs-train`'s own `train` command (the same run directory, the same bits),
//!   interruptible by Ctrl-C; the learners on Python environments ([`pyenv::PyEnv`]);
//!   [`policy::Policy`], a saved or just-trained population's actor for `predict` and
//!   `evaluate`;
//! - pictures of states ([`envs::NativeEnv::render`]).
//!
//! Every error is a Python exception: `ValueError` for what the caller gave, `RuntimeError`
//! for a run that could not be read or written, the Python environment's own exception where
//! it raised one, `KeyboardInterrupt` after a run stopped by Ctrl-C wrote its checkpoint.

use pyo3::prelude::*;

mod envs;
mod errors;
mod policy;
mod pyenv;
mod training;
mod vector;

/// The extension module.
#[pymodule]
fn _exptd(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<envs::NativeEnv>()?;
    m.add_class::<vector::NativeVectorEnv>()?;
    m.add_class::<policy::Policy>()?;
    m.add_function(wrap_pyfunction!(training::train_cli, m)?)?;
    m.add_function(wrap_pyfunction!(training::train_python, m)?)?;
    m.add_function(wrap_pyfunction!(policy::load_policy, m)?)?;
    m.add_function(wrap_pyfunction!(envs::param_names, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
