//! The planar co-rotational Euler–Bernoulli beam element (`docs/design/model.md` section 2.2), as pure
//! functions of the element DOF `p = [x_a, y_a, theta_a, x_b, y_b, theta_b]` (m, m, rad, ...).
//! Straight reference configuration (zero reference local angles).

/// Internal force and stress resultants of one element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementForces {
    /// Internal force vector `f_int = dU/dp` (N, N, N*m, N, N, N*m).
    pub f: [f64; 6],
    /// Axial force N. Units: N.
    pub axial: f64,
    /// End moment at node a. Units: N*m.
    pub moment_a: f64,
    /// End moment at node b. Units: N*m.
    pub moment_b: f64,
    /// Strain energy U_e. Units: J.
    pub energy: f64,
}

/// Local (chord-frame) quantities: chord length, direction cosines and local rotations.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Local {
    pub l: f64,
    pub c: f64,
    pub s: f64,
    pub u: f64,
    pub ta: f64,
    pub tb: f64,
}

/// Chord frame and local rotations from the chord vector and the nodal angle sines/cosines.
#[inline(always)]
pub(crate) fn local(dx: f64, dy: f64, sa: f64, ca: f64, sb: f64, cb: f64, l0: f64) -> Local {
    let l2 = dx * dx + dy * dy;
    let l = l2.sqrt();
    let inv = 1.0 / l;
    let c = dx * inv;
    let s = dy * inv;
    let u = (l2 - l0 * l0) / (l + l0);
    let ta = (sa * c - ca * s).atan2(ca * c + sa * s);
    let tb = (sb * c - cb * s).atan2(cb * c + sb * s);
    Local { l, c, s, u, ta, tb }
}

/// Internal force, resultants and strain energy. `ea` = E*A (N), `ei` = E*I (N*m^2), `l0` (m).
pub fn element_forces(p: &[f64; 6], l0: f64, ea: f64, ei: f64) -> ElementForces {
    let (sa, ca) = p[2].sin_cos();
    let (sb, cb) = p[5].sin_cos();
    let lc = local(p[3] - p[0], p[4] - p[1], sa, ca, sb, cb, l0);
    let k2 = 2.0 * ei / l0;
    let n = ea * lc.u / l0;
    let ma = k2 * (2.0 * lc.ta + lc.tb);
    let mb = k2 * (lc.ta + 2.0 * lc.tb);
    let sh = (ma + mb) / lc.l;
    let (c, s) = (lc.c, lc.s);
    ElementForces {
        f: [
            -c * n - s * sh,
            -s * n + c * sh,
            ma,
            c * n + s * sh,
            s * n - c * sh,
            mb,
        ],
        axial: n,
        moment_a: ma,
        moment_b: mb,
        energy: 0.5 * ea * lc.u * lc.u / l0 + k2 * (lc.ta * lc.ta + lc.ta * lc.tb + lc.tb * lc.tb),
    }
}

/// Strain energy `U_e`. Units: J.
pub fn element_energy(p: &[f64; 6], l0: f64, ea: f64, ei: f64) -> f64 {
    element_forces(p, l0, ea, ei).energy
}

/// Consistent tangent stiffness `K_t = d f_int / d p` (`docs/design/model.md` section 2.2).
pub fn element_tangent(p: &[f64; 6], l0: f64, ea: f64, ei: f64) -> [[f64; 6]; 6] {
    let ef = element_forces(p, l0, ea, ei);
    let dx = p[3] - p[0];
    let dy = p[4] - p[1];
    let l = (dx * dx + dy * dy).sqrt();
    let (c, s) = (dx / l, dy / l);
    let b = [
        [-c, -s, 0.0, c, s, 0.0],
        [-s / l, c / l, 1.0, s / l, -c / l, 0.0],
        [-s / l, c / l, 0.0, s / l, -c / l, 1.0],
    ];
    let d = [
        [ea / l0, 0.0, 0.0],
        [0.0, 4.0 * ei / l0, 2.0 * ei / l0],
        [0.0, 2.0 * ei / l0, 4.0 * ei / l0],
    ];
    let r = [-c, -s, 0.0, c, s, 0.0];
    let z = [s, -c, 0.0, -s, c, 0.0];
    let mm = (ef.moment_a + ef.moment_b) / (l * l);
    let mut k = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            let mut v = 0.0;
            for a in 0..3 {
                for bb in 0..3 {
                    v += b[a][i] * d[a][bb] * b[bb][j];
                }
            }
            v += ef.axial / l * z[i] * z[j];
            v += mm * (r[i] * z[j] + z[i] * r[j]);
            k[i][j] = v;
        }
    }
    k
}
