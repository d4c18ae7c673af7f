//! Sigma-point schemes, their weights and the generation of the point sets.
//!
//! The symmetric schemes generate `2n + 1` points from a mean `x` and the lower Cholesky factor
//! `L` of the covariance (`P = L L^T`):
//!
//! ```text
//! X_0 = x,   X_i = x + gamma L[:, i-1],   X_{n+i} = x - gamma L[:, i-1]   (i = 1..n)
//! ```
//!
//! and differ only in `gamma` and in the weights `Wm_0, Wc_0, W_i` (`W_i` is the same for the
//! mean and the covariance and for every `i >= 1`):
//!
//! | scheme | `gamma` | `Wm_0` | `Wc_0` | `W_i` |
//! |---|---|---|---|---|
//! | `Paper { n_sigma }` | `n_sigma` | `1 - n / n_sigma^2` | `= Wm_0` | `1 / (2 n_sigma^2)` |
//! | `Julier { kappa }` | `sqrt(n + kappa)` | `kappa / (n + kappa)` | `= Wm_0` | `1 / (2 (n + kappa))` |
//! | `Merwe { alpha, beta, kappa }` | `sqrt(n + lambda)` | `lambda / (n + lambda)` | `Wm_0 + 1 - alpha^2 + beta` | `1 / (2 (n + lambda))` |
//!
//! with `lambda = alpha^2 (n + kappa) - n`.
//!
//! Equivalences: the paper form is Julier's set with `kappa = n_sigma^2 - n` (so `n_sigma =
//! sqrt(n)` gives `W_0 = 0`), and Merwe with `alpha = 1, beta = 0` is Julier with the same
//! `kappa`. In every scheme `2 W_i gamma^2 = 1` and `Wm_0 + 2 n W_i = 1`, which is why the
//! unscented transform reproduces the mean and covariance of a linear map exactly.
//!
//! Caution for large `n`: when `gamma^2 < n` the central weight is negative and large (paper
//! form with `n_sigma = sqrt(3)` at `n = 131`: `W_0 = -42.7`); with a strongly nonlinear `h`
//! this can make `S` or `P^+` indefinite, which the filter reports as
//! [`FilterError::NotPositiveDefinite`]. `n_sigma >= sqrt(n)` (`W_0 >= 0`) avoids it.
//!
//! # The spherical simplex set
//! `Simplex` (Julier, "The spherical simplex unscented transformation", ACC 2003, with a
//! centre weight of 0; filterpy's `SimplexSigmaPoints` is the same family) uses `n + 1` points of
//! equal weight `W = 1 / (n + 1)` instead of `2n + 1`, all at `sqrt(n)` standard deviations from
//! the mean, as the paper set with `n_sigma = sqrt(n)` places its own:
//!
//! ```text
//! X_k = x + L u_k  (k = 0..n),   u_k[j] = 0 (j < k - 1),   u_k[k - 1] = k / sqrt(k (k + 1) W),
//! u_k[j] = -1 / sqrt((j + 1) (j + 2) W)  (j >= k)      (rows j = 0..n-1)
//! ```
//!
//! so that `sum_k W u_k = 0` and `sum_k W u_k u_k^T = I`: the mean and covariance of a linear
//! map are again exact, at half the model runs. What it gives up is the symmetry that cancels
//! the odd moments, so a nonlinear map's third-order terms enter the mean and covariance. The
//! points share a suffix sum, so they are written in `O(n^2)` like the symmetric set.
//!
//! # The paired simplex set
//! `PairedSimplex { pairs }` keeps the symmetric pairs for the last `k = pairs` coordinates
//! and uses a simplex for the other `m = n - k`. It is drawn from the lower Cholesky factor of
//! the reversed covariance, `J P J = R R^T` (`J` reverses the coordinates), so that the first
//! `k` columns of `R` factor the marginal covariance of the last `k` coordinates and the others
//! the rest given them:
//!
//! ```text
//! X_{2i}, X_{2i+1} = x ± gamma J R[:, i]   (i < k, weight W_i = 1 / (2n), gamma = sqrt(n))
//! X_{2k+j} = x + J R[:, k..] u_j           (j = 0..m, the simplex above with weight
//!                                           W_b = m / (n (m + 1)), also at sqrt(n))
//! ```
//!
//! `2k W_i + (m + 1) W_b = 1`, and the mean and covariance of a linear map are exact. The
//! simplex points leave the last `k` coordinates at the mean and the pairs are symmetric, so
//! every third central moment that involves one of those coordinates is zero, as for a
//! Gaussian. Only the odd moments among the other coordinates are the simplex's. `pairs >= n`
//! is the paper set with `n_sigma = sqrt(n)` (`W_0 = 0`) drawn from `R`: the same full set in
//! the other orientation. The [`crate::Ukf`] keeps `R` instead of `P`'s own factor for this
//! shape (its downdate takes `J B^T`), so the order costs nothing. With a low-rank factor
//! ([`crate::Ukf::set_covariance_factor`]) the pairs go to its last `k` columns.
//!
//! # Custom sets
//! The filter takes its set through the [`SigmaPoints`] trait, which [`SigmaScheme`]
//! implements; a caller can supply any other spread and weights of the symmetric `2n + 1`
//! family (a different parametrisation, weights tuned offline, a set for one known `n`), or of
//! the simplex shape. The filter checks the identities of the shape when it is built and
//! rejects a set that breaks them, since the mean and the linear-map covariance would then be
//! wrong: for the symmetric shape `|Wm_0 + 2 n W_i - 1| <= 1e-9 (1 + |Wm_0|)` and
//! `|2 W_i gamma^2 - 1| <= 1e-9`; for the simplex `Wm_0 = Wc_0 = W_i` and `|(n + 1) W_i - 1| <=
//! 1e-9`; for the paired shape `Wm_0 = Wc_0 = W_i`, `2 pairs W_i + (n - pairs + 1) W_b = 1`
//! and `2 W_i gamma^2 = 1`. Sets of another shape (fifth-order sets with more points) are not
//! supported. The square-root form needs the symmetric shape: its update rotates the `±` pairs.

