//! The covariance policies: P0 and Q of the augmented state, the per-sample body-covariance
//! reset (diagonal or modal, with the modal factor handed to the filter for low-rank sigma
//! points), the health restart after the gait's ramp, the recovery's re-inflation, and the
//! change detector's re-opening of health.
//!
//! All but the last keep what the filter knows of health: they replace the body block
//! `[q; qdot]` of P and zero its cross-covariance with health. The re-opening widens the
//! health variances too, because the detector has just said they are out of date.

use faer::Mat;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, cholesky_in_place, cholesky_in_place_scratch};
use reach_filter::{Covariance, FilterError, Ukf};

use crate::config::FilterSettings;
use crate::model::ReachModel;

/// Frequency below which a mode counts as a rigid-body mode (not given the modal variance).
/// Units: Hz.
pub const RIGID_MODE_HZ: f64 = 0.02;

/// Smallest diagonal variance a reset installs, so the installed P stays positive definite.
const VARIANCE_FLOOR: f64 = 1e-18;

/// Which variances [`body_health_variances`] gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// P0.
    Initial,
    /// Q per filter step.
    Process,
}

/// Diagonal variances of the REACH state `[q; qdot; h]` (length `n`, `nd` DOF, health from
/// `off`): positions, angles (every third DOF, the bodies' rotations), their rates and health
/// each get their own standard deviation. Units: squares of m, rad, m/s, rad/s and 1.
pub fn body_health_variances(
    f: &FilterSettings,
    nd: usize,
    off: usize,
    n: usize,
    stage: Stage,
) -> Vec<f64> {
    let (pos, ang, rate, arate, health) = match stage {
        Stage::Initial => (
            f.p0_position_sd,
            f.p0_angle_sd,
            f.p0_rate_sd,
            f.p0_angular_rate_sd,
            f.p0_health_sd,
        ),
        Stage::Process => (
            f.q_position_sd,
            f.q_angle_sd,
            f.q_rate_sd,
            f.q_angular_rate_sd,
            f.q_health_sd,
        ),
    };
    (0..n)
        .map(|i| {
            let sd = if i < nd {
                if i % 3 == 2 { ang } else { pos }
            } else if i < off {
                if (i - nd) % 3 == 2 { arate } else { rate }
            } else {
                health
            };
            sd * sd
        })
        .collect()
}

/// Which health block a reset installs.
#[derive(Clone, Copy)]
enum HealthBlock {
    /// The filter's current one.
    Current,
    /// `v I` (the restart's P0).
    Diagonal(f64),
}

/// Workspace of the covariance resets: the modal analysis of the filter model and the factor
/// buffers, so that the modal reset with low-rank sigma points allocates nothing per sample.
/// (The full-matrix forms build an `n x n` matrix per call.)
pub struct CovarianceReset {
    modal: assrsim::ModalAnalysis,
    state: assrsim::State,
    /// `n x (2 n_dof + n_health)`: the factor handed to the filter (its first r columns).
    factor: Mat<f64>,
    /// Health block and its Cholesky factor.
    health: Mat<f64>,
    mem: MemBuffer,
    /// The health mean of a restart.
    x: Vec<f64>,
}

impl CovarianceReset {
    /// Buffers for a REACH model (allocates).
    pub fn new(rm: &ReachModel) -> CovarianceReset {
        let model = rm.model();
        let n = rm.state_dim();
        let nh = n - rm.health_offset();
        let nd = rm.n_dof();
        CovarianceReset {
            modal: assrsim::ModalAnalysis::new(model),
            state: model.initial_state(),
            factor: Mat::zeros(n, 2 * nd + nh),
            health: Mat::zeros(nh, nh),
            mem: MemBuffer::new(cholesky_in_place_scratch::<f64>(
                nh.max(1),
                faer::Par::Seq,
                Default::default(),
            )),
            x: vec![0.0; n],
        }
    }

