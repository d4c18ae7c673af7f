//! The two model traits the filter is generic over. Dimensions are runtime values; models write
//! into caller-provided buffers and must not allocate, so that a filter step allocates nothing.
//!
//! Besides `f` and `h`, each trait has two optional hooks for spaces that are not flat (an
//! angle, a heading, a bearing): how a mean of sigma points is formed and how the difference of
//! two points is taken. The defaults are the plain arithmetic the filter used before the hooks
//! existed ([`weighted_mean`] and [`residual`]), so a flat model implements neither and gets
//! bit-identical results. The filter calls the hooks at every place it forms a mean or a
//! residual (see the crate documentation for the equations); helpers for the common angular
//! case are [`wrap_angle`] and [`circular_mean`].

use crate::sigma::Weights;

/// Process model `x_{k+1} = f(x_k, t, dt)` (noise is additive: `Q` is passed to
/// [`crate::Ukf::predict`]).
///
/// `Sync` so that sigma points can be propagated in parallel: the filter owns one
/// [`ProcessModel::Workspace`] per sigma point and hands each call its own, so `f` may keep
/// mutable scratch (e.g. a simulator stepper) there.
pub trait ProcessModel: Sync {
    /// Per-sigma-point scratch space.
    type Workspace: Send;
    /// The state dimension `n`.
    fn state_dim(&self) -> usize;
    /// A fresh workspace (called `2n + 1` times at construction, never during a step).
    fn workspace(&self) -> Self::Workspace;
    /// Write `f(x, t, dt)` into `out` (`x.len() == out.len() == n`). Must not allocate; must be
    /// deterministic for serial and parallel runs to give the same bits.
    fn f(&self, ws: &mut Self::Workspace, x: &[f64], t: f64, dt: f64, out: &mut [f64]);

    /// How many points one [`ProcessModel::f_batch`] call takes (default 1: no batching). The
    /// filter hands `f_batch` consecutive groups of this many sigma points (the last group may
    /// be shorter), each with the workspace of the group's index. Read once per predict.
    fn batch_width(&self) -> usize {
        1
    }

    /// `f` on `k = x.len() / n` points at once (`1 <= k <= batch_width()`): `x` and `out` are
    /// column-major `n x k`. It must write, for every point, the bits `f` writes, so that the
    /// batch width never changes a result (a model that vectorises across the points, as a
    /// simulator stepping sigma points in SIMD lanes does, implements it). Default: `f` per
    /// point. Must not allocate.
    fn f_batch(&self, ws: &mut Self::Workspace, x: &[f64], t: f64, dt: f64, out: &mut [f64]) {
        let n = self.state_dim();
        for (xi, oi) in x.chunks(n).zip(out.chunks_mut(n)) {
            self.f(ws, xi, t, dt, oi);
        }
    }

    /// State residual `out = a ⊖ b` (filterpy's `residual_x`), used for the deviations
    /// `Y_i ⊖ x^-` of the propagated points from the predicted mean, which form `P^-` (and the
    /// square-root pre-array). Default: `a - b`. Must not allocate.
    #[inline]
    fn state_residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        residual(a, b, out);
    }

    /// State mean of the propagated sigma points (filterpy's `x_mean_fn`): `points` is
    /// column-major `n x L` (point `i` in `points[i n .. (i + 1) n]`, `L = weights.len()`),
    /// the mean weights are [`Weights::mean`]. Default: [`weighted_mean`]. Must not allocate.
    #[inline]
    fn state_mean(&self, points: &[f64], weights: &Weights, out: &mut [f64]) {
        weighted_mean(points, out.len(), weights, out);
    }
}

/// Measurement model `z = h(x, t)` (noise is additive: `R` is passed to [`crate::Ukf::update`]).
///
/// `h` always writes the full measurement vector of dimension `m`; the filter then keeps only the
/// rows that are present in a given update, so rows of a sensor that had no sample may hold any
/// value (even NaN).
///
/// The two hooks work on those compact vectors: entry `k` of `a`, `b`, `out` or of a point is
/// row `rows[k]` of the full measurement (`rows` is increasing, as in
/// [`crate::Ukf::present_rows`]).
pub trait MeasurementModel: Sync {
    /// Per-sigma-point scratch space.
    type Workspace: Send;
    /// The full measurement dimension `m`.
    fn measurement_dim(&self) -> usize;
    /// A fresh workspace (called `2n + 1` times at construction, never during a step).
    fn workspace(&self) -> Self::Workspace;
    /// Write `h(x, t)` into `out` (`x.len() == n`, `out.len() == m`). Must not allocate.
    fn h(&self, ws: &mut Self::Workspace, x: &[f64], t: f64, out: &mut [f64]);