use crate::error::FilterError;

/// A sigma-point scheme (see the module documentation for the formulas).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SigmaScheme {
    /// The paper's form: spread `n_sigma` (> 0), `W_0 = 1 - n / n_sigma^2`.
    Paper {
        /// Spread of the points in standard deviations.
        n_sigma: f64,
    },
    /// Julier's original set with parameter `kappa` (`n + kappa > 0`).
    Julier {
        /// Julier's kappa.
        kappa: f64,
    },
    /// Van der Merwe's scaled set (`alpha > 0`, `n + lambda > 0`).
    Merwe {
        /// Spread, typically 1e-3..1.
        alpha: f64,
        /// Prior-knowledge term in `Wc_0` (2 for Gaussian priors).
        beta: f64,
        /// Secondary scaling, usually 0 or `3 - n`.
        kappa: f64,
    },
    /// The spherical simplex set: `n + 1` points of weight `1 / (n + 1)` (module docs).
    Simplex,
    /// The paired simplex set: `±` pairs for the last `pairs` coordinates, a simplex for the
    /// others given them, `n + pairs + 1` points (module docs). `pairs >= n` is the symmetric
    /// set with `W_0 = 0` drawn from the factor that orders the coordinates last to first.
    PairedSimplex {
        /// How many trailing coordinates get `±` pairs (`>= 1`; more than `n` means `n`).
        pairs: usize,
    },
}

/// The shape of a sigma-point set: how many points there are and how they are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Shape {
    /// `2n + 1` points: the mean and `x ± gamma L[:, j]`.
    #[default]
    Symmetric,
    /// `n + 1` points of equal weight on a sphere of radius `gamma` (no central point).
    Simplex,
    /// `n + pairs + 1` points: `±gamma` pairs along the marginal factor of the last `pairs`
    /// coordinates (weight `W_i` each) and a simplex over the others given them (weight `W_b`
    /// each), all `gamma = sqrt(n)` whitened standard deviations from the mean.
    Paired {
        /// How many trailing coordinates get `±` pairs.
        pairs: usize,
    },
}

