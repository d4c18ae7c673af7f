//! Trigonometry of the force kernel's inner loop, cheaper than libm and matched to it (libm's
//! `atan2` takes about three times as long): every force evaluation takes each element's angle
//! and each node's sine and cosine, and the tests below bound the difference from libm.

use std::f64::consts::PI;

/// wrap to [-pi, pi] without a division-free fmod (cheap rounding form).
#[inline(always)]
pub(crate) fn wrap_fast(d: f64) -> f64 {
    if d.abs() <= PI {
        d
    } else if d > PI && d <= 3.0 * PI {
        d - 2.0 * PI
    } else if (-3.0 * PI..-PI).contains(&d) {
        d + 2.0 * PI
    } else {
        d - 2.0 * PI * (d * (0.5 / PI)).round()
    }
}

/// fdlibm's atan constants, as their bit patterns (shared with the lane kernel).
pub(crate) mod atan2_consts {
    pub(crate) const ATANHI: [f64; 4] = [
        f64::from_bits(0x3FDDAC670561BB4F),
        std::f64::consts::FRAC_PI_4,
        f64::from_bits(0x3FEF730BD281F69B),
        std::f64::consts::FRAC_PI_2,
    ];
    pub(crate) const ATANLO: [f64; 4] = [
        f64::from_bits(0x3C7A2B7F222F65E2),
        f64::from_bits(0x3C81A62633145C07),
        f64::from_bits(0x3C7007887AF0CBBD),
        f64::from_bits(0x3C91A62633145C07),
    ];
    pub(crate) const AT: [f64; 11] = [
        f64::from_bits(0x3FD555555555550D),
        f64::from_bits(0xBFC999999998EBC4),
        f64::from_bits(0x3FC24924920083FF),
        f64::from_bits(0xBFBC71C6FE231671),
        f64::from_bits(0x3FB745CDC54C206E),
        f64::from_bits(0xBFB3B0F2AF749A6D),
        f64::from_bits(0x3FB10D66A0D03D51),
        f64::from_bits(0xBFADDE2D52DEFD9A),
        f64::from_bits(0x3FA97B4B24760DEB),
        f64::from_bits(0xBFA2B4442C6A6C2F),
        f64::from_bits(0x3F90AD3AE322DA11),
    ];
    pub(crate) const PI_LO: f64 = f64::from_bits(0x3CA1A62633145C07);
}

/// atan2 for finite arguments: the fdlibm (Sun, freely distributable) argument reduction and
/// polynomial of atan, with the reduced argument formed from y and x by one division (libm's
/// atan2 takes about three times longer); within 1 ulp of libm. Zero, huge, tiny or
/// non-finite arguments go to libm.
#[inline]
pub(crate) fn atan2_fast(y: f64, x: f64) -> f64 {
    use atan2_consts::{AT, ATANHI, ATANLO, PI_LO};
    let (ax, ay) = (x.abs(), y.abs());
    let big = ax.max(ay);
    if !(big < 1e300 && ax.min(ay) > 1e-300) {
        return y.atan2(x);
    }
    // fdlibm's coefficients, as their bit patterns
    // atan(ay/ax) = atanhi[id] + atan(t) with t from the reduction of fdlibm's atan
    let (num, den, id) = if ay < 0.4375 * ax {
        (ay, ax, usize::MAX)
    } else if ay < 0.6875 * ax {
        (2.0 * ay - ax, 2.0 * ax + ay, 0)
    } else if ay < 1.1875 * ax {
        (ay - ax, ay + ax, 1)
    } else if ay < 2.4375 * ax {
        (ay - 1.5 * ax, ax + 1.5 * ay, 2)
    } else {
        (-ax, ay, 3)
    };
    let t = num / den;
    let z = t * t;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    let a = if id == usize::MAX {
        t - t * (s1 + s2)
    } else {
        ATANHI[id] - ((t * (s1 + s2) - ATANLO[id]) - t)
    };
    match (x < 0.0, y.is_sign_negative()) {
        (false, false) => a,
        (false, true) => -a,
        (true, false) => PI - (a - PI_LO),
        (true, true) => (a - PI_LO) - PI,
    }
}