    /// Reset the body block of the filter covariance: the diagonal P0, or the modal form when
    /// `reset_modes_below_hz` is set.
    pub fn reset(
        &mut self,
        ukf: &mut Ukf<ReachModel, ReachModel>,
        rm: &ReachModel,
        f: &FilterSettings,
    ) -> Result<(), FilterError> {
        match f.reset_modes_below_hz {
            None => {
                let p = ukf.covariance().to_owned();
                shrink_body_covariance(ukf, rm, f, 1.0, p.as_ref())
            }
            Some(fc) => self.modal(ukf, rm, f, fc, HealthBlock::Current),
        }
    }

    /// Put the health estimate back to the initial health and its covariance to P0's health
    /// block (no cross-covariance with the body).
    pub fn restart_health(
        &mut self,
        ukf: &mut Ukf<ReachModel, ReachModel>,
        rm: &ReachModel,
        f: &FilterSettings,
    ) -> Result<(), FilterError> {
        let n = rm.state_dim();
        let off = rm.health_offset();
        self.x.copy_from_slice(ukf.state());
        self.x[off..].fill(f.initial_health);
        let v = f.p0_health_sd * f.p0_health_sd;
        ukf.set_state(&self.x)?;
        if let (true, true, Some(fc)) = (
            f.reset_body_covariance,
            f.modal_sigma_points,
            f.reset_modes_below_hz,
        ) {
            // The covariance is a modal factor whose P is singular: rebuild the factor with the
            // fresh health block instead of refactorising P.
            return self.modal(ukf, rm, f, fc, HealthBlock::Diagonal(v));
        }
        let mut m = ukf.covariance().to_owned();
        for i in 0..n {
            for j in off..n {
                let e = if i == j { v } else { 0.0 };
                m[(i, j)] = e;
                m[(j, i)] = e;
            }
        }
        ukf.set_covariance(Covariance::Full(m))
    }

