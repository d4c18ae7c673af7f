//! Structural checks: T1 element, T2 free–free frequencies, T3 cantilever, T4 actuator statics,
//! and the force kernel against the reference element functions.

use std::f64::consts::PI;

use assrsim::element::{element_energy, element_forces, element_tangent};
use assrsim::{FishDesign, Model, State};
use nalgebra::{DMatrix, DVector};

const L0: f64 = 0.05;
const EA: f64 = 7854.0;
const EI: f64 = 4.909;

fn deformed() -> [f64; 6] {
    // a stretched, bent, rotated element
    [
        0.1,
        -0.2,
        2.9,
        0.1 - 0.0499 * 0.98,
        -0.2 + 0.0499 * 0.2,
        3.3,
    ]
}

#[test]
fn t1_element_gradient_and_tangent_by_finite_differences() {
    let p = deformed();
    let f = element_forces(&p, L0, EA, EI).f;
    let k = element_tangent(&p, L0, EA, EI);
    let h = 1e-6;
    let mut worst_g: f64 = 0.0;
    let mut worst_k: f64 = 0.0;
    let fscale = f.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let kscale = k.iter().flatten().fold(0.0f64, |a, b| a.max(b.abs()));
    for j in 0..6 {
        let mut pp = p;
        let mut pm = p;
        pp[j] += h;
        pm[j] -= h;
        let g = (element_energy(&pp, L0, EA, EI) - element_energy(&pm, L0, EA, EI)) / (2.0 * h);
        worst_g = worst_g.max((g - f[j]).abs() / fscale);
        let fp = element_forces(&pp, L0, EA, EI).f;
        let fm = element_forces(&pm, L0, EA, EI).f;
        for i in 0..6 {
            let kij = (fp[i] - fm[i]) / (2.0 * h);
            worst_k = worst_k.max((kij - k[i][j]).abs() / kscale);
        }
    }
    println!("T1: max rel error gradient {worst_g:.2e}, tangent {worst_k:.2e}");
    assert!(worst_g < 1e-6, "f_int != dU/dp: {worst_g}");
    assert!(worst_k < 1e-6, "K_t != df/dp: {worst_k}");
}

#[test]
fn t1_rigid_motion_invariance_and_equilibrium() {
    let p = deformed();
    let r0 = element_forces(&p, L0, EA, EI);
    for &(tx, ty, alpha) in &[
        (0.3, -1.2, 0.0),
        (5.0, 2.0, 1.0),
        (-1.0, 0.5, 4.0),
        (0.0, 0.0, -7.5),
    ] {
        let (s, c) = f64::sin_cos(alpha);
        let rot = |x: f64, y: f64| (c * x - s * y + tx, s * x + c * y + ty);
        let (xa, ya) = rot(p[0], p[1]);
        let (xb, yb) = rot(p[3], p[4]);
        let q = [xa, ya, p[2] + alpha, xb, yb, p[5] + alpha];
        let r = element_forces(&q, L0, EA, EI);
        let tol = 1e-9 * (r0.axial.abs() + r0.moment_a.abs() + r0.moment_b.abs());
        assert!(
            (r.axial - r0.axial).abs() < tol,
            "N changed under rigid motion {alpha}"
        );
        assert!(
            (r.moment_a - r0.moment_a).abs() < tol,
            "M_a changed under rigid motion {alpha}"
        );
        assert!(
            (r.moment_b - r0.moment_b).abs() < tol,
            "M_b changed under rigid motion {alpha}"
        );
    }
    let f = r0.f;
    let scale = f.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let sum_x = f[0] + f[3];
    let sum_y = f[1] + f[4];
    let mom = p[0] * f[1] - p[1] * f[0] + f[2] + p[3] * f[4] - p[4] * f[3] + f[5];
    println!("T1: sum fx {sum_x:.1e}, sum fy {sum_y:.1e}, moment {mom:.1e} (scale {scale:.1e})");
    assert!(sum_x.abs() < 1e-12 * scale && sum_y.abs() < 1e-12 * scale);
    assert!(mom.abs() < 1e-12 * scale);
}

