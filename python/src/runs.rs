//! `reach.simulate` and `reach.replay`: a whole run through the CLI's own code
//! ([`reach_cli::run::run`], [`reach_cli::replay::replay`]), handed back as the columns of its
//! CSV files (numpy arrays) and its `summary.json` (a dict).

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use reach_cli::replay::ReplayError;
use reach_cli::report;
use reach_cli::run::{RunOptions, RunRecord};
use reach_cli::samples::{OpenOptions, open_log};
use reach_cli::scenario::Scenario;

use crate::convert::{arg, columns_to_dict, json_to_py, path_arg, scenario_arg};
use crate::errors;
use crate::estimator::lab_options;

/// The outputs of one run, as `reach simulate` / `reach replay` write them.
///
/// Attributes:
///     truth (dict[str, numpy.ndarray] | None): the columns of `truth.csv` (None for a replay:
///         a log has no truth).
///     measurements (dict[str, numpy.ndarray]): the columns of `measurements.csv` (NaN where a
///         sample was missing).
///     estimate (dict[str, numpy.ndarray | list[str]] | None): the columns of `estimate.csv`
///         (`verdict` is a list of str; None with `truth_only=True`).
///     alarms (list[dict]): the rows of `alarms.csv` (t, actuator, kind, probability).
///     summary (dict): `summary.json`.
///     timing (dict): `timing.json` (`reach simulate --timing`): wall time, filter time, the
///         real-time factor `rtf` and the per-stage budget, which differ from run to run and so
///         are not in `summary`.
///     scenario (str): the scenario's TOML text.
#[pyclass(module = "reach", frozen)]
pub struct Run {
    /// The columns of `truth.csv` (None for a replay).
    #[pyo3(get)]
    truth: Option<Py<PyDict>>,
    /// The columns of `measurements.csv` (NaN where a sample was missing).
    #[pyo3(get)]
    measurements: Py<PyDict>,
    /// The columns of `estimate.csv` (None with `truth_only=True`).
    #[pyo3(get)]
    estimate: Option<Py<PyDict>>,
    /// The rows of `alarms.csv` as dicts (t, actuator, kind, probability).
    #[pyo3(get)]
    alarms: Py<PyList>,
    /// `summary.json` as a dict.
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// `timing.json` as a dict (wall-clock figures, not in `summary`).
    #[pyo3(get)]
    timing: Py<PyAny>,
    /// The scenario's TOML text.
    #[pyo3(get)]
    scenario: String,
}

#[pymethods]
impl Run {
    /// Health estimate columns `health_hat_1..n` stacked as an array of shape (rows, n).
    ///
    /// Returns:
    ///     numpy.ndarray | None: the estimated health per row and actuator (None without an
    ///     estimate).
    fn health(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.stack(py, "health_hat_")
    }

    /// Health standard-deviation columns `health_sd_1..n` as an array of shape (rows, n).
    ///
    /// Returns:
    ///     numpy.ndarray | None: the posterior standard deviation of health per row and actuator.
    fn health_sd(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.stack(py, "health_sd_")
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let rows = self
            .measurements
            .bind(py)
            .get_item("t")
            .ok()
            .flatten()
            .and_then(|t| t.len().ok())
            .unwrap_or(0);
        format!(
            "<reach.Run: {rows} rows, truth {}, estimate {}>",
            if self.truth.is_some() { "yes" } else { "no" },
            if self.estimate.is_some() { "yes" } else { "no" },
        )
    }
}

impl Run {
    fn stack(&self, py: Python<'_>, prefix: &str) -> PyResult<Option<Py<PyAny>>> {
        let Some(est) = &self.estimate else {
            return Ok(None);
        };
        let est = est.bind(py);
        let mut cols = Vec::new();
        for i in 1.. {
            match est.get_item(format!("{prefix}{i}"))? {
                Some(c) => cols.push(c),
                None => break,
            }
        }
        let np = py.import("numpy")?;
        Ok(Some(
            np.call_method1("column_stack", (PyList::new(py, cols)?,))?
                .unbind(),
        ))
    }

