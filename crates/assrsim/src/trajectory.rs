//! One trajectory (a truth, a dry rod) advanced by a few implicit steps per output step, at a
//! cost linear in the mesh (`docs/design/model.md` section 4.6).
//!
//! Why: the explicit [`crate::Stepper`] must resolve the stiffest mode of the mesh, and for a
//! beam that frequency grows as the square of the number of elements, so its cost grows as
//! their cube (10 / 26 / 116 sub-steps per 0.01 s at 10 / 20 / 40 elements). The implicit step
//! of [`crate::implicit`] is L-stable, so its step is set by the modes that matter instead: the
//! first three bending modes, whose frequencies converge as the mesh is refined. The number of
//! steps per output step then stops growing with the mesh, and each step costs force
//! evaluations and banded solves, both linear in it.
//!
//! # The step length
//! A scheme lengthens a mode's period by about `c (ω h)²`: `c = 1/24` for Bathe's (measured in
//! `docs/results/implicit_scalar.py`: +0.121 % at ω h = 0.173, +3.10 % at 0.890), `1/12` for
//! the trapezoidal rule. The default step keeps that at or below
//! [`TrajectorySettings::period_error`] (0.5 %, the tolerance of the free–free frequency test
//! T2) for the third dry bending mode: `h ≤ sqrt(period_error / c) / ω₃`. This is a physical choice, made on the model's own
//! frequencies, not on any trajectory. The stiffer modes above are damped, as the
//! Kelvin–Voigt damping does physically; the numerical damping of each mode is stated in
//! `docs/results/perf.md`.
//!
//! # When an iteration does not converge
//! The iteration matrix is rebuilt every [`TrajectorySettings::refresh_every`] steps. A step
//! whose last iteration misses `fail_tol` is taken again after a rebuild at its own start; if
//! that misses too, the explicit stepper takes it (counted in
//! [`TrajectoryCounters::explicit_fallbacks`]). So [`ImplicitTrajectory::step`] cannot fail,
//! like [`crate::Stepper::step`].

use crate::error::StepError;
use crate::gait::Gait;
use crate::implicit::{ImplicitSettings, ImplicitStepper, IterationMatrix, Scheme};
use crate::model::{Model, State};
use crate::stepper::Stepper;

/// A scheme's relative period error per `(ω h)²` at small `ω h`: `1/12` for the trapezoidal
/// rule (the classical result), about half that for Bathe's (0.0404 and 0.0393 measured at
/// `ω h` = 0.17 and 0.89 by `docs/results/implicit_scalar.py`; 1/24 = 0.0417). Units: 1.
fn period_error_per_wh2(scheme: Scheme) -> f64 {
    match scheme {
        Scheme::Trapezoidal => 1.0 / 12.0,
        Scheme::Bathe => 1.0 / 24.0,
    }
}

/// Settings of an [`ImplicitTrajectory`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySettings {
    /// Implicit steps per output step; 0 chooses them from `period_error`. Units: 1.
    pub substeps: usize,
    /// With `substeps = 0`: the largest period error of the third dry bending mode that the
    /// step may cause. Units: 1 (a fraction).
    pub period_error: f64,
    /// Steps between rebuilds of the iteration matrix (1: every step; 0: once per output
    /// step, that is every `substeps` steps). A step that misses `fail_tol` also rebuilds it.
    /// Units: 1.
    pub refresh_every: usize,
    /// The implicit step itself.
    pub implicit: ImplicitSettings,
}

impl Default for TrajectorySettings {
    /// Bathe, steps chosen for a 0.5 % period error of the third mode, the matrix rebuilt at
    /// every output step, two iterations per stage, `fail_tol = 1e-3` m/s.
    ///
    /// Two iterations: the linearised guess already settles the stiff modes. On the dry rod at
    /// 20 elements, the bends of two iterations differ from those of six by 4.3e-6 of their
    /// RMS, one iteration by 2.8e-4, and the scheme itself from the explicit run by 2.8e-3
    /// (measured, `docs/results/perf.md`, lever 8). `fail_tol`: the last increment after two
    /// iterations is about 1e-4 m/s there, so ten times that marks an iteration that is not
    /// contracting (1e-6 failed almost every step with two iterations, measured).
    fn default() -> Self {
        TrajectorySettings {
            substeps: 0,
            period_error: 0.005,
            refresh_every: 0,
            implicit: ImplicitSettings {
                scheme: Scheme::Bathe,
                iterations: 2,
                fail_tol: 1e-3,
            },
        }
    }
}

/// Work counters of an [`ImplicitTrajectory`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrajectoryCounters {
    /// Output steps.
    pub steps: u64,
    /// Implicit steps that converged (the first or the second time).
    pub implicit_steps: u64,
    /// Rebuilds of the iteration matrix (scheduled and after a miss).
    pub refreshes: u64,
    /// Implicit steps taken again after a rebuild.
    pub retries: u64,
    /// Implicit steps that the explicit stepper took instead.
    pub explicit_fallbacks: u64,
    /// Force evaluations of the implicit steps (the rebuilds' 19 each not included).
    pub force_evals: u64,
}

