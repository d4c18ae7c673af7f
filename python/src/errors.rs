//! Python exceptions. Bad input (the CLI's exit status 2: a scenario, log, calibration or
//! stiffness file, or an argument that cannot be used) raises [`InputError`], a `ValueError`;
//! a run that fails at run time (the CLI's exit status 1) raises [`ReachError`], a
//! `RuntimeError`. The message is the CLI's text (file, field or line, and the problem).
//!
//! An argument of the wrong type (a str for the number `t`, None for the flag `truth_only`, a
//! float for the count `steps_per_sample`, an int for a path) raises `InputTypeError`
//! ([`input_type`]), a subclass of both `InputError` and the built-in `TypeError`, with the
//! argument, the type it needs and the type it got in the message itself
//! (`t: expected a real number, got str`). Both bases because both are right: it is bad input
//! like every other refusal of the package (`except reach.InputError` catches it), and it is
//! the error Python raises for a wrong type (`except TypeError` catches it too, as it caught
//! pyo3's own error before); pyo3's plain `TypeError` named the argument only in a note, which
//! a log line or `str(e)` does not show. numpy's `AxisError` (a `ValueError` and an
//! `IndexError`) is the precedent.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyType};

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

const INPUT_TYPE_ERROR_DOC: &str = "An argument of the wrong type (a str where a number is \
    needed, None for a flag, a float for a count). Both a reach.InputError and a TypeError; \
    the message names the argument, the type it needs and the type it got, e.g. \
    `t: expected a real number, got str`.";

static INPUT_TYPE_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The `reach.InputTypeError` class. `create_exception!` takes a single base, so the class is
/// made the way Python's `class InputTypeError(InputError, TypeError)` makes it.
pub fn input_type_error(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    INPUT_TYPE_ERROR
        .get_or_try_init(py, || {
            let ns = PyDict::new(py);
            ns.set_item("__module__", "reach")?;
            ns.set_item("__doc__", INPUT_TYPE_ERROR_DOC)?;
            let bases = (py.get_type::<InputError>(), py.get_type::<PyTypeError>());
            let ty = py
                .get_type::<PyType>()
                .call1(("InputTypeError", bases, ns))?
                .cast_into::<PyType>()?;
            Ok::<_, PyErr>(ty.unbind())
        })
        .map(|t| t.bind(py))
}

/// Bad input, with the CLI's message.
pub fn input(e: impl std::fmt::Display) -> PyErr {
    InputError::new_err(e.to_string())
}

/// A run-time failure, with the CLI's message.
pub fn runtime(e: impl std::fmt::Display) -> PyErr {
    ReachError::new_err(e.to_string())
}

/// Argument `name` of the wrong type: `{name}: expected {expected}, got {type of obj}`.
pub fn input_type(name: &str, expected: &str, obj: &Bound<'_, PyAny>) -> PyErr {
    let py = obj.py();
    let msg = format!("{name}: expected {expected}, got {}", type_name(obj));
    match input_type_error(py) {
        Ok(ty) => PyErr::from_type(ty.clone(), msg),
        Err(e) => e,
    }
}

/// The name of `obj`'s type as Python prints it (`str`, `NoneType`, `float64`).
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}
