//! Models built from closures: [`FnProcess`] wraps an `f` and [`FnMeasurement`] an `h`, so a
//! model needs no struct and no trait implementation (what filterpy's `fx` and `hx` functions
//! are). Components declared as angles ([`FnProcess::angles`], [`FnMeasurement::angles`]) get
//! the wrapped residual ([`wrap_angle`]) and the circular mean ([`circular_mean`]), which is
//! what filterpy's `residual_x`/`x_mean_fn` and `residual_z`/`z_mean_fn` are written for in
//! its range-bearing example; every other component gets the trait defaults.
//!
//! The hooks compute exactly what a hand-written trait implementation with the same angular
//! helpers computes (the plain [`weighted_mean`] first, then the angles overwritten), so a
//! closure model and that implementation give the same bits. A closure model has no workspace
//! (`Workspace = ()`): the closure gets only `x`, the times and `out`, and a model that needs
//! per-point scratch (a simulator stepper) implements the traits instead. The closure must be
//! `Fn + Sync` because with [`crate::UkfOptions::parallel`] the sigma points call it from the
//! rayon pool at once; the angle declarations are stored when the model is built, so a step
//! allocates nothing.

use crate::model::{MeasurementModel, ProcessModel, circular_mean, weighted_mean, wrap_angle};
use crate::sigma::Weights;

/// A mask of `dim` components with `angles` set. Panics on an index outside `0..dim`: a
/// model's dimensions are fixed when it is written, so such an index is a programming error.
fn angle_mask(mut mask: Vec<bool>, angles: &[usize], what: &str) -> Vec<bool> {
    let dim = mask.len();
    for &i in angles {
        assert!(
            i < dim,
            "{what} {i} declared as an angle, but the dimension is {dim} (indices 0..{dim})"
        );
        mask[i] = true;
    }
    mask
}

/// A process model `x_{k+1} = f(x_k, t, dt)` from a closure `|x, t, dt, out|` that writes
/// `f(x, t, dt)` into `out` (`x`, `out` of length `n`; `t`, `dt` in the caller's time unit).
///
/// ```
/// use reach_filter::FnProcess;
/// // Constant velocity in 2-D, x = [px, py, vx, vy].
/// let cv = FnProcess::new(4, |x, _t, dt, out| {
///     out.copy_from_slice(&[x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])
/// });
/// // A heading and its rate, x = [theta, omega]: theta is an angle.
/// let turn = FnProcess::new(2, |x, _t, dt, out| out.copy_from_slice(&[x[0] + dt * x[1], x[1]]))
///     .angles(&[0]);
/// # let _ = (cv, turn);
/// ```
#[derive(Clone)]
pub struct FnProcess<F> {
    f: F,
    angle: Vec<bool>,
}

impl<F> FnProcess<F> {
    /// A process model of state dimension `n` with no angle components.
    pub fn new(n: usize, f: F) -> Self
    where
        F: Fn(&[f64], f64, f64, &mut [f64]) + Sync,
    {
        FnProcess {
            f,
            angle: vec![false; n],
        }
    }

    /// The same model with the state components `indices` (0-based) treated as angles in
    /// radians: their residual is wrapped into `[-pi, pi)` and their mean is circular.
    ///
    /// # Panics
    /// If an index is not below the state dimension.
    pub fn angles(self, indices: &[usize]) -> Self {
        FnProcess {
            angle: angle_mask(self.angle, indices, "state component"),
            f: self.f,
        }
    }
}

impl<F> std::fmt::Debug for FnProcess<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnProcess")
            .field("n", &self.angle.len())
            .field("angles", &indices(&self.angle))
            .finish_non_exhaustive()
    }
}

impl<F> ProcessModel for FnProcess<F>
where
    F: Fn(&[f64], f64, f64, &mut [f64]) + Sync,
{
    type Workspace = ();

    fn state_dim(&self) -> usize {
        self.angle.len()
    }

    fn workspace(&self) {}

    fn f(&self, _: &mut (), x: &[f64], t: f64, dt: f64, out: &mut [f64]) {
        (self.f)(x, t, dt, out);
    }

    fn state_residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            let d = a[i] - b[i];
            *o = if self.angle[i] { wrap_angle(d) } else { d };
        }
    }

    fn state_mean(&self, points: &[f64], weights: &Weights, out: &mut [f64]) {
        let n = out.len();
        weighted_mean(points, n, weights, out);
        for (i, o) in out.iter_mut().enumerate() {
            if self.angle[i] {
                *o = circular_mean(points, n, i, weights);
            }
        }
    }
}

/// A measurement model `z = h(x, t)` from a closure `|x, t, out|` that writes the full
/// measurement `h(x, t)` into `out` (`x` of length `n`, `out` of length `m`).
///
/// ```
/// use reach_filter::FnMeasurement;
/// // Range and bearing from the origin; the bearing (row 1) is an angle.
/// let radar = FnMeasurement::new(2, |x, _t, out| {
///     out.copy_from_slice(&[x[0].hypot(x[1]), x[1].atan2(x[0])])
/// })
/// .angles(&[1]);
/// # let _ = radar;
/// ```
#[derive(Clone)]
pub struct FnMeasurement<H> {
    h: H,
    angle: Vec<bool>,
}

impl<H> FnMeasurement<H> {
    /// A measurement model of dimension `m` with no angle rows.
    pub fn new(m: usize, h: H) -> Self
    where
        H: Fn(&[f64], f64, &mut [f64]) + Sync,
    {
        FnMeasurement {
            h,
            angle: vec![false; m],
        }
    }

    /// The same model with the measurement rows `rows` (0-based, of the full measurement)
    /// treated as angles in radians: their residual (innovation and sigma-point deviations) is
    /// wrapped into `[-pi, pi)` and their mean is circular, in every update where they are
    /// present.
    ///
    /// # Panics
    /// If a row is not below the measurement dimension.
    pub fn angles(self, rows: &[usize]) -> Self {
        FnMeasurement {
            angle: angle_mask(self.angle, rows, "measurement row"),
            h: self.h,
        }
    }
}

impl<H> std::fmt::Debug for FnMeasurement<H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnMeasurement")
            .field("m", &self.angle.len())
            .field("angles", &indices(&self.angle))
            .finish_non_exhaustive()
    }
}

impl<H> MeasurementModel for FnMeasurement<H>
where
    H: Fn(&[f64], f64, &mut [f64]) + Sync,
{
    type Workspace = ();

    fn measurement_dim(&self) -> usize {
        self.angle.len()
    }

    fn workspace(&self) {}

    fn h(&self, _: &mut (), x: &[f64], t: f64, out: &mut [f64]) {
        (self.h)(x, t, out);
    }

    fn measurement_residual(&self, rows: &[usize], a: &[f64], b: &[f64], out: &mut [f64]) {
        for (k, &row) in rows.iter().enumerate() {
            let d = a[k] - b[k];
            out[k] = if self.angle[row] { wrap_angle(d) } else { d };
        }
    }

    fn measurement_mean(&self, rows: &[usize], points: &[f64], weights: &Weights, out: &mut [f64]) {
        let d = rows.len();
        weighted_mean(points, d, weights, out);
        for (k, &row) in rows.iter().enumerate() {
            if self.angle[row] {
                out[k] = circular_mean(points, d, k, weights);
            }
        }
    }
}

/// The set entries of a mask (for `Debug`).
fn indices(mask: &[bool]) -> Vec<usize> {
    (0..mask.len()).filter(|&i| mask[i]).collect()
}