/// A sigma-point set of the symmetric `2n + 1` family or of the simplex shape: its spread and
/// weights for a given dimension. Called once when the filter is built (for `n`) and by
/// [`crate::Ukf::set_covariance_factor`] (for the factor's rank `r`), so it should not allocate.
pub trait SigmaPoints {
    /// Spread and weights for dimension `n` (`Weights::n` must equal `n`), or an error for
    /// parameters invalid at this `n`.
    fn weights(&self, n: usize) -> Result<Weights, FilterError>;
}

impl SigmaPoints for SigmaScheme {
    fn weights(&self, n: usize) -> Result<Weights, FilterError> {
        SigmaScheme::weights(self, n)
    }
}

impl<T: SigmaPoints + ?Sized> SigmaPoints for &T {
    fn weights(&self, n: usize) -> Result<Weights, FilterError> {
        (**self).weights(n)
    }
}

/// Weights from [`SigmaPoints::weights`], checked: the right dimension, finite, `gamma > 0`,
/// and the two identities of the symmetric family to `1e-9`.
pub(crate) fn checked_weights<S: SigmaPoints + ?Sized>(
    s: &S,
    n: usize,
) -> Result<Weights, FilterError> {
    let w = s.weights(n)?;
    let bad = |name, value, reason| {
        Err(FilterError::InvalidParameter {
            name,
            value,
            reason,
        })
    };
    if w.n != n {
        return bad(
            "sigma.n",
            w.n as f64,
            "weights returned for another dimension",
        );
    }
    for (name, v) in [
        ("sigma.gamma", w.gamma),
        ("sigma.wm0", w.wm0),
        ("sigma.wc0", w.wc0),
        ("sigma.wi", w.wi),
    ] {
        finite(name, v)?;
    }
    if w.gamma <= 0.0 {
        return bad("sigma.gamma", w.gamma, "must be > 0");
    }
    // Every point but the first shares a weight in the simplex and paired shapes: the
    // suffix-sum generation gives the identity covariance only then.
    let one_weight = |reason| {
        if w.wm0 != w.wi || w.wc0 != w.wi {
            bad("sigma.wm0", w.wm0, reason)
        } else {
            Ok(w)
        }
    };
    const SPREAD: &str = "need 2 W_i gamma^2 = 1 (covariance of a linear map)";
    match w.shape {
        Shape::Paired { pairs } => {
            finite("sigma.wb", w.wb)?;
            if pairs == 0 || pairs > n {
                return bad("sigma.pairs", pairs as f64, "must be in 1..=n");
            }
            one_weight("a paired set has one weight for the pairs (Wm_0 = Wc_0 = W_i)")?;
            if w.wi <= 0.0 || w.wb < 0.0 {
                return bad("sigma.wb", w.wb, "need W_i > 0 and W_b >= 0");
            }
            let sum = 2.0 * pairs as f64 * w.wi + (n - pairs + 1) as f64 * w.wb;
            near_one(
                sum,
                1e-9,
                "sigma.wi",
                "paired weights must sum to 1 (2 pairs W_i + (n - pairs + 1) W_b)",
            )?;
            near_one(2.0 * w.wi * w.gamma * w.gamma, 1e-9, "sigma.wi", SPREAD)?;
        }
        Shape::Simplex => {
            one_weight("a simplex set has one weight for every point (Wm_0 = Wc_0 = W_i)")?;
            let sum = (n + 1) as f64 * w.wi;
            near_one(
                sum,
                1e-9,
                "sigma.wi",
                "simplex weights must sum to 1 ((n + 1) W_i)",
            )?;
        }
        Shape::Symmetric => {
            // Relative to |Wm_0|: a strongly negative central weight cancels against the
            // outer ones.
            let sum = w.wm0 + 2.0 * n as f64 * w.wi;
            near_one(
                sum,
                1e-9 * (1.0 + w.wm0.abs()),
                "sigma.wm0",
                "mean weights must sum to 1 (Wm_0 + 2 n W_i)",
            )?;
            near_one(2.0 * w.wi * w.gamma * w.gamma, 1e-9, "sigma.wi", SPREAD)?;
        }
    }
    Ok(w)
}

