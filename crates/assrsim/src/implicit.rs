//! An implicit one-step integrator for the filter model (and, through
//! [`crate::trajectory`], for a single trajectory): Bathe's composite scheme (or the
//! trapezoidal rule) over the whole output step, solved by a fixed number of simplified Newton
//! iterations with one iteration matrix that is built at a reference state and shared by every
//! caller (`docs/design/model.md` section 4.4).
//!
//! Why: the explicit [`crate::Stepper`] must resolve the stiff nodal-rotation modes
//! (ω_max ≈ 9700 rad/s at 20 elements, 26 sub-steps per 0.01 s), which the swimming never
//! excites. An L-stable implicit step takes the 0.01 s filter step whole and damps those modes,
//! as the Kelvin–Voigt damping does physically. The sigma points of one filter step lie close to
//! their mean, so one Jacobian at the mean serves all 2n + 1 of them: each point pays only
//! force evaluations and a banded solve per iteration.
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
//! recover them exactly as a dense difference would, in 19 force evaluations. `S` lives on that
//! band and is factored by faer's sparse LU, so a refresh and a solve are linear in the mesh.
//!
//! Newton starts from the stage's equation linearised about its start (the step's start for
//! the first stage, the first stage's end for the second), `S a = g_r + G_q (q_p - q_r) +
//! G_v (v_p - v_r)`, which settles the stiff modes before the first force evaluation (see
//! [`ImplicitStepper`]'s `linear_guess`).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::lu::{
    LuRef, LuSymbolicParams, NumericLu, SymbolicLu, factorize_symbolic_lu,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, Mat, Par};

use crate::batch::BatchStepper;
use crate::forces::Workspace;
use crate::gait::{Gait, GaitFactors};
use crate::lanes::LANES;
use crate::model::{Model, State};
use crate::stepper::Stepper;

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

/// The iteration matrix `S` of a scheme at a reference state, factored, with the scratch that
/// rebuilds it. One per filter (or per trajectory); [`IterationMatrix::refresh`] once per step
/// (or every few steps), then shared read-only by every [`ImplicitStepper`].
///
/// Why sparse: the mesh couples only neighbouring bodies, so `S` is banded (3 unknowns per
/// body, each column reaches its own body and the two beside it). faer's sparse LU factors it
/// and solves with it in time linear in the mesh; a dense LU and inverse cost `n^3` per refresh
/// and `n^2` per iteration, which at 40 elements cost more than all the force evaluations
/// (`docs/results/perf.md`, lever 8).
pub struct IterationMatrix {
    scheme: Scheme,
    dt: f64,
    n: usize,
    band: Band,
    /// `G_q`, `G_v` and `S` as the values of `band`'s pattern; a refresh builds the Jacobians
    /// in the spares and swaps them in with the factors, so that a failed one leaves both (the
    /// linearised guess reads the Jacobians).
    gq: Vec<f64>,
    gv: Vec<f64>,
    gq_spare: Vec<f64>,
    gv_spare: Vec<f64>,
    s: Vec<f64>,
    symbolic: SymbolicLu<usize>,
    /// The factors in use, and the spare that a refresh factors into: a failed refresh leaves
    /// the previous factors in place.
    numeric: NumericLu<usize, f64>,
    spare: NumericLu<usize, f64>,
    mem: MemBuffer,
    probe: Mat<f64>,
    ws: Workspace,
    law: GaitFactors,
    q: Vec<f64>,
    v: Vec<f64>,
    g0: Vec<f64>,
    g1: Vec<f64>,
    body_of_dof: Vec<usize>,
    /// Four states in SIMD lanes for the differences, on models without rigid groups.
    batch: Option<BatchStepper>,
    refreshes: u64,
}

/// The column-compressed pattern of a matrix over 3-unknown bodies in which each body meets
/// only its neighbours: column `j` holds rows `first[j]..first[j] + count`, contiguous.
#[derive(Debug, Clone)]
struct Band {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl Band {
    fn new(n: usize) -> Band {
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for col in 0..n {
            row_idx.extend(Self::rows(n, col));
            col_ptr.push(row_idx.len());
        }
        Band { col_ptr, row_idx }
    }

