//! An implicit one-step integrator for the filter model: Bathe's composite scheme (or the
//! trapezoidal rule) over the whole output step, solved by a fixed number of simplified Newton
//! iterations with one iteration matrix that is built at a reference state and shared by every
//! caller (`docs/design/model.md` section 4.4).
//!
//! Why: the explicit [`crate::Stepper`] must resolve the stiff nodal-rotation modes
//! (ω_max ≈ 9700 rad/s at 20 elements, 26 sub-steps per 0.01 s), which the swimming never
//! excites. An L-stable implicit step takes the 0.01 s filter step whole and damps those modes,
//! as the Kelvin–Voigt damping does physically. The sigma points of one filter step lie close to
//! their mean, so one Jacobian at the mean serves all 2n + 1 of them: each point pays only
//! force evaluations and a matrix-vector product per iteration.
//!
//! # Equations
//! The model is `q'' = g(q, q', t) = M(q)^-1 F(q, q', t)`. Each implicit stage solves for its
//! end acceleration `a`, given the stage's known parts `(q_p, v_p)` and its weight `Γ`:
//!
//! ```text
//! q = q_p + Γ² a,   v = v_p + Γ a,   r(a) = a - g(q, v, t_s) = 0
//! a <- a - S^-1 r(a),   S = I - Γ² G_q - Γ G_v,   G_q = ∂g/∂q, G_v = ∂g/∂q'  (at the reference)
//! ```
//!
//! With `a_0 = g(q_0, v_0, t)`:
//! * **Bathe** (Bathe & Baig 2005; the same as TR-BDF2, Bank et al. 1985): a trapezoidal step
//!   to `t + γh`, then the three-point backward difference through `t`, `t + γh`, `t + h`,
//!   `c_1 = (1-γ)/(γh)`, `c_2 = -1/((1-γ)γh)`, `c_3 = (2-γ)/((1-γ)h)`:
//!   `v_1 = c_1 q_0 + c_2 q_γ + c_3 q_1`, `a_1 = c_1 v_0 + c_2 v_γ + c_3 v_1`. The split
//!   `γ = 2 - √2` makes both stages' weights equal, `Γ = γh/2 = (1-γ)h/(2-γ)`, so one matrix
//!   serves both. Second order and L-stable: the spectral radius falls to 0 as ωh grows, while
//!   a swimming mode (ωh ≈ 0.1) keeps its period and amplitude (`tests/implicit.rs`).
//! * **trapezoidal** (Newmark β = 1/4, γ = 1/2), one stage over h, `Γ = h/2`:
//!   `q_p = q_0 + h v_0 + h²/4 a_0`, `v_p = v_0 + h/2 a_0`. Second order, no numerical damping
//!   (high modes keep `|R| -> 1`).
//!
//! Every stage takes the same fixed number of iterations. A stopping test would make the step
//! a piecewise function of the state, with jumps of the size of its tolerance between
//! neighbouring sigma points; the unscented transform divides such jumps by the points' spread
//! (about 1e-5 with the default α = 1e-3), so it must see a smooth map. The last increment is
//! checked instead: above `fail_tol` the step is reported ([`ImplicitError::NotConverged`]) and
//! the caller falls back to the explicit stepper.
//!
//! The Jacobians are forward differences of `g` at the reference state; the mesh couples only
//! neighbouring bodies, so three colours of bodies (3 × 3 = 9 directions each for q and q')
//! recover them exactly as a dense difference would, in 19 force evaluations.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::lu::partial_pivoting::{factor, inverse};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};

use crate::gait::{Gait, GaitFactors};
use crate::model::{Model, State, Workspace};

/// The implicit scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheme {
    /// Bathe's composite trapezoidal / three-point backward difference step with the split
    /// `γ = 2 - √2` (TR-BDF2): second order, L-stable.
    #[default]
    Bathe,
    /// The trapezoidal rule (Newmark average acceleration): second order, no numerical
    /// damping.
    Trapezoidal,
}

