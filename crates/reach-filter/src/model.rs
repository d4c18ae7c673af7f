//! The two model traits the filter is generic over. Dimensions are runtime values; models write
//! into caller-provided buffers and must not allocate, so that a filter step allocates nothing.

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
}

/// Measurement model `z = h(x, t)` (noise is additive: `R` is passed to [`crate::Ukf::update`]).
///
/// `h` always writes the full measurement vector of dimension `m`; the filter then keeps only the
/// rows that are present in a given update, so rows of a sensor that had no sample may hold any
/// value (even NaN).
pub trait MeasurementModel: Sync {
    /// Per-sigma-point scratch space.
    type Workspace: Send;
    /// The full measurement dimension `m`.
    fn measurement_dim(&self) -> usize;
    /// A fresh workspace (called `2n + 1` times at construction, never during a step).
    fn workspace(&self) -> Self::Workspace;
    /// Write `h(x, t)` into `out` (`x.len() == n`, `out.len() == m`). Must not allocate.
    fn h(&self, ws: &mut Self::Workspace, x: &[f64], t: f64, out: &mut [f64]);
}