/// sin and cos by their series to x^15 and x^16: truncation error < 5e-17 for |x| < 0.8.
#[inline(always)]
fn sincos_series(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let s = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0
                    + x2 * (-1.0 / 5040.0
                        + x2 * (1.0 / 362_880.0
                            + x2 * (-1.0 / 39_916_800.0
                                + x2 * (1.0 / 6_227_020_800.0 - x2 / 1_307_674_368_000.0)))))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40_320.0
                        + x2 * (-1.0 / 3_628_800.0
                            + x2 * (1.0 / 479_001_600.0
                                + x2 * (-1.0 / 87_178_291_200.0 + x2 / 20_922_789_888_000.0)))))));
    (s, c)
}

/// sin and cos; series (error < 1e-16) for |x| < 0.8, libm otherwise.
#[inline(always)]
pub(crate) fn sincos_small(x: f64) -> (f64, f64) {
    if x.abs() < 0.25 {
        // truncation < 3e-18 (sin to x^11, cos to x^12)
        let x2 = x * x;
        let s = x
            * (1.0
                + x2 * (-1.0 / 6.0
                    + x2 * (1.0 / 120.0
                        + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0 - x2 / 39_916_800.0)))));
        let c = 1.0
            + x2 * (-0.5
                + x2 * (1.0 / 24.0
                    + x2 * (-1.0 / 720.0
                        + x2 * (1.0 / 40_320.0 + x2 * (-1.0 / 3_628_800.0 + x2 / 479_001_600.0)))));
        (s, c)
    } else if x.abs() < 0.8 {
        sincos_series(x)
    } else {
        x.sin_cos()
    }
}

/// sin and cos of any angle: Cody-Waite reduction by pi/2 to |r| <= pi/4, the series of
/// [`sincos_small`] on r, then the quadrant's signs (within 1 ulp of libm, several times
/// cheaper); libm beyond |x| = 1e5, where the two-term reduction loses bits.
#[inline(always)]
pub(crate) fn sincos_fast(x: f64) -> (f64, f64) {
    // pi/2 = PIO2_HI + PIO2_LO, PIO2_HI with 33 significant bits so k * PIO2_HI is exact
    const PIO2_HI: f64 = f64::from_bits(0x3FF921FB54400000);
    const PIO2_LO: f64 = f64::from_bits(0x3DD0B4611A626331);
    if x.abs() >= 1e5 || x.is_nan() {
        return x.sin_cos();
    }
    // round to nearest by the 1.5 * 2^52 shift: f64::round is a libm call on baseline x86-64
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let (s, c) = sincos_series(r);
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::{atan2_fast, sincos_fast, sincos_small, wrap_fast};

    #[test]
    fn atan2_fast_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in 0..400_000 {
            let a = -3.2 + k as f64 * 1.6e-5;
            for r in [1e-3, 0.07, 2.5] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let d = atan2_fast(y, x) - y.atan2(x);
                worst = worst.max(d.abs());
            }
        }
        assert!(worst < 5e-16, "{worst}");
        for (y, x) in [
            (0.0, 1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (0.0, 0.0),
            (1e-320, 1.0),
            (f64::NAN, 1.0),
            (1.0, f64::INFINITY),
        ] {
            let (a, b) = (atan2_fast(y, x), y.atan2(x));
            assert!(a.to_bits() == b.to_bits(), "{y} {x}: {a} {b}");
        }
    }

    #[test]
    fn sincos_fast_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in -200_000..=200_000 {
            let x = k as f64 * 2.5e-4 + 1e-9;
            let (s, c) = sincos_fast(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 4e-16, "{worst}");
        for x in [1e5, -3e7, f64::INFINITY, f64::NAN] {
            let (s, c) = sincos_fast(x);
            let (s0, c0) = x.sin_cos();
            assert!(s.to_bits() == s0.to_bits() && c.to_bits() == c0.to_bits());
        }
    }

    #[test]
    fn small_angle_sincos_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in -2000..=2000 {
            let x = k as f64 * 1e-3;
            let (s, c) = sincos_small(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-16, "{worst}");
    }

    #[test]
    fn wrap_fast_wraps() {
        for k in -100..=100 {
            let x = k as f64 * 0.37;
            let w = wrap_fast(x);
            assert!(w.abs() <= std::f64::consts::PI + 1e-15);
            assert!(
                ((x - w) / (2.0 * std::f64::consts::PI)).round() * 2.0 * std::f64::consts::PI
                    - (x - w)
                    < 1e-12
            );
        }
    }
}