    /// The rows that column `col` reaches: its body's and its neighbours'.
    fn rows(n: usize, col: usize) -> std::ops::Range<usize> {
        let b = col / 3;
        3 * b.saturating_sub(1)..(3 * (b + 2)).min(n)
    }

    /// The position of entry `(row, col)` in the values, if it is in the pattern.
    #[cfg(test)]
    fn at(&self, n: usize, row: usize, col: usize) -> Option<usize> {
        let r = Self::rows(n, col);
        r.contains(&row)
            .then(|| self.col_ptr[col] + (row - r.start))
    }

    fn symbolic(&self, n: usize) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx)
    }

    fn nnz(&self) -> usize {
        self.row_idx.len()
    }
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
            band: self.band.clone(),
            gq: self.gq.clone(),
            gv: self.gv.clone(),
            gq_spare: self.gq_spare.clone(),
            gv_spare: self.gv_spare.clone(),
            s: self.s.clone(),
            symbolic: self.symbolic.clone(),
            numeric: self.numeric.clone(),
            spare: self.spare.clone(),
            mem: MemBuffer::new(Self::scratch(&self.symbolic)),
            probe: self.probe.clone(),
            ws: self.ws.clone(),
            law: self.law.clone(),
            q: self.q.clone(),
            v: self.v.clone(),
            g0: self.g0.clone(),
            g1: self.g1.clone(),
            body_of_dof: self.body_of_dof.clone(),
            batch: self.batch.clone(),
            refreshes: self.refreshes,
        }
    }
}

/// Forward-difference step of the Jacobians: about sqrt(machine epsilon) for state entries of
/// order one (m, rad, m/s, rad/s). Units: as the state entry.
const FD_STEP: f64 = 1e-7;

/// Colours of the finite differences: 3 colours of bodies (neighbours differ) x 3 unknowns.
const COLOURS: usize = 9;
/// Directions: the colours of `q`, then those of `v`.
const DIRECTIONS: usize = 2 * COLOURS;

/// Whether direction `k` (of [`DIRECTIONS`]) moves unknown `d`.
fn perturbed(body_of_dof: &[usize], k: usize, d: usize) -> bool {
    let colour = k % COLOURS;
    d % 3 == colour % 3 && body_of_dof[d] % 3 == colour / 3
}

/// Adds `step` to every unknown of `q` (k < 9) or `v` that direction `k` moves.
fn perturb(q: &mut [f64], v: &mut [f64], body_of_dof: &[usize], k: usize, step: f64) {
    let x = if k < COLOURS { q } else { v };
    for (d, xd) in x.iter_mut().enumerate() {
        if perturbed(body_of_dof, k, d) {
            *xd += step;
        }
    }
}

/// The symbolic LU of the band pattern. Simplicial: at a few hundred unknowns with a band of
/// 6 on each side, supernodes would be 3 wide and their bookkeeping would cost more than the
/// arithmetic.
fn band_symbolic(band: &Band, n: usize) -> SymbolicLu<usize> {
    factorize_symbolic_lu(
        band.symbolic(n),
        LuSymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        },
    )
    .expect("the symbolic LU of a band of a few hundred unknowns fits in memory")
}