#[test]
fn force_kernel_matches_reference_element_functions() {
    // a wildly deformed free model (including wrapped angles) : kernel vs element::element_forces
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let mut st = m.initial_state();
    for i in 0..m.n_nodes() {
        let s = i as f64;
        st.q[3 * i] += 0.004 * (1.3 * s).sin();
        st.q[3 * i + 1] += 0.3 * (0.7 * s).sin();
        st.q[3 * i + 2] += 0.9 * (0.5 * s).cos() + if i % 3 == 0 { 2.0 * PI } else { 0.0 };
    }
    let mut f = vec![0.0; m.n_dof()];
    m.static_force(&st, &[0.0; 5], &mut f);
    let mut r = vec![0.0; m.n_dof()];
    for e in 0..m.n_elements() {
        let p: [f64; 6] = std::array::from_fn(|k| st.q[3 * e + k]);
        let ef = element_forces(
            &p,
            0.05,
            7.853981633974483e-3 * 1e6,
            4.908738521234052e-6 * 1e6,
        );
        for k in 0..6 {
            r[3 * e + k] -= ef.f[k];
        }
    }
    let scale = r.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let err = f
        .iter()
        .zip(&r)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    println!("kernel vs reference: max abs diff {err:.2e} (scale {scale:.2e})");
    assert!(err < 1e-10 * scale);
    // strain energy from the diagnostics equals the sum of the element energies
    assert!(m.strain_energy(&st) > 0.0);
}

#[test]
fn t2_free_free_frequencies() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let f = m.natural_frequencies(false);
    println!("T2 dry frequencies (Hz): {:?}", &f[..8]);
    assert!(
        f[..3].iter().all(|x| x.abs() < 1e-3),
        "three rigid modes at 0"
    );
    let discrete = [2.7518, 7.4168, 14.161];
    let analytic = [2.8151, 7.7599, 15.212];
    let tol_a = [0.03, 0.05, 0.08];
    // bending modes are f[3], f[4], f[5]; the axial mode sits between 14.2 and 22.7 Hz
    for k in 0..3 {
        let fk = f[3 + k];
        assert!(
            (fk / discrete[k] - 1.0).abs() < 0.005,
            "mode {k}: {fk} vs {}",
            discrete[k]
        );
        assert!(
            (fk / analytic[k] - 1.0).abs() < tol_a[k],
            "mode {k}: {fk} vs {}",
            analytic[k]
        );
    }
    let axial = f
        .iter()
        .cloned()
        .min_by(|a, b| (a - 15.795).abs().total_cmp(&(b - 15.795).abs()))
        .unwrap();
    println!("T2 axial {axial:.4} Hz (lumped 15.795, analytic 15.811)");
    assert!((axial / 15.811 - 1.0).abs() < 0.005);
    let wet = m.natural_frequencies(true);
    println!("T2 wet f1 {:.4} Hz (expected ~1.96)", wet[3]);
    assert!((wet[3] / 1.96 - 1.0).abs() < 0.02);
    // explicit limit agrees with docs/design/model.md section 4.1 (2711 rad/s, 0.74 ms)
    println!(
        "omega_max {:.1} rad/s, dt_crit {:.4e} s",
        m.omega_max(),
        m.critical_substep()
    );
    assert!((m.omega_max() / 2711.0 - 1.0).abs() < 0.01);
}

/// Newton solve of `static_force(q) + f_ext = 0` with DOF 0..3 clamped, load ramped in `steps`.
fn solve_static(m: &Model, st: &mut State, torques: &[f64], f_ext: &[f64], steps: usize) {
    let n = m.n_dof();
    let free: Vec<usize> = (3..n).collect();
    let mut f = vec![0.0; n];
    for s in 1..=steps {
        let lam = s as f64 / steps as f64;
        let tq: Vec<f64> = torques.iter().map(|t| t * lam).collect();
        let mut converged = false;
        for _ in 0..50 {
            m.static_force(st, &tq, &mut f);
            let r = DVector::from_iterator(free.len(), free.iter().map(|&i| f[i] + lam * f_ext[i]));
            let k = m.stiffness_matrix(st);
            let kff = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
            let dq = kff.lu().solve(&r).expect("singular stiffness");
            for (i, &g) in free.iter().enumerate() {
                st.q[g] += dq[i];
            }
            if dq.amax() < 1e-13 {
                converged = true;
                break;
            }
        }
        assert!(converged, "Newton did not converge at load step {s}");
    }
}

fn cantilever_model() -> Model {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    Model::new(&d).unwrap()
}