    fn new(
        py: Python<'_>,
        sc: &Scenario,
        rec: &RunRecord,
        with_truth: bool,
        summary: serde_json::Value,
    ) -> PyResult<Run> {
        let n = sc.n_actuators();
        let truth = with_truth
            .then(|| columns_to_dict(py, &report::truth_columns(rec, n)).map(Bound::unbind))
            .transpose()?;
        let estimate = (!rec.estimate.is_empty())
            .then(|| columns_to_dict(py, &report::estimate_columns(rec, n)).map(Bound::unbind))
            .transpose()?;
        let alarms = PyList::empty(py);
        for a in &rec.alarms {
            let d = PyDict::new(py);
            d.set_item("t", a.t)?;
            d.set_item("actuator", a.actuator)?;
            d.set_item("kind", a.kind.as_str())?;
            d.set_item("probability", a.probability)?;
            alarms.append(d)?;
        }
        Ok(Run {
            truth,
            measurements: columns_to_dict(py, &report::measurement_columns(rec))?.unbind(),
            estimate,
            alarms: alarms.unbind(),
            summary: json_to_py(py, &summary)?.unbind(),
            timing: json_to_py(py, &report::timing_json(sc, rec))?.unbind(),
            scenario: sc.text.clone(),
        })
    }
}

/// Simulate a scenario: the truth fish, its sensors and REACH, as `reach simulate` does.
///
/// Nothing is written to disk; the result holds what `reach simulate` writes.
///
/// Args:
///     scenario: None (the embedded default: paper fish, A1 fails at 1 s, 10 s), "default",
///         "ucsd-3", a dict (the TOML document as nested dicts/lists), a TOML string, or a path
///         to a TOML file.
///     truth_only (bool): the simulator alone, no estimator (`reach simulate --truth-only`).
///
/// Returns:
///     reach.Run: `truth`, `measurements`, `estimate` (dicts of numpy arrays keyed by the CSV
///     column names), `alarms` and `summary` (the `summary.json` dict).
///
/// Raises:
///     reach.InputError: the scenario is invalid (the message names the source and the field);
///         an argument of the wrong type (`truth_only` not a bool) is a reach.InputTypeError,
///         also a TypeError.
///     reach.ReachError: the run failed.
#[pyfunction]
#[pyo3(signature = (scenario=None, *, truth_only=false))]
pub fn simulate(
    py: Python<'_>,
    scenario: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = arg::truth_only)] truth_only: bool,
) -> PyResult<Run> {
    let sc = scenario_arg(scenario)?;
    if !truth_only {
        warn_imu_resolution(py, &sc)?;
    }
    let warnings = py.import("warnings")?;
    for w in sc
        .late_health_warnings()
        .into_iter()
        .chain(sc.duration_steps_warning())
    {
        warnings.call_method1("warn", (w,))?;
    }
    let rec = py
        .detach(|| {
            reach_cli::run::run(
                &sc,
                &RunOptions {
                    truth_only,
                    progress: None,
                },
            )
        })
        .map_err(|e| errors::runtime(format!("running scenario {}: {e}", sc.source)))?;
    warn_skipped_steps(py, &sc.source, &rec)?;
    if let Some(w) = report::unsampled_warning(&sc, &rec) {
        warnings.call_method1("warn", (w,))?;
    }
    let summary = report::summary_json(&sc, &rec, serde_json::json!({}));
    Run::new(py, &sc, &rec, true, summary)
}

/// The CLI's stderr warnings for a filter that diverged and recovered, or skipped steps
/// (`report::filter_warnings`), as Python warnings, like the log reader's warnings.
fn warn_skipped_steps(py: Python<'_>, source: &str, rec: &RunRecord) -> PyResult<()> {
    for w in report::filter_warnings(source, rec.counters.as_ref()) {
        py.import("warnings")?.call_method1("warn", (w,))?;
    }
    Ok(())
}

/// The CLI's stderr warning for an IMU on a filter-model segment too coarse to predict its
/// acceleration (`Scenario::imu_resolution_warning`) as a Python warning: `simulate` (unless
/// `truth_only`) and `replay` give it, as `reach simulate`, `replay`, `stream` and `tune` do
/// (`Estimator` takes bend sensors only).
pub(crate) fn warn_imu_resolution(py: Python<'_>, sc: &Scenario) -> PyResult<()> {
    if let Some(w) = sc.imu_resolution_warning() {
        py.import("warnings")?.call_method1("warn", (w,))?;
    }
    Ok(())
}

