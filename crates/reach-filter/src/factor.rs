//! Cholesky factors of a covariance: the jitter-and-retry policy for a factorisation that
//! fails, and the order (plain or reversed) in which the sigma-point shape needs `P` factored.

use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Mat, MatMut, MatRef, Par};

use crate::error::{FilterError, Stage};
use crate::kernels::finite;
use crate::sigma::Shape;

/// Jitter-and-retry policy for failed Cholesky factorisations.
///
/// When a factorisation of `A` (`P` before predict, `P^-` before the redraw, or `S`) fails, the
/// filter adds `eps I` with `eps = absolute + relative * mean(|diag(A)|)` and tries **once**
/// more. If the retry succeeds the jittered matrix is the one used from then on (it becomes part
/// of `P^-` or `S`) and [`FilterStats::jitter_retries`](crate::FilterStats::jitter_retries) is incremented; if it fails the typed
/// [`FilterError::NotPositiveDefinite`] is returned and the state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JitterPolicy {
    /// Jitter relative to the mean absolute diagonal of the failing matrix.
    pub relative: f64,
    /// Absolute jitter floor.
    pub absolute: f64,
}

impl JitterPolicy {
    /// Relative jitter only.
    pub fn relative(eps: f64) -> Self {
        JitterPolicy {
            relative: eps,
            absolute: 0.0,
        }
    }
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        for (name, v) in [
            ("jitter.relative", self.relative),
            ("jitter.absolute", self.absolute),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(FilterError::InvalidParameter {
                    name,
                    value: v,
                    reason: "must be finite and >= 0",
                });
            }
        }
        if self.relative == 0.0 && self.absolute == 0.0 {
            return Err(FilterError::InvalidParameter {
                name: "jitter.relative",
                value: 0.0,
                reason: "relative and absolute jitter cannot both be 0",
            });
        }
        Ok(())
    }
    fn amount(&self, a: MatRef<'_, f64>) -> f64 {
        let n = a.nrows();
        let mut s = 0.0;
        for i in 0..n {
            s += a[(i, i)].abs();
        }
        let mean = if n > 0 { s / n as f64 } else { 0.0 };
        let eps = self.absolute + self.relative * mean;
        if eps > 0.0 { eps } else { self.relative }
    }
}

impl Default for JitterPolicy {
    fn default() -> Self {
        JitterPolicy::relative(1e-9)
    }
}

/// Cholesky-factor `a` into `l` (lower, strict upper zeroed), with the optional jitter retry.
/// On success after jitter, `a` holds the jittered matrix. Returns the number of retries.
pub(crate) fn factor(
    mut a: MatMut<'_, f64>,
    mut l: MatMut<'_, f64>,
    stack: &mut MemStack,
    jitter: Option<JitterPolicy>,
    stage: Stage,
    retries: &mut u64,
) -> Result<(), FilterError> {
    let n = a.nrows();
    l.copy_from(a.rb());
    let first = llt::factor::cholesky_in_place(
        l.rb_mut(),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    );
    let result = match first {
        Ok(_) => Ok(()),
        Err(llt::factor::LltError::NonPositivePivot { index }) => match jitter {
            None => Err(FilterError::NotPositiveDefinite { stage, index }),
            Some(j) => {
                *retries += 1;
                let eps = j.amount(a.rb());
                l.copy_from(a.rb());
                for i in 0..n {
                    l[(i, i)] += eps;
                }
                match llt::factor::cholesky_in_place(
                    l.rb_mut(),
                    Default::default(),
                    Par::Seq,
                    stack,
                    Default::default(),
                ) {
                    Ok(_) => {
                        for i in 0..n {
                            a[(i, i)] += eps;
                        }
                        Ok(())
                    }
                    Err(llt::factor::LltError::NonPositivePivot { index }) => {
                        Err(FilterError::NotPositiveDefinite { stage, index })
                    }
                }
            }
        },
    };
    result?;
    for j in 0..n {
        let mut c = l.rb_mut().col_mut(j);
        match c.rb_mut().try_as_col_major_mut() {
            Some(c) => {
                let c = c.as_slice_mut();
                c[..j].fill(0.0);
                if !finite(&c[j..]) {
                    return Err(FilterError::NonFinite { stage });
                }
            }
            None => {
                for i in 0..n {
                    if i < j {
                        c[i] = 0.0;
                    } else if !c[i].is_finite() {
                        return Err(FilterError::NonFinite { stage });
                    }
                }
            }
        }
    }
    Ok(())
}

/// The order in which the filter factors `P`. The paired shape needs the marginal factor of
/// the last coordinates, so it keeps `L` as the lower Cholesky factor of the reversed
/// covariance `J P J` (`J` reverses the coordinates) instead of `P`'s own, at no extra cost:
/// `rev` holds the reversed copy that is factored.
pub(crate) struct Order {
    pub(crate) reversed: bool,
    rev: Mat<f64>,
}

impl Order {
    pub(crate) fn new(n: usize, shape: Shape) -> Order {
        let reversed = matches!(shape, Shape::Paired { .. });
        // The other shapes keep no n x n scratch for it.
        let m = if reversed { n } else { 0 };
        Order {
            reversed,
            rev: Mat::zeros(m, m),
        }
    }

    /// [`factor`] in this order: `l` factors `a` (or `J a J`); a jitter lands on `a`'s
    /// diagonal either way.
    pub(crate) fn factor(
        &mut self,
        mut a: MatMut<'_, f64>,
        l: MatMut<'_, f64>,
        stack: &mut MemStack,
        jitter: Option<JitterPolicy>,
        stage: Stage,
        retries: &mut u64,
    ) -> Result<(), FilterError> {
        if !self.reversed {
            return factor(a, l, stack, jitter, stage, retries);
        }
        let n = a.nrows();
        for j in 0..n {
            // Column j of `J a J` from row j down is column n - 1 - j of `a` from row n - 1 - j
            // up: one reversed slice copy where both are contiguous.
            let src = a.rb().col(n - 1 - j).subrows(0, n - j).try_as_col_major();
            let mut dst = self.rev.as_mut().col_mut(j).subrows_mut(j, n - j);
            match (src, dst.rb_mut().try_as_col_major_mut()) {
                (Some(src), Some(dst)) => {
                    for (d, &v) in dst
                        .as_slice_mut()
                        .iter_mut()
                        .zip(src.as_slice().iter().rev())
                    {
                        *d = v;
                    }
                }
                _ => {
                    for i in j..n {
                        self.rev[(i, j)] = a[(n - 1 - i, n - 1 - j)];
                    }
                }
            }
        }
        factor(self.rev.as_mut(), l, stack, jitter, stage, retries).map_err(|e| match e {
            FilterError::NotPositiveDefinite { stage, index } => FilterError::NotPositiveDefinite {
                stage,
                index: n - 1 - index,
            },
            e => e,
        })?;
        for i in 0..n {
            a[(n - 1 - i, n - 1 - i)] = self.rev[(i, i)];
        }
        Ok(())
    }
}
