//! Filter validation by the windowed normalised innovation squared (NIS).
//!
//! Per update the filter reports `eps_k = v_k^T S_k^-1 v_k` with `nz_k` degrees of freedom (the
//! rows present). Over the last `N` updates
//!
//! ```text
//! lambda(N) = (1/N) sum_k eps_k,    dof = sum_k nz_k
//! b_L = chi2inv(alpha/2; dof) / N,  b_U = chi2inv(1 - alpha/2; dof) / N
//! ```
//!
//! and the verdict is `consistent` if `b_L < lambda < b_U`, `biased` if `lambda >= b_U`
//! (innovations larger than the filter believes: over-confident) and `conservative` if
//! `lambda <= b_L`.
//!
//! **Warm-up.** While fewer than `N` updates have been pushed, the window holds the `k < N`
//! available ones and the statistic and the bounds use that `k` (with the matching `dof`), so
//! every step gets a valid test at the same false-positive rate; [`WindowStat::count`] says how
//! many updates the window held. **Empty updates** (`dof == 0`, no row present) carry no
//! information: they are not stored and not counted in [`Consistency::fraction_consistent`].

use std::collections::HashMap;
use std::fmt;

use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::error::FilterError;

/// Outcome of the windowed NIS test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Verdict {
    /// `b_L < lambda < b_U`.
    Consistent,
    /// `lambda >= b_U`: the innovations are larger than `S` says (over-confident filter).
    Biased,
    /// `lambda <= b_L`: the innovations are smaller than `S` says (too much noise assumed).
    Conservative,
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Verdict::Consistent => "consistent",
            Verdict::Biased => "biased",
            Verdict::Conservative => "conservative",
        })
    }
}

/// The windowed statistic after a push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowStat {
    /// `lambda = (1/count) sum eps` over the updates in the window.
    pub mean: f64,
    /// `b_L`.
    pub lower: f64,
    /// `b_U`.
    pub upper: f64,
    /// Sum of the degrees of freedom in the window.
    pub dof: usize,
    /// Number of updates in the window (`min(pushed, N)`).
    pub count: usize,
    /// The verdict.
    pub verdict: Verdict,
}

fn check_alpha(alpha: f64) -> Result<(), FilterError> {
    if alpha.is_finite() && alpha > 0.0 && alpha < 1.0 {
        Ok(())
    } else {
        Err(FilterError::InvalidParameter {
            name: "alpha",
            value: alpha,
            reason: "must lie in (0, 1)",
        })
    }
}

/// The raw two-sided quantiles `(chi2inv(alpha/2; dof), chi2inv(1 - alpha/2; dof))`.
pub fn chi2_quantiles(dof: usize, alpha: f64) -> Result<(f64, f64), FilterError> {
    check_alpha(alpha)?;
    if dof == 0 {
        return Err(FilterError::InvalidParameter {
            name: "dof",
            value: 0.0,
            reason: "must be >= 1",
        });
    }
    let d = ChiSquared::new(dof as f64).map_err(|_| FilterError::InvalidParameter {
        name: "dof",
        value: dof as f64,
        reason: "invalid chi-square degrees of freedom",
    })?;
    Ok((d.inverse_cdf(0.5 * alpha), d.inverse_cdf(1.0 - 0.5 * alpha)))
}

/// Checked form of [`chi2_bounds`].
pub fn try_chi2_bounds(dof: usize, n: usize, alpha: f64) -> Result<(f64, f64), FilterError> {
    if n == 0 {
        return Err(FilterError::InvalidParameter {
            name: "n",
            value: 0.0,
            reason: "window must hold at least one update",
        });
    }
    let (lo, hi) = chi2_quantiles(dof, alpha)?;
    Ok((lo / n as f64, hi / n as f64))
}

/// Bounds of the windowed mean NIS: `b_L = chi2inv(alpha/2; dof) / n`,
/// `b_U = chi2inv(1 - alpha/2; dof) / n`.
///
/// Never panics: for invalid input (`alpha` outside (0, 1), `dof == 0` or `n == 0`) it returns
/// the trivial bounds `(0, +inf)`; use [`try_chi2_bounds`] to get an error instead.
pub fn chi2_bounds(dof: usize, n: usize, alpha: f64) -> (f64, f64) {
    try_chi2_bounds(dof, n, alpha).unwrap_or((0.0, f64::INFINITY))
}

