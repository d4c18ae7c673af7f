//! A vector of [`LANES`] `f64`s with the scalar kernel's operations, one lane per state.
//!
//! Every operation is a fixed-length loop over the lanes, which the compiler turns into one
//! SIMD instruction (4 lanes of AVX2, or two SSE2 halves). Each lane sees the same IEEE
//! operations in the same order as the scalar kernel in [`crate::model`]; Rust never contracts
//! `a * b + c` into a fused multiply-add, so a lane gives the scalar kernel's bits. Branches of
//! the scalar kernel become selects; the rare inputs the scalar kernel sends to libm are
//! reported in a mask and redone per lane by the caller.

use std::f64::consts::PI;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// States advanced together by [`crate::BatchStepper`]: four, the width of an AVX2 register.
pub const LANES: usize = 4;

/// One value per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct V(pub(crate) [f64; LANES]);

/// One condition per lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Mask(pub(crate) [bool; LANES]);

impl Mask {
    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }
    #[inline(always)]
    pub(crate) fn or(self, o: Mask) -> Mask {
        let mut r = [false; LANES];
        for l in 0..LANES {
            r[l] = self.0[l] | o.0[l];
        }
        Mask(r)
    }
}

impl V {
    pub(crate) const ZERO: V = V([0.0; LANES]);

    #[inline(always)]
    pub(crate) fn splat(x: f64) -> V {
        V([x; LANES])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l]);
        }
        V(r)
    }
    #[inline(always)]
    fn cmp(self, o: V, f: impl Fn(f64, f64) -> bool) -> Mask {
        let mut r = [false; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l], o.0[l]);
        }
        Mask(r)
    }
    #[inline(always)]
    pub(crate) fn sqrt(self) -> V {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    pub(crate) fn abs(self) -> V {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max(self, o: V) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = self.0[l].max(o.0[l]);
        }
        V(r)
    }
    #[inline(always)]
    fn min(self, o: V) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = self.0[l].min(o.0[l]);
        }
        V(r)
    }
    #[inline(always)]
    fn lt(self, o: V) -> Mask {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: V) -> Mask {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: V) -> Mask {
        self.cmp(o, |a, b| a > b)
    }
}

/// `m ? a : b` per lane.
#[inline(always)]
fn select(m: Mask, a: V, b: V) -> V {
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = if m.0[l] { a.0[l] } else { b.0[l] };
    }
    V(r)
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                let mut r = [0.0; LANES];
                for l in 0..LANES {
                    r[l] = self.0[l] $op o.0[l];
                }
                V(r)
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        self.map(|x| -x)
    }
}
impl AddAssign for V {
    #[inline(always)]
    fn add_assign(&mut self, o: V) {
        *self = *self + o;
    }
}
impl SubAssign for V {
    #[inline(always)]
    fn sub_assign(&mut self, o: V) {
        *self = *self - o;
    }
}

/// `crate::model::atan2_fast` per lane. The mask marks the lanes the scalar kernel hands to
/// libm (a zero, huge, tiny or non-finite argument); their value here is meaningless.
#[inline(always)]
pub(crate) fn atan2(y: V, x: V) -> (V, Mask) {
    use crate::trig::atan2_consts::{ATANHI, ATANLO};
    let s = V::splat;
    let (ax, ay) = (x.abs(), y.abs());
    let big = ax.max(ay);
    let small = ax.min(ay);
    let ok = big.lt(s(1e300)).0;
    let ok2 = small.gt(s(1e-300)).0;
    let mut libm = [false; LANES];
    for l in 0..LANES {
        libm[l] = !(ok[l] && ok2[l]);
    }
    let c0 = ay.lt(s(0.4375) * ax);
    if c0.0.iter().all(|&b| b) {
        // every chord within 23.6 degrees of the x axis (a fish swimming along it): the first
        // reduction interval only
        return (quadrant(y, x, poly_small(ay / ax)), Mask(libm));
    }
    let c1 = ay.lt(s(0.6875) * ax);
    let c2 = ay.lt(s(1.1875) * ax);
    let c3 = ay.lt(s(2.4375) * ax);
    // the scalar kernel's cascade of reductions, innermost last
    let num = select(
        c0,
        ay,
        select(
            c1,
            s(2.0) * ay - ax,
            select(c2, ay - ax, select(c3, ay - s(1.5) * ax, -ax)),
        ),
    );
    let den = select(
        c0,
        ax,
        select(
            c1,
            s(2.0) * ax + ay,
            select(c2, ay + ax, select(c3, ax + s(1.5) * ay, ay)),
        ),
    );
    let hi = select(
        c1,
        s(ATANHI[0]),
        select(c2, s(ATANHI[1]), select(c3, s(ATANHI[2]), s(ATANHI[3]))),
    );
    let lo = select(
        c1,
        s(ATANLO[0]),
        select(c2, s(ATANLO[1]), select(c3, s(ATANLO[2]), s(ATANLO[3]))),
    );
    let t = num / den;
    let (s1, s2) = atan_series(t);
    let a = select(c0, t - t * (s1 + s2), hi - ((t * (s1 + s2) - lo) - t));
    (quadrant(y, x, a), Mask(libm))
}

