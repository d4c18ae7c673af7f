//! Fixed-sub-step velocity Verlet (kick–drift–kick) with a preallocated workspace
//! (`docs/design/model.md` section 4.2).

use crate::error::StepError;
use crate::forces::Workspace;
use crate::gait::{Gait, GaitFactors};
use crate::model::{Model, State};

/// Work counters of a [`Stepper`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepCounters {
    /// Calls of [`Stepper::step`].
    pub steps: u64,
    /// Sub-steps taken.
    pub substeps: u64,
    /// Force (acceleration) evaluations, including [`Stepper::accelerations`].
    pub force_evals: u64,
    /// Steps whose first kick reused the last acceleration of the previous step (FSAL).
    pub fsal_hits: u64,
}

/// The integrator with its workspace. `Clone + Send`; one per thread.
///
/// Each sub-step of length h = dt/n:
/// `v += h/2 a; q += h v; a = M(q)^-1 F(q, v, t+h); v += h/2 a`, where F uses the half-step
/// velocity. The final acceleration of a step is reused by the next step (first-same-as-last)
/// when that step starts from exactly the state, time, gait and health the previous one ended
/// with; otherwise the acceleration is recomputed.
#[derive(Debug, Clone)]
pub struct Stepper {
    dt: f64,
    n_sub: usize,
    h: f64,
    ws: Workspace,
    acc: Vec<f64>,
    acc_out: Vec<f64>,
    // FSAL cache key
    cache_valid: bool,
    cache_t: f64,
    cache_q: Vec<f64>,
    cache_v: Vec<f64>,
    cache_health: Vec<f64>,
    cache_gait: Gait,
    // the gait law's per-step factors, refreshed at the start of every step
    law: GaitFactors,
    // time of the torques in ws.u
    u_time: f64,
    counters: StepCounters,
}

impl Stepper {
    /// A stepper for output step `dt` (s) with `ceil(dt / model.stable_substep())` sub-steps.
    ///
    /// # Panics
    /// If `dt` is not a finite positive number; use [`Stepper::try_new`] for unchecked input.
    pub fn new(model: &Model, dt: f64) -> Stepper {
        Stepper::try_new(model, dt).expect("Stepper::new: invalid dt")
    }

    /// Like [`Stepper::new`] but returns an error for a bad `dt`.
    pub fn try_new(model: &Model, dt: f64) -> Result<Stepper, StepError> {
        check_dt(dt)?;
        let n = (dt / model.stable_substep()).ceil().max(1.0);
        if n > 1e9 {
            return Err(StepError::InvalidValue {
                field: "dt".into(),
                value: crate::Num(dt).to_string(),
                reason: "needs more than 1e9 sub-steps".into(),
            });
        }
        Ok(Stepper::build(model, dt, n as usize))
    }

    /// A stepper with an explicit number of sub-steps `n` (>= 1; 0 is treated as 1).
    ///
    /// # Panics
    /// If `dt` is not a finite positive number.
    pub fn with_substeps(model: &Model, dt: f64, n: usize) -> Stepper {
        check_dt(dt).expect("Stepper::with_substeps: invalid dt");
        Stepper::build(model, dt, n.max(1))
    }

    fn build(model: &Model, dt: f64, n: usize) -> Stepper {
        let nd = model.n_dof();
        let na = model.n_actuators();
        Stepper {
            dt,
            n_sub: n,
            h: dt / n as f64,
            ws: Workspace::new(model),
            acc: vec![0.0; nd],
            acc_out: vec![0.0; nd],
            cache_valid: false,
            cache_t: f64::NAN,
            cache_q: vec![0.0; nd],
            cache_v: vec![0.0; nd],
            cache_health: vec![0.0; na],
            cache_gait: Gait::paper_default(na),
            law: GaitFactors::new(na),
            u_time: f64::NAN,
            counters: StepCounters::default(),
        }
    }

    /// Number of sub-steps per step.
    pub fn substeps(&self) -> usize {
        self.n_sub
    }
    /// Output step. Units: s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Sub-step h = dt / substeps. Units: s.
    pub fn substep(&self) -> f64 {
        self.h
    }
    /// Work counters.
    pub fn counters(&self) -> &StepCounters {
        &self.counters
    }
    /// Forgets the cached acceleration (the next step recomputes it).
    pub fn invalidate(&mut self) {
        self.cache_valid = false;
    }

