//! The noise covariances `Q` and `R` as the filter takes them: diagonal (what REACH uses) or
//! dense, checked once, and added to a matrix without forming the dense one.

use faer::{Mat, MatMut, MatRef};

use crate::error::{FilterError, Stage};

/// A covariance matrix: diagonal (what REACH uses for `Q` and `R`) or dense.
#[derive(Debug, Clone, PartialEq)]
pub enum Covariance {
    /// Diagonal matrix given by its diagonal (variances).
    Diagonal(Vec<f64>),
    /// Dense symmetric matrix (only the symmetric part is used).
    Full(Mat<f64>),
}

impl Covariance {
    /// `sigma^2 I` of dimension `n`.
    pub fn scalar(n: usize, variance: f64) -> Self {
        Covariance::Diagonal(vec![variance; n])
    }
    /// Dimension of the (square) matrix; for `Full`, the number of rows.
    pub fn dim(&self) -> usize {
        match self {
            Covariance::Diagonal(d) => d.len(),
            Covariance::Full(m) => m.nrows(),
        }
    }
    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        match self {
            Covariance::Diagonal(d) => {
                if i == j {
                    d[i]
                } else {
                    0.0
                }
            }
            Covariance::Full(m) => m[(i, j)],
        }
    }
    /// The dense matrix (allocates).
    pub fn to_mat(&self) -> Mat<f64> {
        let n = self.dim();
        Mat::from_fn(n, n, |i, j| self.get(i, j))
    }
    /// Check the shape (`n x n`) and that every entry is finite; diagonal variances must be >= 0.
    pub fn validate(&self, what: &'static str, n: usize) -> Result<(), FilterError> {
        match self {
            Covariance::Diagonal(d) => {
                if d.len() != n {
                    return Err(FilterError::DimensionMismatch {
                        what,
                        expected: n,
                        got: d.len(),
                    });
                }
                for &v in d {
                    if !v.is_finite() {
                        return Err(FilterError::NonFinite {
                            stage: Stage::Input,
                        });
                    }
                    if v < 0.0 {
                        return Err(FilterError::InvalidParameter {
                            name: what,
                            value: v,
                            reason: "variances must be >= 0",
                        });
                    }
                }
            }
            Covariance::Full(m) => {
                if m.nrows() != n {
                    return Err(FilterError::DimensionMismatch {
                        what,
                        expected: n,
                        got: m.nrows(),
                    });
                }
                if m.ncols() != n {
                    return Err(FilterError::DimensionMismatch {
                        what,
                        expected: n,
                        got: m.ncols(),
                    });
                }
                for j in 0..n {
                    for i in 0..n {
                        if !m[(i, j)].is_finite() {
                            return Err(FilterError::NonFinite {
                                stage: Stage::Input,
                            });
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

impl From<Mat<f64>> for Covariance {
    fn from(m: Mat<f64>) -> Self {
        Covariance::Full(m)
    }
}

impl From<&Mat<f64>> for Covariance {
    fn from(m: &Mat<f64>) -> Self {
        Covariance::Full(m.clone())
    }
}

impl From<MatRef<'_, f64>> for Covariance {
    fn from(m: MatRef<'_, f64>) -> Self {
        Covariance::Full(m.to_owned())
    }
}

impl From<&Covariance> for Covariance {
    fn from(c: &Covariance) -> Self {
        c.clone()
    }
}

/// Add the symmetric part of the covariance to `a`: to its lower triangle only when
/// `lower_only` (the caller mirrors it afterwards), else to the whole matrix.
pub(crate) fn add_cov(mut a: MatMut<'_, f64>, c: &Covariance, lower_only: bool) {
    match c {
        Covariance::Diagonal(d) => {
            for (i, &v) in d.iter().enumerate() {
                a[(i, i)] += v;
            }
        }
        Covariance::Full(m) => {
            let n = a.nrows();
            for j in 0..n {
                for i in if lower_only { j } else { 0 }..n {
                    a[(i, j)] += 0.5 * (m[(i, j)] + m[(j, i)]);
                }
            }
        }
    }
}