/// The weights and spread of a scheme for a given dimension `n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// State dimension the weights were computed for.
    pub n: usize,
    /// Spread: `X_{i} = x ± gamma L[:, i-1]` (symmetric shape); the points' distance from the
    /// mean in standard deviations of the whitened state, `sqrt(n)` (simplex).
    pub gamma: f64,
    /// Mean weight of the first point (the central one in the symmetric shape).
    pub wm0: f64,
    /// Covariance weight of the first point.
    pub wc0: f64,
    /// Weight (mean and covariance) of each of the other points (of the pairs, for the mixed
    /// shape).
    pub wi: f64,
    /// Weight of each point of the mixed shape's simplex part (`= wi` for the other shapes).
    pub wb: f64,
    /// How many points there are and how they are drawn.
    pub shape: Shape,
}

impl Weights {
    /// The weights of a set of the symmetric `2n + 1` family.
    pub fn symmetric(n: usize, gamma: f64, wm0: f64, wc0: f64, wi: f64) -> Weights {
        Weights {
            n,
            gamma,
            wm0,
            wc0,
            wi,
            wb: wi,
            shape: Shape::Symmetric,
        }
    }
    /// Number of sigma points: `2n + 1` (symmetric), `n + 1` (simplex) or `n + pairs + 1`
    /// (paired).
    pub fn len(&self) -> usize {
        match self.shape {
            Shape::Symmetric => 2 * self.n + 1,
            Shape::Simplex => self.n + 1,
            Shape::Paired { pairs } => self.n + pairs + 1,
        }
    }
    /// Always false (there is at least one point).
    pub fn is_empty(&self) -> bool {
        false
    }
    /// Mean weight of point `i`.
    pub fn mean(&self, i: usize) -> f64 {
        match self.shape {
            Shape::Paired { pairs } if i >= 2 * pairs => self.wb,
            _ if i == 0 => self.wm0,
            _ => self.wi,
        }
    }
    /// Covariance weight of point `i`.
    pub fn cov(&self, i: usize) -> f64 {
        match self.shape {
            Shape::Paired { pairs } if i >= 2 * pairs => self.wb,
            _ if i == 0 => self.wc0,
            _ => self.wi,
        }
    }
    /// All mean weights (allocates; for inspection).
    pub fn mean_weights(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.mean(i)).collect()
    }
    /// All covariance weights (allocates; for inspection).
    pub fn cov_weights(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.cov(i)).collect()
    }
}

/// `value` within `tol` of 1, or the named parameter error.
fn near_one(
    value: f64,
    tol: f64,
    name: &'static str,
    reason: &'static str,
) -> Result<(), FilterError> {
    if (value - 1.0).abs() > tol {
        Err(FilterError::InvalidParameter {
            name,
            value,
            reason,
        })
    } else {
        Ok(())
    }
}

fn finite(name: &'static str, v: f64) -> Result<(), FilterError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FilterError::InvalidParameter {
            name,
            value: v,
            reason: "must be finite",
        })
    }
}

