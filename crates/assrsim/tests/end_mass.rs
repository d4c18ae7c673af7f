//! [`EndMass::Corrected`]: the free ends carry their half element's first moment of mass
//! (`docs/design/model.md` section 2.3). Frequencies against the continuum limit, the stability
//! limit, the coarse-mesh guard, momentum, energy and swimming.

use crate::common;

use assrsim::{EndMass, FishDesign, Gait, HydroParams, Model, ModelOptions, Stepper};
use common::{stats, swim};

fn rod(elements_per_segment: usize, end_mass: EndMass, hydro: HydroParams, beta: f64) -> Model {
    let mut d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(elements_per_segment);
    d.hydro = hydro;
    d.structural_damping = beta;
    let opts = ModelOptions {
        end_mass,
        ..ModelOptions::default()
    };
    Model::with_options(&d, opts).unwrap()
}

/// The first three dry bending frequencies (after the three rigid-body modes). Units: Hz.
fn bending(m: &Model) -> [f64; 3] {
    let f = m.natural_frequencies(false);
    assert!(
        f[..3].iter().all(|x| x.abs() < 1e-3),
        "three rigid modes: {f:?}"
    );
    [f[3], f[4], f[5]]
}

/// The dry rod's continuum limit, and the corrected 10-element model within 0.2 % of it (goal 5
/// of issue 14) where the lumped one is 2.9-6 % low. The limit is estimated twice, by
/// Richardson extrapolation from 40 and 80 elements: of the corrected model with its `l^4`
/// error and of the lumped model with its `l^2` error. That the two agree shows the correction
/// changes the error, not the beam being solved.
#[test]
fn corrected_ends_converge_to_the_same_continuum_as_l4() {
    let off = HydroParams::off();
    let fc = |k| bending(&rod(k, EndMass::Corrected, off.clone(), 0.0));
    let fl = |k| bending(&rod(k, EndMass::Lumped, off.clone(), 0.0));
    let (c8, c16) = (fc(8), fc(16));
    let (l8, l16) = (fl(8), fl(16));
    let (c2, l2) = (fc(2), fl(2));
    for k in 0..3 {
        let lim_c = c16[k] + (c16[k] - c8[k]) / 15.0;
        let lim_l = l16[k] + (l16[k] - l8[k]) / 3.0;
        let err_c = c2[k] / lim_c - 1.0;
        let err_l = l2[k] / lim_c - 1.0;
        println!(
            "mode {}: limit {lim_c:.5} Hz (lumped extrapolation {lim_l:.5}); 10 el corrected \
             {:+.3} %, lumped {:+.3} %",
            k + 1,
            100.0 * err_c,
            100.0 * err_l
        );
        assert!((lim_l / lim_c - 1.0).abs() < 2e-4, "same continuum");
        assert!(err_c.abs() < 2e-3, "corrected within 0.2 %");
        assert!(err_l < -0.02, "the lumped ends are the error being removed");
        // l^4: halving the element from 40 to 80 elements cuts the error about 16-fold
        let r = (c8[k] - lim_c) / (c16[k] - lim_c);
        assert!(
            r.abs() > 8.0 || (c8[k] / lim_c - 1.0).abs() < 1e-5,
            "ratio {r}"
        );
    }
}

/// The dense stability analysis sees the coupled end blocks: `omega_max` is the largest
/// frequency of the generalized eigenproblem, and the correction does not shorten the step.
#[test]
fn corrected_ends_keep_the_stability_limit() {
    for k in [2, 4] {
        let c = rod(k, EndMass::Corrected, HydroParams::default(), 1e-4);
        let l = rod(k, EndMass::Lumped, HydroParams::default(), 1e-4);
        let top = c.natural_frequencies(false).into_iter().fold(0.0, f64::max)
            * 2.0
            * std::f64::consts::PI;
        println!(
            "{} el: omega_max corrected {:.1}, lumped {:.1}, generalized eigen {top:.1} rad/s",
            5 * k,
            c.omega_max(),
            l.omega_max()
        );
        assert!((c.omega_max() / top - 1.0).abs() < 1e-6);
        assert!(c.omega_max() <= 1.01 * l.omega_max());
    }
}

/// At one element per segment (l = 0.2 m > sqrt(18) r) the plain 1/12 moment would make the
/// end block indefinite; the raised rotary inertia keeps it definite and the first mode still
/// gains most of the accuracy (measured -1.0 % against -10.5 % lumped, `l^3` now).
#[test]
fn the_coarse_guard_keeps_the_end_block_definite() {
    let off = HydroParams::off();
    let c = rod(1, EndMass::Corrected, off.clone(), 0.0);
    assert!(c.omega_max().is_finite());
    let lim = bending(&rod(16, EndMass::Corrected, off.clone(), 0.0));
    let fc = bending(&c);
    let fl = bending(&rod(1, EndMass::Lumped, off, 0.0));
    println!("5 el: first mode corrected {fc:?}, lumped {fl:?}, limit {lim:?}");
    assert!((fc[0] / lim[0] - 1.0).abs() < 0.02);
    assert!(fl[0] / lim[0] - 1.0 < -0.08);
}

