//! `reach.Fish`: the assrsim body (a [`Model`], its [`State`] and a [`Stepper`]) stepped with
//! torques the user chooses, for controller experiments outside REACH's gait law.
//!
//! The torques are held constant over each step (zero-order hold, as a digital controller
//! applies them): they enter the simulator as a gait whose oscillating part is switched off
//! (`C_A = 0`) and whose offset torques are the user's (`C_O = 1`), so the integrator, its
//! sub-steps and its hydrodynamics are exactly those of `reach simulate`.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::IntoPyDict;

use assrsim::{FishDesign, Gait, Model, State, StepError, Stepper, Waveform};
use reach::error::Num;

use crate::convert::{arg, require_reals, vector_arg};
use crate::errors;

/// A simulated soft fish to drive with your own torques.
///
/// Args:
///     design: None or a preset name ("paper-sim-5", the paper's five-actuator fish, the
///         default; "ucsd-3", the laboratory fish) or a dict with the fields of assrsim's
///         `FishDesign`.
///     dt (float): the step (s), at least 1e-9 s (REACH resolves time to the nanosecond);
///         the simulator sub-steps inside it for stability.
///
/// Raises:
///     reach.InputError: unknown preset, invalid design (more than 1000 elements in all, as
///         a scenario's truth), or invalid step (`dt` not a number: a
///         reach.InputTypeError, also a TypeError).
#[pyclass(module = "reach")]
pub struct Fish {
    model: Model,
    state: State,
    stepper: Stepper,
    gait: Gait,
    health: Vec<f64>,
    t: f64,
    nodes: Vec<f64>,
}

/// The first float of a design dict that is not finite, with its dotted key
/// (`segments[0].youngs_modulus`), looking through dicts, lists and tuples only.
fn non_finite_at(v: &Bound<'_, PyAny>, at: &str, depth: usize) -> Option<(String, f64)> {
    use pyo3::types::{PyDict, PyFloat, PyList, PyTuple};
    if depth > 32 {
        return None;
    }
    if v.is_instance_of::<PyFloat>() {
        let x: f64 = v.extract().ok()?;
        return (!x.is_finite()).then(|| (at.to_string(), x));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return d.iter().find_map(|(k, x)| {
            let k = k.str().ok()?.to_string();
            let key = if at.is_empty() {
                k
            } else {
                format!("{at}.{k}")
            };
            non_finite_at(&x, &key, depth + 1)
        });
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return v
            .try_iter()
            .ok()?
            .enumerate()
            .find_map(|(i, x)| non_finite_at(&x.ok()?, &format!("{at}[{i}]"), depth + 1));
    }
    None
}