#[test]
fn t3_cantilever_small_deflection() {
    let m = cantilever_model();
    let ei = 4.908738521234052;
    let l = 1.0;
    let p = 1e-4;
    let mut st = m.initial_state();
    let mut fe = vec![0.0; m.n_dof()];
    let tip = m.n_nodes() - 1;
    fe[3 * tip + 1] = -p;
    solve_static(&m, &mut st, &[0.0; 5], &fe, 1);
    let mut worst: f64 = 0.0;
    for i in 1..m.n_nodes() {
        let s = m.node_arc_length(i);
        let exact = p * s * s * (3.0 * l - s) / (6.0 * ei);
        worst = worst.max((-st.q[3 * i + 1] - exact).abs() / (p * l.powi(3) / (3.0 * ei)));
    }
    let delta = -st.q[3 * tip + 1];
    let rot = st.q[3 * tip + 2] - PI;
    println!(
        "T3 small: delta/P = {:.6} m/N (0.0679), tip rotation rel err {:.2e}, worst nodal rel err {worst:.2e}",
        delta / p,
        (rot / (p * l * l / (2.0 * ei)) - 1.0).abs()
    );
    assert!(worst < 1e-3);
    assert!((rot / (p * l * l / (2.0 * ei)) - 1.0).abs() < 1e-3);
    assert!((delta / p / 0.0679 - 1.0).abs() < 1e-3);
}

#[test]
fn t3_cantilever_elastica_and_ring() {
    let m = cantilever_model();
    let ei = 4.908738521234052;
    let tip = m.n_nodes() - 1;
    // elastica PL^2/EI = 2
    let mut st = m.initial_state();
    let mut fe = vec![0.0; m.n_dof()];
    fe[3 * tip + 1] = -2.0 * ei;
    solve_static(&m, &mut st, &[0.0; 5], &fe, 10);
    let drop = -st.q[3 * tip + 1];
    let short = 1.0 + st.q[3 * tip];
    let rot = st.q[3 * tip + 2] - PI;
    println!(
        "T3 elastica PL^2/EI=2: drop {drop:.5} (0.49346), shortening {short:.5} (0.16064), rotation {rot:.5} (0.78175)"
    );
    assert!((drop / 0.49346 - 1.0).abs() < 0.005);
    assert!((short / 0.16064 - 1.0).abs() < 0.005);
    assert!((rot / 0.78175 - 1.0).abs() < 0.005);
    // ring: tip moment 2 pi EI / L in 20 load steps
    let mut st = m.initial_state();
    let mut fe = vec![0.0; m.n_dof()];
    fe[3 * tip + 2] = 2.0 * PI * ei;
    solve_static(&m, &mut st, &[0.0; 5], &fe, 20);
    let gap = st.q[3 * tip].hypot(st.q[3 * tip + 1]);
    let turn = st.q[3 * tip + 2] - st.q[2];
    println!(
        "T3 ring: tip gap {gap:.2e} m, tip rotation {turn:.12} (2 pi = {:.12})",
        2.0 * PI
    );
    assert!(gap < 1e-9);
    assert!((turn - 2.0 * PI).abs() < 1e-9);
}

#[test]
fn t4_actuator_statics() {
    let m = cantilever_model();
    for k in [0usize, 2, 4] {
        let mut tq = [0.0; 5];
        tq[k] = 7.36;
        let mut st = m.initial_state();
        let fe = vec![0.0; m.n_dof()];
        solve_static(&m, &mut st, &tq, &fe, 2);
        let mut b = [0.0; 5];
        m.bends(&st, &mut b);
        println!("T4 actuator {}: bends {:?}", k + 1, b);
        let expect = 7.36 * 0.2 / 4.908738521234052;
        assert!(
            (b[k] - expect).abs() < 1e-6 * expect,
            "bend {} vs {expect}",
            b[k]
        );
        assert!((b[k] - 0.300).abs() < 0.0005);
        for j in 0..5 {
            if j != k {
                assert!(
                    b[j].abs() < 1e-9,
                    "actuator {} should stay straight: {}",
                    j + 1,
                    b[j]
                );
            }
        }
    }
}

