//! `reach.Estimator`: live samples pushed one at a time, through exactly the path `reach stream`
//! takes per row: the scenario with the lab options on top ([`LabOptions::estimator_config`]),
//! then one [`reach::Estimator::push`] with the default gap policy. A sample is laid out as one
//! of the stream's two CSV layouts (`Layout`): a trial log's row (sensor `i` on actuator `i`,
//! raw values through the calibration, by the stream's own [`Feed`]) or a row of a table of
//! measurement columns (the scenario's measurement rows as they are, which is how IMU and GPS
//! robots are read). Every policy (time, delay, gaps, resets, alarms) is the estimator's;
//! nothing is decided here.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use reach::error::Num;
use reach::{EstimatorError, Sample};
use reach_cli::calibrate::Calibration;
use reach_cli::gps_frame::GpsFrameCheck;
use reach_cli::lab::Stiffness;
use reach_cli::log_input::{
    CLOCK_INTERVALS, Feed, LabOptions, check_clock, gap_warning, late_start_warning,
    sample_interval,
};
use reach_cli::samples::{implausible_measurement, measurement_names};
use reach_cli::scenario::Scenario;
use reach_cli::trial::{CurveFolds, TrialHeader, TrialRow};

use crate::convert::{
    arg, masked_vector_arg, path_arg, require_bools, require_reals, scenario_arg, vector_arg,
};
use crate::errors;

/// Health mean and standard deviation, one entry per actuator.
type MeanAndSd<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The lab options of `replay` and `stream` from Python arguments (files read and checked as
/// the CLI reads them; the messages name the argument or the file).
pub fn lab_options(
    calibration: Option<std::path::PathBuf>,
    stiffness: Option<std::path::PathBuf>,
    delay_s: f64,
    steps_per_sample: i64,
    keep_body_covariance: bool,
    no_health_restart: bool,
) -> PyResult<LabOptions> {
    // Signed, so that a negative count gets this message rather than pyo3's OverflowError.
    let Some(steps_per_sample) = usize::try_from(steps_per_sample)
        .ok()
        .filter(|s| (1..=reach::config::MAX_STEPS_PER_SAMPLE).contains(s))
    else {
        return Err(errors::input(format!(
            "steps_per_sample: must be 1 to {}, got {steps_per_sample}",
            reach::config::MAX_STEPS_PER_SAMPLE
        )));
    };
    let max = reach::config::MAX_GAP_S;
    if !(delay_s.is_finite() && (0.0..=max).contains(&delay_s)) {
        return Err(errors::input(format!(
            "delay_s: must be a number of seconds from 0 to {max} (the longest gap the filter \
             predicts through), got {}",
            Num(delay_s)
        )));
    }
    Ok(LabOptions {
        calibration: calibration
            .as_deref()
            .map(Calibration::from_path)
            .transpose()
            .map_err(errors::input)?,
        stiffness: stiffness
            .as_deref()
            .map(Stiffness::from_path)
            .transpose()
            .map_err(errors::input)?
            .map(|s| s.scale),
        stiffness_source: stiffness.as_ref().map(|p| p.display().to_string()),
        delay_s,
        steps_per_sample,
        keep_body_covariance,
        no_health_restart,
    })
}

/// REACH on live samples: `push` one sample at a time, get the health estimate back.
///
/// Each `push` is what `reach stream` does with one row of a trial log, so the same samples
/// give the same numbers as `reach stream` with the same scenario and options.
///
/// Args:
///     scenario: None (the embedded default), "default", "ucsd-3", a dict, a TOML string or a
///         path (see `reach.simulate`).
///     layout (str, optional): what one `z` holds, as the two CSV layouts `reach stream`
///         reads. "trial": one value per actuator, sensor i on actuator i (a trial log's
///         `bend_i` or `raw_i` columns). "measurements": one value per measurement row of
///         the scenario, in the order of `measurement_names` (a table of measurement columns:
///         `imu_2_ax`, `gps_x`, `bend_3`, ...). Default: "measurements" when the scenario has
///         an IMU or a GPS, which a trial log cannot carry, else "trial".
///     calibration: calibration TOML from `reach calibrate`; with it, `z` holds the sensors'
///         raw outputs (the log's `raw_i`), without it angles in rad (`bend_i`). Trial layout
///         only: measurement columns hold angles.
///     stiffness: stiffness TOML from `reach fit-stiffness` (scales of the filter model).
///     delay_s (float): measurement delay to correct: a sample stamped t shows the body at
///         t - delay_s (s).
///     keep_body_covariance (bool): turn the scenario's body-covariance reset off.
///     no_health_restart (bool): turn the scenario's health restart after the ramp off.
///     steps_per_sample (int): filter steps per sample (>= 1).
///
/// Raises:
///     reach.InputError: the scenario, a file or an option cannot be used (the CLI's message);
///         an argument of the wrong type is a reach.InputTypeError, also a TypeError.
#[pyclass(module = "reach")]
pub struct Estimator {
    est: reach::Estimator,
    layout: Layout,
    /// What each entry of `z` is: the trial log's `bend_i`/`raw_i` columns, or the scenario's
    /// measurement names.
    names: Vec<String>,
    z: Vec<f64>,
    present: Vec<bool>,
    /// For `reach stream`'s period check and gap warning: the scenario, the last accepted
    /// time, the first sample intervals and whether they were checked.
    scenario: Scenario,
    last_t: Option<f64>,
    intervals: Vec<f64>,
    period_checked: bool,
    /// `reach stream`'s check that the GPS fixes lie in the model's world frame.
    gps_frame: GpsFrameCheck,
}

/// How a pushed `z` maps onto the scenario's measurement vector: `reach stream`'s two CSV
/// layouts (`reach_cli::samples::RowLayout`).
// One per estimator, never in a collection, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum Layout {
    /// A trial log's row: one value per actuator, through the stream's [`Feed`].
    Trial {
        feed: Feed,
        row: TrialRow,
        /// The log header the pushes stand for, and the side of each calibration curve's
        /// turning point their raw outputs lie on (`reach replay`'s and `reach stream`'s rule).
        header: TrialHeader,
        folds: CurveFolds,
    },
    /// A row of a table of measurement columns: one value per measurement row of the scenario,
    /// in its order (bend angles in rad, IMU accelerations in m/s² and rates in rad/s, GPS
    /// positions in m).
    Measurements,
}

