//! The implicit step (`assrsim::implicit`) against the explicit reference: swimming (T8/T9),
//! the first bending mode's period and amplitude (T2), damping of the stiff modes, momentum
//! (T5).

use crate::common::{sample, stats};

use assrsim::{
    FishDesign, Gait, HydroParams, ImplicitSettings, ImplicitStepper, IterationMatrix, Model,
    Scheme, State,
};

fn paper20(hydro: HydroParams) -> Model {
    let mut d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(4);
    d.hydro = hydro;
    Model::new(&d).unwrap()
}

/// `duration` s of the gait from `state` with the implicit step at 0.01 s, the matrix refreshed
/// at every step's start (a single trajectory).
fn run_implicit(
    m: &Model,
    gait: &Gait,
    scheme: Scheme,
    state: &mut State,
    duration: f64,
    mut each: impl FnMut(&State, f64),
) -> ImplicitStepper {
    let settings = ImplicitSettings {
        scheme,
        ..Default::default()
    };
    let mut imp = ImplicitStepper::new(m, settings);
    let mut mat = IterationMatrix::new(m, 0.01, scheme);
    let h = vec![1.0; m.n_actuators()];
    for k in 0..(duration / 0.01).round() as usize {
        let t = k as f64 * 0.01;
        imp.step_refreshing(m, gait, &h, state, t, &mut mat)
            .unwrap_or_else(|e| panic!("t = {t}: {e}"));
        each(state, t + 0.01);
    }
    imp
}

/// T9's implicit line ("implicit at h = 10 ms against explicit is within 2 %") and the T8
/// bends, on the paper-fidelity 20-element fish: the implicit step swims at the explicit
/// speed and keeps the bend amplitudes.
#[test]
fn implicit_swimming_matches_the_explicit_reference() {
    let m = paper20(HydroParams::default());
    let g = Gait::paper_default(5);
    let reference = stats(&crate::common::swim(&m, &g, &[1.0; 5], 10.0, None), 6.0);
    let mut st = m.initial_state();
    let mut samples = vec![sample(&m, &st, 0.0)];
    let imp = run_implicit(&m, &g, Scheme::Bathe, &mut st, 10.0, |s, t| {
        samples.push(sample(&m, s, t))
    });
    let got = stats(&samples, 6.0);
    let du = got.speed / reference.speed - 1.0;
    println!(
        "implicit (Bathe) U {:.5} m/s vs explicit {:.5} (rel {du:.2e}); bends {:?} vs {:?}; {:?}",
        got.speed,
        reference.speed,
        got.bend_amp,
        reference.bend_amp,
        imp.counters()
    );
    assert!(du.abs() < 0.02);
    for (a, b) in got.bend_amp.iter().zip(&reference.bend_amp) {
        assert!((a / b - 1.0).abs() < 0.01, "bend amplitude {a} vs {b}");
    }
    assert_eq!(imp.counters().failures, 0);
}

/// Free vibration in the first dry bending mode (T2: 2.7518 Hz at 20 lumped elements), from a
/// 1e-4 scale displacement so that the beam does not stretch: over 3 s (8 periods, ωh = 0.17)
/// Bathe's period is within 0.5 % of the eigenfrequency and its amplitude within 1 % of the
/// explicit run's (which carries only the physical Kelvin–Voigt damping, ζ = βω/2 ≈ 9e-4).
#[test]
fn first_mode_keeps_its_period_and_amplitude() {
    let m = paper20(HydroParams::off());
    let rest = m.initial_state();
    let (freqs, shapes) = m.modes(&rest, false);
    // the first elastic mode: above the three rigid modes
    let k = freqs.iter().position(|&f| f > 1.0).unwrap();
    let f1 = freqs[k];
    assert!((f1 / 2.7518 - 1.0).abs() < 0.005, "f1 = {f1}");
    let n = m.n_dof();
    let amp = 1e-4 / (0..n).map(|i| shapes[(i, k)].abs()).fold(0.0, f64::max);
    let mut st = rest.clone();
    for i in 0..n {
        st.q[i] += amp * shapes[(i, k)];
    }
    // modal coordinate: the bend of the middle actuator is dominated by mode 1
    let zero_g = Gait {
        amplitude: vec![0.0; 5],
        ..Gait::paper_default(5)
    };
    let mut s_imp = st.clone();
    let mut imp = Vec::new();
    run_implicit(&m, &zero_g, Scheme::Bathe, &mut s_imp, 3.0, |s, t| {
        imp.push((t, m.bend(s, 2)))
    });
    let mut s_exp = st.clone();
    let mut stepper = assrsim::Stepper::new(&m, 0.01);
    let mut exp = Vec::new();
    for j in 0..300 {
        let t = j as f64 * 0.01;
        stepper.step(&m, &zero_g, &[1.0; 5], &mut s_exp, t);
        exp.push((t + 0.01, m.bend(&s_exp, 2)));
    }
    let period = |s: &[(f64, f64)]| {
        // upward zero crossings, linearly interpolated
        let ups: Vec<f64> = s
            .windows(2)
            .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
            .map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1) / (w[1].1 - w[0].1))
            .collect();
        (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
    };
    let last_amp = |s: &[(f64, f64)]| s[200..].iter().fold(0.0f64, |a, x| a.max(x.1.abs()));
    let (ti, te) = (period(&imp), period(&exp));
    let (ai, ae) = (last_amp(&imp), last_amp(&exp));
    println!(
        "mode 1: f = {f1:.4} Hz; period implicit {ti:.5} s, explicit {te:.5} s, 1/f {:.5} s; \
         amplitude over the last second implicit {ai:.4e}, explicit {ae:.4e}",
        1.0 / f1
    );
    assert!((ti * f1 - 1.0).abs() < 0.005);
    assert!((te * f1 - 1.0).abs() < 0.005);
    assert!((ai / ae - 1.0).abs() < 0.01);
}

