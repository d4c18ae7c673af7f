//! Square-root form: the filter propagates the lower Cholesky factor `L` of `P` (`P = L L^T`)
//! instead of `P`, so `P` never has to be refactorised and never loses positive definiteness by
//! cancellation.
//!
//! **Predict.** With deviations `D_i = Y_i - x^-`, the factor of
//! `P^- = sum_{i>=1} W_i D_i D_i^T + Q + Wc_0 D_0 D_0^T` is obtained from the QR factorisation
//! of the `(2n + n) x n` pre-array
//!
//! ```text
//! A^T = [ sqrt(W_i) D_1 .. sqrt(W_i) D_2n , sqrt(Q) ]^T = Q_A R,     L^- = R^T  (diag made >= 0)
//! ```
//!
//! followed by a rank-1 Cholesky update (`Wc_0 > 0`) or downdate (`Wc_0 < 0`) with `D_0`.
//!
//! **Update.** With redrawn sigma points (`X_j - x^- = gamma L^-[:, j]`, `X_{n+j} - x^- =
//! -gamma L^-[:, j]`) and compact measurement deviations `E_i = Z_i - z^`, the joint pre-array
//!
//! ```text
//! A = [ sqrt(W_i) E_1 .. sqrt(W_i) E_2n   sqrt(R) ]      (m rows)
//!     [ sqrt(W_i) DX_1 .. sqrt(W_i) DX_2n     0   ]      (n rows)
//! ```
//!
//! satisfies `A A^T = [[S - Wc_0 E_0 E_0^T, P_zx], [P_xz, P^-]]`. Its columns come in pairs
//! `(j, n + j)`; rotating each pair to `((a + b), (a - b)) / sqrt(2)` is orthogonal (it leaves
//! `A A^T` unchanged) and, because `2 W_i gamma^2 = 1`, turns the state part of the sum columns
//! into 0 and that of the difference columns into `L^-[:, j]` exactly. So the QR of `A^T` is
//! done in two stages instead of one on `(2n + m) x (m + n)`: a QR of the `(n + m) x m`
//! rows without state part, `[Es^T; sqrt(R)^T] = Q_1 [R_1; 0]` (`O(n m^2)`), then a QR of the
//! square `(m + n) x (m + n)` array `[[R_1, 0], [Ed^T, L^-^T]]`. A rank-1 update/downdate of
//! the `(m + n)` factor with `[E_0; 0]` (`DX_0 = 0`) then gives the lower-triangular
//! `T = [[S_z, 0], [Kbar, L^+]]` with `S_z S_z^T = S`, `Kbar = P_xz S_z^-T` and
//! `L^+ L^+^T = P^- - P_xz S^-1 P_xz^T`: the posterior factor comes out of orthogonal
//! transformations, without the subtraction of the standard form. Then
//! `e = S_z^-1 v`, `nis = e^T e`, `x^+ = x^- + Kbar e` (`K = Kbar S_z^-1`).
//!
//! The only steps that can fail are the rank-1 downdates (when `Wc_0 < 0`) and a singular
//! `S_z`; both return [`FilterError::NotPositiveDefinite`]. A `Full` `Q` or `R` must be
//! positive definite in this form (it is factorised); a `Diagonal` one may contain zeros. The
//! jitter policy applies only to the initial covariance here (nothing else is factorised). The
//! square-root form needs `W_i > 0`, true for every valid scheme.
//!
//! Cost: the QR of the `3n x n` predict pre-array (`16/3 n^3` flops) is the floor of this
//! form: at `n = 131` it alone takes more instructions than a whole standard step, so a step
//! costs about three times the standard form (`docs/results/perf.md`); use it for
//! ill-conditioned problems.