impl IterationMatrix {
    /// The matrix for `model`, output step `dt` (s) and `scheme`, built at the model's initial
    /// state with every health at 1 (call [`IterationMatrix::refresh`] at the state to step
    /// from).
    pub fn new(model: &Model, dt: f64, scheme: Scheme) -> IterationMatrix {
        let n = model.n_dof();
        let body_of_dof = (0..n).map(|d| d / 3).collect();
        let band = Band::new(n);
        let symbolic = band_symbolic(&band, n);
        let nnz = band.nnz();
        let mut m = IterationMatrix {
            scheme,
            dt,
            n,
            band,
            gq: vec![0.0; nnz],
            gv: vec![0.0; nnz],
            gq_spare: vec![0.0; nnz],
            gv_spare: vec![0.0; nnz],
            s: vec![0.0; nnz],
            mem: MemBuffer::new(Self::scratch(&symbolic)),
            symbolic,
            numeric: NumericLu::new(),
            spare: NumericLu::new(),
            probe: Mat::zeros(n, 1),
            ws: Workspace::new(model),
            law: GaitFactors::new(model.n_actuators()),
            q: vec![0.0; n],
            v: vec![0.0; n],
            g0: vec![0.0; n],
            g1: vec![0.0; n],
            body_of_dof,
            // (a bad `dt` shows at the first step, as before; the batch only needs a valid one)
            batch: (dt.is_finite() && dt > 0.0)
                .then(|| BatchStepper::from_stepper(model, &Stepper::with_substeps(model, dt, 1)))
                .and_then(Result::ok),
            refreshes: 0,
        };
        let st = model.initial_state();
        let health = vec![1.0; model.n_actuators()];
        let gait = Gait::paper_default(model.n_actuators());
        m.reserve_fill();
        // At rest S is the identity plus a positive stiffness term: invertible; a failure here
        // would show again at the first refresh, which the caller checks.
        let _ = m.refresh(model, &gait, &health, &st, 0.0);
        m.refreshes = 0;
        m
    }

    /// Sizes both factor buffers for the fill of partial pivoting anywhere on the band.
    ///
    /// Why: faer grows the factors' storage as the fill requires, and the fill depends on the
    /// pivots, which change with the state; a refresh at a new kind of state would then
    /// allocate (the counting-allocator test saw it, with random entries alone as the warm-up).
    /// Factoring matrices of the band's pattern whose pivots fall on the last row of each
    /// column, on the first, and anywhere (random entries) reaches the band's largest fill
    /// first; a later growth, if any, reallocates with room to spare.
    fn reserve_fill(&mut self) {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let n = self.n;
        // the bottom row of every column, then the top, then random magnitudes
        for kind in 0..6 {
            for col in 0..n {
                let at = self.band.col_ptr[col];
                for (k, row) in Band::rows(n, col).enumerate() {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    let r = (seed >> 11) as f64 / (1u64 << 53) as f64 + 0.5;
                    self.s[at + k] = match kind {
                        0 => 1.0 + row as f64,
                        1 => 1.0 + (n - row) as f64,
                        _ => r,
                    };
                }
            }
            for buf in [&mut self.spare, &mut self.numeric] {
                let a = SparseColMatRef::new(self.band.symbolic(n), &self.s);
                let _ = self.symbolic.factorize_numeric_lu(
                    buf,
                    a,
                    Par::Seq,
                    MemStack::new(&mut self.mem),
                    Default::default(),
                );
            }
        }
    }

    fn scratch(symbolic: &SymbolicLu<usize>) -> StackReq {
        symbolic
            .factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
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

    /// Overwrites `rhs` (one column of `n`) with `S^-1 rhs`. Does not allocate.
    fn solve_in_place(&self, rhs: faer::MatMut<'_, f64>, stack: &mut MemStack) {
        LuRef::new_unchecked(&self.symbolic, &self.numeric).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            stack,
        );
    }

    /// Adds `G_q dq + G_v dv` to `out` (one column of `n`), over the band only.
    fn apply_jacobians(&self, dq: &[f64], dv: &[f64], mut out: faer::MatMut<'_, f64>) {
        for col in 0..self.n {
            let at = self.band.col_ptr[col];
            let (xq, xv) = (dq[col], dv[col]);
            for (k, row) in Band::rows(self.n, col).enumerate() {
                out[(row, 0)] += self.gq[at + k] * xq + self.gv[at + k] * xv;
            }
        }
    }

    /// `(G_q, G_v)[which]` at `(row, col)` (zero outside the band). Units: 1/s² or 1/s.
    #[cfg(test)]
    fn jacobian(&self, which: usize, row: usize, col: usize) -> f64 {
        let g = if which == 0 { &self.gq } else { &self.gv };
        self.band.at(self.n, row, col).map_or(0.0, |k| g[k])
    }