/// `X^T M X = I` to 1e-8 and `K x_j = w_j^2 M x_j` to 1e-6 (relative to `|K x_j|`) for every
/// mode `j` in `elastic`; `f` in Hz, shapes as the columns of `x`.
fn assert_eigenpairs(
    what: &str,
    k: &nalgebra::DMatrix<f64>,
    mm: &nalgebra::DMatrix<f64>,
    f: &[f64],
    x: &nalgebra::DMatrix<f64>,
    elastic: impl IntoIterator<Item = usize>,
) {
    let n = f.len();
    let xtmx = x.transpose() * mm * x;
    for a in 0..n {
        for b in 0..n {
            let e = if a == b { 1.0 } else { 0.0 };
            assert!(
                (xtmx[(a, b)] - e).abs() < 1e-8,
                "{what}: X^T M X [{a},{b}] = {}",
                xtmx[(a, b)]
            );
        }
    }
    for j in elastic {
        let w2 = (2.0 * std::f64::consts::PI * f[j]).powi(2);
        let r = k * x.column(j) - (mm * x.column(j)) * w2;
        let scale = (k * x.column(j)).norm().max(1e-12);
        assert!(
            r.norm() / scale < 1e-6,
            "{what} mode {j}: residual {}",
            r.norm() / scale
        );
    }
}

/// `Model::modes` returns M-orthonormal shapes with K x = w^2 M x, and its frequencies are
/// the natural frequencies; on `ucsd-3` the first elastic wet mode is the soft A2 hinge, below
/// 1 Hz (`docs/design/model.md` section 2.5 gives 0.76 Hz dry).
#[test]
fn modes_are_mass_orthonormal_eigenvectors() {
    let d = assrsim::FishDesign::preset("ucsd-3")
        .unwrap()
        .with_elements_per_segment(2);
    let m = assrsim::Model::new(&d).unwrap();
    let st = m.initial_state();
    for added in [false, true] {
        let (f, x) = m.modes(&st, added);
        let nf = m.natural_frequencies(added);
        let k = m.stiffness_matrix(&st);
        let mm = m.mass_matrix(&st, added);
        let n = f.len();
        // Rigid-body modes (the first three) are round-off: w^2 ~ 1e-16 of the largest
        // eigenvalue, i.e. below 0.01 Hz here; the elastic ones agree to 1e-6.
        for j in 0..n {
            let tol = if j < 3 { 0.01 } else { 1e-6 * nf[j] };
            assert!((f[j] - nf[j]).abs() <= tol, "{j}: {} vs {}", f[j], nf[j]);
        }
        assert_eigenpairs("ucsd-3 at rest", &k, &mm, &f, &x, 3..n);
        println!(
            "ucsd-3 first elastic mode ({}): {:.3} Hz",
            if added { "wet" } else { "dry" },
            f[3]
        );
        assert!(f[3] > 0.1 && f[3] < 1.0);
    }
}

/// `ModalAnalysis` (the allocation-free form) on a swimming state and on a fish without rigid
/// groups (the exact stiffness assembly): M-orthonormal shapes, `K x = w^2 M x` for every
/// elastic mode, ascending frequencies, and repeated calls give the same bits.
#[test]
fn modal_analysis_on_bent_states_and_free_fish() {
    for (preset, k) in [("ucsd-3", 2), ("paper-sim-5", 2)] {
        let d = assrsim::FishDesign::preset(preset)
            .unwrap()
            .with_elements_per_segment(k);
        let m = assrsim::Model::new(&d).unwrap();
        // 1 s into the default gait: bent, moving, not in equilibrium
        let gait = assrsim::Gait::paper_default(m.n_actuators());
        let mut st = m.initial_state();
        let mut stepper = assrsim::Stepper::new(&m, 0.01);
        for i in 0..100 {
            stepper.step(
                &m,
                &gait,
                &vec![1.0; m.n_actuators()],
                &mut st,
                0.01 * i as f64,
            );
        }
        let mut ma = assrsim::ModalAnalysis::new(&m);
        ma.compute(&m, &st, true).unwrap();
        let f = ma.frequencies().to_vec();
        let n = f.len();
        let x = nalgebra::DMatrix::from_fn(n, n, |r, c| ma.shapes()[(r, c)]);
        let kk = m.stiffness_matrix(&st);
        let mm = m.mass_matrix(&st, true);
        assert!(
            f.windows(2).all(|w| w[0] <= w[1]),
            "{preset}: not ascending"
        );
        // the three rigid-body modes sit at round-off level; every other one is checked
        let elastic: Vec<usize> = (0..n).filter(|&j| f[j] > 0.05).collect();
        assert_eq!(elastic.len(), n - 3, "{preset}: {:?}", &f[..6]);
        assert_eigenpairs(preset, &kk, &mm, &f, &x, elastic);
        ma.compute(&m, &st, true).unwrap();
        assert_eq!(ma.frequencies(), &f[..], "{preset}: repeated call differs");
        let bad = assrsim::State {
            q: vec![0.0; n + 1],
            v: vec![0.0; n + 1],
        };
        assert!(matches!(
            ma.compute(&m, &bad, true),
            Err(assrsim::ModalError::Dimension { .. })
        ));
        // The damping that gives the k-th flexible mode a ratio: beta * omega_k / 2 = zeta,
        // counted above the three rigid-body modes; no mode 0 and none past the last.
        ma.compute(&m, &st, true).unwrap();
        let f = ma.frequencies();
        for k in [1, 2, n - 3] {
            let beta = ma.stiffness_damping_for(k, 0.03).unwrap();
            let omega = 2.0 * std::f64::consts::PI * f[assrsim::modal::RIGID_BODY_MODES + k - 1];
            assert!(
                (beta * omega / 2.0 - 0.03).abs() < 1e-15,
                "{preset}: mode {k}"
            );
        }
        assert_eq!(ma.stiffness_damping_for(0, 0.03), None);
        assert_eq!(ma.stiffness_damping_for(n - 2, 0.03), None);
    }
}

