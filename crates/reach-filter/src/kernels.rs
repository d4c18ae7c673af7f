//! The filter's passes over its point buffers and covariance triangles: drawing the sigma
//! points, their deviations, rank-1 and triangular products, the mirror, the finiteness checks
//! and the bounds. Each loop that pays for it runs at the machine's width (`crate::simd`).

use faer::linalg::matmul::triangular::{self as tri, BlockStructure};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, MatMut, MatRef, Par};

use crate::model::ProcessModel;
use crate::sigma::{self, Shape, Weights};

/// Copy the lower triangle into the upper one (after an update of the lower triangle) or
/// average both triangles.
pub(crate) fn symmetrize(mut a: MatMut<'_, f64>) {
    let n = a.nrows();
    for j in 0..n {
        for i in j + 1..n {
            let v = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
}

/// `dst = alpha a b^T` (or `dst += ...`) on the lower triangle only, with faer's
/// triangular-output product (half the flops of the full product, no allocation); the strict
/// upper triangle is not touched and must be mirrored afterwards.
pub(crate) fn lower_product(
    dst: MatMut<'_, f64>,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    tri::matmul(
        dst,
        BlockStructure::TriangularLower,
        accum,
        a,
        BlockStructure::Rectangular,
        b.transpose(),
        BlockStructure::Rectangular,
        alpha,
        Par::Seq,
    );
}

crate::simd::wide_fn! {
    /// The full sigma-point set of `(x, L)` (`L` lower triangular: `P = L L^T`, or `J P J = L
    /// L^T` for the paired shape, see [`Order`](crate::factor::Order)) into `sig`.
    pub(crate) fn draw<'a>(
        x: &'a [f64],
        l: MatRef<'a, f64>,
        w: &'a Weights,
        sig: &'a mut [f64],
        suffix: &'a mut [f64],
    ) -> () = draw_in;
}

#[inline(always)]
fn draw_in(x: &[f64], l: MatRef<'_, f64>, w: &Weights, sig: &mut [f64], suffix: &mut [f64]) {
    match w.shape {
        Shape::Symmetric => sigma::generate(x, l, w.gamma, sig),
        Shape::Simplex => sigma::generate_simplex(x, l, true, w.wi, sig, suffix),
        Shape::Paired { .. } => sigma::generate_paired(x, l, w, sig, suffix),
    }
}

/// `out_i = points_i ⊖ mean` for every point, through the model's hook: an operation of its
/// own (see `crate::simd::wide_fn!`), generic over the model so that the default residual is
/// inlined into the wide loop.
pub(crate) struct StateResiduals<'a, P> {
    pub(crate) process: &'a P,
    pub(crate) points: &'a [f64],
    pub(crate) mean: &'a [f64],
    pub(crate) out: &'a mut [f64],
}

impl<P: ProcessModel> pulp::WithSimd for StateResiduals<'_, P> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.mean.len();
        for (y, d) in self.points.chunks(n).zip(self.out.chunks_mut(n)) {
            self.process.state_residual(y, self.mean, d);
        }
    }
}

crate::simd::wide_fn! {
    /// `dev_i = sig_i - x` for every point `i` (columns of length `x.len()`).
    pub(crate) fn deviations<'a>(sig: &'a [f64], x: &'a [f64], dev: &'a mut [f64]) -> () = deviations_in;
}

#[inline(always)]
fn deviations_in(sig: &[f64], x: &[f64], dev: &mut [f64]) {
    for (s, d) in sig.chunks(x.len()).zip(dev.chunks_mut(x.len())) {
        for ((d, &s), &x) in d.iter_mut().zip(s).zip(x) {
            *d = s - x;
        }
    }
}

crate::simd::wide_fn! {
    /// `a += alpha d d^T` on the lower triangle.
    pub(crate) fn add_rank1_lower<'a>(a: MatMut<'a, f64>, d: &'a [f64], alpha: f64) -> () = add_rank1_lower_in;
}

#[inline(always)]
fn add_rank1_lower_in(mut a: MatMut<'_, f64>, d: &[f64], alpha: f64) {
    for (j, &dj) in d.iter().enumerate() {
        let s = alpha * dj;
        let mut c = a.rb_mut().col_mut(j);
        match c.rb_mut().try_as_col_major_mut() {
            Some(c) => {
                for (ci, &di) in c.as_slice_mut()[j..].iter_mut().zip(&d[j..]) {
                    *ci += s * di;
                }
            }
            None => {
                for (i, &di) in d.iter().enumerate().skip(j) {
                    c[i] += s * di;
                }
            }
        }
    }
}

crate::simd::wide_fn! {
    /// Whether every entry is finite.
    pub(crate) fn finite<'a>(v: &'a [f64]) -> bool = finite_in;
}