impl Scheme {
    /// The scheme's name as written in a scenario (`"bathe"`, `"trapezoidal"`).
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Bathe => "bathe",
            Scheme::Trapezoidal => "trapezoidal",
        }
    }
}

/// Settings of the implicit step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImplicitSettings {
    /// The scheme.
    pub scheme: Scheme,
    /// Simplified Newton iterations per stage (fixed, see the module documentation). Units: 1.
    pub iterations: usize,
    /// A step whose last iteration still changed a velocity by more than this, `Γ |Δa|_∞`,
    /// is reported as not converged. Units: m/s (and rad/s for the rotation rows).
    pub fail_tol: f64,
}

impl Default for ImplicitSettings {
    /// Bathe, three iterations per stage, `fail_tol = 1e-3`. On a swimming state of the
    /// 20-element fish the iteration contracts 25- to 70-fold per iteration (measured), and
    /// the third increment is about 1e-6 m/s, a thousandth of the default filter's velocity
    /// process noise (1e-3 m/s per step). A last increment of `fail_tol`, that noise, leaves
    /// an error of a few percent of it.
    fn default() -> Self {
        ImplicitSettings {
            scheme: Scheme::Bathe,
            iterations: 3,
            fail_tol: 1e-3,
        }
    }
}

/// Which integrator advances a model instance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Integrator {
    /// The explicit fixed-sub-step velocity Verlet of [`crate::Stepper`] (the reference).
    #[default]
    Explicit,
    /// The implicit step of this module over the whole output step.
    Implicit(ImplicitSettings),
}

/// Why an implicit step failed; the state is left unchanged.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ImplicitError {
    /// The last simplified Newton iteration still changed a velocity by more than
    /// `fail_tol`.
    #[error("implicit stage {stage}: the last iteration changed a velocity by {change:e}")]
    NotConverged {
        /// Stage (0: the first).
        stage: usize,
        /// `Γ |Δa|_∞` of the last iteration. Units: m/s.
        change: f64,
    },
    /// A force evaluation or the iteration produced a non-finite value.
    #[error("implicit stage {stage} produced a non-finite value")]
    NonFinite {
        /// Stage (0: the first).
        stage: usize,
    },
    /// The iteration matrix of a stage is singular at the reference state.
    #[error("the iteration matrix is singular at the reference state")]
    Singular,
}

/// Work counters of an [`ImplicitStepper`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImplicitCounters {
    /// Steps attempted.
    pub steps: u64,
    /// Newton iterations, all stages.
    pub iterations: u64,
    /// Force evaluations (one per iteration plus one per step for `a_0`).
    pub force_evals: u64,
    /// Steps that returned an error.
    pub failures: u64,
}

/// Bathe's split: the first stage ends at `t + BATHE_SPLIT h`. Units: 1.
const BATHE_SPLIT: f64 = 2.0 - std::f64::consts::SQRT_2;

/// The stage weight Γ of a scheme for step h (both of Bathe's stages share it). Units: s.
fn stage_weight(scheme: Scheme, h: f64) -> f64 {
    match scheme {
        Scheme::Trapezoidal => h / 2.0,
        Scheme::Bathe => BATHE_SPLIT * h / 2.0,
    }
}

/// The inverse iteration matrix `S^-1` of a scheme at a reference state, with the scratch that
/// rebuilds it. One per filter; [`IterationMatrix::refresh`] once per step, then shared
/// read-only by every [`ImplicitStepper`].
pub struct IterationMatrix {
    scheme: Scheme,
    dt: f64,
    n: usize,
    inv: Mat<f64>,
    gq: Mat<f64>,
    gv: Mat<f64>,
    lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    mem: MemBuffer,
    ws: Workspace,
    law: GaitFactors,
    q: Vec<f64>,
    v: Vec<f64>,
    g0: Vec<f64>,
    g1: Vec<f64>,
    body_of_dof: Vec<usize>,
    refreshes: u64,
}