#[pymethods]
impl Fish {
    #[new]
    #[pyo3(signature = (design=None, dt=0.01))]
    fn new(
        design: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = arg::dt)] dt: f64,
    ) -> PyResult<Fish> {
        let design = match design.filter(|d| !d.is_none()) {
            None => FishDesign::preset("paper-sim-5").map_err(errors::input)?,
            Some(d) if d.extract::<String>().is_ok() => {
                FishDesign::preset(&d.extract::<String>()?).map_err(errors::input)?
            }
            Some(design) => {
                // Only JSON-like values (dicts, lists, str, numbers, bool) spell a design.
                let text: String = design
                    .py()
                    .import("json")?
                    .call_method(
                        "dumps",
                        (design,),
                        Some(&[("allow_nan", false)].into_py_dict(design.py())?),
                    )
                    .map_err(|e| {
                        // Which value, as a scenario dict's message names its field: the JSON
                        // encoder's message names none.
                        let at = non_finite_at(design, "", 0)
                            .map(|(at, v)| format!(": `{at}` = {}", Num(v)))
                            .unwrap_or_default();
                        errors::input(format!(
                            "design: expected None, a preset name or a dict of FishDesign fields \
                             with JSON-like finite values ({}){at}",
                            e.value(design.py())
                        ))
                    })?
                    .extract()?;
                serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
                    .map_err(|e| errors::input(design_json_error(&e)))?
            }
        };
        // The estimator's shortest step, so a Fish and a scenario agree on what a step is: at
        // dt = 1e-300 every step left every coordinate unchanged and the fish never moved.
        if dt.is_finite() && dt > 0.0 {
            reach::config::check_dt(dt).map_err(|reason| errors::input(format!("dt: {reason}")))?;
        }
        // The bound a scenario's truth has: building the model forms dense matrices of its
        // DOF, and a design of 8000 elements raised a PanicException allocating 4.6 GB (at the
        // former 100 000 per segment the process would have aborted).
        let elements: usize = design.segments.iter().map(|s| s.elements).sum();
        if elements > reach::config::MAX_TRUTH_ELEMENTS {
            return Err(errors::input(format!(
                "design: {elements} elements in all, at most {} (a scenario's truth has the same \
                 bound: the model's stability analysis forms dense matrices of its DOF)",
                reach::config::MAX_TRUTH_ELEMENTS
            )));
        }
        let model = Model::new(&design).map_err(errors::input)?;
        // The sub-step limit comes from the design as much as from dt: say so, and print dt as
        // the estimator prints numbers (`1e300`, not its 301 digits).
        let stepper = Stepper::try_new(&model, dt).map_err(|e| match e {
            StepError::InvalidValue { field, reason, .. }
                if field == "dt" && dt.is_finite() && dt > 0.0 =>
            {
                errors::input(format!(
                    "dt = {} s: {reason} of the design's stable sub-step ({} s): give a shorter \
                     dt, or check the design's material (a stiffer or lighter fish needs a \
                     shorter step)",
                    Num(dt),
                    Num(model.stable_substep())
                ))
            }
            StepError::InvalidValue { field, reason, .. } if field == "dt" => {
                errors::input(format!("dt = {}: {reason}", Num(dt)))
            }
            e => errors::input(e),
        })?;
        let n = model.n_actuators();
        let gait = Gait {
            c_a: 0.0,
            c_w: 1.0,
            c_o: 1.0,
            omega: 1.0,
            amplitude: vec![0.0; n],
            phase: vec![0.0; n],
            tau_offset: vec![0.0; n],
            ramp_s: 0.0,
            waveform: Waveform::Sine,
        };
        Ok(Fish {
            state: model.initial_state(),
            nodes: vec![0.0; 3 * model.n_nodes()],
            stepper,
            gait,
            health: vec![1.0; n],
            t: 0.0,
            model,
        })
    }

    /// Advance the body by one step `dt` with the given actuator torques.
    ///
    /// Args:
    ///     torques (array-like of float): one torque per actuator (N·m, A1 first), held over
    ///         the step.
    ///
    /// Returns:
    ///     float: the time after the step (s).
    ///
    /// Raises:
    ///     reach.InputError: `torques` not a 1-D array-like of one real number per actuator
    ///         (bools, complex numbers, dates or text are refused, not cast), a
    ///         torque that is not finite, or a masked array with masked entries (a torque
    ///         cannot be missing; an all-unmasked one is taken as its data).
    ///     reach.ReachError: the body diverged under the torques (the fish is then unchanged).
    fn step(&mut self, torques: &Bound<'_, PyAny>) -> PyResult<f64> {
        let n = self.gait.tau_offset.len();
        require_reals("torques", torques)?;
        let u: Vec<f64> = vector_arg(
            "torques",
            torques,
            &format!("{n} numbers, one per actuator"),
        )?;
        if u.len() != n {
            return Err(errors::input(format!(
                "torques: {} values for a fish with {n} actuators",
                u.len()
            )));
        }
        if let Some((i, v)) = u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(errors::input(format!(
                "torques[{i}]: must be finite, got {v}"
            )));
        }
        for (o, &v) in self.gait.tau_offset.iter_mut().zip(u.iter()) {
            *o = v;
        }
        let before = self.state.clone();
        self.stepper.step(
            &self.model,
            &self.gait,
            &self.health,
            &mut self.state,
            self.t,
        );
        // Torques far beyond the body's range blow the integrator up: refuse the step rather
        // than hand back NaN positions, and keep the body where it was.
        if self
            .state
            .q
            .iter()
            .chain(&self.state.v)
            .any(|x| !x.is_finite())
        {
            self.state = before;
            self.stepper.invalidate();
            return Err(errors::runtime(format!(
                "step at t = {} s: the body diverged (a non-finite position or velocity) under \
                 torques {:?} N·m; the fish is unchanged",
                self.t, u
            )));
        }
        self.t += self.stepper.dt();
        Ok(self.t)
    }

    /// Back to the straight body at rest at the origin, t = 0.
    fn reset(&mut self) {
        self.state = self.model.initial_state();
        self.stepper.invalidate();
        self.t = 0.0;
    }

    /// Node positions head to tail, shape (nodes, 2): x, y in m.
    fn node_positions<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.model.node_positions(&self.state, &mut self.nodes);
        let xy: Vec<[f64; 2]> = self.nodes.chunks_exact(3).map(|c| [c[0], c[1]]).collect();
        crate::estimator::nodes_array(py, &xy)
    }

    /// Node angles head to tail (rad), shape (nodes,).
    fn node_angles<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.model.node_positions(&self.state, &mut self.nodes);
        let th: Vec<f64> = self.nodes.chunks_exact(3).map(|c| c[2]).collect();
        PyArray1::from_vec(py, th)
    }

    /// Bend angle of each actuator (rad), what a bend sensor on it reads without noise.
    fn bends<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut b = vec![0.0; self.model.n_actuators()];
        self.model.bends(&self.state, &mut b);
        PyArray1::from_vec(py, b)
    }

    /// Head position (x, y) in m.
    fn head(&self) -> (f64, f64) {
        let h = self.model.head_position(&self.state);
        (h[0], h[1])
    }

    /// Heading of the head segment (rad).
    fn heading(&self) -> f64 {
        self.model.heading(&self.state)
    }

    /// Centre of mass (x, y) in m.
    fn center_of_mass(&self) -> (f64, f64) {
        let c = self.model.center_of_mass(&self.state);
        (c[0], c[1])
    }

    /// Centre-of-mass velocity (vx, vy) in m/s.
    fn com_velocity(&self) -> (f64, f64) {
        let c = self.model.com_velocity(&self.state);
        (c[0], c[1])
    }

    /// Time since construction or `reset` (s).
    #[getter]
    fn t(&self) -> f64 {
        self.t
    }

    /// The step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.stepper.dt()
    }

    /// Sub-steps per step (from the model's stability limit).
    #[getter]
    fn substeps(&self) -> usize {
        self.stepper.substeps()
    }

    /// Number of actuators (torques per `step`).
    #[getter]
    fn n_actuators(&self) -> usize {
        self.model.n_actuators()
    }

    /// Number of nodes (rows of `node_positions`).
    #[getter]
    fn n_nodes(&self) -> usize {
        self.model.n_nodes()
    }
}

