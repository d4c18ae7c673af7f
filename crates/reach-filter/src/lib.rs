//! Generic sigma-point (unscented) Kalman filter with windowed NIS chi-square consistency testing.
//!
//! The crate knows nothing about the system it filters: the caller implements
//! [`ProcessModel`] (`x_{k+1} = f(x_k, t, dt)`) and [`MeasurementModel`] (`z = h(x, t)`), both
//! with runtime dimensions and caller-provided output buffers, and passes them to every call;
//! or writes `f` and `h` as closures ([`FnProcess`], [`FnMeasurement`]) and declares which
//! components are angles.
//!
//! # Module map
//! - [`model`]: the [`ProcessModel`] and [`MeasurementModel`] traits, their mean and residual
//!   hooks, and the default and angular helpers.
//! - [`closure`]: models from closures ([`FnProcess`], [`FnMeasurement`]) with declared angle
//!   components.
//! - [`sigma`]: sigma-point sets ([`SigmaScheme`], the [`SigmaPoints`] trait) and generation.
//! - [`ukf`]: the filter ([`Ukf`]), its options, stats and innovations.
//! - [`covariance`]: the noise covariances `Q` and `R` ([`Covariance`]), diagonal or dense.
//! - [`factor`]: Cholesky factors of a covariance, with the jitter retry ([`JitterPolicy`]) and
//!   the order the sigma-point shape needs.
//! - `kernels` (private): the passes over the point buffers and covariance triangles.
//! - [`sqrt`]: the square-root form.
//! - `simd` (private): the filter's own loops compiled for the machine's widest instruction set.
//! - [`consistency`]: the windowed NIS chi-square test.
//! - [`error`]: typed failures.
//!
//! # Equations
//!
//! Sigma points ([`sigma`]): with `L = chol(P)` (lower, `P = L L^T`),
//! `X_0 = x`, `X_i = x + gamma L[:, i-1]`, `X_{n+i} = x - gamma L[:, i-1]`; `gamma` and the
//! weights `Wm_0, Wc_0, W_i` come from the sigma-point set ([`SigmaScheme`]: paper form,
//! Julier, Merwe scaled; or any [`SigmaPoints`] implementation).
//!
//! Means and residuals go through four hooks of the model traits (filterpy's `x_mean_fn`,
//! `residual_x`, `z_mean_fn`, `residual_z`), written `mean_x`, `⊖_x`, `mean_z`, `⊖_z` below.
//! Their defaults are the plain weighted sum and difference (computed exactly as before the
//! hooks existed, so a flat model gives the same bits); an angle overrides them with a
//! circular mean and a wrapped difference ([`circular_mean`], [`wrap_angle`]).
//!
//! Predict ([`Ukf::predict`]), additive `Q`:
//! ```text
//! Y_i = clip(f(X_i, t, dt))                          sigma points through f, clipped to the bounds
//! x^- = clip(mean_x(Y, Wm))                          default: sum_i Wm_i Y_i
//! D_i = Y_i ⊖_x x^-                                  default: Y_i - x^-
//! P^- = sum_i Wc_i D_i D_i^T + Q                     symmetrised
//! ```
//! Update ([`Ukf::update`]), additive `R`, only the rows present:
//! ```text
//! X_i  = sigma points redrawn from (x^-, P^-),  DX_i = X_i - x^-  (= ±gamma L[:, j], as drawn)
//! Z_i  = h(X_i, t)[present]
//! z^   = mean_z(Z, Wm),        E_i = Z_i ⊖_z z^,        v = z ⊖_z z^
//! S    = sum_i Wc_i E_i E_i^T + R[present, present]
//! P_xz = sum_i Wc_i DX_i E_i^T
//! S    = L_S L_S^T (Cholesky),  K = P_xz S^-1 (triangular solves, never an inverse)
//! x^+  = clip(x^- + K v),       P^+ = P^- - K S K^T   (= P^- - B^T B, B = L_S^-1 P_xz^T)
//! nis  = v^T S^-1 v  with  dof = number of rows present
//! ```
//! The state deviations of the update are the drawn displacements, so `⊖_x` is not called
//! there: a residual hook returns the displacement for a point drawn by plain addition (an
//! angle wrapped into `[-pi, pi)` does so while the spread is below `pi`). The posterior
//! `x^+` is a plain sum too, so an angle in the state may leave `[-pi, pi)`; the next
//! predict's `mean_x` and `⊖_x` bring it back. Because the points are redrawn before the
//! update, on a linear-Gaussian model the filter equals the Kalman filter exactly (for every
//! scheme).
//!
//! Low-rank prediction ([`Ukf::set_covariance_factor`]): when the caller knows that `P = S S^T`
//! with an `n x r` factor `S` (its uncertainty lives in `r` directions), the next predict
//! draws only `X_0 = x`, `X_j = x ± gamma_r S[:, j-1]` (`2r + 1` points, weights for
//! dimension `r`) instead of `2n + 1`; `mean_x`, `⊖_x` and `Q` then apply as usual. The
//! optional square-root form ([`UkfOptions::square_root`]) propagates `L` instead of `P` with
//! QR factorisations and rank-1 Cholesky updates of the same deviations `D_i`, `E_i`, `DX_i`
//! (see [`sqrt`]).
//!
//! Consistency ([`consistency`]): over the last `N` updates
//! `lambda = (1/N) sum eps_k` is compared with
//! `b_L = chi2inv(alpha/2; dof)/N`, `b_U = chi2inv(1 - alpha/2; dof)/N`, `dof = sum nz_k`.
//!
//! # Failures are values
//! Every step returns `Result<_, FilterError>`: a failed Cholesky is
//! [`FilterError::NotPositiveDefinite`] with the [`Stage`] and pivot, a NaN/inf from `f`, `h`,
//! a hook or an input is [`FilterError::NonFinite`], wrong sizes are
//! [`FilterError::DimensionMismatch`]. On error the filter is left exactly as it was before
//! the call, in every mode (standard, square-root, low-rank, parallel): mean, covariance,
//! factor, the pending low-rank factor, the last innovation and its rows; only the failure
//! counter, the attempted jitter retries and the timings of [`FilterStats`] move. Every step
//! computes into scratch buffers and swaps them in only once nothing can fail. An optional
//! [`JitterPolicy`] adds `eps I` and retries once, counted in [`FilterStats::jitter_retries`].
//!
//! # Performance
//! All buffers are allocated in [`Ukf::new`]; `predict` and `update` allocate nothing in serial
//! mode (tested with a counting allocator, with and without the hooks). The one exception is
//! the first matrix product of the process, where faer reads the CPU cache sizes once. With
//! [`UkfOptions::parallel`] the sigma points go through `f` and `h` on the rayon pool; every
//! point writes its own output column and every reduction (the hooks included) runs serially
//! in a fixed order, so parallel and serial runs give identical bits.
//!
//! # Example: tracking a target by range and bearing across the ±π cut
//! ```
//! use reach_filter::{
//!     Consistency, Covariance, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions,
//!     Weights, circular_mean, weighted_mean, wrap_angle,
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
//! /// Range and bearing from the origin; the bearing (row 1) is an angle.
//! struct Radar;
//! impl MeasurementModel for Radar {
//!     type Workspace = ();
//!     fn measurement_dim(&self) -> usize { 2 }
//!     fn workspace(&self) {}
//!     fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
//!         out[0] = x[0].hypot(x[1]);
//!         out[1] = x[1].atan2(x[0]);
//!     }
//!     // The hooks see only the present rows: entry k is row rows[k].
//!     fn measurement_residual(&self, rows: &[usize], a: &[f64], b: &[f64], out: &mut [f64]) {
//!         for (k, &row) in rows.iter().enumerate() {
//!             out[k] = if row == 1 { wrap_angle(a[k] - b[k]) } else { a[k] - b[k] };
//!         }
//!     }
//!     fn measurement_mean(&self, rows: &[usize], z: &[f64], w: &Weights, out: &mut [f64]) {
//!         weighted_mean(z, rows.len(), w, out);
//!         if let Some(k) = rows.iter().position(|&row| row == 1) {
//!             out[k] = circular_mean(z, rows.len(), k, w);
//!         }
//!     }
//! }
//!
//! # fn main() -> Result<(), reach_filter::FilterError> {
//! let (cv, radar) = (Cv, Radar);
//! // West of the radar, heading south: the bearing crosses +pi -> -pi near step 15.
//! let mut truth = [-100.0_f64, 15.0, 0.5, -1.0];
//! let mut ukf = Ukf::new(
//!     &cv,
//!     &radar,
//!     &truth,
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
//! for k in 0..30 {
//!     let t = k as f64;
//!     truth[0] += truth[2];
//!     truth[1] += truth[3];
//!     let z = [truth[0].hypot(truth[1]), truth[1].atan2(truth[0])];
//!     ukf.predict(&cv, t, 1.0, &q)?;
//!     // The bearing sensor runs at half rate: its row is missing on odd steps.
//!     let innovation = ukf.update(&radar, t, &z, &[true, k % 2 == 0], &r)?;
//!     assert!(innovation.nis < 30.0, "step {k}: NIS {}", innovation.nis);
//!     let stat = monitor.push(innovation.nis, innovation.dof);
//!     assert!(stat.lower < stat.upper);
//! }
//! assert!(truth[1] < 0.0, "the target crossed the cut");
//! assert!((ukf.state()[0] - truth[0]).abs() < 2.0);
//! assert!((ukf.state()[1] - truth[1]).abs() < 2.0);
//! assert!((ukf.state()[3] + 1.0).abs() < 0.2);
//! assert!(ukf.variance(0) > 0.0);
//! println!("consistent on {:.0} % of the steps", 100.0 * monitor.fraction_consistent());
//! # Ok(())
//! # }
//! ```
//! Without the two hooks (plain arithmetic) the bearing innovation at the cut is of order
//! `pi` (5.5 rad in `tests/bearing.rs`, against 0.013 rad with them) and the estimate
//! degrades; it does not diverge only because the points that straddle the cut also
//! inflate `S`, which discards the bearing at those steps.
//!
//! # Coming from filterpy
//! | filterpy 2.0 | reach-filter |
//! |---|---|
//! | `UnscentedKalmanFilter(dim_x, dim_z, dt, hx, fx, points)` | `Ukf::new(&fx, &hx, &x0, p0, UkfOptions { scheme, .. })`; `dim_x` and `dim_z` are the models' dimensions ([`ProcessModel::state_dim`], [`MeasurementModel::measurement_dim`]), `dt` is passed to each predict |
//! | `def fx(x, dt): return ...` | `let fx = FnProcess::new(dim_x, \|x, t, dt, out\| ...)` (writes `f(x, t, dt)` into `out`), or a type implementing [`ProcessModel::f`] |
//! | `def hx(x): return ...` | `let hx = FnMeasurement::new(dim_z, \|x, t, out\| ...)`, or a type implementing [`MeasurementModel::h`] |
//! | `MerweScaledSigmaPoints(n, alpha, beta, kappa)` | `SigmaScheme::Merwe { alpha, beta, kappa }` (`n` from the model) |
//! | `JulierSigmaPoints(n, kappa)` | `SigmaScheme::Julier { kappa }` |
//! | `SimplexSigmaPoints(n)` (`n + 1` points of weight `1/(n + 1)`) | `SigmaScheme::Simplex` (Julier's spherical simplex; the same weights and radius, points in another orientation, so a nonlinear model gives a slightly different answer) |
//! | (none) | `SigmaScheme::PairedSimplex { pairs }` (symmetric pairs for the last `pairs` coordinates, a simplex for the rest given them; `n + pairs + 1` points) |
//! | a custom `points` object | any type implementing [`SigmaPoints`], via [`UkfOptions::with_sigma_points`] |
//! | `ukf.predict()` | `ukf.predict(&process, t, dt, &q)?` |
//! | `ukf.update(z)` | `ukf.update(&measurement, t, &z, &present, &r)?` (returns the NIS; `present` masks missing rows) |
//! | `residual_x=`, `x_mean_fn=` for angles in the state | [`FnProcess::angles`]`(&[i, ..])` (wrapped residual, circular mean) |
//! | `residual_z=`, `z_mean_fn=` for angles in the measurement (a bearing) | [`FnMeasurement::angles`]`(&[row, ..])` |
//! | any other `residual_x=` / `x_mean_fn=` | [`ProcessModel::state_residual`] / [`ProcessModel::state_mean`] |
//! | any other `residual_z=` / `z_mean_fn=` | [`MeasurementModel::measurement_residual`] / [`MeasurementModel::measurement_mean`] (they see only the present rows) |
//! | `ukf.Q = ...` | `q: Covariance` passed to each predict ([`Covariance::Diagonal`] or [`Covariance::Full`] with a [`faer::Mat`]) |
//! | `ukf.R = ...` | `r: Covariance` passed to each update |
//! | `ukf.P = ...` / `ukf.P` | [`Ukf::set_covariance`] / [`Ukf::covariance`] |
//! | `ukf.x = ...` / `ukf.x` | [`Ukf::set_state`] / [`Ukf::state`] |
//! | `ukf.y`, `ukf.S` | [`Ukf::innovation`], [`Ukf::innovation_covariance`] |
//!
//! The update redraws its sigma points from `(x^-, P^-)`, as filterpy 2.0 does at the end of
//! its `predict` (`sigmas_f = points_fn.sigma_points(x, P)`), which makes the filter exact on
//! linear models. With the same model, points and hooks the two filters give the same means,
//! covariances and NIS to round-off: `tests/filterpy.rs` runs filterpy itself on the
//! range-bearing tracker below and finds them within 1e-13. One difference in the equations:
//! the state residual is applied to the propagated points only (see above). The example
//! above is filterpy's range-bearing tracker ported with the traits; `examples/bearing.rs`
//! ports its filterpy twin `examples/bearing_filterpy.py` with the closure models, line for
//! line, in fewer lines:
//! ```
//! use reach_filter::{FnMeasurement, FnProcess, Ukf, UkfOptions, Covariance};
//! let fx = FnProcess::new(4, |x, _t, dt, out| {
//!     out.copy_from_slice(&[x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])
//! });
//! let hx = FnMeasurement::new(2, |x, _t, out| {
//!     out.copy_from_slice(&[x[0].hypot(x[1]), x[1].atan2(x[0])])
//! })
//! .angles(&[1]); // the bearing: filterpy's residual_z and z_mean_fn
//! let p0 = Covariance::Diagonal(vec![10.0, 10.0, 1.0, 1.0]);
//! // Heading south 1 m west of the radar's x axis: predicted on the cut, bearing pi.
//! let mut ukf = Ukf::new(&fx, &hx, &[-100.0, 1.0, 0.0, -1.0], p0, UkfOptions::default())?;
//! ukf.predict(&fx, 0.0, 1.0, &Covariance::scalar(4, 0.01))?;
//! // Measured just past the cut, at -pi + 0.0016 rad: 0.0016 rad from the prediction.
//! let z = [100.0, -3.14];
//! let inn = ukf.update(&hx, 0.0, &z, &[true; 2], &Covariance::Diagonal(vec![0.25, 1e-4]))?;
//! assert!(ukf.innovation()[1].abs() < 0.05, "bearing innovation {}", ukf.innovation()[1]);
//! assert!(inn.nis < 30.0);
//! # Ok::<(), reach_filter::FilterError>(())
//! ```
#![forbid(unsafe_code)]

pub mod closure;
pub mod consistency;
pub mod covariance;
pub mod error;
pub mod factor;
mod kernels;
pub mod model;
pub mod sigma;
mod simd;
pub mod sqrt;
pub mod ukf;

pub use closure::{FnMeasurement, FnProcess};
pub use consistency::{
    Consistency, Verdict, WindowStat, chi2_bounds, chi2_quantiles, try_chi2_bounds,
};
pub use covariance::Covariance;
pub use error::{FilterError, Stage};
pub use factor::JitterPolicy;
pub use faer;
pub use model::{
    MeasurementModel, ProcessModel, circular_mean, residual, weighted_mean, wrap_angle,
};
pub use sigma::{Shape, SigmaPoints, SigmaScheme, Weights};
pub use ukf::{FilterStats, Innovation, Ukf, UkfOptions};
