//! `reach.observability`: sensor placements ranked by the Cramér–Rao bound on actuator health,
//! through the code of `reach observability` ([`reach_cli::ranking::analyse`]), so that a
//! placement study can be planned from Python with the command's numbers and messages.

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use reach::observability::ObservabilityError;
use reach_cli::observability::{self as ranking, ObservabilityOptions};

use crate::convert::{arg, int_arg, real_arg, require_reals, scenario_arg, vector_arg};
use crate::errors;

/// Rank sensor placements by the Cramér–Rao bound on each actuator's health, before any
/// filter is run, as `reach observability` does.
///
/// The sensitivity of every measurement to each actuator's health comes from central
/// differences through the truth simulator (2 n runs per sensor type for a fish of n
/// actuators); the Fisher information of a placement sums them over the window, weighted by the
/// sensors' noise. The bound is what no unbiased estimator can beat from those sensors.
///
/// Args:
///     scenario: as in `reach.simulate` (None: the embedded default).
///     sensor (str | None): "imu" or "bend"; None ranks both.
///     placements: "all" (every placement of 1..n sensors, up to 12 actuators), a str as
///         `--placements` takes it ("S14,S245"; "S1.2.13" on a fish of 10 or more actuators),
///         or a list of placements, each a list of 1-based actuators ([[1, 4], [2, 4, 5]]).
///     duration (float | None): the window's end (default: the scenario's `run.duration`). Units: s.
///     skip_s (float): the start-up transient left out of the information (default 1 s, as
///         `--skip-s`). Units: s.
///     delta (float): the finite-difference step of the health (default 0.05, as `--delta`).
///         Units: 1.
///     health (array-like | None): the operating health, one per actuator, where the
///         information is linearised (None: full health). Units: 1.
///
/// Returns:
///     list[dict]: one dict per placement, best (smallest worst bound) first within each
///     sensor type, the rows of `observability.csv`: `sensor` (str), `placement` (str, "S14"),
///     `actuators` (list[int]), `sd` (numpy.ndarray, the bound per actuator; inf where the
///     sensors cannot see it), `worst_sd` (float), `correlation` (numpy.ndarray of shape (n, n),
///     NaN where a bound is infinite), `condition` (float, of the information; inf when
///     singular) and `most_confused` ((a, b, correlation) with 1-based actuators, or None).
///
/// Raises:
///     reach.InputError: the scenario or an argument cannot be used (the message names it);
///         a wrong type is a reach.InputTypeError.
///     reach.ReachError: a simulation failed.
#[pyfunction]
#[pyo3(signature = (scenario=None, *, sensor=None, placements=None, duration=None, skip_s=1.0,
    delta=0.05, health=None))]