/// atan(t) on the first reduction interval, `t - t (s1 + s2)` of fdlibm.
#[inline(always)]
fn poly_small(t: V) -> V {
    let (s1, s2) = atan_series(t);
    t - t * (s1 + s2)
}

/// fdlibm's odd and even parts of the atan polynomial at `t`.
#[inline(always)]
fn atan_series(t: V) -> (V, V) {
    use crate::trig::atan2_consts::AT;
    let s = V::splat;
    let z = t * t;
    let w = z * z;
    let s1 = z
        * (s(AT[0])
            + w * (s(AT[2]) + w * (s(AT[4]) + w * (s(AT[6]) + w * (s(AT[8]) + w * s(AT[10]))))));
    let s2 = w * (s(AT[1]) + w * (s(AT[3]) + w * (s(AT[5]) + w * (s(AT[7]) + w * s(AT[9])))));
    (s1, s2)
}

/// atan2's signs and quadrant from atan(|y| / |x|) = `a`.
#[inline(always)]
fn quadrant(y: V, x: V, a: V) -> V {
    use crate::trig::atan2_consts::PI_LO;
    let s = V::splat;
    let xneg = x.lt(V::ZERO);
    let mut yneg = [false; LANES];
    for l in 0..LANES {
        yneg[l] = y.0[l].is_sign_negative();
    }
    let yneg = Mask(yneg);
    select(
        xneg,
        select(yneg, (a - s(PI_LO)) - s(PI), s(PI) - (a - s(PI_LO))),
        select(yneg, -a, a),
    )
}

/// `crate::model::wrap_fast` per lane for |d| <= 3 pi; the mask marks the other lanes.
#[inline(always)]
pub(crate) fn wrap(d: V) -> (V, Mask) {
    let s = V::splat;
    let ad = d.abs();
    let r = select(
        ad.le(s(PI)),
        d,
        select(d.gt(V::ZERO), d - s(2.0 * PI), d + s(2.0 * PI)),
    );
    let inside = ad.le(s(3.0 * PI)).0;
    let mut out = [false; LANES];
    for l in 0..LANES {
        out[l] = !inside[l];
    }
    (r, Mask(out))
}