/// The stiff nodal-rotation modes that set the explicit step: a spin of one node excites
/// them. Bathe (L-stable) removes their energy within a few steps, as the physical damping
/// does in the explicit run; the trapezoidal rule (|R| -> 1) keeps most of it. Dry and
/// undamped, so that only the integrator can dissipate.
#[test]
fn bathe_damps_the_stiff_modes_and_the_trapezoidal_rule_does_not() {
    let mut d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(4);
    d.hydro = HydroParams::off();
    d.structural_damping = 0.0;
    let m = Model::new(&d).unwrap();
    let zero_g = Gait {
        amplitude: vec![0.0; 5],
        ..Gait::paper_default(5)
    };
    let mut kick = m.initial_state();
    kick.v[3 * 10 + 2] = 1.0;
    let e0 = m.kinetic_energy(&kick) + m.strain_energy(&kick);
    let energy_after = |scheme| {
        let mut s = kick.clone();
        run_implicit(&m, &zero_g, scheme, &mut s, 0.05, |_, _| {});
        m.kinetic_energy(&s) + m.strain_energy(&s)
    };
    let (eb, et) = (
        energy_after(Scheme::Bathe),
        energy_after(Scheme::Trapezoidal),
    );
    println!(
        "energy after 5 steps / initial: Bathe {:.3e}, trapezoidal {:.3}",
        eb / e0,
        et / e0
    );
    assert!(eb < 0.05 * e0);
    assert!(et > 0.5 * e0);
    assert!(et < 1.05 * e0);
}

/// T5 with the implicit step: internal torques only, no water, from rest. Linear momentum
/// holds to round-off although the iteration stops short of convergence: every force
/// evaluation has `Σ m g = 0`, so the Jacobians have `1ᵀ M G = 0`, hence `1ᵀ M S^-1 = 1ᵀ M`,
/// and each update `a -= S^-1 (a - g)` leaves `Σ m a = 0`.
#[test]
fn implicit_step_conserves_momentum_to_round_off() {
    let m = paper20(HydroParams::off());
    let g = Gait::paper_default(5);
    let mut st = m.initial_state();
    let mut pmax = 0.0f64;
    let mut bmax = 0.0f64;
    run_implicit(&m, &g, Scheme::Bathe, &mut st, 2.0, |s, _| {
        let p = m.linear_momentum(s);
        pmax = pmax.max(p[0].hypot(p[1]));
        bmax = bmax.max(m.bend(s, 0).abs());
    });
    println!("implicit T5: max |P| {pmax:.2e} kg m/s, max bend {bmax:.3} rad");
    assert!(bmax > 0.1);
    assert!(pmax <= 1e-12);
}

/// `ImplicitStepper::new` documents that `iterations = 0` is treated as 1: the same bits as one
/// iteration, and one iteration per stage counted.
#[test]
fn zero_iterations_are_taken_as_one() {
    let m = paper20(HydroParams::default());
    let gait = Gait::preset("linear", m.design()).unwrap();
    let h = vec![1.0; m.n_actuators()];
    let run = |iterations: usize| {
        // One iteration does not meet the default fail_tol on this fish; the bits are compared
        // here, not the convergence.
        let settings = ImplicitSettings {
            iterations,
            fail_tol: 1e9,
            ..Default::default()
        };
        let mut imp = ImplicitStepper::new(&m, settings);
        let mut mat = IterationMatrix::new(&m, 0.01, settings.scheme);
        let mut st = m.initial_state();
        for k in 0..30 {
            imp.step_refreshing(&m, &gait, &h, &mut st, k as f64 * 0.01, &mut mat)
                .unwrap();
        }
        (st, imp.settings().iterations, imp.counters().iterations)
    };
    let (s0, it0, n0) = run(0);
    let (s1, it1, n1) = run(1);
    assert_eq!((it0, n0), (it1, n1), "settings and counted iterations");
    assert_eq!(it1, 1);
    assert!(n1 > 0);
    assert_eq!(s0.q, s1.q);
    assert_eq!(s0.v, s1.v);
}

/// `IterationMatrix::refresh` documents that a failed refresh leaves the previous factors, and
/// `ReachModel::prepare` relies on it: after a refresh at a non-finite state (an error), a step
/// gives the bits it gave with the matrix of the last good refresh.
#[test]
fn a_failed_refresh_keeps_the_previous_factors() {
    let m = paper20(HydroParams::default());
    let gait = Gait::paper_default(5);
    let h = vec![1.0; m.n_actuators()];
    let mut st = m.initial_state();
    let mut imp = ImplicitStepper::new(&m, ImplicitSettings::default());
    let mut mat = IterationMatrix::new(&m, 0.01, Scheme::Bathe);
    for k in 0..50 {
        imp.step_refreshing(&m, &gait, &h, &mut st, k as f64 * 0.01, &mut mat)
            .unwrap();
    }
    mat.refresh(&m, &gait, &h, &st, 0.5).unwrap();
    let mut before = st.clone();
    imp.step(&m, &gait, &h, &mut before, 0.5, &mat).unwrap();
    let mut bad = st.clone();
    bad.v[4] = f64::NAN;
    assert!(mat.refresh(&m, &gait, &h, &bad, 0.5).is_err());
    let mut after = st.clone();
    imp.step(&m, &gait, &h, &mut after, 0.5, &mat).unwrap();
    assert_eq!(before.q, after.q);
    assert_eq!(before.v, after.v);
}