/// The `layout` argument: `"trial"`, `"measurements"`, or None for the one the scenario needs
/// (measurements when it has an IMU or a GPS, which a trial log cannot carry).
fn layout_arg(arg: Option<&Bound<'_, PyAny>>, sc: &Scenario) -> PyResult<bool> {
    let auto = sc
        .sensors
        .iter()
        .any(|s| s.kind != assrsim::SensorKind::Bend);
    let Some(a) = arg.filter(|a| !a.is_none()) else {
        return Ok(auto);
    };
    let Ok(name) = a.extract::<String>() else {
        return Err(errors::input_type(
            "layout",
            "a str (\"trial\" or \"measurements\")",
            a,
        ));
    };
    match name.as_str() {
        "trial" => Ok(false),
        "measurements" => Ok(true),
        other => Err(errors::input(format!(
            "layout: must be \"trial\" (one value per actuator, as a trial log's bend_i or raw_i \
             columns) or \"measurements\" (one per measurement row of the scenario, as a table \
             of measurement columns), got {other:?}"
        ))),
    }
}

#[pymethods]
impl Estimator {
    #[new]
    #[pyo3(signature = (scenario=None, *, layout=None, calibration=None, stiffness=None,
        delay_s=0.0, keep_body_covariance=false, no_health_restart=false, steps_per_sample=1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: Option<&Bound<'_, PyAny>>,
        layout: Option<&Bound<'_, PyAny>>,
        calibration: Option<&Bound<'_, PyAny>>,
        stiffness: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = arg::delay_s)] delay_s: f64,
        #[pyo3(from_py_with = arg::keep_body_covariance)] keep_body_covariance: bool,
        #[pyo3(from_py_with = arg::no_health_restart)] no_health_restart: bool,
        #[pyo3(from_py_with = arg::steps_per_sample)] steps_per_sample: i64,
    ) -> PyResult<Estimator> {
        let sc = scenario_arg(scenario)?;
        let measurements = layout_arg(layout, &sc)?;
        let lab = lab_options(
            path_arg("calibration", calibration)?,
            path_arg("stiffness", stiffness)?,
            delay_s,
            steps_per_sample,
            keep_body_covariance,
            no_health_restart,
        )?;
        let (layout, names) = if measurements {
            // `reach stream` refuses a calibration with a table of measurement columns.
            if lab.calibration.is_some() {
                return Err(errors::input(format!(
                    "calibration: the measurements layout holds angles (rad), not raw outputs: \
                     {}",
                    reach_cli::samples::CALIBRATION_UNUSED
                )));
            }
            (Layout::Measurements, measurement_names(&sc))
        } else {
            // The header a log for this scenario would have: raw outputs with a calibration,
            // angles without, one column per actuator (what `reach stream` accepts).
            let n = sc.n_actuators();
            let prefix = if lab.calibration.is_some() {
                "raw"
            } else {
                "bend"
            };
            let names: Vec<String> = (1..=n).map(|i| format!("{prefix}_{i}")).collect();
            let header =
                TrialHeader::parse(&format!("t,{}", names.join(","))).map_err(errors::input)?;
            let feed = Feed::new(&sc, &header, lab.calibration.as_ref()).map_err(|m| {
                errors::input(format!(
                    "{}: {m} (layout=\"measurements\" takes one value per measurement row)",
                    sc.source
                ))
            })?;
            let folds = CurveFolds::new(&header, lab.calibration.as_ref()).counting("push");
            let row = TrialRow {
                t: 0.0,
                signal: vec![0.0; n],
                health: None,
                flow: None,
            };
            let layout = Layout::Trial {
                feed,
                row,
                header,
                folds,
            };
            (layout, names)
        };
        let cfg = lab.estimator_config(&sc);
        let est = reach::Estimator::from_config(&cfg).map_err(|e| match e {
            EstimatorError::Config(c) => errors::input(format!("{}: {c}", sc.source)),
            e => errors::runtime(e),
        })?;
        let m = measurement_names(&sc).len();
        let gps_frame = GpsFrameCheck::new(&sc);
        Ok(Estimator {
            est,
            layout,
            names,
            z: vec![0.0; m],
            present: vec![false; m],
            scenario: sc,
            last_t: None,
            intervals: Vec::with_capacity(CLOCK_INTERVALS),
            period_checked: false,
            gps_frame,
        })
    }

    /// Push one sample and return the health estimate after it.
    ///
    /// Args:
    ///     t (float): the sample's time stamp (s), >= 0 (the gait's start) and below 1.8e10
    ///         (a recording's bound, as in a log), increasing from sample to sample.
    ///     z (array-like of float): in the trial layout one value per sensor, sensor i on
    ///         actuator i (A1 first): angles in rad, or raw outputs when the estimator has a
    ///         calibration; in the measurements layout one value per `measurement_names`
    ///         entry (m/s², rad/s, m, rad). NaN, None
    ///         in a list, or a masked entry of a `numpy.ma.MaskedArray`, is a sensor without a
    ///         reading; an infinity is refused, as in a log's row.
    ///     present (array-like of bool, optional): False where a sensor has no reading (its
    ///         value is ignored); a sensor is read where it is present and `z` is not masked.
    ///         True/False only (a bool array or a list of bools): numbers and str are refused.
    ///         Default: every value that is not NaN and not masked is present.
    ///
    /// Returns:
    ///     tuple[numpy.ndarray, numpy.ndarray]: the health mean and its standard deviation per
    ///     actuator (the stream's `health_hat_i`, `health_sd_i`).
    ///
    /// Raises:
    ///     reach.InputError: `z` or `present` not a 1-D array-like of `n_sensors` values, `z`
    ///         not of real numbers (bools, complex numbers, dates or text are refused, not cast; or
    ///         `present` a masked array with masked entries, or not of bools), a present value
    ///         that is not finite, a raw output the calibration maps to no finite angle or one
    ///         beyond a full turn, a negative time or one at or beyond 1.8e10 s, or a sample the estimator refuses (time not
    ///         increasing, a gap beyond `max_gap_s`, or the push that completes the first 20
    ///         sample intervals when the period they give differs from the scenario's `run.dt`
    ///         by more than 1 %, as `reach stream` and `reach replay` refuse such a log); the estimator is then unchanged. `t` not a
    ///         number is a reach.InputTypeError (also a TypeError).
    ///
    /// Warns:
    ///     UserWarning: the first sample lies more than `max_gap_s` after the gait's t = 0, a
    ///         sample lies five periods or more after the previous one, or the GPS fixes of the
    ///         first second lie farther from the origin than the fish can swim (another frame),
    ///         as `reach stream` warns of such a log.
    ///     reach.ReachError: the filter failed beyond its recovery.
    #[pyo3(signature = (t, z, present=None))]
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = arg::t)] t: f64,
        z: &Bound<'py, PyAny>,
        present: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<MeanAndSd<'py>> {
        let n = self.names.len();
        // As the estimator's own messages print the time (`1e300`, not its 301 digits).
        let at = format!("push at t = {} s", Num(t));
        // A log row with a negative time is a bad row for `reach stream` (the gait law, and so
        // the estimator's clock, starts at t = 0); the estimator itself only orders samples.
        if t < 0.0 {
            return Err(errors::input(format!(
                "{at}: the time is negative: times count from the gait's start, t = 0"
            )));
        }
        let (per, has) = match self.layout {
            Layout::Trial { .. } => (
                format!("{n} values, one per sensor"),
                format!("the estimator's fish has {n} sensors"),
            ),
            Layout::Measurements => (
                format!("{n} values, one per measurement row"),
                format!("the scenario has {n} measurement rows (Estimator.measurement_names)"),
            ),
        };
        require_reals(&format!("{at}: z"), z)?;
        let (z, masked): (Vec<f64>, _) = masked_vector_arg(&format!("{at}: z"), z, &per)?;
        if z.len() != n {
            return Err(errors::input(format!(
                "{at}: z has {} values, {has}",
                z.len()
            )));
        }
        let present_arg = present.filter(|p| !p.is_none());
        let present: Option<Vec<bool>> = present_arg
            .map(|p| vector_arg(&format!("{at}: present"), p, &per))
            .transpose()?;
        if let Some(p) = &present {
            if p.len() != n {
                return Err(errors::input(format!(
                    "{at}: present has {} values, {has}",
                    p.len()
                )));
            }
        }
        if let Some(p) = present_arg {
            require_bools(&format!("{at}: present"), p)?;
        }
        // A time at or beyond a recording's bound is a bad row for `reach stream` too: t =
        // 1e300 was estimated (and the next push, 1e300 s later, refused only as a gap).
        if t >= reach_cli::trial::MAX_LOG_TIME_S {
            return Err(errors::input(format!(
                "{at}: {}",
                reach_cli::trial::log_time_too_large(t)
            )));
        }
        // Read into the sample buffers; a refusal below leaves the estimator as it was (the
        // buffers are rewritten whole by the next push).
        for (i, &v) in z.iter().enumerate() {
            // A masked entry is a reading the user struck out, as `present = False` is.
            let here =
                present.as_ref().is_none_or(|p| p[i]) && masked.as_ref().is_none_or(|m| !m[i]);
            if here && present.is_some() && !v.is_finite() {
                return Err(errors::input(format!(
                    "{at}: z[{i}] = {v} is marked present but is not finite"
                )));
            }
            // NaN is the missing reading; an infinity is an overflowed one, a bad cell in a
            // log's row (`reach stream` refuses "inf"), and was taken for missing here.
            if here && v.is_infinite() {
                return Err(errors::input(format!(
                    "{at}: z[{i}] = {v} is not finite (NaN, None, a masked entry or \
                     present=False marks a sensor without a reading)"
                )));
            }
            match &mut self.layout {
                Layout::Trial { feed, row, .. } => {
                    // A raw output the calibration maps to no finite angle was taken for a
                    // missing reading, even marked present; a log's row with it is refused.
                    if let Some(cal) = feed.calibration().filter(|_| here) {
                        if let Some(why) = cal
                            .sensor
                            .get(i)
                            .and_then(|s| reach_cli::trial::calibrated_reading_problem(v, i, s))
                        {
                            return Err(errors::input(format!("{at}: z[{i}]: {why}")));
                        }
                    }
                    // An absent reading is NaN in the row, as a log's empty cell: the feed
                    // marks it missing.
                    row.signal[i] = if here { v } else { f64::NAN };
                }
                Layout::Measurements => {
                    // A reading beyond its quantity's full range is a bad cell of a
                    // measurement table's row for `reach stream`.
                    if let Some(why) = implausible_measurement(&self.names[i], v).filter(|_| here) {
                        return Err(errors::input(format!(
                            "{at}: z[{i}] ({}): {why}",
                            self.names[i]
                        )));
                    }
                    self.z[i] = v;
                    self.present[i] = here && v.is_finite();
                }
            }
        }
        if let Layout::Trial { feed, row, .. } = &mut self.layout {
            row.t = t;
            feed.fill(row, &mut self.z, &mut self.present);
            // The estimator's sensors are bend sensors: an angle beyond a full turn is refused
            // as a log's row is (`reach stream`), before the estimator sees it.
            for (i, (&a, &p)) in self.z.iter().zip(&self.present).enumerate() {
                let why = match feed.calibration() {
                    Some(_) => reach_cli::trial::implausible_calibrated_bend(a),
                    None => reach_cli::trial::implausible_bend(a),
                };
                if let Some(why) = why.filter(|_| p) {
                    return Err(errors::input(format!("{at}: z[{i}]: {why}")));
                }
            }
        }
        // `reach stream` refuses a log whose first sample intervals differ from run.dt and
        // warns of long gaps; pushes at 1 s into a 12 Hz estimator ran as gaps, silently. The
        // interval is kept only once the push is accepted, so a refused one changes nothing.
        let mut intervals = self.intervals.clone();
        let mut gap = None;
        if let Some(prev) = self.last_t.filter(|&p| t > p) {
            if intervals.len() < CLOCK_INTERVALS {
                intervals.push(t - prev);
            }
            if !self.period_checked && intervals.len() == CLOCK_INTERVALS {
                if let Err(m) = check_clock(&intervals, &self.scenario) {
                    return Err(errors::input(format!("{at}: {m}")));
                }
            }
            gap = gap_warning(
                "Estimator.push",
                None,
                prev,
                t,
                sample_interval(&self.scenario),
            );
        }
        // Kept only once the push is accepted, as the intervals are.
        let ordinal = self.est.counters().samples as usize + 1;
        let folds = match &self.layout {
            Layout::Trial {
                folds, header, row, ..
            } => {
                let mut folds = folds.clone();
                if let Err(bad) = folds.check(header, row, ordinal) {
                    let column = bad.column.unwrap_or_default();
                    return Err(errors::input(format!("{at}: {column}: {}", bad.reason)));
                }
                Some(folds)
            }
            Layout::Measurements => None,
        };
        let first = self.est.counters().samples == 0;
        let e = self
            .est
            .push(&Sample::new(t, &self.z, &self.present))
            .map_err(|e| match e {
                EstimatorError::Sample { .. } => errors::input(e),
                e => errors::runtime(e),
            })?;
        let (health, sd) = (
            PyArray1::from_slice(py, &e.health),
            PyArray1::from_slice(py, &e.sd),
        );
        // `reach stream` warns of a log whose first row lies far past the gait's origin (a
        // clock that did not start with the gait); the first push is that row.
        if first {
            if let Some(w) = late_start_warning("Estimator.push", self.est.config(), t) {
                py.import("warnings")?.call_method1("warn", (w,))?;
            }
        }
        self.period_checked = intervals.len() == CLOCK_INTERVALS;
        self.intervals = intervals;
        if let (Some(new), Layout::Trial { folds, .. }) = (folds, &mut self.layout) {
            *folds = new;
        }
        self.last_t = Some(t);
        if let Some(w) = gap {
            py.import("warnings")?.call_method1("warn", (w,))?;
        }
        // As `reach stream` warns of fixes in another frame; only accepted pushes reach it.
        if let Some(w) = self
            .gps_frame
            .push("Estimator.push", t, &self.z, &self.present)
        {
            py.import("warnings")?.call_method1("warn", (w,))?;
        }
        Ok((health, sd))
    }

    /// The estimate after the last push, as the stream's output row.
    ///
    /// Returns:
    ///     dict: `t`, `health_hat` and `health_sd` (arrays), `nis`, `nis_dof`,
    ///     `nis_window_mean`, `nis_lower`, `nis_upper` (float or None), `verdict` (str),
    ///     `alarms` (active actuators, 1-based), `events` (list of dicts: actuator, kind,
    ///     probability) and `recovery` (str or None).
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.est.estimate();
        let d = PyDict::new(py);
        d.set_item("t", e.t)?;
        d.set_item("health_hat", PyArray1::from_slice(py, &e.health))?;
        d.set_item("health_sd", PyArray1::from_slice(py, &e.sd))?;
        d.set_item("nis", e.nis)?;
        d.set_item("nis_dof", e.nis.map(|_| e.dof))?;
        d.set_item("nis_window_mean", e.window_mean)?;
        d.set_item("nis_lower", e.lower)?;
        d.set_item("nis_upper", e.upper)?;
        d.set_item("verdict", e.verdict_str())?;
        let active: Vec<usize> = (1..=e.alarms.len()).filter(|&i| e.alarms[i - 1]).collect();
        d.set_item("alarms", active)?;
        let events = PyList::empty(py);
        for a in &e.events {
            let ev = PyDict::new(py);
            ev.set_item("actuator", a.actuator)?;
            ev.set_item("kind", a.kind.as_str())?;
            ev.set_item("probability", a.probability)?;
            events.append(ev)?;
        }
        d.set_item("events", events)?;
        d.set_item("recovery", e.recovery.map(|c| c.as_str()))?;
        Ok(d)
    }

    /// Number of values per `z`: one per actuator in the trial layout, one per measurement row
    /// of the scenario in the measurements layout.
    #[getter]
    fn n_sensors(&self) -> usize {
        self.names.len()
    }

    /// What each entry of `z` is, in order: the trial log's columns (`bend_1`.., or `raw_1`..
    /// with a calibration), or the scenario's measurement names (`imu_1_ax`, `gps_x`, ...).
    #[getter]
    fn measurement_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// The layout of `z`: "trial" or "measurements".
    #[getter]
    fn layout(&self) -> &'static str {
        match self.layout {
            Layout::Trial { .. } => "trial",
            Layout::Measurements => "measurements",
        }
    }

    /// Node positions of the posterior-mean body, head to tail, shape (nodes, 2), in m.
    fn node_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let nodes = self.est.node_positions();
        nodes_array(py, &nodes)
    }

    /// Posterior covariance of the head's position (the first node) in the world frame,
    /// shape (2, 2), in m²: how sure the filter is of where the robot is (the circle
    /// Foxglove's Map panel draws around `/reach/fix/estimate`).
    fn head_covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let [xx, xy, yy] = self.est.head_covariance();
        PyArray1::from_vec(py, vec![xx, xy, xy, yy])
            .reshape([2, 2])
            .map(Bound::into_any)
    }

    /// The estimator's counters (updates, gap samples, recoveries, skipped steps, resets).
    ///
    /// Returns:
    ///     dict: counter name → count.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(self.est.counters()).map_err(errors::runtime)?;
        crate::convert::json_to_py(py, &v)
    }
}

/// Points `[x, y]` as a numpy array of shape (len, 2).
pub fn nodes_array<'py>(py: Python<'py>, nodes: &[[f64; 2]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = nodes.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat)
        .reshape([nodes.len(), 2])
        .map(Bound::into_any)
}