/// Windowed NIS consistency monitor.
#[derive(Debug, Clone)]
pub struct Consistency {
    window: usize,
    alpha: f64,
    nis: Vec<f64>,
    dof: Vec<usize>,
    head: usize,
    len: usize,
    cache: HashMap<usize, (f64, f64)>,
    steps: u64,
    consistent: u64,
    last: Option<WindowStat>,
}

impl Consistency {
    /// A monitor over the last `window` (>= 1) updates at false-positive rate `alpha` in (0, 1).
    pub fn new(window: usize, alpha: f64) -> Result<Consistency, FilterError> {
        check_alpha(alpha)?;
        if window == 0 {
            return Err(FilterError::InvalidParameter {
                name: "window",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(Consistency {
            window,
            alpha,
            nis: vec![0.0; window],
            dof: vec![0; window],
            head: 0,
            len: 0,
            // Room for every window count at a constant row count (dof sums k * m, k = 1..=N), so
            // the window's fill allocates nothing after construction either.
            cache: HashMap::with_capacity(window + 1),
            steps: 0,
            consistent: 0,
            last: None,
        })
    }

    /// Window length `N`.
    pub fn window(&self) -> usize {
        self.window
    }
    /// False-positive rate `alpha`.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    /// Number of (non-empty) updates pushed so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The statistic after the last non-empty push.
    pub fn last(&self) -> Option<WindowStat> {
        self.last
    }

    fn quantiles(&mut self, dof: usize) -> (f64, f64) {
        let alpha = self.alpha;
        *self
            .cache
            .entry(dof)
            .or_insert_with(|| chi2_quantiles(dof, alpha).unwrap_or((0.0, f64::INFINITY)))
    }

    /// Add one update's NIS and degrees of freedom and return the windowed statistic.
    /// A push with `dof == 0` is ignored (see the module docs) and returns the previous statistic
    /// (or, before any real push, `count == 0`, `mean == 0`, bounds `(0, inf)`, `Consistent`).
    pub fn push(&mut self, nis: f64, dof: usize) -> WindowStat {
        if dof == 0 {
            return self.last.unwrap_or(WindowStat {
                mean: 0.0,
                lower: 0.0,
                upper: f64::INFINITY,
                dof: 0,
                count: 0,
                verdict: Verdict::Consistent,
            });
        }
        self.nis[self.head] = nis;
        self.dof[self.head] = dof;
        self.head = (self.head + 1) % self.window;
        self.len = (self.len + 1).min(self.window);
        // Sum in a fixed order (oldest first) so the result does not drift.
        let start = (self.head + self.window - self.len) % self.window;
        let mut sum = 0.0;
        let mut dsum = 0;
        for k in 0..self.len {
            let i = (start + k) % self.window;
            sum += self.nis[i];
            dsum += self.dof[i];
        }
        let count = self.len;
        let (qlo, qhi) = self.quantiles(dsum);
        let mean = sum / count as f64;
        let lower = qlo / count as f64;
        let upper = qhi / count as f64;
        let verdict = if mean.is_nan() || mean >= upper {
            Verdict::Biased
        } else if mean <= lower {
            Verdict::Conservative
        } else {
            Verdict::Consistent
        };
        self.steps += 1;
        if verdict == Verdict::Consistent {
            self.consistent += 1;
        }
        let s = WindowStat {
            mean,
            lower,
            upper,
            dof: dsum,
            count,
            verdict,
        };
        self.last = Some(s);
        s
    }

    /// Share of (non-empty) pushes whose verdict was `Consistent` (0 before any push).
    pub fn fraction_consistent(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.consistent as f64 / self.steps as f64
        }
    }

    /// Number of distinct degrees of freedom whose quantiles have been computed.
    pub fn cached_bounds(&self) -> usize {
        self.cache.len()
    }
}
