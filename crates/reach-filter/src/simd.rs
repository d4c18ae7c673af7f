//! The filter's own loops compiled for the widest instruction set of the machine.
//!
//! **Why.** The crate is built for baseline x86-64 (SSE2: two doubles per instruction). The
//! passes over the `n x (2n + 1)` sigma-point buffers (drawing the points, checking them, their
//! mean and deviations) and the covariance's mirror are plain loops that the compiler
//! vectorises for whatever it may assume. [`dispatch`] runs an operation inside a function compiled
//! for the instruction set `pulp` detects at run time (AVX2 and FMA where present), so the loops
//! inlined into it use it too. faer's kernels already dispatch this way.
//!
//! **Same bits on every machine.** Rust neither fuses `a * b + c` into an FMA nor reorders a
//! floating-point sum unless told to, so a wider loop computes every entry with the same
//! operations in the same order: the results are bit-identical to the baseline build's, which
//! `ukf::tests::the_wide_loops_give_the_baseline_bits` checks with the dispatch forced to the
//! baseline.

/// Run `op` compiled for the instruction set found at run time. Everything its `with_simd`
/// calls that is to use it must be inlined into it (`#[inline(always)]`); a closure is not, so
/// each caller passes an operation type of its own.
#[inline(always)]
pub(crate) fn dispatch<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    #[cfg(test)]
    if BASELINE.with(std::cell::Cell::get) {
        return pulp::Arch::Scalar.dispatch(op);
    }
    pulp::Arch::new().dispatch(op)
}

#[cfg(test)]
thread_local! {
    /// Unit tests only: run [`dispatch`] on this thread compiled for the baseline instead.
    pub(crate) static BASELINE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}
