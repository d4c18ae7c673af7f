//! Generic sigma-point (unscented) Kalman filter with windowed NIS chi-square consistency testing.
//!
//! The crate knows nothing about the system it filters: the caller implements
//! [`ProcessModel`] (`x_{k+1} = f(x_k, t, dt)`) and [`MeasurementModel`] (`z = h(x, t)`), both
//! with runtime dimensions and caller-provided output buffers, and passes them to every call.
//!
//! # Equations
//!
//! Sigma points ([`sigma`]): with `L = chol(P)` (lower, `P = L L^T`),
//! `X_0 = x`, `X_i = x + gamma L[:, i-1]`, `X_{n+i} = x - gamma L[:, i-1]`; `gamma` and the
//! weights `Wm_0, Wc_0, W_i` depend on the [`SigmaScheme`] (paper form, Julier, Merwe scaled).
//!
//! Predict ([`Ukf::predict`]), additive `Q`:
//! ```text
//! Y_i = clip(f(X_i, t, dt))                        sigma points through f, clipped to the bounds
//! x^- = clip(sum_i Wm_i Y_i)
//! P^- = sum_i Wc_i (Y_i - x^-)(Y_i - x^-)^T + Q   symmetrised
//! ```
//! Update ([`Ukf::update`]), additive `R`, only the rows present:
//! ```text
//! X_i  = sigma points redrawn from (x^-, P^-)
//! Z_i  = h(X_i, t)[present]
//! z^   = sum_i Wm_i Z_i,               v = z - z^
//! S    = sum_i Wc_i (Z_i - z^)(Z_i - z^)^T + R[present, present]
//! P_xz = sum_i Wc_i (X_i - x^-)(Z_i - z^)^T
//! S    = L_S L_S^T (Cholesky),  K = P_xz S^-1 (triangular solves, never an inverse)
//! x^+  = clip(x^- + K v),       P^+ = P^- - K S K^T   (= P^- - B^T B, B = L_S^-1 P_xz^T)
//! nis  = v^T S^-1 v  with  dof = number of rows present
//! ```
//! Because the points are redrawn before the update, on a linear-Gaussian model the filter
//! equals the Kalman filter exactly (for every scheme).
//!
//! Low-rank prediction ([`Ukf::set_covariance_factor`]): when the caller knows that `P = S S^T`
//! with an `n x r` factor `S` (its uncertainty lives in `r` directions), the next predict
//! draws only `X_0 = x`, `X_j = x ± gamma_r S[:, j-1]` (`2r + 1` points, weights for
//! dimension `r`) instead of `2n + 1`; `P^-` then gets `Q` added as usual. The optional square-root form
//! ([`UkfOptions::square_root`]) propagates `L` instead of `P` with QR factorisations and rank-1
//! Cholesky updates (see [`sqrt`]).
//!
//! Consistency ([`consistency`]): over the last `N` updates
//! `lambda = (1/N) sum eps_k` is compared with
//! `b_L = chi2inv(alpha/2; dof)/N`, `b_U = chi2inv(1 - alpha/2; dof)/N`, `dof = sum nz_k`.
//!
//! # Failures are values
//! Every step returns `Result<_, FilterError>`: a failed Cholesky is
//! [`FilterError::NotPositiveDefinite`] with the [`Stage`] and pivot, a NaN/inf from `f`, `h`
//! or an input is [`FilterError::NonFinite`], wrong sizes are
//! [`FilterError::DimensionMismatch`]. On error the filter state is left as it was before the
//! call (never a NaN). An optional [`JitterPolicy`] adds `eps I` and retries once, counted in
//! [`FilterStats::jitter_retries`].
//!
//! # Performance
//! All buffers are allocated in [`Ukf::new`]; `predict` and `update` allocate nothing in serial
//! mode (tested with a counting allocator). The one exception is the first matrix product of
//! the process, where faer reads the CPU cache sizes once. With [`UkfOptions::parallel`] the sigma points go
//! through `f` and `h` on the rayon pool; every point writes its own output column and every
//! reduction runs serially in a fixed order, so parallel and serial runs give identical bits.
//!
//! # Example: tracking a target by range and bearing
//! ```
//! use reach_filter::{
//!     Consistency, Covariance, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions,
//! };
//!
//! /// Constant velocity in 2-D: x = [px, py, vx, vy].
//! struct Cv;
//! impl ProcessModel for Cv {
//!     type Workspace = ();
//!     fn state_dim(&self) -> usize { 4 }
//!     fn workspace(&self) {}
//!     fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
//!         out[0] = x[0] + dt * x[2];
//!         out[1] = x[1] + dt * x[3];
//!         out[2] = x[2];
//!         out[3] = x[3];
//!     }
//! }
//! /// Range and bearing from the origin.
//! struct Radar;
//! impl MeasurementModel for Radar {
//!     type Workspace = ();
//!     fn measurement_dim(&self) -> usize { 2 }
//!     fn workspace(&self) {}
//!     fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
//!         out[0] = x[0].hypot(x[1]);
//!         out[1] = x[1].atan2(x[0]);
//!     }
//! }
//!
//! # fn main() -> Result<(), reach_filter::FilterError> {
//! let (cv, radar) = (Cv, Radar);
//! let mut ukf = Ukf::new(
//!     &cv,
//!     &radar,
//!     &[100.0, 50.0, 1.0, 0.0],
//!     Covariance::Diagonal(vec![10.0, 10.0, 1.0, 1.0]),
//!     UkfOptions {
//!         scheme: SigmaScheme::Paper { n_sigma: 2.0 },
//!         bounds: vec![(2, -5.0, 5.0)], // vx is known to stay within +-5
//!         ..Default::default()
//!     },
//! )?;
//! let q = Covariance::Diagonal(vec![0.01, 0.01, 0.01, 0.01]);
//! let r = Covariance::Diagonal(vec![0.25, 1e-4]);
//! let mut monitor = Consistency::new(10, 0.05)?;
//! let mut truth = [100.0_f64, 50.0, 1.0, 0.5];
//! for k in 0..30 {
//!     let t = k as f64;
//!     truth[0] += truth[2];
//!     truth[1] += truth[3];
//!     let z = [truth[0].hypot(truth[1]), truth[1].atan2(truth[0])];
//!     ukf.predict(&cv, t, 1.0, &q)?;
//!     // The bearing sensor runs at half rate: its row is missing on odd steps.
//!     let innovation = ukf.update(&radar, t, &z, &[true, k % 2 == 0], &r)?;
//!     let stat = monitor.push(innovation.nis, innovation.dof);
//!     assert!(stat.lower < stat.upper);
//! }
//! assert!((ukf.state()[0] - truth[0]).abs() < 2.0);
//! assert!((ukf.state()[3] - 0.5).abs() < 0.2);
//! assert!(ukf.variance(0) > 0.0);
//! println!("consistent on {:.0} % of the steps", 100.0 * monitor.fraction_consistent());
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]

pub mod consistency;
pub mod error;
pub mod model;
pub mod sigma;
pub mod sqrt;
pub mod ukf;

pub use consistency::{
    Consistency, Verdict, WindowStat, chi2_bounds, chi2_quantiles, try_chi2_bounds,
};
pub use error::{FilterError, Stage};
pub use model::{MeasurementModel, ProcessModel};
pub use sigma::{SigmaScheme, Weights};
pub use ukf::{Covariance, FilterStats, Innovation, JitterPolicy, Ukf, UkfOptions};
