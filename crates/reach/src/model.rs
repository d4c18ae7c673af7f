//! The REACH model: the filter model's FEM state augmented with actuator health,
//! `x = [q; qdot; H]`, as a process and measurement model for the sigma-point filter.

use std::sync::atomic::{AtomicU64, Ordering};

use assrsim::{
    BatchStepper, Gait, ImplicitSettings, ImplicitStepper, Integrator, IterationMatrix, LANES,
    Model, Sensor, State, Stepper,
};
use reach_filter::{MeasurementModel, ProcessModel};

/// The augmented-state model the filter runs: one assrsim step per `f`, the configured sensors'
/// noise-free outputs per `h`.
#[derive(Debug, Clone)]
pub struct ReachModel {
    model: Model,
    gait: Gait,
    sensors: Vec<Sensor>,
    stepper: Stepper,
    health_bounds: [f64; 2],
    n_dof: usize,
    n_act: usize,
    needs_accel: bool,
    meas_dim: usize,
    fault: Option<(f64, f64)>,
    implicit: Option<ImplicitPart>,
    batch: bool,
}

/// The shared half of the implicit integrator: its settings, the iteration matrix refreshed
/// by [`ReachModel::prepare`] and the fallback count (an atomic, as `f` takes `&self`).
#[derive(Debug)]
struct ImplicitPart {
    settings: ImplicitSettings,
    matrix: IterationMatrix,
    state: State,
    health: Vec<f64>,
    fallbacks: AtomicU64,
}

impl Clone for ImplicitPart {
    fn clone(&self) -> Self {
        ImplicitPart {
            settings: self.settings,
            matrix: self.matrix.clone(),
            state: self.state.clone(),
            health: self.health.clone(),
            fallbacks: AtomicU64::new(self.fallbacks.load(Ordering::Relaxed)),
        }
    }
}

/// Per-sigma-point scratch: a stepper with its own buffers, a state and a health vector, so
/// sigma points propagate in parallel without allocating.
#[derive(Debug, Clone)]
pub struct ReachWorkspace {
    stepper: Stepper,
    implicit: Option<ImplicitStepper>,
    // the sigma points of one `f_batch` or `h_batch` call in SIMD lanes (free nodes)
    batch: Option<BatchStepper>,
    // one lane's accelerations, for the IMU outputs of `h_batch`
    acc: Vec<f64>,
    state: State,
    health: Vec<f64>,
}

impl ReachModel {
    /// Build the REACH model over a filter-model instance.
    ///
    /// `dt` is the filter step (s); `substeps` fixes the integrator sub-steps per step (`None`:
    /// from the model's stability limit). Health bounds clip the health the model applies, so a
    /// sigma point outside them still drives a physical torque.
    pub fn new(
        model: Model,
        gait: Gait,
        sensors: Vec<Sensor>,
        dt: f64,
        substeps: Option<usize>,
        health_bounds: [f64; 2],
    ) -> ReachModel {
        let stepper = match substeps {
            Some(n) => Stepper::with_substeps(&model, dt, n),
            None => Stepper::new(&model, dt),
        };
        let n_dof = model.n_dof();
        let n_act = model.n_actuators();
        let needs_accel = sensors.iter().any(|s| s.kind == assrsim::SensorKind::Imu);
        let meas_dim = sensors.iter().map(|s| s.dim()).sum();
        ReachModel {
            model,
            gait,
            sensors,
            stepper,
            health_bounds,
            n_dof,
            n_act,
            needs_accel,
            meas_dim,
            fault: None,
            implicit: None,
            batch: true,
        }
    }

    /// Whether `f_batch` steps [`LANES`] sigma points at once in SIMD lanes
    /// ([`BatchStepper`]), which it does by default where it can: with the explicit integrator
    /// on a model without rigid groups. Batching gives the bits of the point-by-point
    /// propagation (tested), so this switch only changes speed; it exists to measure that.
    pub fn set_batching(&mut self, on: bool) {
        self.batch = on;
    }

    /// Sigma points per `f_batch` call: [`LANES`] when batching applies, else 1.
    pub fn batch_width(&self) -> usize {
        if self.batch && self.implicit.is_none() && BatchStepper::supports(&self.model) {
            LANES
        } else {
            1
        }
    }

    /// Chooses the integrator of the filter model (the default is [`Integrator::Explicit`]).
    /// With [`Integrator::Implicit`], call [`ReachModel::prepare`] at the prior mean before
    /// every prediction.
    pub fn set_integrator(&mut self, integrator: Integrator) {
        self.implicit = match integrator {
            Integrator::Explicit => None,
            Integrator::Implicit(settings) => Some(ImplicitPart {
                settings,
                matrix: IterationMatrix::new(&self.model, self.stepper.dt(), settings.scheme),
                state: self.model.initial_state(),
                health: vec![1.0; self.n_act],
                fallbacks: AtomicU64::new(0),
            }),
        };
    }