/// Swimming with no water: the offset end masses make momentum a truncation error of the
/// sub-step (it is round-off with lumped masses, T5), so it must be small and fall with the
/// sub-step. It falls as `h`, not `h^2`: the end's `S omega^2 tau` is a velocity-dependent
/// force, which the Verlet step evaluates at the half-step velocity (first order, as for
/// the hydrodynamics and the damping, `docs/design/model.md` section 4.2). The angular momentum
/// likewise. Energy of the released arc is conserved
/// to T6's tolerance.
#[test]
fn corrected_ends_conserve_momentum_to_truncation_and_energy() {
    let m = rod(2, EndMass::Corrected, HydroParams::off(), 0.0);
    let g = Gait::paper_default(5);
    let h = [1.0; 5];
    let n = Stepper::new(&m, 0.01).substeps();
    let drift = |sub: usize| {
        let mut st = m.initial_state();
        let mut sp = Stepper::with_substeps(&m, 0.01, sub);
        let (mut p, mut l) = (0.0f64, 0.0f64);
        for k in 0..200 {
            sp.step(&m, &g, &h, &mut st, k as f64 * 0.01);
            let q = m.linear_momentum(&st);
            p = p.max(q[0].hypot(q[1]));
            l = l.max(m.angular_momentum(&st).abs());
        }
        (p, l)
    };
    let (p1, l1) = drift(n);
    let (p2, l2) = drift(2 * n);
    // scale: the mass times a swimming speed of 0.3 m/s
    let scale = m.total_mass() * 0.3;
    println!(
        "momentum drift {p1:.2e} -> {p2:.2e} kg m/s, Lz {l1:.2e} -> {l2:.2e} (scale {scale:.2})"
    );
    // measured 7.4e-6 and 1.3e-6 of the scale at the default sub-step
    assert!(p1 < 2e-5 * scale && l1 < 2e-5 * scale);
    assert!(p2 < p1 / 1.8 && l2 < l1 / 1.8, "truncation falls with h");

    let st0 = m.arc_state(0.5);
    let e0 = m.kinetic_energy(&st0) + m.strain_energy(&st0);
    let still = Gait {
        amplitude: vec![0.0; 5],
        ..Gait::paper_default(5)
    };
    let arc = |m: &Model, sub: usize| {
        let mut st = st0.clone();
        let mut sp = Stepper::with_substeps(m, 0.01, sub);
        let mut worst: f64 = 0.0;
        for k in 0..200 {
            sp.step(m, &still, &h, &mut st, k as f64 * 0.01);
            let e = m.kinetic_energy(&st) + m.strain_energy(&st);
            worst = worst.max((e / e0 - 1.0).abs());
        }
        worst
    };
    let (e1, e2) = (arc(&m, n), arc(&m, 2 * n));
    let lumped = arc(&rod(2, EndMass::Lumped, HydroParams::off(), 0.0), n);
    println!(
        "released arc, max |E/E0 - 1| over 2 s: {e1:.2e} ({n} sub-steps), {e2:.2e} ({}); lumped {lumped:.2e}",
        2 * n
    );
    // the same velocity-dependent term: measured 1.8e-2 against 8.5e-3 lumped at the default
    // step, and T6's 5e-3 reached by halving it
    assert!(e1 < 3e-2);
    assert!(e2 < 5e-3 && e1 / e2 > 2.5, "a truncation error, not a leak");
}

/// In water the 10-element corrected fish swims head-first at the truth resolution's speed.
#[test]
fn corrected_ends_swim_like_the_fine_model() {
    let g = Gait::paper_default(5);
    let fine = stats(
        &swim(
            &rod(4, EndMass::Lumped, HydroParams::default(), 1e-4),
            &g,
            &[1.0; 5],
            10.0,
            None,
        ),
        6.0,
    );
    let coarse = |e| {
        stats(
            &swim(
                &rod(2, e, HydroParams::default(), 1e-4),
                &g,
                &[1.0; 5],
                10.0,
                None,
            ),
            6.0,
        )
    };
    let (c, l) = (coarse(EndMass::Corrected), coarse(EndMass::Lumped));
    println!(
        "speed: 20 el lumped {:.4}, 10 el corrected {:.4}, 10 el lumped {:.4} m/s; bend amplitudes \
         {:?} / {:?} / {:?}",
        fine.speed, c.speed, l.speed, fine.bend_amp, c.bend_amp, l.bend_amp
    );
    assert!(c.speed > 0.0);
    assert!((c.speed / fine.speed - 1.0).abs() < 0.05);
}

/// A rigid-group end is already an exact rigid body: the option leaves the lab fish as it was.
#[test]
fn rigid_ends_are_left_alone() {
    let d = FishDesign::preset("ucsd-3").unwrap();
    let l = Model::new(&d).unwrap();
    let c = Model::with_options(
        &d,
        ModelOptions {
            end_mass: EndMass::Corrected,
            ..ModelOptions::default()
        },
    )
    .unwrap();
    assert_eq!(c.end_moment(0), 0.0);
    assert_eq!(c.end_moment(c.n_nodes() - 1), 0.0);
    assert_eq!(c.natural_frequencies(false), l.natural_frequencies(false));
}