/// One trajectory advanced by implicit steps (see the module documentation). Owns its
/// iteration matrix, its scratch and an explicit stepper for the steps that miss. Does not
/// allocate in [`ImplicitTrajectory::step`].
#[derive(Debug, Clone)]
pub struct ImplicitTrajectory {
    dt: f64,
    substeps: usize,
    refresh_every: usize,
    since_refresh: usize,
    matrix: IterationMatrix,
    stepper: ImplicitStepper,
    fallback: Stepper,
    counters: TrajectoryCounters,
}

impl ImplicitTrajectory {
    /// A trajectory stepper for `model` with output step `dt` (s).
    ///
    /// # Panics
    /// On the settings [`ImplicitTrajectory::try_new`] refuses.
    pub fn new(model: &Model, dt: f64, settings: TrajectorySettings) -> ImplicitTrajectory {
        ImplicitTrajectory::try_new(model, dt, settings).expect("ImplicitTrajectory::new")
    }

    /// Like [`ImplicitTrajectory::new`], but refuses, naming the field, each of these unless
    /// it is a finite number above 0:
    /// * `dt`;
    /// * `period_error` when `substeps = 0` (no step count meets a zero error);
    /// * `fail_tol` (every step would miss it, or none could).
    ///
    /// `iterations = 0` is taken as 1, as by [`ImplicitStepper::new`].
    pub fn try_new(
        model: &Model,
        dt: f64,
        settings: TrajectorySettings,
    ) -> Result<ImplicitTrajectory, StepError> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(StepError::InvalidValue {
                    field: field.into(),
                    value: crate::Num(v).to_string(),
                    reason: "must be a finite number > 0".into(),
                })
            }
        };
        positive("dt", dt)?;
        positive("fail_tol", settings.implicit.fail_tol)?;
        let substeps = if settings.substeps > 0 {
            settings.substeps
        } else {
            positive("period_error", settings.period_error)?;
            Self::substeps_for(model, dt, settings.implicit.scheme, settings.period_error)
        };
        let h = dt / substeps as f64;
        Ok(ImplicitTrajectory {
            dt,
            substeps,
            refresh_every: if settings.refresh_every > 0 {
                settings.refresh_every
            } else {
                substeps
            },
            since_refresh: 0,
            matrix: IterationMatrix::new(model, h, settings.implicit.scheme),
            stepper: ImplicitStepper::new(model, settings.implicit),
            fallback: Stepper::try_new(model, h)?,
            counters: TrajectoryCounters::default(),
        })
    }

    /// Steps per output step `dt` for a period error of at most `period_error` under `scheme`
    /// in the third dry bending mode (the highest bending mode if the model has fewer).
    /// `period_error` must be a finite number > 0 (as [`ImplicitTrajectory::try_new`]
    /// checks); otherwise, and for a model without bending modes, this is 1. Units: 1.
    pub fn substeps_for(model: &Model, dt: f64, scheme: Scheme, period_error: f64) -> usize {
        let f = model.natural_frequencies(false);
        // the first three entries are the free body's rigid motions
        let bending = &f[f.len().min(3)..];
        let Some(&f3) = bending.get(2).or(bending.last()) else {
            return 1;
        };
        let wh = (period_error.max(0.0) / period_error_per_wh2(scheme)).sqrt();
        let h_max = wh / (2.0 * std::f64::consts::PI * f3);
        if !(h_max.is_finite() && h_max > 0.0) {
            return 1;
        }
        ((dt / h_max).ceil() as usize).max(1)
    }

    /// Implicit steps per output step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }
    /// Output step. Units: s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Work counters.
    pub fn counters(&self) -> &TrajectoryCounters {
        &self.counters
    }
    /// Rebuilds the iteration matrix before the next step (after a jump in the state).
    pub fn invalidate(&mut self) {
        self.since_refresh = 0;
    }

    /// Advances `state` from `t` to `t + dt` with torques `health * gait.torque`. Does not
    /// allocate.
    pub fn step(&mut self, model: &Model, gait: &Gait, health: &[f64], state: &mut State, t: f64) {
        self.counters.steps += 1;
        let h = self.dt / self.substeps as f64;
        for j in 0..self.substeps {
            let ts = t + j as f64 * h;
            if self.since_refresh == 0 {
                // a failed rebuild keeps the last matrix; a step it cannot serve is retried
                self.counters.refreshes += 1;
                let _ = self.matrix.refresh(model, gait, health, state, ts);
            }
            self.since_refresh = (self.since_refresh + 1) % self.refresh_every;
            let evals = self.stepper.counters().force_evals;
            let mut ok = self
                .stepper
                .step(model, gait, health, state, ts, &self.matrix)
                .is_ok();
            if !ok {
                self.counters.retries += 1;
                self.counters.refreshes += 1;
                ok = self.matrix.refresh(model, gait, health, state, ts).is_ok()
                    && self
                        .stepper
                        .step(model, gait, health, state, ts, &self.matrix)
                        .is_ok();
            }
            self.counters.force_evals += self.stepper.counters().force_evals - evals;
            if ok {
                self.counters.implicit_steps += 1;
            } else {
                // the implicit step leaves the state as it was on error
                self.counters.explicit_fallbacks += 1;
                self.fallback.invalidate();
                self.fallback.step(model, gait, health, state, ts);
            }
        }
    }
}
