//! The unscented Kalman filter: predict and update with additive noise.
//!
//! See the crate documentation for the equations. All buffers are allocated in [`Ukf::new`];
//! [`Ukf::predict`] and [`Ukf::update`] allocate nothing in serial mode.

use std::time::{Duration, Instant};

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self as tri, BlockStructure};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::ReborrowMut;
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;

use crate::covariance::add_cov;
use crate::error::{FilterError, Stage};
use crate::factor::{Order, factor};
use crate::kernels::{
    StateResiduals, add_rank1_lower, all_finite, clip_bounds, deviations, draw, finite,
    lower_product, mirror_lower, symmetrize,
};
use crate::model::{MeasurementModel, ProcessModel};
use crate::sigma::{self, Shape, SigmaPoints, SigmaScheme, Weights};
use crate::sqrt;

pub use crate::covariance::Covariance;
pub use crate::factor::JitterPolicy;

/// Filter options. `S` is the sigma-point set: a [`SigmaScheme`] by default, or any
/// [`SigmaPoints`] implementation (see [`UkfOptions::with_sigma_points`]).
#[derive(Debug, Clone, PartialEq)]
pub struct UkfOptions<S = SigmaScheme> {
    /// Sigma-point set.
    pub scheme: S,
    /// Propagate sigma points through `f` and `h` in parallel with rayon (bit-identical to serial).
    pub parallel: bool,
    /// Optional jitter-and-retry policy for failed Cholesky factorisations.
    pub jitter: Option<JitterPolicy>,
    /// Box constraints `(state index, lo, hi)`: sigma points are clipped after `f`, and the
    /// predicted and posterior means are clipped.
    pub bounds: Vec<(usize, f64, f64)>,
    /// Use the square-root form (propagate the Cholesky factor of `P` with QR and rank-1
    /// updates instead of `P`).
    pub square_root: bool,
}

impl<S> UkfOptions<S> {
    /// The same options with another sigma-point set (struct-update syntax cannot change the
    /// type parameter).
    pub fn with_sigma_points<T: SigmaPoints>(self, scheme: T) -> UkfOptions<T> {
        UkfOptions {
            scheme,
            parallel: self.parallel,
            jitter: self.jitter,
            bounds: self.bounds,
            square_root: self.square_root,
        }
    }
}

impl Default for UkfOptions {
    fn default() -> Self {
        UkfOptions {
            scheme: SigmaScheme::Merwe {
                alpha: 1.0,
                beta: 2.0,
                kappa: 0.0,
            },
            parallel: false,
            jitter: None,
            bounds: Vec::new(),
            square_root: false,
        }
    }
}

/// Counters and timings, so the real-time budget can be read.
///
/// A call that fails changes only `failures` (+1), `jitter_retries` (the retries it
/// attempted) and the time fields; everything else in the filter is as before the call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FilterStats {
    /// Successful predicts.
    pub predicts: u64,
    /// Successful updates (including updates with no row present).
    pub updates: u64,
    /// Predicts and updates that returned an error.
    pub failures: u64,
    /// Jitter retries that were attempted (successful or not).
    pub jitter_retries: u64,
    /// Total wall time in `predict` (successful or not).
    pub predict_time: Duration,
    /// Of which: propagating sigma points through `f`.
    pub process_time: Duration,
    /// Total wall time in `update`.
    pub update_time: Duration,
    /// Of which: evaluating `h` on the sigma points.
    pub measurement_time: Duration,
    /// Wall time of the last predict.
    pub last_predict: Duration,
    /// Wall time of the last update.
    pub last_update: Duration,
}

/// Result of an update: the normalised innovation squared and its degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// `v^T S^-1 v` over the present rows.
    pub nis: f64,
    /// Number of rows present (degrees of freedom of the NIS).
    pub dof: usize,
}

