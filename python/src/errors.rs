//! Python exceptions. Bad input (the CLI's exit status 2: a scenario, log, calibration or
//! stiffness file, or an argument that cannot be used) raises [`InputError`], a `ValueError`;
//! a run that fails at run time (the CLI's exit status 1) raises [`ReachError`], a
//! `RuntimeError`. The message is the CLI's text (file, field or line, and the problem).

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    reach,
    InputError,
    PyValueError,
    "Bad input: a scenario, log, calibration or stiffness file, or an argument that cannot be used. The message names the file, the field or line, and the problem (the `reach` command's text)."
);
create_exception!(
    reach,
    ReachError,
    PyRuntimeError,
    "A run that failed at run time (the `reach` command's exit status 1), e.g. a filter failing beyond its recovery."
);

/// Bad input, with the CLI's message.
pub fn input(e: impl std::fmt::Display) -> PyErr {
    InputError::new_err(e.to_string())
}

/// A run-time failure, with the CLI's message.
pub fn runtime(e: impl std::fmt::Display) -> PyErr {
    ReachError::new_err(e.to_string())
}