    /// Refreshes the implicit integrator's iteration matrix at the augmented state `x` and time
    /// `t` (s), the start of the step that follows; a no-op for the explicit integrator. A
    /// refresh that fails (a non-finite state) keeps the previous matrix, which only slows the
    /// iteration; the points that then miss the tolerance fall back to the explicit stepper.
    pub fn prepare(&mut self, x: &[f64], t: f64) {
        let (off, bounds) = (self.health_offset(), self.health_bounds);
        if let Some(p) = self.implicit.as_mut() {
            split_state(x, off, bounds, &mut p.state, &mut p.health);
            // A failed refresh needs no answer here: the previous matrix stays, and the points
            // it cannot serve fall back (and are counted) in `f`.
            let _ = p
                .matrix
                .refresh(&self.model, &self.gait, &p.health, &p.state, t);
        }
    }

    /// Implicit steps that fell back to the explicit stepper so far (zero for the explicit
    /// integrator).
    pub fn implicit_fallbacks(&self) -> u64 {
        self.implicit
            .as_ref()
            .map_or(0, |p| p.fallbacks.load(Ordering::Relaxed))
    }

    /// Fault injection (for robustness tests): while a step starts at a time `t` with
    /// `from <= t < to`, `f` returns NaN, as a model blowing up would. `None` removes the fault.
    pub fn inject_fault(&mut self, window: Option<(f64, f64)>) {
        self.fault = window;
    }

    /// The filter model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The sensors, in measurement order.
    pub fn sensors(&self) -> &[Sensor] {
        &self.sensors
    }

    /// Number of generalized coordinates of the filter model.
    pub fn n_dof(&self) -> usize {
        self.n_dof
    }

    /// Number of actuators (health states).
    pub fn n_actuators(&self) -> usize {
        self.n_act
    }

    /// Dimension of the augmented state `[q; qdot; H]`.
    pub fn state_dim(&self) -> usize {
        self.health_offset() + self.n_act
    }

    /// Number of measurement rows (all sensors).
    pub fn measurement_dim(&self) -> usize {
        self.meas_dim
    }

    /// Index of the first health entry in the state vector.
    pub fn health_offset(&self) -> usize {
        2 * self.n_dof
    }

    /// Sub-steps per filter step.
    pub fn substeps(&self) -> usize {
        self.stepper.substeps()
    }

    /// The initial augmented state: the straight fish at rest with every health at `h0`.
    pub fn initial_state(&self, h0: f64) -> Vec<f64> {
        let mut x = vec![0.0; self.health_offset() + self.n_act];
        self.model
            .initial_state()
            .write_to(&mut x[..2 * self.n_dof]);
        x[2 * self.n_dof..].fill(h0);
        x
    }

    /// Up to [`LANES`] points of `x` (column-major `n x k`) into the lanes of `batch`, their
    /// health clipped as [`split_state`] clips it (`health` is scratch); a short group repeats
    /// its last point in the spare lanes, whose results the callers drop.
    fn load_lanes(&self, batch: &mut BatchStepper, health: &mut [f64], x: &[f64]) {
        let n = self.state_dim();
        let k = x.len() / n;
        let (nd, off) = (self.n_dof, self.health_offset());
        for lane in 0..LANES {
            let xi = &x[lane.min(k - 1) * n..][..n];
            clip_health(&xi[off..], self.health_bounds, health);
            batch.load(lane, &xi[..nd], &xi[nd..off], health);
        }
    }

    /// The sensors' noise-free outputs at `state` with its accelerations `accel` (empty when
    /// no sensor needs them), in measurement order.
    fn outputs(&self, state: &State, accel: &[f64], out: &mut [f64]) {
        let mut row = 0;
        for s in &self.sensors {
            let d = s.dim();
            s.output(&self.model, state, accel, &mut out[row..row + d]);
            row += d;
        }
    }

    fn load(&self, ws: &mut ReachWorkspace, x: &[f64]) {
        split_state(
            x,
            self.health_offset(),
            self.health_bounds,
            &mut ws.state,
            &mut ws.health,
        );
    }
}

/// `x = [q; qdot; H]` into the FEM state and the health the model applies, clipped to
/// `bounds` so that a sigma point outside them still drives a physical torque.
fn split_state(x: &[f64], off: usize, bounds: [f64; 2], state: &mut State, health: &mut [f64]) {
    state.read_from(&x[..off]);
    clip_health(&x[off..], bounds, health);
}

/// `out = clamp(h, bounds)` per actuator.
fn clip_health(h: &[f64], [lo, hi]: [f64; 2], out: &mut [f64]) {
    for (o, &v) in out.iter_mut().zip(h) {
        *o = v.clamp(lo, hi);
    }
}

impl ProcessModel for ReachModel {
    type Workspace = ReachWorkspace;

    fn state_dim(&self) -> usize {
        ReachModel::state_dim(self)
    }

    fn workspace(&self) -> ReachWorkspace {
        ReachWorkspace {
            batch: (self.batch && BatchStepper::supports(&self.model))
                .then(|| BatchStepper::from_stepper(&self.model, &self.stepper).ok())
                .flatten(),
            acc: vec![0.0; self.n_dof],
            stepper: self.stepper.clone(),
            implicit: self
                .implicit
                .as_ref()
                .map(|p| ImplicitStepper::new(&self.model, p.settings)),
            state: self.model.initial_state(),
            health: vec![1.0; self.n_act],
        }
    }

