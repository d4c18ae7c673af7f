//! `reach._native`: the Rust extension behind the `reach` Python package. Every function here
//! drives the same code as the `reach` command (crate `reach_cli`): the same scenario parsing,
//! the same lab options, the same per-row path into [`reach::Estimator::push`], the same output
//! columns, so a Python user gets the CLI's numbers and the CLI's error messages.
//!
//! # Modules
//! | module | owns |
//! | --- | --- |
//! | [`errors`] | the Python exceptions and the mapping of the CLI's errors onto them |
//! | [`convert`] | scenario arguments (path, TOML text, dict, preset name) and JSON/column → Python |
//! | [`runs`] | `simulate` and `replay`: a whole run, its CSV columns as numpy arrays, its summary |
//! | [`estimator`] | `Estimator`: live samples pushed one by one, exactly as `reach stream` does |
//! | [`fish`] | `Fish`: the assrsim body stepped with the user's own torques |
//! | [`observability`] | `observability`: placements ranked by the Cramér–Rao bound, as `reach observability` |
// The doc comments here are the Python docstrings, in Python's notation (`dict[str, ...]`,
// `list[float]`), which rustdoc would read as links.
#![allow(rustdoc::broken_intra_doc_links)]

use pyo3::prelude::*;

pub mod convert;
pub mod errors;
pub mod estimator;
pub mod fish;
pub mod observability;
pub mod runs;

/// REACH: real-time estimator of actuator control and health for soft swimming robots.
///
/// `simulate` runs a scenario (truth, sensors, estimator); `Estimator` takes live samples;
/// `replay` runs a recorded trial log; `Fish` steps the simulated body with your torques.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ReachError", py.get_type::<errors::ReachError>())?;
    m.add("InputError", py.get_type::<errors::InputError>())?;
    m.add("InputTypeError", errors::input_type_error(py)?)?;
    m.add("__version__", reach_cli::report::VERSION)?;
    m.add_function(wrap_pyfunction!(runs::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(runs::replay, m)?)?;
    m.add_function(wrap_pyfunction!(convert::scenario_toml, m)?)?;
    m.add_function(wrap_pyfunction!(observability::observability, m)?)?;
    m.add_class::<runs::Run>()?;
    m.add_class::<estimator::Estimator>()?;
    m.add_class::<fish::Fish>()?;
    Ok(())
}