impl SigmaScheme {
    /// Weights and spread for dimension `n`, validating the parameters.
    pub fn weights(&self, n: usize) -> Result<Weights, FilterError> {
        if n == 0 {
            return Err(FilterError::InvalidParameter {
                name: "n",
                value: 0.0,
                reason: "state dimension must be at least 1",
            });
        }
        let nf = n as f64;
        if let SigmaScheme::PairedSimplex { pairs } = *self {
            if pairs == 0 {
                return Err(FilterError::InvalidParameter {
                    name: "pairs",
                    value: 0.0,
                    reason: "must be at least 1 (with no pairs, use Simplex)",
                });
            }
            let k = pairs.min(n);
            let wa = 0.5 / nf;
            let m = (n - k) as f64;
            let wb = m / (nf * (m + 1.0));
            return Ok(Weights {
                n,
                gamma: nf.sqrt(),
                wm0: wa,
                wc0: wa,
                wi: wa,
                wb,
                shape: Shape::Paired { pairs: k },
            });
        }
        if let SigmaScheme::Simplex = self {
            let w = 1.0 / (nf + 1.0);
            return Ok(Weights {
                n,
                gamma: nf.sqrt(),
                wm0: w,
                wc0: w,
                wi: w,
                wb: w,
                shape: Shape::Simplex,
            });
        }
        // c = n + lambda (the squared spread).
        let (c, wm0, wc0) = match *self {
            SigmaScheme::Paper { n_sigma } => {
                finite("n_sigma", n_sigma)?;
                if n_sigma <= 0.0 {
                    return Err(FilterError::InvalidParameter {
                        name: "n_sigma",
                        value: n_sigma,
                        reason: "must be > 0",
                    });
                }
                let c = n_sigma * n_sigma;
                let w0 = 1.0 - nf / c;
                (c, w0, w0)
            }
            SigmaScheme::Julier { kappa } => {
                finite("kappa", kappa)?;
                let c = nf + kappa;
                if c <= 0.0 {
                    return Err(FilterError::InvalidParameter {
                        name: "kappa",
                        value: kappa,
                        reason: "n + kappa must be > 0",
                    });
                }
                let w0 = kappa / c;
                (c, w0, w0)
            }
            SigmaScheme::Merwe { alpha, beta, kappa } => {
                finite("alpha", alpha)?;
                finite("beta", beta)?;
                finite("kappa", kappa)?;
                if alpha <= 0.0 {
                    return Err(FilterError::InvalidParameter {
                        name: "alpha",
                        value: alpha,
                        reason: "must be > 0",
                    });
                }
                let c = alpha * alpha * (nf + kappa);
                if c <= 0.0 || !c.is_finite() {
                    return Err(FilterError::InvalidParameter {
                        name: "kappa",
                        value: kappa,
                        reason: "n + lambda = alpha^2 (n + kappa) must be > 0",
                    });
                }
                let lambda = c - nf;
                let wm0 = lambda / c;
                (c, wm0, wm0 + 1.0 - alpha * alpha + beta)
            }
            SigmaScheme::Simplex | SigmaScheme::PairedSimplex { .. } => {
                unreachable!("returned above")
            }
        };
        Ok(Weights::symmetric(n, c.sqrt(), wm0, wc0, 0.5 / c))
    }
}

/// Write the `2r + 1` sigma points of `(x, S)` for a covariance given as an `n x r` factor
/// `P = S S^T` (any shape, not triangular) into `out` (column-major, point `i` in
/// `out[i n .. (i + 1) n]`): `X_0 = x`, `X_j = x + gamma S[:, j-1]`, `X_{r+j} = x - gamma
/// S[:, j-1]`. Panics if `out.len() < n (2r + 1)` or `s` has fewer than `n` rows.
pub fn generate_factor(x: &[f64], s: faer::MatRef<'_, f64>, gamma: f64, out: &mut [f64]) {
    let n = x.len();
    let r = s.ncols();
    out[..n].copy_from_slice(x);
    for j in 0..r {
        let (plus, minus) = out[(1 + j) * n..(1 + r + j + 1) * n].split_at_mut(r * n);
        let (plus, minus) = (&mut plus[..n], &mut minus[..n]);
        for i in 0..n {
            let d = gamma * s[(i, j)];
            plus[i] = x[i] + d;
            minus[i] = x[i] - d;
        }
    }
}

/// Write the `2n + 1` sigma points of `(x, L)` into `out` (column-major `n x (2n + 1)`, point `i`
/// in `out[i n .. (i + 1) n]`). Only the lower triangle of `l` is read. Panics if
/// `l` is smaller than `n x n` or `out.len() < n (2n + 1)`.
#[inline(always)]
pub fn generate(x: &[f64], l: faer::MatRef<'_, f64>, gamma: f64, out: &mut [f64]) {
    let n = x.len();
    out[..n].copy_from_slice(x);
    for j in 0..n {
        let (plus, minus) = out[(1 + j) * n..(1 + n + j + 1) * n].split_at_mut(n * n);
        let minus = &mut minus[..n];
        let plus = &mut plus[..n];
        plus[..j].copy_from_slice(&x[..j]);
        minus[..j].copy_from_slice(&x[..j]);
        // On a contiguous column the loop vectorises; `l[(i, j)]` checks bounds at every entry.
        match l.col(j).subrows(j, n - j).try_as_col_major() {
            Some(c) => {
                let (c, xs) = (c.as_slice(), &x[j..n]);
                for (((p, m), &xi), &li) in
                    plus[j..n].iter_mut().zip(&mut minus[j..n]).zip(xs).zip(c)
                {
                    let d = gamma * li;
                    *p = xi + d;
                    *m = xi - d;
                }
            }
            None => {
                for i in j..n {
                    let d = gamma * l[(i, j)];
                    plus[i] = x[i] + d;
                    minus[i] = x[i] - d;
                }
            }
        }
    }
}