/// `crate::model::sincos_small` per lane for |x| < 0.8; the mask marks the other lanes.
#[inline(always)]
pub(crate) fn sincos_small(x: V) -> (V, V, Mask) {
    let s = V::splat;
    let x2 = x * x;
    // |x| < 0.25: sin to x^11, cos to x^12
    let s_a = x
        * (s(1.0)
            + x2 * (s(-1.0 / 6.0)
                + x2 * (s(1.0 / 120.0)
                    + x2 * (s(-1.0 / 5040.0) + x2 * (s(1.0 / 362_880.0) - x2 / s(39_916_800.0))))));
    let c_a = s(1.0)
        + x2 * (s(-0.5)
            + x2 * (s(1.0 / 24.0)
                + x2 * (s(-1.0 / 720.0)
                    + x2 * (s(1.0 / 40_320.0)
                        + x2 * (s(-1.0 / 3_628_800.0) + x2 / s(479_001_600.0))))));
    let ax = x.abs();
    let near = ax.lt(s(0.25));
    // A swimming fish's local angles are all small: then the longer series is not needed.
    if near.0.iter().all(|&b| b) {
        return (s_a, c_a, Mask([false; LANES]));
    }
    // 0.25 <= |x| < 0.8: the series to x^15 and x^16
    let s_b = x
        * (s(1.0)
            + x2 * (s(-1.0 / 6.0)
                + x2 * (s(1.0 / 120.0)
                    + x2 * (s(-1.0 / 5040.0)
                        + x2 * (s(1.0 / 362_880.0)
                            + x2 * (s(-1.0 / 39_916_800.0)
                                + x2 * (s(1.0 / 6_227_020_800.0)
                                    - x2 / s(1_307_674_368_000.0))))))));
    let c_b = s(1.0)
        + x2 * (s(-0.5)
            + x2 * (s(1.0 / 24.0)
                + x2 * (s(-1.0 / 720.0)
                    + x2 * (s(1.0 / 40_320.0)
                        + x2 * (s(-1.0 / 3_628_800.0)
                            + x2 * (s(1.0 / 479_001_600.0)
                                + x2 * (s(-1.0 / 87_178_291_200.0)
                                    + x2 / s(20_922_789_888_000.0))))))));
    let inside = ax.lt(s(0.8)).0;
    let mut out = [false; LANES];
    for l in 0..LANES {
        out[l] = !inside[l];
    }
    (select(near, s_a, s_b), select(near, c_a, c_b), Mask(out))
}

#[cfg(test)]
mod tests {
    use super::{LANES, V, atan2, sincos_small, wrap};
    use crate::trig::{atan2_fast, sincos_small as sc_scalar, wrap_fast};

    fn lanes(f: impl Fn(usize) -> f64) -> V {
        let mut r = [0.0; LANES];
        for (l, x) in r.iter_mut().enumerate() {
            *x = f(l);
        }
        V(r)
    }

    /// The lane kernels reproduce the scalar ones bit for bit wherever they do not defer to
    /// libm, over every reduction interval and sign.
    #[test]
    fn lanes_match_the_scalar_kernels_bit_for_bit() {
        let mut checked = 0;
        for i in 0..4000 {
            let a = -7.0 + 14.0 * (i as f64 + 0.37) / 4000.0;
            let (y, x) = (
                lanes(|l| a.sin() * (1.0 + l as f64)),
                lanes(|l| a.cos() * (0.5 + l as f64)),
            );
            let (r, libm) = atan2(y, x);
            for l in 0..LANES {
                if !libm.0[l] {
                    assert_eq!(r.0[l].to_bits(), atan2_fast(y.0[l], x.0[l]).to_bits());
                    checked += 1;
                }
            }
            let d = lanes(|l| a * (1.0 + 0.3 * l as f64));
            let (w, out) = wrap(d);
            for l in 0..LANES {
                if !out.0[l] {
                    assert_eq!(w.0[l].to_bits(), wrap_fast(d.0[l]).to_bits());
                }
            }
            let xs = lanes(|l| a / 9.0 * (1.0 - 0.2 * l as f64));
            let (sn, cs, out) = sincos_small(xs);
            for l in 0..LANES {
                if !out.0[l] {
                    let (s0, c0) = sc_scalar(xs.0[l]);
                    assert_eq!(sn.0[l].to_bits(), s0.to_bits());
                    assert_eq!(cs.0[l].to_bits(), c0.to_bits());
                }
            }
        }
        assert_eq!(checked, 4000 * LANES);
        // the deferred cases are flagged
        assert!(atan2(V::splat(0.0), V::splat(1.0)).1.any());
        assert!(wrap(V::splat(10.0)).1.any());
        assert!(sincos_small(V::splat(0.9)).2.any());
    }
}