/// serde_json's message on a design dict, with the dotted path of its field and without its
/// line and column: they point into the JSON text this module wrote from the dict, which the
/// user never saw ("missing field `name` at line 1 column 16"), and a nested field was named by
/// nothing else ("invalid type: string \"x\", expected f64" of which segment?). A `preset` key
/// gets the way a preset is given.
fn design_json_error(e: &serde_path_to_error::Error<serde_json::Error>) -> String {
    let inner = e.inner();
    let text = inner.to_string();
    let suffix = format!(" at line {} column {}", inner.line(), inner.column());
    let message = text.strip_suffix(&suffix).unwrap_or(&text);
    let hint = if message.starts_with("unknown field `preset`") {
        " (a preset is given by its name: reach.Fish(\"paper-sim-5\"))"
    } else {
        ""
    };
    // The root's path is "."; a missing field is reported at the dict that lacks it, and an
    // unknown one at itself, which its message names already, so at the dict that holds it.
    let path = e.path().to_string();
    // (Inside a tagged enum such as `section` the path stops at the enum.)
    let unknown = message
        .strip_prefix("unknown field `")
        .and_then(|m| m.split_once('`'))
        .map(|(field, _)| field);
    let at = match (unknown, path.rsplit_once('.')) {
        (Some(field), Some((dict, last))) if last == field => dict,
        (Some(field), None) if path == field => "",
        _ => path.as_str(),
    };
    let at = if at.is_empty() || at == "." {
        String::new()
    } else {
        format!("`{at}`: ")
    };
    format!("design: {at}{message}{hint}")
}