/// A sigma-point (unscented) Kalman filter with additive noise.
///
/// `P` and `M` are the process and measurement model types; the filter owns one workspace of
/// each per sigma point but not the models themselves, which are passed to every call.
pub struct Ukf<P: ProcessModel, M: MeasurementModel, S: SigmaPoints = SigmaScheme> {
    pub(crate) n: usize,
    pub(crate) m_max: usize,
    pub(crate) w: Weights,
    pub(crate) opts: UkfOptions<S>,
    pub(crate) x: Vec<f64>,
    pub(crate) p: Mat<f64>,
    /// Lower Cholesky factor of `p` (standard form: valid when `l_valid`, or the low-rank
    /// factor when `low_rank` is set; square-root form: the state).
    pub(crate) l: Mat<f64>,
    /// Scratch factor: a step factorises into it and swaps it into `l` only on success, so a
    /// failed step leaves `l` (and with it `l_valid` and `low_rank`) as it was.
    pub(crate) l_work: Mat<f64>,
    pub(crate) x_new: Vec<f64>,
    pub(crate) p_new: Mat<f64>,
    /// Sigma points / propagated points / deviations, `n x L`.
    pub(crate) sig: Vec<f64>,
    pub(crate) prop: Vec<f64>,
    pub(crate) dev: Vec<f64>,
    /// Measurement buffers: full `h` outputs `m_max x L`, compact present rows, deviations.
    pub(crate) zfull: Vec<f64>,
    pub(crate) zc: Vec<f64>,
    pub(crate) dz: Vec<f64>,
    pub(crate) dzw: Vec<f64>,
    pub(crate) zhat: Vec<f64>,
    pub(crate) v: Vec<f64>,
    /// The present rows of `z`, compacted.
    pub(crate) zsel: Vec<f64>,
    pub(crate) a: Mat<f64>,
    pub(crate) rows: Vec<usize>,
    /// What the last successful update published (swapped from `rows`, `v`, `s` on success).
    pub(crate) last_rows: Vec<usize>,
    pub(crate) last_v: Vec<f64>,
    pub(crate) last_s: Mat<f64>,
    pub(crate) m_last: usize,
    /// Standard form: `l` is the factor of the current `p` (set by a successful update's
    /// rank-m downdate or by `set_covariance`), so the next predict need not refactorise.
    pub(crate) l_valid: bool,
    /// Set by [`Ukf::set_covariance_factor`]: the next predict draws its `2r + 1` points from
    /// the first `r` columns of `l` with these weights (for dimension `r`).
    pub(crate) low_rank: Option<Weights>,
    /// Scratch for the simplex set's suffix sum.
    pub(crate) suffix: Vec<f64>,
    /// The order in which `P` is factored (reversed for the paired shape).
    pub(crate) order: Order,
    pub(crate) neg_ones: Mat<f64>,
    pub(crate) s: Mat<f64>,
    pub(crate) ls: Mat<f64>,
    pub(crate) pxz: Mat<f64>,
    pub(crate) bt: Mat<f64>,
    pub(crate) sq: sqrt::SqrtBuffers,
    pub(crate) mem: MemBuffer,
    pub(crate) pws: Vec<P::Workspace>,
    pub(crate) mws: Vec<M::Workspace>,
    pub(crate) stats: FilterStats,
}