use faer::dyn_stack::{MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::qr::no_pivoting::factor as qr;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::error::{FilterError, Stage};
use crate::model::{MeasurementModel, ProcessModel};
use crate::sigma::SigmaPoints;
use crate::ukf::{Covariance, Innovation, Ukf};

/// Preallocated buffers of the square-root form (empty when the form is not used is not worth
/// the complexity: they are small next to the sigma-point buffers).
pub(crate) struct SqrtBuffers {
    /// Pre-array of the predict, `(2n + n) x n`.
    pa: Mat<f64>,
    pa_h: Mat<f64>,
    /// First stage of the update, `(n + m) x m`.
    ua1: Mat<f64>,
    ua1_h: Mat<f64>,
    /// Second stage of the update, `(m + n) x (m + n)`.
    ua: Mat<f64>,
    ua_h: Mat<f64>,
    /// Joint factor `(m + n) x (m + n)`.
    t: Mat<f64>,
    /// Factor of a full `Q` or `R`.
    lq: Mat<f64>,
    /// Rank-1 vector and weight.
    w: Mat<f64>,
    alpha: Mat<f64>,
    /// New factor.
    l_new: Mat<f64>,
}

fn bs(rows: usize, cols: usize) -> usize {
    qr::recommended_block_size::<f64>(rows, cols).max(1)
}

impl SqrtBuffers {
    pub(crate) fn new(n: usize, m: usize, nl: usize) -> Self {
        let k = n + m;
        let pr = nl - 1 + n;
        let mm = m.max(1);
        SqrtBuffers {
            pa: Mat::zeros(pr, n),
            pa_h: Mat::zeros(bs(pr, n), n),
            ua1: Mat::zeros(n + mm, mm),
            ua1_h: Mat::zeros(bs(n + mm, mm), mm),
            ua: Mat::zeros(k, k),
            ua_h: Mat::zeros(bs(k, k), k),
            t: Mat::zeros(k, k),
            lq: Mat::zeros(n.max(m), n.max(m)),
            w: Mat::zeros(k, 1),
            alpha: Mat::zeros(1, 1),
            l_new: Mat::zeros(n, n),
        }
    }
}

/// Scratch needed by the square-root form.
pub(crate) fn scratch(n: usize, m: usize, nl: usize) -> StackReq {
    let k = n + m;
    let pr = nl - 1 + n;
    let mm = m.max(1);
    StackReq::any_of(&[
        qr::qr_in_place_scratch::<f64>(pr, n, bs(pr, n), Par::Seq, Default::default()),
        qr::qr_in_place_scratch::<f64>(n + mm, mm, bs(n + mm, mm), Par::Seq, Default::default()),
        qr::qr_in_place_scratch::<f64>(k, k, bs(k, k), Par::Seq, Default::default()),
        llt::factor::cholesky_in_place_scratch::<f64>(
            n.max(m).max(1),
            Par::Seq,
            Default::default(),
        ),
    ])
}

/// Lower factor of a covariance into `out` (`d x d`), zero upper part.
fn cov_factor(
    c: &Covariance,
    rows: Option<&[usize]>,
    mut out: MatMut<'_, f64>,
    stack: &mut MemStack,
    stage: Stage,
) -> Result<(), FilterError> {
    let d = out.nrows();
    let idx = |a: usize| rows.map_or(a, |r| r[a]);
    match c {
        Covariance::Diagonal(v) => {
            out.fill(0.0);
            for a in 0..d {
                out[(a, a)] = v[idx(a)].sqrt();
            }
        }
        Covariance::Full(_) => {
            for b in 0..d {
                for a in 0..d {
                    out[(a, b)] = 0.5 * (c.get(idx(a), idx(b)) + c.get(idx(b), idx(a)));
                }
            }
            llt::factor::cholesky_in_place(
                out.rb_mut(),
                Default::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|llt::factor::LltError::NonPositivePivot { index }| {
                FilterError::NotPositiveDefinite { stage, index }
            })?;
            for b in 0..d {
                for a in 0..b {
                    out[(a, b)] = 0.0;
                }
            }
        }
    }
    Ok(())
}

/// After an in-place QR whose `R` is the top `k x k` of `a`, write `R^T` (lower,
/// non-negative diagonal) into `out` (`k x k`).
fn upper_to_lower(a: MatRef<'_, f64>, mut out: MatMut<'_, f64>) {
    let k = out.nrows();
    out.copy_from(a.submatrix(0, 0, k, k).transpose());
    for i in 0..k {
        let mut c = out.rb_mut().col_mut(i);
        let flip = c[i] < 0.0;
        for j in 0..i {
            c[j] = 0.0;
        }
        if flip {
            for j in i..k {
                c[j] = -c[j];
            }
        }
    }
}

/// Rank-1 update `L L^T += alpha w w^T` of the lower factor.
fn rank1(
    l: MatMut<'_, f64>,
    w: &mut Mat<f64>,
    alpha: &mut Mat<f64>,
    a: f64,
    stage: Stage,
) -> Result<(), FilterError> {
    if a == 0.0 {
        return Ok(());
    }
    alpha[(0, 0)] = a;
    let k = l.nrows();
    let wm = w.as_mut().submatrix_mut(0, 0, k, 1);
    llt::update::rank_r_update_clobber(l, wm, alpha.as_mut().col_mut(0).as_diagonal_mut()).map_err(
        |llt::factor::LltError::NonPositivePivot { index }| FilterError::NotPositiveDefinite {
            stage,
            index,
        },
    )
}

/// Square-root predict: `self.dev` holds `Y_i - x^-`, `self.x_new` holds `x^-`.
pub(crate) fn predict_factor<P: ProcessModel, M: MeasurementModel, S: SigmaPoints>(
    f: &mut Ukf<P, M, S>,
    q: &Covariance,
) -> Result<(), FilterError> {
    let n = f.n;
    let nl = f.w.len();
    let sw = f.w.wi.sqrt();
    let sq = &mut f.sq;
    for j in 1..nl {
        for r in 0..n {
            sq.pa[(j - 1, r)] = sw * f.dev[j * n + r];
        }
    }
    {
        let mut lq = sq.lq.as_mut().submatrix_mut(0, 0, n, n);
        cov_factor(
            q,
            None,
            lq.rb_mut(),
            MemStack::new(&mut f.mem),
            Stage::PredictCovariance,
        )?;
        for i in 0..n {
            for r in 0..n {
                // row (nl - 1 + i) of A^T is column i of sqrt(Q)
                sq.pa[(nl - 1 + i, r)] = lq[(r, i)];
            }
        }
    }
    qr::qr_in_place(
        sq.pa.as_mut(),
        sq.pa_h.as_mut(),
        Par::Seq,
        MemStack::new(&mut f.mem),
        Default::default(),
    );
    upper_to_lower(sq.pa.as_ref(), sq.l_new.as_mut());
    for r in 0..n {
        sq.w[(r, 0)] = f.dev[r];
    }
    rank1(
        sq.l_new.as_mut(),
        &mut sq.w,
        &mut sq.alpha,
        f.w.wc0,
        Stage::PredictCovariance,
    )?;
    if !crate::kernels::all_finite(sq.l_new.as_ref()) {
        return Err(FilterError::NonFinite {
            stage: Stage::PredictCovariance,
        });
    }
    std::mem::swap(&mut f.l, &mut sq.l_new);
    f.refresh_factor_products();
    Ok(())
}

/// Square-root update; `self.dz` holds the compact deviations `E_i` (`m x L`), `self.l` the
/// factor the points were drawn from, `self.v` the innovation, `self.rows` the present rows.
pub(crate) fn update_factor<P: ProcessModel, M: MeasurementModel, S: SigmaPoints>(
    f: &mut Ukf<P, M, S>,
    m: usize,
    r: &Covariance,
) -> Result<Innovation, FilterError> {
    let n = f.n;
    let k = m + n;
    // Outer point j (+) and n + j (-) scaled by sqrt(W_i), combined by the orthogonal pair
    // rotation (a, b) -> ((a + b), (a - b)) / sqrt(2).
    let h = (0.5 * f.w.wi).sqrt();
    let sq = &mut f.sq;
    let plus = |j: usize, a: usize| f.dz[(1 + j) * m + a];
    let minus = |j: usize, a: usize| f.dz[(1 + n + j) * m + a];
    // Stage 1: the sum rows and sqrt(R) have no state part; QR of [Es^T; sqrt(R)^T]
    // ((n + m) x m) reduces them to R1 (m x m) at O(n m^2).
    let mut a1 = sq.ua1.as_mut().submatrix_mut(0, 0, n + m, m);
    for a in 0..m {
        for j in 0..n {
            a1[(j, a)] = h * (plus(j, a) + minus(j, a));
        }
    }
    {
        let mut lr = sq.lq.as_mut().submatrix_mut(0, 0, m, m);
        cov_factor(
            r,
            Some(&f.rows[..m]),
            lr.rb_mut(),
            MemStack::new(&mut f.mem),
            Stage::Innovation,
        )?;
        for i in 0..m {
            for a in 0..m {
                a1[(n + i, a)] = lr[(a, i)];
            }
        }
    }
    let hb1 = bs(n + m, m).min(sq.ua1_h.nrows());
    qr::qr_in_place(
        a1.rb_mut(),
        sq.ua1_h.as_mut().submatrix_mut(0, 0, hb1, m),
        Par::Seq,
        MemStack::new(&mut f.mem),
        Default::default(),
    );
    // Stage 2: the square pre-array [[R1, 0], [Ed^T, L^T]] ((m + n) x (m + n)); the state
    // part of the difference rows is sqrt(2 W_i) gamma L[:, j] = L[:, j] exactly.
    let mut ua = sq.ua.as_mut().submatrix_mut(0, 0, k, k);
    for a in 0..m {
        for i in 0..m {
            ua[(i, a)] = if i <= a { a1[(i, a)] } else { 0.0 };
        }
        for j in 0..n {
            ua[(m + j, a)] = h * (plus(j, a) - minus(j, a));
        }
    }
    ua.rb_mut().submatrix_mut(0, m, m, n).fill(0.0);
    ua.rb_mut()
        .submatrix_mut(m, m, n, n)
        .copy_from(f.l.as_ref().transpose());
    let hb = bs(k, k).min(sq.ua_h.nrows());
    qr::qr_in_place(
        ua.rb_mut(),
        sq.ua_h.as_mut().submatrix_mut(0, 0, hb, k),
        Par::Seq,
        MemStack::new(&mut f.mem),
        Default::default(),
    );
    let mut t = sq.t.as_mut().submatrix_mut(0, 0, k, k);
    upper_to_lower(ua.rb(), t.rb_mut());
    for a in 0..m {
        sq.w[(a, 0)] = f.dz[a];
    }
    for rr in 0..n {
        sq.w[(m + rr, 0)] = 0.0;
    }
    rank1(
        t.rb_mut(),
        &mut sq.w,
        &mut sq.alpha,
        f.w.wc0,
        Stage::Innovation,
    )?;
    let t = sq.t.as_ref().submatrix(0, 0, k, k);
    let sz = t.submatrix(0, 0, m, m);
    for a in 0..m {
        if sz[(a, a)].is_nan() || sz[(a, a)] <= 0.0 {
            return Err(FilterError::NotPositiveDefinite {
                stage: Stage::Innovation,
                index: a,
            });
        }
    }
    // S = S_z S_z^T (for inspection), e = S_z^-1 v.
    matmul(
        f.s.as_mut().submatrix_mut(0, 0, m, m),
        Accum::Replace,
        sz,
        sz.transpose(),
        1.0,
        Par::Seq,
    );
    let mut e = f.a.as_mut().submatrix_mut(0, 0, m, 1);
    for a in 0..m {
        e[(a, 0)] = f.v[a];
    }
    solve_lower_triangular_in_place(sz, e.rb_mut(), Par::Seq);
    let mut nis = 0.0;
    for a in 0..m {
        nis += e[(a, 0)] * e[(a, 0)];
    }
    f.x_new.copy_from_slice(&f.x);
    for a in 0..m {
        let ea = e[(a, 0)];
        for rr in 0..n {
            f.x_new[rr] += t[(m + rr, a)] * ea;
        }
    }
    crate::kernels::clip_bounds(&mut f.x_new, &f.opts.bounds);
    sq.l_new.copy_from(t.submatrix(m, m, n, n));
    if !nis.is_finite()
        || f.x_new.iter().any(|v| !v.is_finite())
        || !crate::kernels::all_finite(sq.l_new.as_ref())
    {
        return Err(FilterError::NonFinite {
            stage: Stage::Update,
        });
    }
    std::mem::swap(&mut f.l, &mut sq.l_new);
    std::mem::swap(&mut f.x, &mut f.x_new);
    f.refresh_factor_products();
    Ok(Innovation { nis, dof: m })
}