/// Write the `r + 1` points of the spherical simplex set of `(x, S)` for a covariance factor
/// `P = S S^T` (`n x r`; lower triangular when `lower`, so that only its lower triangle is read)
/// with point weight `w = 1 / (r + 1)` into `out` (column-major, point `k` in
/// `out[k n .. (k + 1) n]`); `t` (length `n`) is scratch. Panics if `out.len() < n (r + 1)` or
/// `t.len() < n`.
///
/// Point `k` is `x + T_k + d_k S[:, k-1]` with the suffix sum `T_k = sum_{j >= k} c_j S[:, j]`,
/// `c_j = -1 / sqrt((j + 1) (j + 2) w)` and `d_k = k / sqrt(k (k + 1) w)` (module docs), built
/// from the last point back so that every point costs one or two columns.
#[inline(always)]
pub fn generate_simplex(
    x: &[f64],
    s: faer::MatRef<'_, f64>,
    lower: bool,
    w: f64,
    out: &mut [f64],
    t: &mut [f64],
) {
    let n = x.len();
    let r = s.ncols();
    let t = &mut t[..n];
    t.fill(0.0);
    for k in (0..=r).rev() {
        let pt = &mut out[k * n..(k + 1) * n];
        for ((p, &xi), &ti) in pt.iter_mut().zip(x).zip(t.iter()) {
            *p = xi + ti;
        }
        if k >= 1 {
            let col = k - 1;
            let first = if lower { col } else { 0 };
            let d = k as f64 / ((k * (k + 1)) as f64 * w).sqrt();
            let c = -1.0 / ((k * (k + 1)) as f64 * w).sqrt();
            match s.col(col).subrows(first, n - first).try_as_col_major() {
                Some(cv) => {
                    let (pt, t) = (&mut pt[first..], &mut t[first..]);
                    for ((p, tr), &v) in pt.iter_mut().zip(t.iter_mut()).zip(cv.as_slice()) {
                        *p += d * v;
                        *tr += c * v;
                    }
                }
                None => {
                    for i in first..n {
                        let v = s[(i, col)];
                        pt[i] += d * v;
                        t[i] += c * v;
                    }
                }
            }
        }
    }
}

/// The pairs, their spread `1 / sqrt(2 W_i)` and the simplex weight of a paired set.
fn paired(w: &Weights) -> (usize, f64, f64) {
    match w.shape {
        Shape::Paired { pairs } => (pairs, 1.0 / (2.0 * w.wi).sqrt(), w.wb),
        _ => panic!("weights of the paired shape expected, got {:?}", w.shape),
    }
}