    /// How many points one [`MeasurementModel::h_batch`] call takes (default 1), as
    /// [`ProcessModel::batch_width`] for `f`.
    fn batch_width(&self) -> usize {
        1
    }

    /// `h` on `k = x.len() / n` points at once (`1 <= k <= batch_width()`): `x` is column-major
    /// `n x k`, `out` column-major `m x k`. It must write, for every point, the bits `h` writes.
    /// Default: `h` per point. Must not allocate.
    fn h_batch(&self, ws: &mut Self::Workspace, x: &[f64], t: f64, out: &mut [f64]) {
        let m = self.measurement_dim();
        let n = x.len() / (out.len() / m).max(1);
        for (xi, oi) in x.chunks(n).zip(out.chunks_mut(m)) {
            self.h(ws, xi, t, oi);
        }
    }

    /// Measurement residual `out = a ⊖ b` over the present `rows` (filterpy's `residual_z`),
    /// used for the deviations `Z_i ⊖ z^` (which form `S` and `P_xz`) and for the innovation
    /// `v = z ⊖ z^` (and so the NIS). Default: `a - b`. Must not allocate.
    fn measurement_residual(&self, rows: &[usize], a: &[f64], b: &[f64], out: &mut [f64]) {
        let _ = rows;
        residual(a, b, out);
    }

    /// Measurement mean of the sigma points over the present `rows` (filterpy's `z_mean_fn`):
    /// `points` is column-major `d x L` with `d = rows.len()` (point `i` in
    /// `points[i d .. (i + 1) d]`). Default: [`weighted_mean`]. Must not allocate.
    fn measurement_mean(&self, rows: &[usize], points: &[f64], weights: &Weights, out: &mut [f64]) {
        weighted_mean(points, rows.len(), weights, out);
    }
}

/// The default residual, `out = a - b`.
#[inline]
pub fn residual(a: &[f64], b: &[f64], out: &mut [f64]) {
    for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
        *o = x - y;
    }
}

crate::simd::wide_fn! {
    /// The default mean: the weighted mean `sum_i Wm_i X_i` of the columns of `points`
    /// (column-major `d x L`, `L = w.len()`), written into `out[..d]`. It is computed as
    /// `X_0 + W_i sum_{i>=1} (X_i - X_0)` in a fixed order, which equals the weighted sum because
    /// `Wm_0 + (L - 1) W_i = 1`, is exact when the points coincide and is free of the cancellation
    /// a large negative `Wm_0` would cause.
    pub fn weighted_mean<'a>(points: &'a [f64], d: usize, w: &'a Weights, out: &'a mut [f64]) -> () = weighted_mean_in;
}

#[inline(always)]
fn weighted_mean_in(points: &[f64], d: usize, w: &Weights, out: &mut [f64]) {
    let l = w.len();
    let x0 = &points[..d];
    let out = &mut out[..d];
    out.fill(0.0);
    // Column by column (contiguous); for each row the sum still runs over i = 1..L in order.
    let split = match w.shape {
        crate::sigma::Shape::Paired { pairs } => 2 * pairs,
        _ => l,
    };
    for i in 1..split {
        let xi = &points[i * d..(i + 1) * d];
        for r in 0..d {
            out[r] += xi[r] - x0[r];
        }
    }
    for r in 0..d {
        out[r] *= w.wi;
    }
    for i in split..l {
        let xi = &points[i * d..(i + 1) * d];
        for r in 0..d {
            out[r] += w.wb * (xi[r] - x0[r]);
        }
    }
    for r in 0..d {
        out[r] += x0[r];
    }
}

/// An angle wrapped into `[-pi, pi)`: the residual of two angles is `wrap_angle(a - b)`.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    // rem_euclid can round up to exactly 2 pi.
    if w >= std::f64::consts::PI {
        w - two_pi
    } else {
        w
    }
}

/// The weighted circular mean `atan2(sum_i Wm_i sin X_i[k], sum_i Wm_i cos X_i[k])` of entry
/// `k` of the columns of `points` (column-major `d x L`, `L = w.len()`), in `[-pi, pi]`.
pub fn circular_mean(points: &[f64], d: usize, k: usize, w: &Weights) -> f64 {
    let (mut s, mut c) = (0.0, 0.0);
    for i in 0..w.len() {
        let (si, ci) = points[i * d + k].sin_cos();
        s += w.mean(i) * si;
        c += w.mean(i) * ci;
    }
    s.atan2(c)
}