impl<P: ProcessModel, M: MeasurementModel, S: SigmaPoints> Ukf<P, M, S> {
    /// Build a filter with initial mean `x0` and covariance `p0`, validating dimensions,
    /// parameters and that `p0` is positive definite (or becomes so with the jitter policy).
    /// Allocates every buffer used by later steps.
    pub fn new(
        process: &P,
        measurement: &M,
        x0: &[f64],
        p0: impl Into<Covariance>,
        options: UkfOptions<S>,
    ) -> Result<Self, FilterError> {
        let n = process.state_dim();
        let m_max = measurement.measurement_dim();
        let w = sigma::checked_weights(&options.scheme, n)?;
        if x0.len() != n {
            return Err(FilterError::DimensionMismatch {
                what: "x0",
                expected: n,
                got: x0.len(),
            });
        }
        if let Some(j) = options.jitter {
            j.validate()?;
        }
        for &(i, lo, hi) in &options.bounds {
            if i >= n {
                return Err(FilterError::InvalidParameter {
                    name: "bounds.index",
                    value: i as f64,
                    reason: "state index out of range",
                });
            }
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(FilterError::InvalidParameter {
                    name: "bounds.lo",
                    value: lo,
                    reason: "need lo <= hi (not NaN)",
                });
            }
        }
        if options.square_root && w.shape != Shape::Symmetric {
            return Err(FilterError::InvalidParameter {
                name: "square_root",
                value: 1.0,
                reason: "the square-root form needs a symmetric sigma-point set (its update \
                         rotates the +/- pairs)",
            });
        }
        if options.square_root && (w.wi.is_nan() || w.wi <= 0.0) {
            return Err(FilterError::InvalidParameter {
                name: "square_root",
                value: w.wi,
                reason: "the square-root form needs positive outer weights",
            });
        }
        let big = n.max(m_max).max(1);
        let mm = m_max.max(1);
        let nl = w.len();
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(big, par, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(big, big, par),
            sqrt::scratch(n, m_max, nl),
        ]);
        let mut f = Ukf {
            n,
            m_max,
            w,
            opts: options,
            x: vec![0.0; n],
            p: Mat::zeros(n, n),
            l: Mat::zeros(n, n),
            l_work: Mat::zeros(n, n),
            x_new: vec![0.0; n],
            p_new: Mat::zeros(n, n),
            sig: vec![0.0; n * nl],
            suffix: vec![0.0; n],
            order: Order::new(n, w.shape),
            prop: vec![0.0; n * nl],
            dev: vec![0.0; n * nl],
            zfull: vec![0.0; mm * nl],
            zc: vec![0.0; mm * nl],
            dz: vec![0.0; mm * nl],
            dzw: vec![0.0; mm * nl],
            zhat: vec![0.0; mm],
            v: vec![0.0; mm],
            zsel: vec![0.0; mm],
            a: Mat::zeros(mm, 1),
            rows: vec![0; mm],
            last_rows: vec![0; mm],
            last_v: vec![0.0; mm],
            last_s: Mat::zeros(mm, mm),
            m_last: 0,
            l_valid: false,
            low_rank: None,
            neg_ones: Mat::from_fn(mm, 1, |_, _| -1.0),
            s: Mat::zeros(mm, mm),
            ls: Mat::zeros(mm, mm),
            pxz: Mat::zeros(n, mm),
            bt: Mat::zeros(mm, n),
            sq: sqrt::SqrtBuffers::new(n, m_max, nl),
            mem: MemBuffer::new(req),
            pws: (0..nl).map(|_| process.workspace()).collect(),
            mws: (0..nl).map(|_| measurement.workspace()).collect(),
            stats: FilterStats::default(),
        };
        f.set_state(x0)?;
        f.set_covariance(p0)?;
        f.warm_up();
        Ok(f)
    }

    /// Run the products once so that lazily allocated thread-local matmul scratch (faer/gemm)
    /// exists before the first step.
    fn warm_up(&mut self) {
        let n = self.n;
        let nl = self.w.len();
        let a = MatRef::from_column_major_slice(&self.dev, n, nl);
        let b = a;
        matmul(
            self.p_new.as_mut(),
            Accum::Replace,
            b,
            a.transpose(),
            1.0,
            Par::Seq,
        );
        let mut l = self.l.clone();
        let _ = llt::factor::cholesky_in_place(
            l.as_mut(),
            Default::default(),
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        if self.opts.square_root {
            self.refresh_factor_products();
        }
    }

    /// State dimension `n`.
    pub fn state_dim(&self) -> usize {
        self.n
    }
    /// Full measurement dimension `m`.
    pub fn measurement_dim(&self) -> usize {
        self.m_max
    }
    /// The weights in use.
    pub fn weights(&self) -> &Weights {
        &self.w
    }
    /// The options in use.
    pub fn options(&self) -> &UkfOptions<S> {
        &self.opts
    }
    /// Current mean (posterior after `update`, prior after `predict`).
    pub fn state(&self) -> &[f64] {
        &self.x
    }
    /// Current covariance `P` (symmetric).
    pub fn covariance(&self) -> MatRef<'_, f64> {
        self.p.as_ref()
    }
    /// Lower Cholesky factor of `P`: in the square-root form the propagated factor; in the
    /// standard form the factor computed in the last successful step (not necessarily of the
    /// current `P`; after [`Ukf::set_covariance_factor`] its first `r` columns are `S`). With
    /// the paired sigma-point shape it factors the reversed covariance `J P J` instead
    /// (`sigma` module docs), so that `P = J L L^T J`.
    pub fn covariance_factor(&self) -> MatRef<'_, f64> {
        self.l.as_ref()
    }
    /// `P[i, i]`. Panics if `i >= n` (like slice indexing).
    pub fn variance(&self, i: usize) -> f64 {
        self.p[(i, i)]
    }
    /// Counters and timings.
    pub fn stats(&self) -> &FilterStats {
        &self.stats
    }
    /// Reset counters and timings.
    pub fn reset_stats(&mut self) {
        self.stats = FilterStats::default();
    }
    /// Innovation `v = z ⊖ z^` of the last successful update (present rows only, in order).
    pub fn innovation(&self) -> &[f64] {
        &self.last_v[..self.m_last]
    }
    /// Innovation covariance `S` of the last successful update (present rows/cols only).
    pub fn innovation_covariance(&self) -> MatRef<'_, f64> {
        self.last_s
            .as_ref()
            .submatrix(0, 0, self.m_last, self.m_last)
    }
    /// Indices (into the full measurement) of the rows present in the last successful update.
    pub fn present_rows(&self) -> &[usize] {
        &self.last_rows[..self.m_last]
    }

    /// Replace the mean (clipped to the bounds). Errors on a wrong length or a non-finite value.
    pub fn set_state(&mut self, x: &[f64]) -> Result<(), FilterError> {
        if x.len() != self.n {
            return Err(FilterError::DimensionMismatch {
                what: "x",
                expected: self.n,
                got: x.len(),
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(FilterError::NonFinite {
                stage: Stage::Input,
            });
        }
        self.x.copy_from_slice(x);
        clip_bounds(&mut self.x, &self.opts.bounds);
        Ok(())
    }

    /// Replace the covariance (symmetrised). It must be positive definite (the jitter policy
    /// applies); otherwise `NotPositiveDefinite { stage: Init, .. }` and nothing changes.
    pub fn set_covariance(&mut self, p: impl Into<Covariance>) -> Result<(), FilterError> {
        let c: Covariance = p.into();
        c.validate("P", self.n)?;
        self.p_new.fill(0.0);
        add_cov(self.p_new.as_mut(), &c, false);
        let mut retries = 0;
        let r = self.order.factor(
            self.p_new.as_mut(),
            self.l_work.as_mut(),
            MemStack::new(&mut self.mem),
            self.opts.jitter,
            Stage::Init,
            &mut retries,
        );
        self.stats.jitter_retries += retries;
        r?;
        std::mem::swap(&mut self.p, &mut self.p_new);
        std::mem::swap(&mut self.l, &mut self.l_work);
        self.l_valid = true;
        self.low_rank = None;
        Ok(())
    }

    /// Replace the covariance by `P = S S^T` given as an `n x r` factor (`1 <= r <= n`, any
    /// shape, rank-deficient allowed): the unscented transform of a Gaussian confined to the
    /// column space of `S`. The next [`Ukf::predict`] then draws only `2r + 1` sigma points,
    /// from the columns of `S`, with the scheme's weights for dimension `r`; since `P^-` gets
    /// `Q` added, the update after it sees a full-rank prior. Use it when the caller knows the
    /// uncertainty lives in a few directions (a filter that resets part of `P` to a low-rank
    /// form, an ensemble): the cost of the predict falls from `2n + 1` to `2r + 1` model calls.
    /// An update straight after this call (without a predict) refactorises `P`, which must
    /// then be positive definite. Not available in the square-root form (its state is a full
    /// triangular factor). Does not allocate.
    pub fn set_covariance_factor(&mut self, s: MatRef<'_, f64>) -> Result<(), FilterError> {
        let n = self.n;
        if s.nrows() != n {
            return Err(FilterError::DimensionMismatch {
                what: "S rows",
                expected: n,
                got: s.nrows(),
            });
        }
        let r = s.ncols();
        if r == 0 || r > n {
            return Err(FilterError::InvalidParameter {
                name: "S columns",
                value: r as f64,
                reason: "need 1 <= r <= n",
            });
        }
        if self.opts.square_root {
            return Err(FilterError::InvalidParameter {
                name: "square_root",
                value: 1.0,
                reason: "a low-rank covariance factor needs the standard form",
            });
        }
        if !all_finite(s) {
            return Err(FilterError::NonFinite {
                stage: Stage::Input,
            });
        }
        let w = sigma::checked_weights(&self.opts.scheme, r)?;
        matmul(
            self.p.as_mut(),
            Accum::Replace,
            s,
            s.transpose(),
            1.0,
            Par::Seq,
        );
        symmetrize(self.p.as_mut());
        self.l.as_mut().subcols_mut(0, r).copy_from(s);
        self.l_valid = false;
        self.low_rank = Some(w);
        Ok(())
    }

    /// Propagate `f` over the first `nl` sigma points in `sig` into `prop`, in groups of the
    /// model's [`ProcessModel::batch_width`] (group `g` with workspace `g`).
    fn propagate(&mut self, process: &P, t: f64, dt: f64, nl: usize) {
        let n = self.n;
        let (sig, prop) = (&self.sig[..n * nl], &mut self.prop[..n * nl]);
        let w = process.batch_width().max(1);
        if w == 1 {
            if self.opts.parallel {
                sig.par_chunks(n)
                    .zip(prop.par_chunks_mut(n))
                    .zip(self.pws.par_iter_mut())
                    .for_each(|((x, out), ws)| process.f(ws, x, t, dt, out));
            } else {
                for ((x, out), ws) in sig
                    .chunks(n)
                    .zip(prop.chunks_mut(n))
                    .zip(self.pws.iter_mut())
                {
                    process.f(ws, x, t, dt, out);
                }
            }
        } else if self.opts.parallel {
            sig.par_chunks(w * n)
                .zip(prop.par_chunks_mut(w * n))
                .zip(self.pws.par_iter_mut())
                .for_each(|((x, out), ws)| process.f_batch(ws, x, t, dt, out));
        } else {
            for ((x, out), ws) in sig
                .chunks(w * n)
                .zip(prop.chunks_mut(w * n))
                .zip(self.pws.iter_mut())
            {
                process.f_batch(ws, x, t, dt, out);
            }
        }
    }

    fn measure(&mut self, measurement: &M, t: f64) {
        let n = self.n;
        let m = self.m_max;
        let nl = self.w.len();
        let zfull = &mut self.zfull[..m * nl];
        let sig = &self.sig[..n * nl];
        let w = measurement.batch_width().max(1);
        if w == 1 {
            if self.opts.parallel {
                sig.par_chunks(n)
                    .zip(zfull.par_chunks_mut(m))
                    .zip(self.mws.par_iter_mut())
                    .for_each(|((x, out), ws)| measurement.h(ws, x, t, out));
            } else {
                for ((x, out), ws) in sig
                    .chunks(n)
                    .zip(zfull.chunks_mut(m))
                    .zip(self.mws.iter_mut())
                {
                    measurement.h(ws, x, t, out);
                }
            }
        } else if self.opts.parallel {
            sig.par_chunks(w * n)
                .zip(zfull.par_chunks_mut(w * m))
                .zip(self.mws.par_iter_mut())
                .for_each(|((x, out), ws)| measurement.h_batch(ws, x, t, out));
        } else {
            for ((x, out), ws) in sig
                .chunks(w * n)
                .zip(zfull.chunks_mut(w * m))
                .zip(self.mws.iter_mut())
            {
                measurement.h_batch(ws, x, t, out);
            }
        }
    }

    /// Cholesky-factor a copy of P into `l_work` (with the jitter policy, counted), leaving P
    /// and `l` untouched; on success `p_new` holds the (possibly jittered) copy.
    fn factor_p(&mut self, stage: Stage) -> Result<(), FilterError> {
        let mut retries = 0;
        self.p_new.copy_from(self.p.as_ref());
        let r = self.order.factor(
            self.p_new.as_mut(),
            self.l_work.as_mut(),
            MemStack::new(&mut self.mem),
            self.opts.jitter,
            stage,
            &mut retries,
        );
        self.stats.jitter_retries += retries;
        r
    }

    /// Time update with additive process noise `q` (`n x n`):
    ///
    /// ```text
    /// L = chol(P),  X_i = sigma points of (x, L),  Y_i = clip_bounds(f(X_i, t, dt))
    /// x^- = sum_i Wm_i Y_i  (clipped),   P^- = sum_i Wc_i (Y_i - x^-)(Y_i - x^-)^T + Q
    /// ```
    ///
    /// `P^-` is symmetrised. On error the state is unchanged.
    pub fn predict(
        &mut self,
        process: &P,
        t: f64,
        dt: f64,
        q: &Covariance,
    ) -> Result<(), FilterError> {
        let start = Instant::now();
        let r = self.predict_inner(process, t, dt, q);
        let el = start.elapsed();
        self.stats.predict_time += el;
        self.stats.last_predict = el;
        match r {
            Ok(()) => self.stats.predicts += 1,
            Err(_) => self.stats.failures += 1,
        }
        r
    }

    fn predict_inner(
        &mut self,
        process: &P,
        t: f64,
        dt: f64,
        q: &Covariance,
    ) -> Result<(), FilterError> {
        let n = self.n;
        if process.state_dim() != n {
            return Err(FilterError::DimensionMismatch {
                what: "process.state_dim",
                expected: n,
                got: process.state_dim(),
            });
        }
        if !t.is_finite() || !dt.is_finite() {
            return Err(FilterError::NonFinite {
                stage: Stage::Input,
            });
        }
        q.validate("Q", n)?;

        // A low-rank factor from set_covariance_factor serves this predict only (kept on error
        // so that a retry sees the same prior).
        let low = self.low_rank;
        let w = low.unwrap_or(self.w);
        let nl = w.len();
        // Whether P was factorised into l_work here (swapped into l on success).
        let mut factored = false;
        match low {
            Some(wl) => {
                let s = self.l.as_ref().subcols(0, wl.n);
                match wl.shape {
                    Shape::Symmetric => sigma::generate_factor(&self.x, s, wl.gamma, &mut self.sig),
                    Shape::Simplex => sigma::generate_simplex(
                        &self.x,
                        s,
                        false,
                        wl.wi,
                        &mut self.sig,
                        &mut self.suffix,
                    ),
                    Shape::Paired { .. } => sigma::generate_paired_factor(
                        &self.x,
                        s,
                        &wl,
                        &mut self.sig,
                        &mut self.suffix,
                    ),
                }
            }
            None => {
                if !self.opts.square_root && !self.l_valid {
                    self.factor_p(Stage::Predict)?;
                    factored = true;
                }
                let l = if factored { &self.l_work } else { &self.l };
                draw(
                    &self.x,
                    l.as_ref(),
                    &self.w,
                    &mut self.sig,
                    &mut self.suffix,
                );
            }
        }

        let tp = Instant::now();
        self.propagate(process, t, dt, nl);
        self.stats.process_time += tp.elapsed();
        if !finite(&self.prop[..n * nl]) {
            return Err(FilterError::NonFinite {
                stage: Stage::Process,
            });
        }
        if !self.opts.bounds.is_empty() {
            for y in self.prop[..n * nl].chunks_mut(n) {
                clip_bounds(y, &self.opts.bounds);
            }
        }
        process.state_mean(&self.prop[..n * nl], &w, &mut self.x_new);
        if !finite(&self.x_new) {
            return Err(FilterError::NonFinite {
                stage: Stage::Process,
            });
        }
        clip_bounds(&mut self.x_new, &self.opts.bounds);
        crate::simd::run(StateResiduals {
            process,
            points: &self.prop[..n * nl],
            mean: &self.x_new[..n],
            out: &mut self.dev[..n * nl],
        });
        if self.opts.square_root {
            sqrt::predict_factor(self, q)?;
        } else {
            // The outer points share one weight: W_i D D^T over them (no weighted copy of the
            // deviations), then the central point as a rank-1 term. Lower triangle only
            // (half the flops), then mirrored.
            let split = match w.shape {
                Shape::Paired { pairs } => 2 * pairs,
                _ => nl,
            };
            let outer = MatRef::from_column_major_slice(&self.dev[n..n * split], n, split - 1);
            lower_product(self.p_new.as_mut(), Accum::Replace, outer, outer, w.wi);
            add_rank1_lower(self.p_new.as_mut(), &self.dev[..n], w.wc0);
            if split < nl {
                let rest =
                    MatRef::from_column_major_slice(&self.dev[n * split..n * nl], n, nl - split);
                lower_product(self.p_new.as_mut(), Accum::Add, rest, rest, w.wb);
            }
            add_cov(self.p_new.as_mut(), q, true);
            if !mirror_lower(self.p_new.as_mut()) {
                return Err(FilterError::NonFinite {
                    stage: Stage::PredictCovariance,
                });
            }
            std::mem::swap(&mut self.p, &mut self.p_new);
            // l no longer factors p (it factors the posterior the points were drawn from).
            self.l_valid = false;
        }
        std::mem::swap(&mut self.x, &mut self.x_new);
        if factored {
            std::mem::swap(&mut self.l, &mut self.l_work);
        }
        self.low_rank = None;
        Ok(())
    }

    /// Measurement update with the rows of `z` for which `present[j]` is true (`z`, `present` and
    /// `r` have the full measurement dimension; only the present rows/columns of `r` are used):
    ///
    /// ```text
    /// L = chol(P^-),  X_i = sigma points of (x^-, L)  (redrawn),  Z_i = h(X_i, t)[present]
    /// z^ = sum_i Wm_i Z_i,   S = sum_i Wc_i (Z_i - z^)(Z_i - z^)^T + R
    /// P_xz = sum_i Wc_i (X_i - x^-)(Z_i - z^)^T,   S = L_S L_S^T,   v = z - z^
    /// nis = v^T S^-1 v,   x^+ = clip_bounds(x^- + P_xz S^-1 v),   P^+ = P^- - B^T B,  B = L_S^-1 P_xz^T
    /// ```
    ///
    /// (`B^T B = K S K^T` with `K = P_xz S^-1`; no inverse is formed.) `P^+` is symmetrised. With
    /// no row present the state is unchanged and `Innovation { nis: 0, dof: 0 }` is returned. On
    /// error the state is unchanged.
    pub fn update(
        &mut self,
        measurement: &M,
        t: f64,
        z: &[f64],
        present: &[bool],
        r: &Covariance,
    ) -> Result<Innovation, FilterError> {
        let start = Instant::now();
        let res = self.update_inner(measurement, t, z, present, r);
        let el = start.elapsed();
        self.stats.update_time += el;
        self.stats.last_update = el;
        match res {
            Ok(_) => self.stats.updates += 1,
            Err(_) => self.stats.failures += 1,
        }
        res
    }

    fn update_inner(
        &mut self,
        measurement: &M,
        t: f64,
        z: &[f64],
        present: &[bool],
        r: &Covariance,
    ) -> Result<Innovation, FilterError> {
        let n = self.n;
        let mf = self.m_max;
        let nl = self.w.len();
        if measurement.measurement_dim() != mf {
            return Err(FilterError::DimensionMismatch {
                what: "measurement.measurement_dim",
                expected: mf,
                got: measurement.measurement_dim(),
            });
        }
        for (what, got) in [("z", z.len()), ("present", present.len()), ("R", r.dim())] {
            if got != mf {
                return Err(FilterError::DimensionMismatch {
                    what,
                    expected: mf,
                    got,
                });
            }
        }
        if let Covariance::Full(rm) = r {
            if rm.ncols() != mf {
                return Err(FilterError::DimensionMismatch {
                    what: "R",
                    expected: mf,
                    got: rm.ncols(),
                });
            }
        }
        if !t.is_finite() {
            return Err(FilterError::NonFinite {
                stage: Stage::Input,
            });
        }
        let mut m = 0;
        for (j, &p) in present.iter().enumerate() {
            if p {
                if !z[j].is_finite() {
                    return Err(FilterError::NonFinite {
                        stage: Stage::Input,
                    });
                }
                self.rows[m] = j;
                m += 1;
            }
        }
        for a in 0..m {
            for b in 0..m {
                let v = r.get(self.rows[a], self.rows[b]);
                if !v.is_finite() {
                    return Err(FilterError::NonFinite {
                        stage: Stage::Input,
                    });
                }
                if a == b && v < 0.0 {
                    return Err(FilterError::InvalidParameter {
                        name: "R",
                        value: v,
                        reason: "variances must be >= 0",
                    });
                }
            }
        }
        if m == 0 {
            self.m_last = 0;
            return Ok(Innovation { nis: 0.0, dof: 0 });
        }

        // Redraw sigma points from (x^-, P^-).
        let l = if self.opts.square_root {
            &self.l
        } else {
            self.factor_p(Stage::Redraw)?;
            // p_new now holds P^- (possibly jittered): it is the prior used below.
            &self.l_work
        };
        draw(
            &self.x,
            l.as_ref(),
            &self.w,
            &mut self.sig,
            &mut self.suffix,
        );
        let tm = Instant::now();
        self.measure(measurement, t);
        self.stats.measurement_time += tm.elapsed();

        // Compact present rows.
        for i in 0..nl {
            for (a, &row) in self.rows[..m].iter().enumerate() {
                let v = self.zfull[i * mf + row];
                if !v.is_finite() {
                    return Err(FilterError::NonFinite {
                        stage: Stage::Measurement,
                    });
                }
                self.zc[i * m + a] = v;
            }
        }
        let rows = &self.rows[..m];
        let zhat = &mut self.zhat[..m];
        measurement.measurement_mean(rows, &self.zc[..m * nl], &self.w, zhat);
        if zhat.iter().any(|v| !v.is_finite()) {
            return Err(FilterError::NonFinite {
                stage: Stage::Measurement,
            });
        }
        for i in 0..nl {
            let wc = self.w.cov(i);
            let (zi, dzi) = (
                &self.zc[i * m..(i + 1) * m],
                &mut self.dz[i * m..(i + 1) * m],
            );
            measurement.measurement_residual(rows, zi, zhat, dzi);
            for a in 0..m {
                self.dzw[i * m + a] = wc * dzi[a];
            }
        }
        // The points were drawn as x^- ± gamma L[:, j] by plain addition, so their state
        // residual is that displacement (the state hooks apply where points come back from f).
        // The square-root form uses `L` itself.
        if !self.opts.square_root {
            deviations(&self.sig[..n * nl], &self.x[..n], &mut self.dev[..n * nl]);
        }
        for (a, &row) in rows.iter().enumerate() {
            self.zsel[a] = z[row];
        }
        measurement.measurement_residual(rows, &self.zsel[..m], zhat, &mut self.v[..m]);
        if self.v[..m].iter().any(|v| !v.is_finite()) {
            return Err(FilterError::NonFinite {
                stage: Stage::Measurement,
            });
        }
        if self.opts.square_root {
            let innovation = sqrt::update_factor(self, m, r)?;
            self.publish(m);
            return Ok(innovation);
        }
        let dx = MatRef::from_column_major_slice(&self.dev, n, nl);
        let dz = MatRef::from_column_major_slice(&self.dz[..m * nl], m, nl);
        let dzw = MatRef::from_column_major_slice(&self.dzw[..m * nl], m, nl);
        // P_xz = Dx diag(Wc) Dz^T
        matmul(
            self.pxz.as_mut().submatrix_mut(0, 0, n, m),
            Accum::Replace,
            dx,
            dzw.transpose(),
            1.0,
            Par::Seq,
        );
        // S = Dz diag(Wc) Dz^T + R
        {
            let mut s = self.s.as_mut().submatrix_mut(0, 0, m, m);
            matmul(
                s.rb_mut(),
                Accum::Replace,
                dzw,
                dz.transpose(),
                1.0,
                Par::Seq,
            );
            for a in 0..m {
                for b in 0..m {
                    s[(a, b)] += r.get(self.rows[a], self.rows[b]);
                }
            }
            symmetrize(s.rb_mut());
        }
        {
            let mut retries = 0;
            let res = factor(
                self.s.as_mut().submatrix_mut(0, 0, m, m),
                self.ls.as_mut().submatrix_mut(0, 0, m, m),
                MemStack::new(&mut self.mem),
                self.opts.jitter,
                Stage::Innovation,
                &mut retries,
            );
            self.stats.jitter_retries += retries;
            res?;
        }
        let ls = self.ls.as_ref().submatrix(0, 0, m, m);
        // a = S^-1 v (Cholesky solve), nis = v^T a
        {
            let mut a = self.a.as_mut().submatrix_mut(0, 0, m, 1);
            for k in 0..m {
                a[(k, 0)] = self.v[k];
            }
            llt::solve::solve_in_place(ls, a.rb_mut(), Par::Seq, MemStack::new(&mut self.mem));
        }
        let mut nis = 0.0;
        for k in 0..m {
            nis += self.v[k] * self.a[(k, 0)];
        }
        // x^+ = x^- + P_xz a
        self.x_new.copy_from_slice(&self.x);
        for k in 0..m {
            let ak = self.a[(k, 0)];
            for rr in 0..n {
                self.x_new[rr] += self.pxz[(rr, k)] * ak;
            }
        }
        clip_bounds(&mut self.x_new, &self.opts.bounds);
        // B = L_S^-1 P_xz^T ; P^+ = P^- - B^T B   (P^- is in p_new)
        {
            let mut bt = self.bt.as_mut().submatrix_mut(0, 0, m, n);
            bt.copy_from(self.pxz.as_ref().submatrix(0, 0, n, m).transpose());
            solve_lower_triangular_in_place(ls, bt.rb_mut(), Par::Seq);
            let bt = self.bt.as_ref().submatrix(0, 0, m, n);
            lower_product(
                self.p_new.as_mut(),
                Accum::Add,
                bt.transpose(),
                bt.transpose(),
                -1.0,
            );
        }
        let p_finite = mirror_lower(self.p_new.as_mut());
        if !nis.is_finite() || !finite(&self.x_new) || !p_finite {
            return Err(FilterError::NonFinite {
                stage: Stage::Update,
            });
        }
        // L^+ = downdate(L^-, B^T): L^+ L^+^T = P^- - B^T B = P^+ (O(n^2 m) instead of the
        // O(n^3) Cholesky the next predict would need). If the downdate fails or loses
        // positivity, the next predict refactorises P^+ as usual (with the jitter policy).
        {
            let mut w = self.pxz.as_mut().submatrix_mut(0, 0, n, m);
            let bt = self.bt.as_ref().submatrix(0, 0, m, n).transpose();
            if self.order.reversed {
                // L factors J P J: downdate by J B^T.
                for a in 0..m {
                    for i in 0..n {
                        w[(i, a)] = bt[(n - 1 - i, a)];
                    }
                }
            } else {
                w.copy_from(bt);
            }
            let alpha = self.neg_ones.as_mut().submatrix_mut(0, 0, m, 1);
            let ok = llt::update::rank_r_update_clobber(
                self.l_work.as_mut(),
                w,
                alpha.col_mut(0).as_diagonal_mut(),
            )
            .is_ok();
            self.neg_ones.fill(-1.0);
            self.l_valid =
                ok && (0..n).all(|i| self.l_work[(i, i)] > 0.0) && all_finite(self.l_work.as_ref());
        }
        std::mem::swap(&mut self.x, &mut self.x_new);
        std::mem::swap(&mut self.p, &mut self.p_new);
        std::mem::swap(&mut self.l, &mut self.l_work);
        self.low_rank = None;
        self.publish(m);
        Ok(Innovation { nis, dof: m })
    }

    /// A successful update with `m` rows: make its rows, innovation and `S` the ones the
    /// accessors show (the work buffers keep the previous ones as scratch).
    fn publish(&mut self, m: usize) {
        std::mem::swap(&mut self.rows, &mut self.last_rows);
        std::mem::swap(&mut self.v, &mut self.last_v);
        std::mem::swap(&mut self.s, &mut self.last_s);
        self.m_last = m;
    }

    /// Square-root form: recompute `P = L L^T` from the propagated factor: only the lower
    /// triangle of the triangular product (a sixth of the flops of the dense `L L^T`), then
    /// mirrored.
    pub(crate) fn refresh_factor_products(&mut self) {
        let l = self.l.as_ref();
        tri::matmul(
            self.p.as_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            l,
            BlockStructure::TriangularLower,
            l.transpose(),
            BlockStructure::TriangularUpper,
            1.0,
            Par::Seq,
        );
        mirror_lower(self.p.as_mut());
    }
}

#[cfg(test)]
mod tests {
    use super::{Covariance, Ukf, UkfOptions};
    use crate::{FnMeasurement, FnProcess, SigmaScheme};
    use faer::Mat;

    /// The loops that [`crate::simd::run`] compiles for the machine give the bits of the
    /// baseline build: twenty steps of a nonlinear filter with an angle, bounds and a missing
    /// row, for every sigma-point shape and both forms, with the dispatch forced to the
    /// baseline and then left to detect the machine. (On a machine without AVX2 both runs take
    /// the baseline and agree trivially; CI's has it.)
    #[test]
    fn the_wide_loops_give_the_baseline_bits() {
        let n = 37;
        let f = FnProcess::new(n, move |x: &[f64], _t, dt, out: &mut [f64]| {
            for i in 0..n {
                out[i] = x[i] + dt * (x[(i + 1) % n] - x[i]) + dt * 0.3 * x[(i + 5) % n].sin();
            }
        })
        .angles(&[3]);
        let h = FnMeasurement::new(6, move |x: &[f64], _t, out: &mut [f64]| {
            for (j, o) in out.iter_mut().enumerate() {
                *o = x[(7 * j) % n] + 0.1 * x[(7 * j + 1) % n].powi(2);
            }
        });
        let schemes = [
            SigmaScheme::Paper {
                n_sigma: 3f64.sqrt(),
            },
            SigmaScheme::Simplex,
            SigmaScheme::PairedSimplex { pairs: 4 },
        ];
        let run = |scheme: SigmaScheme, square_root: bool, baseline: bool| {
            crate::simd::BASELINE.with(|b| b.set(baseline));
            let x0: Vec<f64> = (0..n).map(|i| 0.05 * i as f64).collect();
            let p0 = Mat::from_fn(n, n, |i, j| if i == j { 0.02 } else { 0.001 });
            let mut ukf = Ukf::new(
                &f,
                &h,
                &x0,
                p0,
                UkfOptions {
                    scheme,
                    square_root,
                    bounds: vec![(n - 1, 0.0, 1.5)],
                    ..Default::default()
                },
            )
            .unwrap();
            let q = Covariance::Diagonal(vec![1e-4; n]);
            let r = Covariance::Diagonal(vec![1e-2; 6]);
            let mut nis = Vec::new();
            for k in 0..20 {
                let z: Vec<f64> = (0..6).map(|j| 0.1 * ((k + j) as f64).sin()).collect();
                let present: Vec<bool> = (0..6).map(|j| j != k % 7).collect();
                ukf.predict(&f, 0.01 * k as f64, 0.01, &q).unwrap();
                nis.push(
                    ukf.update(&h, 0.01 * k as f64, &z, &present, &r)
                        .unwrap()
                        .nis,
                );
            }
            crate::simd::BASELINE.with(|b| b.set(false));
            let p: Vec<f64> = (0..n * n)
                .map(|k| ukf.covariance()[(k % n, k / n)])
                .collect();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            (bits(ukf.state()), bits(&p), bits(&nis))
        };
        for scheme in schemes {
            // The square-root form takes the symmetric set only.
            let forms: &[bool] = match scheme {
                SigmaScheme::Paper { .. } => &[false, true],
                _ => &[false],
            };
            for &square_root in forms {
                assert_eq!(
                    run(scheme, square_root, true),
                    run(scheme, square_root, false),
                    "{scheme:?}, square root {square_root}"
                );
            }
        }
    }
}