/// Write the paired set into `out` (column-major, point `i` in `out[i n .. (i + 1) n]`) from
/// `rev`, the lower Cholesky factor of the reversed covariance `J P J` (`J` reverses the
/// coordinates), so that its first `pairs` columns factor the marginal covariance of the last
/// `pairs` coordinates. Points `0..2 pairs` are `x ± gamma J rev[:, i]` with `gamma = 1 / sqrt(2
/// W_i)`; the `n - pairs + 1` others are the spherical simplex of weight `wb` over the remaining
/// columns, which leave the last `pairs` coordinates at the mean. `t` (length `n`) is scratch.
/// `w` holds `pairs` (its shape), `W_i` and `W_b`. Panics if `w` is not of the
/// paired shape, `out` holds fewer than `n + pairs + 1` points or `rev` is smaller than `n x n`.
#[inline(always)]
pub fn generate_paired(
    x: &[f64],
    rev: faer::MatRef<'_, f64>,
    w: &Weights,
    out: &mut [f64],
    t: &mut [f64],
) {
    let n = x.len();
    let (k, a, wb) = paired(w);
    // Columns are read as slices when contiguous (the filter's own factor always is), so
    // that the reversed writes need no bounds checks.
    for i in 0..k {
        let (plus, minus) = out[2 * i * n..(2 * i + 2) * n].split_at_mut(n);
        plus.copy_from_slice(x);
        minus.copy_from_slice(x);
        // Row r of the reversed factor is coordinate n - 1 - r: rows i.. are coordinates
        // ..n - i, walked backwards.
        let (plus, minus) = (&mut plus[..n - i], &mut minus[..n - i]);
        match rev.col(i).try_as_col_major() {
            Some(c) => {
                let c = &c.as_slice()[i..n];
                for ((p, q), &v) in plus.iter_mut().rev().zip(minus.iter_mut().rev()).zip(c) {
                    let d = a * v;
                    *p += d;
                    *q -= d;
                }
            }
            None => {
                for (r, (p, q)) in (i..n).zip(plus.iter_mut().rev().zip(minus.iter_mut().rev())) {
                    let d = a * rev[(r, i)];
                    *p += d;
                    *q -= d;
                }
            }
        }
    }
    let m = n - k;
    let base = 2 * k;
    let t = &mut t[..n];
    t.fill(0.0);
    for kk in (0..=m).rev() {
        let pt = &mut out[(base + kk) * n..(base + kk + 1) * n];
        for ((p, &xi), &tr) in pt.iter_mut().rev().zip(x.iter().rev()).zip(t.iter()) {
            *p = xi + tr;
        }
        if kk >= 1 {
            let col = k + kk - 1;
            let f = ((kk * (kk + 1)) as f64 * wb).sqrt();
            let (d, c) = (kk as f64 / f, -1.0 / f);
            let (pt, t) = (&mut pt[..n - col], &mut t[col..]);
            match rev.col(col).try_as_col_major() {
                Some(cv) => {
                    let cv = &cv.as_slice()[col..n];
                    for ((p, tr), &v) in pt.iter_mut().rev().zip(t.iter_mut()).zip(cv) {
                        *p += d * v;
                        *tr += c * v;
                    }
                }
                None => {
                    for (r, (p, tr)) in (col..n).zip(pt.iter_mut().rev().zip(t.iter_mut())) {
                        let v = rev[(r, col)];
                        *p += d * v;
                        *tr += c * v;
                    }
                }
            }
        }
    }
}

/// The paired set of `(x, S)` for a covariance factor `P = S S^T` (`n x r`, any shape) into
/// `out`: `±gamma` pairs along the last `pairs` columns of `S` and the simplex of weight `wb`
/// over its first `r - pairs` columns (`gamma = 1 / sqrt(2 W_i)`; point order as in
/// [`generate_paired`]). A factor whose last columns alone carry the last coordinates (the
/// low-rank reset's modes, then its health block) gets the same property. `t` is scratch.
/// `w` are the weights for dimension `r`. Panics if `w` is not of the paired shape, `out` holds
/// fewer than `r + pairs + 1` points or `pairs > r`.
pub fn generate_paired_factor(
    x: &[f64],
    s: faer::MatRef<'_, f64>,
    w: &Weights,
    out: &mut [f64],
    t: &mut [f64],
) {
    let n = x.len();
    let r = s.ncols();
    let (k, a, wb) = paired(w);
    let m = r - k;
    for i in 0..k {
        let col = m + i;
        let (plus, minus) = out[2 * i * n..(2 * i + 2) * n].split_at_mut(n);
        for row in 0..n {
            let d = a * s[(row, col)];
            plus[row] = x[row] + d;
            minus[row] = x[row] - d;
        }
    }
    let base = 2 * k;
    generate_simplex(
        x,
        s.subcols(0, m),
        false,
        wb,
        &mut out[base * n..(base + m + 1) * n],
        t,
    );
}