#[allow(clippy::too_many_arguments)]
pub fn observability<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    sensor: Option<&Bound<'py, PyAny>>,
    placements: Option<&Bound<'py, PyAny>>,
    duration: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = arg::skip_s)] skip_s: f64,
    #[pyo3(from_py_with = arg::delta)] delta: f64,
    health: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let sc = scenario_arg(scenario)?;
    let n = sc.n_actuators();
    let kinds = match sensor.filter(|s| !s.is_none()) {
        None => ObservabilityOptions::default().kinds,
        Some(s) if s.is_instance_of::<PyString>() => match s.extract::<String>()?.as_str() {
            "imu" => vec![assrsim::SensorKind::Imu],
            "bend" => vec![assrsim::SensorKind::Bend],
            other => {
                return Err(errors::input(format!(
                    "sensor: {other:?} is not \"imu\" or \"bend\" (None ranks both; a GPS has \
                     no placement)"
                )));
            }
        },
        Some(s) => return Err(errors::input_type("sensor", "\"imu\", \"bend\" or None", s)),
    };
    let placements = placements_arg(placements, n)?;
    let health = match health.filter(|h| !h.is_none()) {
        None => None,
        Some(h) => {
            require_reals("health", h)?;
            let v: Vec<f64> = vector_arg("health", h, "one real number per actuator")?;
            ranking::check_health_count(&v, n)
                .map_err(|e| errors::input(format!("health: {e}")))?;
            Some(v)
        }
    };
    let opts = ObservabilityOptions {
        kinds,
        placements,
        duration: duration
            .filter(|d| !d.is_none())
            .map(|d| real_arg("duration", d))
            .transpose()?,
        skip_s,
        delta,
        health,
    };
    if let Some(d) = opts.duration
        && let Some(e) = reach_cli::scenario::duration_override_problem(&sc, d)
    {
        return Err(errors::input(e.replacen("--duration", "duration", 1)));
    }
    let rows = py
        .detach(|| ranking::analyse(&sc, &opts, None))
        .map_err(|e| match e {
            // The library names its settings by these argument names.
            ObservabilityError::Config { field, message } => {
                errors::input(format!("{field}: {message}"))
            }
            e => errors::runtime(format!("{}: {e}", sc.source)),
        })?;
    let out = PyList::empty(py);
    for r in &rows {
        let d = PyDict::new(py);
        d.set_item(
            "sensor",
            match r.kind {
                assrsim::SensorKind::Imu => "imu",
                assrsim::SensorKind::Bend => "bend",
                assrsim::SensorKind::Gps => "gps",
            },
        )?;
        d.set_item("placement", r.label(n))?;
        d.set_item("actuators", r.actuators.clone())?;
        d.set_item("sd", PyArray1::from_slice(py, &r.bound.sd))?;
        d.set_item("worst_sd", r.bound.worst())?;
        d.set_item(
            "correlation",
            PyArray2::from_vec2(py, &r.bound.correlation)
                .map_err(|e| errors::runtime(format!("the correlation matrix: {e}")))?,
        )?;
        d.set_item("condition", r.bound.condition)?;
        d.set_item(
            "most_confused",
            r.bound
                .strongest_confusion()
                .map(|(a, b, c)| (a + 1, b + 1, c)),
        )?;
        out.append(d)?;
    }
    Ok(out)
}

/// `placements`: None or "all" (every placement), a str as `--placements` takes it, or a list
/// of lists of 1-based actuators, checked as the command checks its flag.
fn placements_arg(arg: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<Vec<usize>>> {
    let Some(arg) = arg.filter(|a| !a.is_none()) else {
        return Ok(Vec::new());
    };
    let bad = |e: String| errors::input(format!("placements: {e}"));
    if arg.is_instance_of::<PyString>() {
        return ranking::parse_placements(&arg.extract::<String>()?, n).map_err(bad);
    }
    let expected = "\"all\", a str like \"S14,S245\" or a list of lists of actuators";
    let Ok(items) = arg.try_iter() else {
        return Err(errors::input_type("placements", expected, arg));
    };
    let mut placements = Vec::new();
    for (i, item) in items.enumerate() {
        let item = item?;
        // A str inside the list would iterate as its characters; a bare int is no list.
        if item.is_instance_of::<PyString>() || item.try_iter().is_err() {
            return Err(errors::input_type(
                &format!("placements[{i}]"),
                "a list of 1-based actuators",
                &item,
            ));
        }
        // Each actuator an int (numpy's cast would read 1.5 as A1 and True as A1).
        let mut acts = Vec::new();
        for (k, a) in item.try_iter()?.enumerate() {
            let at = format!("placements[{i}][{k}]");
            let a = int_arg(&at, &a?)?;
            let a = usize::try_from(a).ok().filter(|&a| a >= 1).ok_or_else(|| {
                errors::input(format!(
                    "{at}: {a} is no actuator (they count from 1, A1 the one nearest the head)"
                ))
            })?;
            acts.push(a);
        }
        placements.push(acts);
    }
    if placements.is_empty() {
        return Err(bad(
            "an empty list (give None or \"all\" for every placement)".into(),
        ));
    }
    ranking::check_placements(&placements, n).map_err(bad)?;
    Ok(placements)
}