impl std::fmt::Debug for IterationMatrix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IterationMatrix")
            .field("scheme", &self.scheme)
            .field("dt", &self.dt)
            .field("n", &self.n)
            .field("refreshes", &self.refreshes)
            .finish()
    }
}

impl Clone for IterationMatrix {
    fn clone(&self) -> Self {
        IterationMatrix {
            scheme: self.scheme,
            dt: self.dt,
            n: self.n,
            inv: self.inv.clone(),
            gq: self.gq.clone(),
            gv: self.gv.clone(),
            lu: self.lu.clone(),
            perm: self.perm.clone(),
            perm_inv: self.perm_inv.clone(),
            mem: MemBuffer::new(Self::scratch(self.n)),
            ws: self.ws.clone(),
            law: self.law.clone(),
            q: self.q.clone(),
            v: self.v.clone(),
            g0: self.g0.clone(),
            g1: self.g1.clone(),
            body_of_dof: self.body_of_dof.clone(),
            refreshes: self.refreshes,
        }
    }
}

/// Forward-difference step of the Jacobians: about sqrt(machine epsilon) for state entries of
/// order one (m, rad, m/s, rad/s). Units: as the state entry.
const FD_STEP: f64 = 1e-7;

impl IterationMatrix {
    /// The matrix for `model`, output step `dt` (s) and `scheme`, built at the model's initial
    /// state with every health at 1 (call [`IterationMatrix::refresh`] at the state to step
    /// from).
    pub fn new(model: &Model, dt: f64, scheme: Scheme) -> IterationMatrix {
        let n = model.n_dof();
        let body_of_dof = (0..n).map(|d| d / 3).collect();
        let mut m = IterationMatrix {
            scheme,
            dt,
            n,
            inv: Mat::zeros(n, n),
            gq: Mat::zeros(n, n),
            gv: Mat::zeros(n, n),
            lu: Mat::zeros(n, n),
            perm: vec![0; n],
            perm_inv: vec![0; n],
            mem: MemBuffer::new(Self::scratch(n)),
            ws: Workspace::new(model),
            law: GaitFactors::new(model.n_actuators()),
            q: vec![0.0; n],
            v: vec![0.0; n],
            g0: vec![0.0; n],
            g1: vec![0.0; n],
            body_of_dof,
            refreshes: 0,
        };
        let st = model.initial_state();
        let health = vec![1.0; model.n_actuators()];
        let gait = Gait::paper_default(model.n_actuators());
        // At rest S is the identity plus a positive stiffness term: invertible; a failure here
        // would show again at the first refresh, which the caller checks.
        let _ = m.refresh(model, &gait, &health, &st, 0.0);
        m
    }

    fn scratch(n: usize) -> StackReq {
        factor::lu_in_place_scratch::<usize, f64>(n, n, Par::Seq, Default::default())
            .or(inverse::inverse_scratch::<usize, f64>(n, Par::Seq))
    }

    /// The scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }
    /// The output step the matrix is built for. Units: s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Calls of [`IterationMatrix::refresh`].
    pub fn refreshes(&self) -> u64 {
        self.refreshes
    }