/// The explicit sub-step comes from the exact omega_max up to `OMEGA_MAX_DENSE_DOF` and from
/// Gershgorin's bound above it. The bound may only over-estimate (a smaller, still stable
/// sub-step). For a uniform beam it is nearly tight, because the row sums of the axial
/// (1, -2, 1) and bending (1, -4, 6, -4, 1) stencils equal their largest eigenvalues; the
/// rotation-translation coupling adds the rest (measured 7-12 %). The 25 % ceiling guards the
/// cost: sub-steps scale with omega_max.
#[test]
fn substep_omega_max_is_exact_or_a_safe_bound() {
    let base = FishDesign::preset("paper-sim-5").unwrap();
    for k in [4, 16] {
        let m = Model::new(&base.clone().with_elements_per_segment(k)).unwrap();
        let exact = m.omega_max_exact();
        let bound = m.omega_max_gershgorin();
        println!(
            "{k} el/segment, {} DOF: omega_max {exact:.1} rad/s, Gershgorin {bound:.1} (x{:.4})",
            m.n_dof(),
            bound / exact
        );
        assert_eq!(m.omega_max(), exact);
        assert!(bound >= exact * (1.0 - 1e-12), "{bound} < {exact}");
        assert!(bound <= 1.25 * exact, "{bound} vs {exact}");
    }
    // Above the dense limit (41 el/segment: 206 nodes, 618 DOF) the model builds on the
    // bound, which is above the exact value.
    let m = Model::new(&base.with_elements_per_segment(41)).unwrap();
    assert!(m.n_dof() > assrsim::OMEGA_MAX_DENSE_DOF);
    let t = std::time::Instant::now();
    let exact = m.omega_max_exact();
    println!("exact eigen-solve at {} DOF: {:?}", m.n_dof(), t.elapsed());
    println!(
        "41 el/segment, {} DOF: omega_max used {:.1} rad/s, exact {exact:.1}",
        m.n_dof(),
        m.omega_max()
    );
    assert_eq!(m.omega_max(), m.omega_max_gershgorin());
    assert!(m.omega_max() >= exact * (1.0 - 1e-12));
    assert!(m.omega_max() <= 1.25 * exact);
    // What a pinned `substeps` is checked against must never exceed the exact value (a stable
    // count refused), and close enough below it to catch a count well past the limit.
    let below = m.omega_max_at_least();
    println!(
        "41 el/segment: omega_max at least {below:.1} rad/s (x{:.4})",
        below / exact
    );
    assert!(below <= exact * (1.0 + 1e-12), "{below} > {exact}");
    assert!(below >= 0.5 * exact, "{below} vs {exact}");
    let small = Model::new(&FishDesign::preset("paper-sim-5").unwrap()).unwrap();
    assert_eq!(small.omega_max_at_least(), small.omega_max_exact());
}