    /// u_k = health_k * gait.torque(k, t) into the workspace (health missing -> 1), through
    /// the factors of the last `self.law.prepare(gait)`.
    #[inline]
    fn set_torques(&mut self, gait: &Gait, health: &[f64], t: f64) {
        self.law.torques_into(gait, t, health, &mut self.ws.u);
        self.u_time = t;
    }

    fn cache_hit(&self, gait: &Gait, health: &[f64], state: &State, t: f64) -> bool {
        self.cache_valid
            && (t - self.cache_t).abs() <= 1e-9 * self.dt
            && state.q == self.cache_q
            && state.v == self.cache_v
            && health.len() >= self.cache_health.len()
            && health[..self.cache_health.len()] == self.cache_health[..]
            && *gait == self.cache_gait
    }

    /// Advances `state` from `t` to `t + dt` in place. Torques `u_i = health[i] *
    /// gait.torque(i, t_sub)` are evaluated at every sub-step. Does not allocate (except on the
    /// first call with a gait whose vectors are longer than the cached ones).
    pub fn step(&mut self, model: &Model, gait: &Gait, health: &[f64], state: &mut State, t: f64) {
        self.counters.steps += 1;
        self.law.prepare(gait);
        if self.cache_hit(gait, health, state, t) {
            self.counters.fsal_hits += 1;
        } else {
            self.set_torques(gait, health, t);
            self.ws.accel(model, &state.q, &state.v, &mut self.acc);
            self.counters.force_evals += 1;
        }
        let h = self.h;
        let hh = 0.5 * h;
        let nd = state.q.len();
        for j in 0..self.n_sub {
            let t1 = t + (j + 1) as f64 * h;
            {
                let (q, v, a) = (&mut state.q[..nd], &mut state.v[..nd], &self.acc[..nd]);
                for k in 0..nd {
                    v[k] += hh * a[k];
                    q[k] += h * v[k];
                }
            }
            self.set_torques(gait, health, t1);
            self.ws.accel(model, &state.q, &state.v, &mut self.acc);
            let (v, a) = (&mut state.v[..nd], &self.acc[..nd]);
            for k in 0..nd {
                v[k] += hh * a[k];
            }
        }
        self.counters.substeps += self.n_sub as u64;
        self.counters.force_evals += self.n_sub as u64;
        // remember the end point for FSAL
        self.cache_t = t + self.dt;
        self.cache_q.copy_from_slice(&state.q);
        self.cache_v.copy_from_slice(&state.v);
        let nh = self.cache_health.len();
        for k in 0..nh {
            self.cache_health[k] = health.get(k).copied().unwrap_or(f64::NAN);
        }
        copy_gait(&mut self.cache_gait, gait);
        self.cache_valid = health.len() >= nh;
    }

    /// Generalized accelerations at (state, t) with torques `health[i]*gait.torque(i, t)`
    /// (for the IMU model). Units: m/s^2, m/s^2, rad/s^2 per body. Does not allocate.
    pub fn accelerations(
        &mut self,
        model: &Model,
        gait: &Gait,
        health: &[f64],
        state: &State,
        t: f64,
    ) -> &[f64] {
        self.law.prepare(gait);
        self.set_torques(gait, health, t);
        self.ws.accel(model, &state.q, &state.v, &mut self.acc_out);
        self.counters.force_evals += 1;
        &self.acc_out
    }

    /// The actuator torques used in the last force evaluation, `health[i] *
    /// gait.torque(i, last_torques_time())` to the bit. Units: N*m.
    pub fn last_torques(&self) -> &[f64] {
        &self.ws.u
    }

    /// Time of [`Stepper::last_torques`]: after [`Stepper::step`] from `t`, its last sub-step
    /// (`t + dt` to round-off); after [`Stepper::accelerations`] at `t`, `t`; NaN before any
    /// force evaluation. Units: s.
    pub fn last_torques_time(&self) -> f64 {
        self.u_time
    }
}

fn check_dt(dt: f64) -> Result<(), StepError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(StepError::InvalidValue {
            field: "dt".into(),
            value: crate::Num(dt).to_string(),
            reason: "must be a finite number > 0".into(),
        })
    }
}

/// Field-wise copy that reuses the destination's allocations.
fn copy_gait(dst: &mut Gait, src: &Gait) {
    dst.c_a = src.c_a;
    dst.c_w = src.c_w;
    dst.c_o = src.c_o;
    dst.omega = src.omega;
    dst.amplitude.clone_from(&src.amplitude);
    dst.phase.clone_from(&src.phase);
    dst.tau_offset.clone_from(&src.tau_offset);
    dst.ramp_s = src.ramp_s;
    dst.waveform = src.waveform;
}