/// Replay a recorded trial log through REACH, as `reach replay` does.
///
/// Args:
///     path: the log, read as `reach replay` reads it: a trial log (CSV: `t,bend_1..bend_n` or
///         `t,raw_1..raw_n`, optional `health_i`), a CSV of the scenario's measurement columns
///         (`reach simulate`'s measurements.csv), or MCAP (a REACH run.mcap or a ROS 2 bag).
///         Unknown columns and long gaps are reported with `warnings.warn`.
///     scenario: as for `simulate`; None picks the recording's own scenario (run.mcap) or the
///         embedded one for the log's bend-sensor count (ucsd-3 for three, else the default),
///         as the CLI does.
///     calibration: calibration TOML from `reach calibrate` (required for `raw_i` logs).
///     stiffness: stiffness TOML from `reach fit-stiffness`.
///     delay_s (float): measurement delay to correct (s).
///     skip_bad_rows (bool): drop malformed rows instead of refusing the log.
///     keep_body_covariance (bool): turn the scenario's body-covariance reset off.
///     no_health_restart (bool): turn the scenario's health restart after the ramp off.
///     steps_per_sample (int): filter steps per log sample (>= 1).
///
/// Returns:
///     reach.Run: `measurements`, `estimate`, `alarms`, `summary` (`truth` is None).
///
/// Raises:
///     reach.InputError: bad log, scenario, calibration, stiffness or option (the CLI's message);
///         an argument of the wrong type (`delay_s="x"`, `steps_per_sample=1.5`) is a
///         reach.InputTypeError, also a TypeError.
///     reach.ReachError: the estimator failed.
#[pyfunction]
#[pyo3(signature = (path, scenario=None, *, calibration=None, stiffness=None, delay_s=0.0,
    skip_bad_rows=false, keep_body_covariance=false, no_health_restart=false, steps_per_sample=1))]
pub fn replay(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    scenario: Option<&Bound<'_, PyAny>>,
    calibration: Option<&Bound<'_, PyAny>>,
    stiffness: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = arg::delay_s)] delay_s: f64,
    #[pyo3(from_py_with = arg::skip_bad_rows)] skip_bad_rows: bool,
    #[pyo3(from_py_with = arg::keep_body_covariance)] keep_body_covariance: bool,
    #[pyo3(from_py_with = arg::no_health_restart)] no_health_restart: bool,
    #[pyo3(from_py_with = arg::steps_per_sample)] steps_per_sample: i64,
) -> PyResult<Run> {
    let path = path_arg("path", Some(path))?.ok_or_else(|| {
        errors::input_type("path", "the trial log's path (str or os.PathLike)", path)
    })?;
    let calibration_path = path_arg("calibration", calibration)?;
    let opts = lab_options(
        calibration_path.clone(),
        path_arg("stiffness", stiffness)?,
        delay_s,
        steps_per_sample,
        keep_body_covariance,
        no_health_restart,
    )?;
    let config = match scenario.filter(|s| !s.is_none()) {
        Some(_) => Some(scenario_arg(scenario)?),
        None => None,
    };

    // The same reader and checks as `reach replay`: trial logs, measurement tables, MCAP.
    let opened = open_log(
        &path,
        &OpenOptions {
            config: config.as_ref(),
            calibration: opts.calibration.as_ref(),
            calibration_path: calibration_path.as_deref(),
            skip_bad_rows,
            strict: false,
        },
    )
    .map_err(errors::input)?;
    let warn = py.import("warnings")?;
    for w in &opened.warnings {
        warn.call_method1("warn", (w.as_str(),))?;
    }
    warn_imu_resolution(py, &opened.scenario)?;
    let log = &opened.log;
    // `reach replay` warns of a log starting far past the gait's t = 0 (a clock that did not
    // start with the gait), as Estimator.push does; reach.replay said nothing.
    let late = log.t.first().and_then(|&t| {
        reach_cli::log_input::late_start_warning(
            &log.file,
            &opts.estimator_config(&opened.scenario),
            t,
        )
    });
    if let Some(w) = late {
        warn.call_method1("warn", (w,))?;
    }
    let r = py
        .detach(|| reach_cli::replay::replay_samples(&opened.scenario, log, &opts))
        .map_err(|e| match e {
            ReplayError::Input(_) => errors::input(e),
            ReplayError::Estimator(_) => errors::runtime(e),
        })?;
    let extra = serde_json::json!({
        "command": "replay",
        "trial": log.file,
        "rows": log.len(),
        "period_s": r.period,
        "delay_s": opts.delay_s,
        "stiffness_scale": opts.stiffness,
        "skipped_rows_count": log.skipped.len(),
        "gap_samples": r.record.counters.map_or(0, |c| c.gap_samples),
    });
    warn_skipped_steps(py, &log.file, &r.record)?;
    let summary = report::summary_json(&r.scenario, &r.record, extra);
    Run::new(py, &r.scenario, &r.record, false, summary)
}