    /// Rebuilds the Jacobians at `(state, t)` with torques `health * gait.torque(t)`, and
    /// factors `S` from them: 19 force evaluations and one sparse LU, in time linear in the
    /// mesh. On error the previous Jacobians and factors stay. Does not allocate once both factor buffers
    /// have seen the fill of the states being stepped.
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
        // The 18 directions (q or v, one of 9 colours), four at a time in SIMD lanes where
        // the model allows: the batch gives the scalar accelerations to the bit, so the
        // Jacobians are the same, at about 0.4 of the cost (`docs/results/perf.md`, lever 8).
        let mut k0 = 0;
        while k0 < DIRECTIONS {
            let k1 = if self.batch.is_some() {
                (k0 + LANES).min(DIRECTIONS)
            } else {
                k0 + 1
            };
            for k in k0..k1 {
                perturb(&mut self.q, &mut self.v, &self.body_of_dof, k, FD_STEP);
                match self.batch.as_mut() {
                    Some(batch) => batch.load(k - k0, &self.q, &self.v, health),
                    None => self.ws.accel(model, &self.q, &self.v, &mut self.g1),
                }
                self.q.copy_from_slice(&state.q);
                self.v.copy_from_slice(&state.v);
            }
            if let Some(batch) = self.batch.as_mut() {
                for lane in k1 - k0..LANES {
                    batch.load(lane, &state.q, &state.v, health);
                }
                batch.accelerations(model, gait, t);
            }
            for k in k0..k1 {
                if let Some(batch) = self.batch.as_ref() {
                    batch.acceleration(k - k0, &mut self.g1);
                }
                let g = if k < COLOURS {
                    &mut self.gq_spare
                } else {
                    &mut self.gv_spare
                };
                for col in 0..n {
                    if !perturbed(&self.body_of_dof, k, col) {
                        continue;
                    }
                    // col's body and its neighbours are the only rows it reaches, and the only
                    // perturbed body those rows see (the rest of the column stays zero)
                    let rows = Band::rows(n, col);
                    let at = self.band.col_ptr[col];
                    for (j, row) in rows.enumerate() {
                        g[at + j] = (self.g1[row] - self.g0[row]) / FD_STEP;
                    }
                }
            }
            k0 = k1;
        }
        let gam = stage_weight(self.scheme, self.dt);
        let b = gam * gam;
        for col in 0..n {
            let at = self.band.col_ptr[col];
            for (k, row) in Band::rows(n, col).enumerate() {
                let id = if row == col { 1.0 } else { 0.0 };
                self.s[at + k] = id - b * self.gq_spare[at + k] - gam * self.gv_spare[at + k];
            }
        }
        if self.s.iter().any(|x| !x.is_finite()) {
            return Err(ImplicitError::NonFinite { stage: 0 });
        }
        self.factor_s()?;
        std::mem::swap(&mut self.gq, &mut self.gq_spare);
        std::mem::swap(&mut self.gv, &mut self.gv_spare);
        Ok(())
    }

    /// Factors the band `s` into the spare factors and, when they solve, makes them the
    /// current ones. On [`ImplicitError::Singular`] the current factors stay.
    fn factor_s(&mut self) -> Result<(), ImplicitError> {
        let n = self.n;
        let stack = MemStack::new(&mut self.mem);
        let a = SparseColMatRef::new(self.band.symbolic(n), &self.s);
        if self
            .symbolic
            .factorize_numeric_lu(&mut self.spare, a, Par::Seq, stack, Default::default())
            .is_err()
        {
            return Err(ImplicitError::Singular);
        }
        // A pivot that is tiny but not zero passes the factorisation; one solve shows it.
        for k in 0..n {
            self.probe[(k, 0)] = 1.0;
        }
        LuRef::new_unchecked(&self.symbolic, &self.spare).solve_in_place_with_conj(
            Conj::No,
            self.probe.as_mut(),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
        if !self.probe.as_ref().is_all_finite() {
            return Err(ImplicitError::Singular);
        }
        std::mem::swap(&mut self.numeric, &mut self.spare);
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
    da: Mat<f64>,
    qp: Vec<f64>,
    vp: Vec<f64>,
    qs: Vec<f64>,
    vs: Vec<f64>,
    /// The solve's scratch (its size depends only on the mesh).
    scratch: Scratch,
    counters: ImplicitCounters,
}

/// faer's scratch memory with the size it was made for, so that a clone gets its own.
struct Scratch {
    req: StackReq,
    mem: MemBuffer,
}

impl Scratch {
    fn new(req: StackReq) -> Scratch {
        Scratch {
            req,
            mem: MemBuffer::new(req),
        }
    }
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch::new(self.req)
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Scratch({:?})", self.req)
    }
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
        let req = band_symbolic(&Band::new(n), n).solve_in_place_scratch::<f64>(1, Par::Seq);
        ImplicitStepper {
            settings,
            ws: Workspace::new(model),
            law: GaitFactors::new(model.n_actuators()),
            a0: z.clone(),
            a: z.clone(),
            g: z.clone(),
            da: Mat::zeros(n, 1),
            qp: z.clone(),
            vp: z.clone(),
            qs: z.clone(),
            vs: z,
            scratch: Scratch::new(req),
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
        // the guess: the stage's equation linearised about the start, (q_0, v_0, a_0)
        for k in 0..n {
            self.qs[k] = self.qp[k] - q0[k];
            self.vs[k] = self.vp[k] - v0[k];
        }
        self.linear_guess(matrix, true);
        self.solve_stage(model, gait, health, t + h1, 0, gam, matrix)?;
        if matrix.scheme == Scheme::Bathe {
            // second stage: the backward difference through t, t + γh, t + h, with
            // q_γ = q_p + Γ² a_γ, v_γ = v_p + Γ a_γ from the first
            let g = BATHE_SPLIT;
            let c1 = (1.0 - g) / (g * h);
            let c2 = -1.0 / ((1.0 - g) * g * h);
            // the guess: the stage's equation linearised about the first stage's end,
            // (q_γ, v_γ, a_γ)
            for k in 0..n {
                let ag = self.a[k];
                let qg = self.qp[k] + gam * gam * ag;
                let vg = self.vp[k] + gam * ag;
                let vp = -gam * (c1 * v0[k] + c2 * vg);
                self.vp[k] = vp;
                self.qp[k] = gam * (vp - c1 * q0[k] - c2 * qg);
                self.qs[k] = self.qp[k] - qg;
                self.vs[k] = vp - vg;
            }
            self.linear_guess(matrix, false);
            self.solve_stage(model, gait, health, t + h, 1, gam, matrix)?;
        }
        for k in 0..n {
            state.q[k] = self.qp[k] + gam * gam * self.a[k];
            state.v[k] = self.vp[k] + gam * self.a[k];
        }
        Ok(())
    }

    /// Sets `self.a` to the solution of the stage equation linearised about a reference point
    /// `(q_r, v_r)` where `g` is `g_r` (`a_0` for the first stage, else the last answer in
    /// `self.a`): `S a = g_r + G_q (q_p - q_r) + G_v (v_p - v_r)`, with `q_p - q_r` and
    /// `v_p - v_r` in `qs` and `vs`.
    ///
    /// Why: the predictor `q_p` carries `Γ² a_0`, and in a stiff mode `a_0` is `ω²` times the
    /// mode's amplitude, so starting Newton from `a = a_0` puts the first iterate
    /// `(Γω)²` amplitudes away, where the co-rotational forces are far from the Jacobian's
    /// (measured: at 80 elements, `(Γω)² ≈ 300` and the iteration diverged within 0.2 s). The
    /// linear answer already settles the stiff modes, so the iterations only correct the
    /// nonlinearity of the swimming ones. It costs sparse products and a solve, no force
    /// evaluation.
    fn linear_guess(&mut self, matrix: &IterationMatrix, first: bool) {
        let n = self.a.len();
        for k in 0..n {
            self.da[(k, 0)] = if first { self.a0[k] } else { self.a[k] };
        }
        matrix.apply_jacobians(&self.qs, &self.vs, self.da.as_mut());
        matrix.solve_in_place(self.da.as_mut(), MemStack::new(&mut self.scratch.mem));
        for k in 0..n {
            self.a[k] = self.da[(k, 0)];
        }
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
                self.da[(k, 0)] = self.a[k] - self.g[k];
            }
            matrix.solve_in_place(self.da.as_mut(), MemStack::new(&mut self.scratch.mem));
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

    /// A singular `S` is refused as `Singular`, whether the factorisation sees it (a zero
    /// column) or only a solve does (a pivot of 1e-320, whose inverse overflows), and the matrix
    /// keeps the factors of its last good refresh (`refresh` swaps in its Jacobians only after
    /// `factor_s` succeeds): that is what lets `ImplicitTrajectory` step on with them, retry, or
    /// fall back to the explicit step.
    #[test]
    fn a_singular_iteration_matrix_keeps_the_last_factors() {
        let model = Model::new(&FishDesign::preset("paper-sim-5").unwrap()).unwrap();
        let gait = Gait::paper_default(model.n_actuators());
        let health = vec![1.0; model.n_actuators()];
        let mut st = model.initial_state();
        let mut stepper = Stepper::new(&model, 0.01);
        for i in 0..50 {
            stepper.step(&model, &gait, &health, &mut st, i as f64 * 0.01);
        }
        let mut m = IterationMatrix::new(&model, 0.01, Scheme::Bathe);
        m.refresh(&model, &gait, &health, &st, 0.5).unwrap();
        let n = m.n;
        let solve = |m: &mut IterationMatrix| {
            let mut x = Mat::from_fn(n, 1, |i, _| 1.0 + i as f64);
            let mut mem = MemBuffer::new(IterationMatrix::scratch(&m.symbolic));
            m.solve_in_place(x.as_mut(), MemStack::new(&mut mem));
            (0..n).map(|i| x[(i, 0)]).collect::<Vec<f64>>()
        };
        let before = solve(&mut m);
        let gq = m.gq.clone();
        assert!(before.iter().all(|x| x.is_finite()));
        let diagonal = |m: &IterationMatrix, pivot: Option<f64>, zero_col: Option<usize>| {
            let mut s = vec![0.0; m.s.len()];
            for col in 0..n {
                let k = m.band.at(n, col, col).unwrap();
                s[k] = if Some(col) == zero_col {
                    0.0
                } else if col == n / 2 {
                    pivot.unwrap_or(1.0)
                } else {
                    1.0
                };
            }
            s
        };
        for (what, s) in [
            ("a zero column", diagonal(&m, None, Some(n / 3))),
            ("a pivot of 1e-320", diagonal(&m, Some(1e-320), None)),
        ] {
            m.s = s;
            assert!(
                matches!(m.factor_s(), Err(ImplicitError::Singular)),
                "{what}"
            );
            assert_eq!(solve(&mut m), before, "{what}: the factors changed");
        }
        // the check is no stricter than it must be: the identity factors and solves, and the
        // next refresh restores the state's own matrix
        m.s = diagonal(&m, None, None);
        assert!(m.factor_s().is_ok(), "the identity");
        assert_eq!(
            solve(&mut m),
            (0..n).map(|i| 1.0 + i as f64).collect::<Vec<_>>()
        );
        m.refresh(&model, &gait, &health, &st, 0.5).unwrap();
        assert_eq!(solve(&mut m), before);
        assert_eq!(m.gq, gq);
    }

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
                    for i in 0..n {
                        let d = (g1[i] - g0[i]) / FD_STEP;
                        worst = worst.max((d - m.jacobian(which, i, j)).abs());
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