    fn f(&self, ws: &mut ReachWorkspace, x: &[f64], t: f64, _dt: f64, out: &mut [f64]) {
        if let Some((from, to)) = self.fault {
            if t >= from && t < to {
                out.fill(f64::NAN);
                return;
            }
        }
        self.load(ws, x);
        let done = match (&self.implicit, ws.implicit.as_mut()) {
            (Some(p), Some(imp)) => {
                let ok = imp
                    .step(
                        &self.model,
                        &self.gait,
                        &ws.health,
                        &mut ws.state,
                        t,
                        &p.matrix,
                    )
                    .is_ok();
                if !ok {
                    p.fallbacks.fetch_add(1, Ordering::Relaxed);
                }
                ok
            }
            _ => false,
        };
        if !done {
            // The explicit reference; a failed implicit step left ws.state as loaded.
            ws.stepper
                .step(&self.model, &self.gait, &ws.health, &mut ws.state, t);
        }
        let off = self.health_offset();
        ws.state.write_to(&mut out[..off]);
        // Health is a random walk: its mean carries over, Q adds the spread.
        out[off..].copy_from_slice(&x[off..]);
    }

    fn batch_width(&self) -> usize {
        ReachModel::batch_width(self)
    }

    /// Up to [`LANES`] points in the lanes of one [`BatchStepper`]; a short last group repeats
    /// its last point in the spare lanes, whose results are dropped.
    fn f_batch(&self, ws: &mut ReachWorkspace, x: &[f64], t: f64, dt: f64, out: &mut [f64]) {
        let n = ReachModel::state_dim(self);
        // A lone point (the last group of 137 = 34 x 4 + 1) costs about 0.7 of a four-lane
        // step's instructions when stepped alone; the lanes give the scalar kernel's bits, so
        // the answer is the same either way.
        if ws.batch.is_none() || self.batch_width() == 1 || x.len() == n {
            for (xi, oi) in x.chunks(n).zip(out.chunks_mut(n)) {
                self.f(ws, xi, t, dt, oi);
            }
            return;
        }
        if let Some((from, to)) = self.fault {
            if t >= from && t < to {
                out.fill(f64::NAN);
                return;
            }
        }
        let (nd, off) = (self.n_dof, self.health_offset());
        let Some(batch) = ws.batch.as_mut() else {
            return;
        };
        self.load_lanes(batch, &mut ws.health, x);
        batch.step(&self.model, &self.gait, t);
        for (lane, (xi, oi)) in x.chunks(n).zip(out.chunks_mut(n)).enumerate() {
            let (q, rest) = oi.split_at_mut(nd);
            batch.store(lane, q, &mut rest[..off - nd]);
            // Health is a random walk: its mean carries over, Q adds the spread.
            oi[off..].copy_from_slice(&xi[off..]);
        }
    }
}

impl MeasurementModel for ReachModel {
    type Workspace = ReachWorkspace;

    fn measurement_dim(&self) -> usize {
        ReachModel::measurement_dim(self)
    }

    fn workspace(&self) -> ReachWorkspace {
        ProcessModel::workspace(self)
    }

    fn h(&self, ws: &mut ReachWorkspace, x: &[f64], t: f64, out: &mut [f64]) {
        self.load(ws, x);
        let accel: &[f64] = if self.needs_accel {
            ws.stepper
                .accelerations(&self.model, &self.gait, &ws.health, &ws.state, t)
        } else {
            &[]
        };
        self.outputs(&ws.state, accel, out);
    }

    /// [`LANES`] when the sensors need accelerations (an IMU) and batching applies (a model
    /// without rigid groups), else 1: the other sensors read the state only.
    fn batch_width(&self) -> usize {
        if self.needs_accel && self.batch && BatchStepper::supports(&self.model) {
            LANES
        } else {
            1
        }
    }

    /// The accelerations of up to [`LANES`] points from one batched force evaluation; the
    /// sensors' outputs per point as in `h`.
    fn h_batch(&self, ws: &mut ReachWorkspace, x: &[f64], t: f64, out: &mut [f64]) {
        let n = ReachModel::state_dim(self);
        let m = self.meas_dim;
        let Some(batch) = ws.batch.as_mut() else {
            for (xi, oi) in x.chunks(n).zip(out.chunks_mut(m)) {
                self.h(ws, xi, t, oi);
            }
            return;
        };
        self.load_lanes(batch, &mut ws.health, x);
        batch.accelerations(&self.model, &self.gait, t);
        for (lane, (xi, oi)) in x.chunks(n).zip(out.chunks_mut(m)).enumerate() {
            ws.state.read_from(&xi[..self.health_offset()]);
            batch.acceleration(lane, &mut ws.acc);
            self.outputs(&ws.state, &ws.acc, oi);
        }
    }
}