#[inline(always)]
fn finite_in(v: &[f64]) -> bool {
    // `x * 0` is 0 for every finite `x` and NaN for inf and NaN, so a sum of them is 0 exactly
    // when all are finite. Eight independent sums vectorise on any SIMD width without
    // reordering a floating-point sum; the earlier test on the exponent bits needed 64-bit
    // integer compares, which baseline x86-64 (SSE2) emulates with three instructions.
    let mut acc = [0.0f64; 8];
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a += x * 0.0;
        }
    }
    for (a, &x) in acc.iter_mut().zip(chunks.remainder()) {
        *a += x * 0.0;
    }
    acc.iter().sum::<f64>() == 0.0
}

crate::simd::wide_fn! {
    /// Copy the strict lower triangle into the upper one (exact symmetry); returns whether the
    /// lower triangle, and so the whole matrix, is finite (one pass instead of two).
    pub(crate) fn mirror_lower<'a>(a: MatMut<'a, f64>) -> bool = mirror_lower_in;
}

#[inline(always)]
fn mirror_lower_in(mut a: MatMut<'_, f64>) -> bool {
    // In strips of `B` source columns: each upper column then takes `B` consecutive entries
    // from `B` source columns that stay in cache, instead of one entry per source column
    // (scattered stores: 10 % of a predict + update at n = 131).
    const B: usize = 16;
    let n = a.nrows();
    let mut ok = true;
    for j in 0..n {
        ok &= match a.rb().col(j).subrows(j, n - j).try_as_col_major() {
            Some(c) => finite_in(c.as_slice()),
            None => (j..n).all(|i| a[(i, j)].is_finite()),
        };
    }
    for jb in (0..n).step_by(B) {
        let e = (jb + B).min(n);
        for j in jb..e {
            for i in j + 1..e {
                a[(j, i)] = a[(i, j)];
            }
        }
        let (left, mut right) = a.rb_mut().split_at_col_mut(e);
        let src: [Option<&[f64]>; B] = std::array::from_fn(|k| {
            (jb + k < e)
                .then(|| {
                    left.rb()
                        .col(jb + k)
                        .try_as_col_major()
                        .map(|c| c.as_slice())
                })
                .flatten()
        });
        for i in e..n {
            let mut dst = right.rb_mut().col_mut(i - e);
            match dst.rb_mut().try_as_col_major_mut() {
                Some(d) if src[..e - jb].iter().all(Option::is_some) => {
                    let d = d.as_slice_mut();
                    for (j, s) in (jb..e).zip(src.iter().flatten()) {
                        d[j] = s[i];
                    }
                }
                _ => {
                    for j in jb..e {
                        dst[j] = left[(i, j)];
                    }
                }
            }
        }
    }
    ok
}

pub(crate) fn all_finite(a: MatRef<'_, f64>) -> bool {
    for j in 0..a.ncols() {
        let c = a.col(j);
        match c.try_as_col_major() {
            Some(c) => {
                if !finite(c.as_slice()) {
                    return false;
                }
            }
            None => {
                for i in 0..a.nrows() {
                    if !c[i].is_finite() {
                        return false;
                    }
                }
            }
        }
    }
    true
}

pub(crate) fn clip_bounds(x: &mut [f64], bounds: &[(usize, f64, f64)]) {
    for &(i, lo, hi) in bounds {
        x[i] = x[i].clamp(lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::{finite, mirror_lower};
    use faer::Mat;

    /// The bit test flags NaN and both infinities wherever they sit in a block (first, last, the
    /// next block, the short tail), and passes the extreme finite values.
    #[test]
    fn finite_finds_every_non_finite_value() {
        let ok = [
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -0.0,
            0.0,
            1.0,
        ];
        let mut v: Vec<f64> = (0..150).map(|i| ok[i % ok.len()]).collect();
        assert!(finite(&v));
        assert!(finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in [0, 63, 64, 127, 128, 149] {
                let keep = v[at];
                v[at] = bad;
                assert!(!finite(&v), "{bad} at {at}");
                v[at] = keep;
            }
        }
    }

    /// `mirror_lower` makes the matrix symmetric and reports a non-finite lower triangle
    /// (an upper-triangle value is overwritten, so it does not count).
    #[test]
    fn mirror_lower_mirrors_and_checks_the_lower_triangle() {
        // Below, at and above one strip of 16 columns, and several strips with a short one.
        for n in [1, 5, 16, 17, 37] {
            let mut a = Mat::from_fn(
                n,
                n,
                |i, j| if i >= j { (i * n + j) as f64 } else { f64::NAN },
            );
            assert!(mirror_lower(a.as_mut()), "n = {n}");
            for i in 0..n {
                for j in 0..n {
                    let lower = (i.max(j) * n + i.min(j)) as f64;
                    assert_eq!(a[(i, j)], lower, "n = {n}, ({i}, {j})");
                }
            }
            a[(n - 1, n / 2)] = f64::INFINITY;
            assert!(!mirror_lower(a.as_mut()), "n = {n}");
        }
    }
}
