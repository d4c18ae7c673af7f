//! Generic sigma-point (unscented) Kalman filter with windowed NIS chi-square consistency testing.
#![forbid(unsafe_code)]

pub mod consistency;
pub mod error;
pub mod model;
pub mod sigma;
mod sqrt;
pub mod ukf;

pub use consistency::{
    Consistency, Verdict, WindowStat, chi2_bounds, chi2_quantiles, try_chi2_bounds,
};
pub use error::{FilterError, Stage};
pub use model::{MeasurementModel, ProcessModel};
pub use sigma::{SigmaScheme, Weights};
pub use ukf::{Covariance, FilterStats, Innovation, JitterPolicy, Ukf, UkfOptions};