    /// The modal reset: the soft modes are those of the filter model linearised about the
    /// current estimate, each scaled to a unit largest rotation (if the modal analysis fails,
    /// e.g. on a non-finite estimate, no mode gets variance and only the health block and the
    /// floor remain).
    fn modal(
        &mut self,
        ukf: &mut Ukf<ReachModel, ReachModel>,
        rm: &ReachModel,
        f: &FilterSettings,
        fc: f64,
        health: HealthBlock,
    ) -> Result<(), FilterError> {
        let n = rm.state_dim();
        let off = rm.health_offset();
        let nd = rm.n_dof();
        let nh = n - off;
        self.state.read_from(&ukf.state()[..off]);
        let ok = self.modal.compute(rm.model(), &self.state, true).is_ok();
        // Soft modes, as columns 2k (angles) and 2k + 1 (rates) of the factor.
        self.factor.fill(0.0);
        let mut k = 0;
        if ok {
            let (freq, shapes) = (self.modal.frequencies(), self.modal.shapes());
            for (j, &fj) in freq.iter().enumerate() {
                if !(fj > RIGID_MODE_HZ && fj < fc) {
                    continue;
                }
                let amax = (0..nd)
                    .filter(|i| i % 3 == 2)
                    .map(|i| shapes[(i, j)].abs())
                    .fold(0.0, f64::max);
                if !(amax > 0.0 && amax.is_finite()) {
                    continue;
                }
                for a in 0..nd {
                    let v = shapes[(a, j)] / amax;
                    self.factor[(a, 2 * k)] = f.p0_angle_sd * v;
                    self.factor[(nd + a, 2 * k + 1)] = f.p0_angular_rate_sd * v;
                }
                k += 1;
            }
        }
        match health {
            HealthBlock::Current => self
                .health
                .copy_from(ukf.covariance().submatrix(off, off, nh, nh)),
            HealthBlock::Diagonal(v) => {
                self.health.fill(0.0);
                for i in 0..nh {
                    self.health[(i, i)] = v;
                }
            }
        }
        if f.modal_sigma_points {
            // Factor form: the modes' columns, then the health block's Cholesky factor.
            cholesky_in_place(
                self.health.as_mut(),
                Default::default(),
                faer::Par::Seq,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .map_err(|e| {
                let LltError::NonPositivePivot { index } = e;
                FilterError::NotPositiveDefinite {
                    stage: reach_filter::Stage::Init,
                    index: off + index,
                }
            })?;
            for c in 0..nh {
                for r in c..nh {
                    self.factor[(off + r, 2 * k + c)] = self.health[(r, c)];
                }
            }
            return ukf.set_covariance_factor(self.factor.as_ref().subcols(0, 2 * k + nh));
        }
        // Full form: the small diagonal floor plus the modes.
        let mut m = Mat::<f64>::zeros(n, n);
        for i in 0..off {
            let sd = if i < nd {
                f.p0_position_sd
            } else {
                f.p0_rate_sd
            };
            m[(i, i)] = (sd * sd).max(VARIANCE_FLOOR);
        }
        for c in 0..k {
            for b in 0..nd {
                for a in 0..nd {
                    m[(a, b)] += self.factor[(a, 2 * c)] * self.factor[(b, 2 * c)];
                    m[(nd + a, nd + b)] +=
                        self.factor[(nd + a, 2 * c + 1)] * self.factor[(nd + b, 2 * c + 1)];
                }
            }
        }
        m.as_mut()
            .submatrix_mut(off, off, nh, nh)
            .copy_from(&self.health);
        ukf.set_covariance(Covariance::Full(m))
    }
}

/// Set the body block of the filter covariance to `factor` times P0 (diagonal), its
/// cross-covariance with health to zero, and the health block to that of `p`.
pub fn shrink_body_covariance(
    ukf: &mut Ukf<ReachModel, ReachModel>,
    rm: &ReachModel,
    f: &FilterSettings,
    factor: f64,
    p: faer::MatRef<'_, f64>,
) -> Result<(), FilterError> {
    let n = rm.state_dim();
    let off = rm.health_offset();
    let var = body_health_variances(f, rm.n_dof(), off, n, Stage::Initial);
    let mut m = Mat::<f64>::zeros(n, n);
    for (i, v) in var.iter().enumerate().take(off) {
        m[(i, i)] = (factor * v).max(VARIANCE_FLOOR);
    }
    for i in off..n {
        for j in off..n {
            m[(i, j)] = p[(i, j)];
        }
    }
    ukf.set_covariance(Covariance::Full(m))
}

/// The largest health sd a filter may carry: past it the covariance has run away (one
/// update on the GPS fixture took every health sd from 0.13 to 4.6e87), and the estimator
/// re-inflates it ([`crate::recovery::RecoveryCause::Runaway`]). A health outside [0, 10] is
/// refused as input, so an sd of 1000 is no estimate; the health random walk alone reaches it
/// only after (1000 / q_health_sd)^2 steps, 1.1e9 at the default 0.03 (130 days at 100 Hz).
/// Units: 1.
pub const MAX_HEALTH_SD: f64 = 1e3;

/// The recovery's re-inflation: non-health covariance back to P0's diagonal plus the
/// rigid translation's covariance from before the recovery, the health block kept where both
/// variances are usable (finite, positive and at most [`MAX_HEALTH_SD`]²; else P0's), cross
/// terms zeroed. Falls back to the diagonal
/// of that, then to P0, if the filter refuses the matrix.
///
/// Why the translation: P0 is the certainty of t = 0, when the fish starts straight and at
/// rest at the origin (a position sd of 1 mm by default). Mid-run the filter knows where the
/// fish is far less well, so P0 alone made it claim millimetres after a recovery while the
/// head was 0.1 m off (the GPS fixture's recovery at 9.26 s: the true head outside the
/// estimate's 95 % ellipse, and the windowed NIS above its bound, for the next 0.75 s). The
/// head body's `(x, y)` block before the recovery is added to every body's `(x, y)` as one
/// rigid shift (`T C T^T`, `T` ones on each body's x or y): the dynamics do not change under a
/// translation, so the retried sigma points differ by where the fish is, not by its shape.
/// That block is scaled down, if need be, so that neither sd exceeds `max_shift_sd` (m; the
/// estimator gives the body length), and taken as that sd on both axes where it is no
/// covariance (not finite, or not positive semidefinite).
pub fn reinflate(
    ukf: &mut Ukf<ReachModel, ReachModel>,
    off: usize,
    p0: &[f64],
    max_shift_sd: f64,
) -> Result<(), FilterError> {
    let n = p0.len();
    let p = ukf.covariance();
    let health_ok = |i: usize| {
        let v = p[(i, i)];
        v.is_finite() && v > 0.0 && v <= MAX_HEALTH_SD * MAX_HEALTH_SD
    };
    // The positions are the first half of the body part, three DOF per body: x, y, angle.
    let n_pos = off / 2;
    let shift = {
        let c = [p[(0, 0)], p[(0, 1)], p[(1, 1)]];
        let usable = c.iter().all(|v| v.is_finite())
            && c[0] > 0.0
            && c[2] > 0.0
            && c[0] * c[2] >= c[1] * c[1];
        // A diverged filter's P can be anything (1e159 m^2 at that recovery): held to the
        // body length, an estimate that has lost the fish says so without claiming more. A
        // block that is no covariance at all (-2.6e61 m^2 on seed 8) says the same: the fish
        // is lost, by a body length (P0's 1 mm there left the NEES near 1e5 to the end).
        let cap = max_shift_sd * max_shift_sd;
        if n_pos < 3 {
            [0.0; 3]
        } else if usable {
            let scale = (cap / c[0].max(c[2])).min(1.0);
            c.map(|v| v * scale)
        } else {
            [cap, 0.0, cap]
        }
    };
    let axis = |i: usize| (i < n_pos && i % 3 < 2).then_some(i % 3);
    let translation = |i: usize, j: usize| match (axis(i), axis(j)) {
        (Some(0), Some(0)) => shift[0],
        (Some(1), Some(1)) => shift[2],
        (Some(_), Some(_)) => shift[1],
        _ => 0.0,
    };
    let full = Mat::from_fn(n, n, |i, j| {
        let keep = i >= off && j >= off && health_ok(i) && health_ok(j);
        if keep {
            let v = p[(i, j)];
            if v.is_finite() { v } else { 0.0 }
        } else if i == j {
            p0[i] + translation(i, j)
        } else {
            translation(i, j)
        }
    });
    let fallback = Covariance::Diagonal(
        (0..n)
            .map(|i| {
                if i >= off && health_ok(i) {
                    p[(i, i)]
                } else {
                    p0[i]
                }
            })
            .collect(),
    );
    if ukf.set_covariance(Covariance::Full(full)).is_err() && ukf.set_covariance(fallback).is_err()
    {
        ukf.set_covariance(Covariance::Diagonal(p0.to_vec()))?;
    }
    Ok(())
}

/// The change detector's response ([`crate::change`]): every health variance raised to at
/// least its P0 value; with `body`, also the body block back to P0's diagonal with the health
/// block's off-diagonal and the cross terms zeroed, else the rest of P kept (adding to the
/// diagonal keeps it positive definite). Builds an `n x n` matrix (a detection is rare).
pub fn reopen_health(
    ukf: &mut Ukf<ReachModel, ReachModel>,
    off: usize,
    p0: &[f64],
    body: bool,
) -> Result<(), FilterError> {
    let raise = |i: usize, v: f64| if v.is_finite() { v.max(p0[i]) } else { p0[i] };
    if body {
        let v: Vec<f64> = (0..p0.len())
            .map(|i| {
                if i >= off {
                    raise(i, ukf.variance(i))
                } else {
                    p0[i]
                }
            })
            .collect();
        return ukf.set_covariance(Covariance::Diagonal(v));
    }
    let mut m = ukf.covariance().to_owned();
    for i in off..p0.len() {
        m[(i, i)] = raise(i, m[(i, i)]);
    }
    ukf.set_covariance(Covariance::Full(m))
}