    /// Rebuilds the Jacobians at `(state, t)` with torques `health * gait.torque(t)`, and `S^-1`
    /// from them: 19 force evaluations, one LU and one inverse. Does not allocate.
    pub fn refresh(
        &mut self,
        model: &Model,
        gait: &Gait,
        health: &[f64],
        state: &State,
        t: f64,
    ) -> Result<(), ImplicitError> {
        self.refreshes += 1;
        let n = self.n;
        self.law.prepare(gait);
        self.law.torques_into(gait, t, health, &mut self.ws.u);
        self.q.copy_from_slice(&state.q);
        self.v.copy_from_slice(&state.v);
        self.ws.accel(model, &self.q, &self.v, &mut self.g0);
        if self.g0.iter().any(|x| !x.is_finite()) {
            return Err(ImplicitError::NonFinite { stage: 0 });
        }
        for which in 0..2 {
            for colour in 0..9 {
                let (body_colour, comp) = (colour / 3, colour % 3);
                let perturbed =
                    |d: usize, bod: &[usize]| d % 3 == comp && bod[d] % 3 == body_colour;
                {
                    let x = if which == 0 { &mut self.q } else { &mut self.v };
                    for d in 0..n {
                        if perturbed(d, &self.body_of_dof) {
                            x[d] += FD_STEP;
                        }
                    }
                }
                self.ws.accel(model, &self.q, &self.v, &mut self.g1);
                {
                    let x = if which == 0 { &mut self.q } else { &mut self.v };
                    let src = if which == 0 { &state.q } else { &state.v };
                    x.copy_from_slice(src);
                }
                let g = if which == 0 {
                    &mut self.gq
                } else {
                    &mut self.gv
                };
                for col in 0..n {
                    if !perturbed(col, &self.body_of_dof) {
                        continue;
                    }
                    // col's body and its neighbours are the only rows it reaches, and the only
                    // perturbed body those rows see (the rest of the column stays zero)
                    let bc = self.body_of_dof[col];
                    let rows = 3 * bc.saturating_sub(1)..(3 * (bc + 2)).min(n);
                    for row in rows {
                        g[(row, col)] = (self.g1[row] - self.g0[row]) / FD_STEP;
                    }
                }
            }
        }
        let gam = stage_weight(self.scheme, self.dt);
        let b = gam * gam;
        for j in 0..n {
            for i in 0..n {
                let id = if i == j { 1.0 } else { 0.0 };
                self.lu[(i, j)] = id - b * self.gq[(i, j)] - gam * self.gv[(i, j)];
            }
        }
        if self.lu.as_ref().has_nan() || !self.lu.as_ref().is_all_finite() {
            return Err(ImplicitError::NonFinite { stage: 0 });
        }
        let stack = MemStack::new(&mut self.mem);
        let (_, perm) = factor::lu_in_place(
            self.lu.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            Par::Seq,
            stack,
            Default::default(),
        );
        // The factors share one matrix: L below the diagonal (unit diagonal implied), U on and
        // above it; each inverse routine reads only its own triangle.
        let lu = self.lu.as_ref();
        if (0..n).any(|i| !(lu[(i, i)].is_finite() && lu[(i, i)] != 0.0)) {
            return Err(ImplicitError::Singular);
        }
        inverse::inverse(self.inv.as_mut(), lu, lu, perm, Par::Seq, stack);
        Ok(())
    }
}

/// Per-caller scratch of the implicit step (one per sigma point or thread). `Clone + Send`.
#[derive(Debug, Clone)]
pub struct ImplicitStepper {
    settings: ImplicitSettings,
    ws: Workspace,
    law: GaitFactors,
    a0: Vec<f64>,
    a: Vec<f64>,
    g: Vec<f64>,
    r: Mat<f64>,
    da: Mat<f64>,
    qp: Vec<f64>,
    vp: Vec<f64>,
    qs: Vec<f64>,
    vs: Vec<f64>,
    counters: ImplicitCounters,
}

