//! Rust errors as Python exceptions.

use pyo3::PyErr;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use rs_train::CliError;

/// An environment's error: the caller gave something it cannot take.
pub fn env_error(e: rs_envs::EnvError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A value the caller gave that cannot be used.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// rs-train's error (with its context chain) as the exception a Python user expects: a usage
/// error is a `ValueError`, a stop by Ctrl-C a `KeyboardInterrupt` (the checkpoint is written;
/// the message says how to continue), anything else a `RuntimeError`.
pub fn cli_error(e: anyhow::Error) -> PyErr {
    let message = format!("{e:#}");
    match e.downcast_ref::<CliError>() {
        Some(CliError::Usage(_)) => PyValueError::new_err(message),
        Some(CliError::Interrupted { .. } | CliError::Stopped { .. }) => {
            PyKeyboardInterrupt::new_err(message)
        }
        _ => PyRuntimeError::new_err(message),
    }
}
