//! The filter's own loops compiled for the widest instruction set of the machine.
//!
//! **Why.** The crate is built for baseline x86-64 (SSE2: two doubles per instruction). The
//! passes over the `n x (2n + 1)` sigma-point buffers (drawing the points, checking them, their
//! mean and deviations) and the covariance's mirror are plain loops that the compiler
//! vectorises for whatever it may assume. [`wide_fn!`] runs such a loop inside a function compiled
//! for the instruction set `pulp` detects at run time (AVX2 and FMA where present). faer's
//! kernels already dispatch this way.
//!
//! **Same bits on every machine.** Rust neither fuses `a * b + c` into an FMA nor reorders a
//! floating-point sum unless told to, so a wider loop computes every entry with the same
//! operations in the same order: the results are bit-identical to the baseline build's, which
//! `ukf::tests::the_wide_loops_give_the_baseline_bits` checks with the dispatch forced to the
//! baseline.

/// Run `op` compiled for the instruction set found at run time.
#[inline(always)]
pub(crate) fn run<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    #[cfg(test)]
    if BASELINE.with(std::cell::Cell::get) {
        return pulp::Arch::Scalar.dispatch(op);
    }
    pulp::Arch::new().dispatch(op)
}

/// `wide_fn! { fn name<'a>(arg: Type, ..) -> Ret = body; }` defines `name`, which runs the
/// `#[inline(always)]` function `body` on its arguments compiled for the machine.
///
/// Why a macro: what is compiled for the wider set is only what is inlined into `pulp`'s
/// `with_simd`. A closure there was not inlined (its loop stayed baseline code, seen in a
/// profile). The generic filter's whole predict and update inlined there were compiled again
/// for every model type: a rebuild after a change in this crate took 67 s instead of 59 s. So
/// each loop gets an operation type of its own, compiled twice (baseline and wide) in this
/// crate, once. Every reference argument takes the one lifetime `'a`.
macro_rules! wide_fn {
    ($(#[$m:meta])* $vis:vis fn $name:ident<'a>($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:path;) => {
        $(#[$m])*
        $vis fn $name<'a>($($arg: $ty),*) -> $ret {
            struct Op<'a>($($ty),*);
            impl<'a> pulp::WithSimd for Op<'a> {
                type Output = $ret;
                #[inline(always)]
                fn with_simd<S: pulp::Simd>(self, _simd: S) -> $ret {
                    let Op($($arg),*) = self;
                    $body($($arg),*)
                }
            }
            $crate::simd::run(Op($($arg),*))
        }
    };
}
pub(crate) use wide_fn;

#[cfg(test)]
thread_local! {
    /// Unit tests only: run [`run`] on this thread compiled for the baseline instead.
    pub(crate) static BASELINE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}