impl ImplicitStepper {
    /// Scratch for `model` with `settings` (`iterations` of 0 is treated as 1).
    pub fn new(model: &Model, settings: ImplicitSettings) -> ImplicitStepper {
        let n = model.n_dof();
        let z = vec![0.0; n];
        let settings = ImplicitSettings {
            iterations: settings.iterations.max(1),
            ..settings
        };
        ImplicitStepper {
            settings,
            ws: Workspace::new(model),
            law: GaitFactors::new(model.n_actuators()),
            a0: z.clone(),
            a: z.clone(),
            g: z.clone(),
            r: Mat::zeros(n, 1),
            da: Mat::zeros(n, 1),
            qp: z.clone(),
            vp: z.clone(),
            qs: z.clone(),
            vs: z,
            counters: ImplicitCounters::default(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &ImplicitSettings {
        &self.settings
    }
    /// Work counters.
    pub fn counters(&self) -> &ImplicitCounters {
        &self.counters
    }

    /// Advances `state` from `t` to `t + matrix.dt()` with torques `health * gait.torque`,
    /// iterating with `matrix` (refreshed at a nearby state). On error `state` is unchanged.
    /// Does not allocate.
    pub fn step(
        &mut self,
        model: &Model,
        gait: &Gait,
        health: &[f64],
        state: &mut State,
        t: f64,
        matrix: &IterationMatrix,
    ) -> Result<(), ImplicitError> {
        self.counters.steps += 1;
        let r = self.step_inner(model, gait, health, state, t, matrix);
        if r.is_err() {
            self.counters.failures += 1;
        }
        r
    }

    fn step_inner(
        &mut self,
        model: &Model,
        gait: &Gait,
        health: &[f64],
        state: &mut State,
        t: f64,
        matrix: &IterationMatrix,
    ) -> Result<(), ImplicitError> {
        let n = state.q.len();
        let h = matrix.dt;
        let gam = stage_weight(matrix.scheme, h);
        self.law.prepare(gait);
        self.law.torques_into(gait, t, health, &mut self.ws.u);
        self.ws.accel(model, &state.q, &state.v, &mut self.a0);
        self.counters.force_evals += 1;
        let (q0, v0) = (&state.q[..n], &state.v[..n]);
        // first stage: trapezoidal over h1 = 2 Γ (h for the trapezoidal rule, γh for Bathe)
        let h1 = 2.0 * gam;
        for k in 0..n {
            self.qp[k] = q0[k] + h1 * v0[k] + gam * gam * self.a0[k];
            self.vp[k] = v0[k] + gam * self.a0[k];
        }
        self.a.copy_from_slice(&self.a0);
        self.solve_stage(model, gait, health, t + h1, 0, gam, matrix)?;
        if matrix.scheme == Scheme::Bathe {
            // second stage: the backward difference through t, t + γh, t + h, with
            // q_γ = q_p + Γ² a_γ, v_γ = v_p + Γ a_γ from the first
            let g = BATHE_SPLIT;
            let c1 = (1.0 - g) / (g * h);
            let c2 = -1.0 / ((1.0 - g) * g * h);
            // the guess extrapolates the acceleration linearly from t and t + γh to t + h
            let ex = (1.0 - g) / g;
            for k in 0..n {
                let ag = self.a[k];
                let qg = self.qp[k] + gam * gam * ag;
                let vg = self.vp[k] + gam * ag;
                let vp = -gam * (c1 * v0[k] + c2 * vg);
                self.vp[k] = vp;
                self.qp[k] = gam * (vp - c1 * q0[k] - c2 * qg);
                self.a[k] = ag + ex * (ag - self.a0[k]);
            }
            self.solve_stage(model, gait, health, t + h, 1, gam, matrix)?;
        }
        for k in 0..n {
            state.q[k] = self.qp[k] + gam * gam * self.a[k];
            state.v[k] = self.vp[k] + gam * self.a[k];
        }
        Ok(())
    }

    /// `settings.iterations` simplified Newton iterations for one stage from the guess in
    /// `self.a`; the answer is left there.
    #[allow(clippy::too_many_arguments)]
    fn solve_stage(
        &mut self,
        model: &Model,
        gait: &Gait,
        health: &[f64],
        ts: f64,
        stage: usize,
        gam: f64,
        matrix: &IterationMatrix,
    ) -> Result<(), ImplicitError> {
        let n = self.a.len();
        let b = gam * gam;
        self.law.torques_into(gait, ts, health, &mut self.ws.u);
        let mut last = 0.0f64;
        for _ in 0..self.settings.iterations {
            for k in 0..n {
                self.qs[k] = self.qp[k] + b * self.a[k];
                self.vs[k] = self.vp[k] + gam * self.a[k];
            }
            self.ws.accel(model, &self.qs, &self.vs, &mut self.g);
            for k in 0..n {
                self.r[(k, 0)] = self.a[k] - self.g[k];
            }
            matmul(
                self.da.as_mut(),
                Accum::Replace,
                matrix.inv.as_ref(),
                self.r.as_ref(),
                1.0,
                Par::Seq,
            );
            last = 0.0;
            for k in 0..n {
                let d = self.da[(k, 0)];
                self.a[k] -= d;
                last = last.max(d.abs());
            }
        }
        let it = self.settings.iterations as u64;
        self.counters.force_evals += it;
        self.counters.iterations += it;
        if !last.is_finite() {
            return Err(ImplicitError::NonFinite { stage });
        }
        if gam * last > self.settings.fail_tol {
            return Err(ImplicitError::NotConverged {
                stage,
                change: gam * last,
            });
        }
        Ok(())
    }

    /// Like [`ImplicitStepper::step`], refreshing `matrix` at the start state first (for a
    /// single trajectory, e.g. a truth model): 19 more force evaluations per step.
    #[allow(clippy::too_many_arguments)]
    pub fn step_refreshing(
        &mut self,
        model: &Model,
        gait: &Gait,
        health: &[f64],
        state: &mut State,
        t: f64,
        matrix: &mut IterationMatrix,
    ) -> Result<(), ImplicitError> {
        matrix.refresh(model, gait, health, state, t)?;
        self.step(model, gait, health, state, t, matrix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FishDesign, Stepper};

    /// The three-colour difference must equal a column-by-column one on a free mesh and on
    /// the lab fish, whose stiff segments are rigid bodies (a wrong colouring mixes two
    /// columns, an error of the order of the entries).
    #[test]
    fn coloured_jacobian_matches_the_dense_one() {
        // the corrected end mass couples an end node's translation and rotation inside its
        // body, so the colouring by bodies still separates the columns
        for (preset, k, end_mass) in [
            ("paper-sim-5", 4, crate::EndMass::Lumped),
            ("paper-sim-5", 2, crate::EndMass::Corrected),
            ("ucsd-3", 2, crate::EndMass::Lumped),
        ] {
            let design = FishDesign::preset(preset)
                .unwrap()
                .with_elements_per_segment(k);
            let opts = crate::ModelOptions {
                end_mass,
                ..crate::ModelOptions::default()
            };
            let model = Model::with_options(&design, opts).unwrap();
            let gait = Gait::paper_default(model.n_actuators());
            let health = vec![1.0; model.n_actuators()];
            let mut s = model.initial_state();
            let mut st = Stepper::new(&model, 0.01);
            for i in 0..150 {
                st.step(&model, &gait, &health, &mut s, i as f64 * 0.01);
            }
            let mut m = IterationMatrix::new(&model, 0.01, Scheme::Bathe);
            m.refresh(&model, &gait, &health, &s, 1.5).unwrap();
            let n = model.n_dof();
            let mut ws = Workspace::new(&model);
            let mut law = GaitFactors::new(model.n_actuators());
            law.prepare(&gait);
            law.torques_into(&gait, 1.5, &health, &mut ws.u);
            let mut g0 = vec![0.0; n];
            let mut g1 = vec![0.0; n];
            ws.accel(&model, &s.q, &s.v, &mut g0);
            for which in 0..2 {
                let (mut worst, mut scale) = (0.0f64, 0.0f64);
                for j in 0..n {
                    let (mut q, mut v) = (s.q.clone(), s.v.clone());
                    if which == 0 {
                        q[j] += FD_STEP;
                    } else {
                        v[j] += FD_STEP;
                    }
                    ws.accel(&model, &q, &v, &mut g1);
                    let g = if which == 0 { &m.gq } else { &m.gv };
                    for i in 0..n {
                        let d = (g1[i] - g0[i]) / FD_STEP;
                        worst = worst.max((d - g[(i, j)]).abs());
                        scale = scale.max(d.abs());
                    }
                }
                assert!(scale > 0.0);
                assert!(
                    worst <= 1e-9 * scale,
                    "{preset} {which}: {worst:e} of {scale:e}"
                );
            }
        }
    }
}
