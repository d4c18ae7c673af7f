//! Dynamic checks on the paper fish: T5 momentum, T6 energy, T7 symmetry, T8 plausibility,
//! T9 sub-step convergence, turning, braking, actuator failure.

use crate::common;

use std::f64::consts::PI;

use assrsim::{FishDesign, Gait, HydroParams, Model, Stepper};
use common::{run_with, stats, swim, turn};

fn paper(hydro: HydroParams) -> Model {
    let mut d = FishDesign::preset("paper-sim-5").unwrap();
    d.hydro = hydro;
    Model::new(&d).unwrap()
}

/// The purely elastic fish (no structural damping), for the energy-conservation checks.
fn elastic(hydro: HydroParams) -> Model {
    let mut d = FishDesign::preset("paper-sim-5").unwrap();
    d.hydro = hydro;
    d.structural_damping = 0.0;
    Model::new(&d).unwrap()
}

fn check_momentum(m: &Model, gait: &Gait, label: &str) {
    let h = vec![1.0; m.n_actuators()];
    let mut st = m.initial_state();
    let c0 = m.center_of_mass(&st);
    let mut sp = Stepper::new(m, 0.01);
    let (mut pmax, mut cmax, mut lmax, mut bmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut b = vec![0.0; m.n_actuators()];
    for k in 0..200 {
        sp.step(m, gait, &h, &mut st, k as f64 * 0.01);
        let p = m.linear_momentum(&st);
        let c = m.center_of_mass(&st);
        pmax = pmax.max(p[0].hypot(p[1]));
        cmax = cmax.max((c[0] - c0[0]).hypot(c[1] - c0[1]));
        lmax = lmax.max(m.angular_momentum(&st).abs());
        m.bends(&st, &mut b);
        bmax = bmax.max(b.iter().fold(0.0f64, |a, x| a.max(x.abs())));
    }
    println!(
        "T5 {label}: max |P| {pmax:.2e} kg m/s, max COM drift {cmax:.2e} m, max |Lz| {lmax:.2e}, max bend {bmax:.3} rad"
    );
    assert!(bmax > 0.1, "the fish must actually bend");
    assert!(pmax <= 1e-12);
    assert!(cmax <= 1e-12);
    assert!(lmax <= 1e-12);
}

#[test]
fn t5_momentum_and_com_without_hydro() {
    let m = paper(HydroParams::off());
    check_momentum(&m, &Gait::paper_default(5), "paper-sim-5");
    // the rigid-body reduction must conserve them too
    let mut d = FishDesign::preset("ucsd-3").unwrap();
    d.hydro = HydroParams::off();
    let m = Model::new(&d).unwrap();
    assert_eq!(m.n_rigid_groups(), 4);
    let g = Gait::preset("linear", &d).unwrap();
    check_momentum(&m, &g, "ucsd-3 (rigid reduction)");
}

#[test]
fn t6_energy_released_arc_and_drag_dissipation() {
    let m = elastic(HydroParams::off());
    let st0 = m.arc_state(0.5);
    let e0 = m.kinetic_energy(&st0) + m.strain_energy(&st0);
    println!("T6 arc E0 = {e0:.5} J (EI k^2 L/2 = 0.61359)");
    assert!((e0 / 0.613592 - 1.0).abs() < 1e-3);
    let g = Gait {
        amplitude: vec![0.0; 5],
        ..Gait::paper_default(5)
    };
    let h = [1.0; 5];
    for n_sub in [40usize, Stepper::new(&m, 0.01).substeps()] {
        let mut st = st0.clone();
        let mut sp = Stepper::with_substeps(&m, 0.01, n_sub);
        let mut worst: f64 = 0.0;
        let mut min_u: f64 = f64::MAX;
        for k in 0..200 {
            sp.step(&m, &g, &h, &mut st, k as f64 * 0.01);
            let e = m.kinetic_energy(&st) + m.strain_energy(&st);
            worst = worst.max((e / e0 - 1.0).abs());
            min_u = min_u.min(m.strain_energy(&st));
        }
        println!(
            "T6 h = {:.3e} s: max |E/E0 - 1| over 2 s = {worst:.2e} (min strain energy {min_u:.3} J)",
            0.01 / n_sub as f64
        );
        assert!(min_u < 0.5 * e0, "the arc must actually oscillate");
        assert!(worst < 5e-3);
    }
    // drag only (no added mass, no Lighthill): energy non-increasing up to the Verlet
    // fluctuation bound measured above (0.5 %), and clearly dissipated
    let hydro = HydroParams {
        added_mass: false,
        lighthill_slice: false,
        lighthill_tail: false,
        ..HydroParams::default()
    };
    let m = paper(hydro);
    let mut st = st0.clone();
    let mut sp = Stepper::new(&m, 0.01);
    let mut run_min = e0;
    let mut worst_rise: f64 = 0.0;
    for k in 0..200 {
        sp.step(&m, &g, &h, &mut st, k as f64 * 0.01);
        let e = m.kinetic_energy(&st) + m.strain_energy(&st);
        worst_rise = worst_rise.max((e - run_min) / e0);
        run_min = run_min.min(e);
    }
    let e_end = m.kinetic_energy(&st) + m.strain_energy(&st);
    println!(
        "T6 drag only: E(2 s)/E0 = {:.4}, worst rise above the running minimum {worst_rise:.2e} E0",
        e_end / e0
    );
    assert!(worst_rise < 5e-3);
    assert!(e_end < 0.9 * e0);
}

#[test]
fn t6_driven_work_balance_without_hydro() {
    // E(t) - E(0) = int sum_k u_k (omega_b - omega_a) dt (no hydrodynamics)
    let m = elastic(HydroParams::off());
    let g = Gait::paper_default(5);
    let h = [1.0; 5];
    let dt = 0.0005;
    let mut sp = Stepper::new(&m, dt);
    let mut st = m.initial_state();
    let power = |st: &assrsim::State, t: f64| -> f64 {
        (0..5)
            .map(|k| {
                let (a, b) = m.actuator_nodes(k);
                g.torque(k, t) * (m.node_kinematics(st, b).omega - m.node_kinematics(st, a).omega)
            })
            .sum()
    };
    let e0 = m.kinetic_energy(&st) + m.strain_energy(&st);
    let mut work = 0.0;
    let mut p_prev = power(&st, 0.0);
    let mut worst: f64 = 0.0;
    let mut e_max: f64 = 0.0;
    let n = (2.0 / dt) as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        sp.step(&m, &g, &h, &mut st, t);
        let p = power(&st, t + dt);
        work += 0.5 * dt * (p + p_prev);
        p_prev = p;
        let e = m.kinetic_energy(&st) + m.strain_energy(&st) - e0;
        e_max = e_max.max(e.abs());
        worst = worst.max((e - work).abs());
    }
    println!(
        "T6 driven: max |dE - W| = {worst:.3e} J against max |dE| = {e_max:.3} J ({:.2e} relative)",
        worst / e_max
    );
    assert!(e_max > 0.1);
    assert!(worst < 0.01 * e_max);
}

#[test]
fn t7_symmetry_without_lighthill() {
    let m = paper(HydroParams::morison_only());
    let h = [1.0; 5];
    let g = Gait::paper_default(5);
    let fwd = stats(&swim(&m, &g, &h, 10.0, None), 6.0);
    let rev_g = Gait {
        phase: g.phase.iter().map(|p| -p).collect(),
        ..g.clone()
    };
    let rev = stats(&swim(&m, &rev_g, &h, 10.0, None), 6.0);
    println!(
        "T7 Morison-only: forward ux {:.4} m/s, reversed wave ux {:.4} m/s",
        fwd.ux, rev.ux
    );
    assert!(fwd.ux > 0.0 && rev.ux < 0.0);
    assert!((rev.ux + fwd.ux).abs() < 0.05 * fwd.ux.abs());
    let zero_g = Gait {
        phase: vec![0.0; 5],
        ..g.clone()
    };
    let zero = stats(&swim(&m, &zero_g, &h, 10.0, None), 6.0);
    println!("T7 zero phase lag: U = {:.5} L/s", zero.speed);
    assert!(zero.speed < 0.01);
    let neg_g = Gait {
        amplitude: g.amplitude.iter().map(|a| -a).collect(),
        ..g.clone()
    };
    let a = swim(&m, &g, &h, 5.0, None);
    let b = swim(&m, &neg_g, &h, 5.0, None);
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(&b) {
        worst = worst
            .max((x.com[0] - y.com[0]).abs())
            .max((x.com[1] + y.com[1]).abs());
        worst = worst
            .max((x.tail[0] - y.tail[0]).abs())
            .max((x.tail[1] + y.tail[1]).abs());
    }
    println!("T7 A -> -A mirror: max deviation {worst:.2e} m");
    assert!(worst < 1e-8);
}

#[test]
fn t8_default_gait_plausibility() {
    let m = paper(HydroParams::default());
    let g = Gait::paper_default(5);
    let s = swim(&m, &g, &[1.0; 5], 10.0, None);
    let st = stats(&s, 6.0);
    let l = m.length();
    let f = g.c_w * g.omega / (2.0 * PI);
    let strouhal = f * st.tail_app / st.speed;
    let heading_deg = st.direction.to_degrees();
    println!(
        "T8 default gait: U = {:.4} L/s, heading {heading_deg:.1} deg, St = {strouhal:.3}, tail A_pp/L = {:.4}, bend amplitudes {:?}",
        st.speed / l,
        st.tail_app / l,
        st.bend_amp
    );
    let last = s.last().unwrap();
    assert!(last.com[0] > 0.5, "the fish swims head-first (+x)");
    assert!(heading_deg.abs() < 20.0);
    assert!((0.1..=1.0).contains(&(st.speed / l)));
    assert!((0.2..=0.6).contains(&strouhal));
    assert!((0.05..=0.25).contains(&(st.tail_app / l)));
    for a in &st.bend_amp {
        assert!((0.2..=0.5).contains(a), "bend amplitude {a}");
    }
}

#[test]
fn t9_substep_convergence() {
    let m = paper(HydroParams::default());
    let g = Gait::paper_default(5);
    let n = Stepper::new(&m, 0.01).substeps();
    let a = stats(&swim(&m, &g, &[1.0; 5], 10.0, Some(n)), 6.0);
    let b = stats(&swim(&m, &g, &[1.0; 5], 10.0, Some(2 * n)), 6.0);
    let rel = (a.speed / b.speed - 1.0).abs();
    println!(
        "T9: U({n} sub-steps) = {:.6} m/s, U({} sub-steps) = {:.6} m/s, rel diff {rel:.2e}",
        a.speed,
        2 * n,
        b.speed
    );
    assert!(rel < 0.01);
}

#[test]
fn turning_gaits_turn_toward_the_sign_of_c_o() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let h = [1.0; 5];
    let mut radius = Vec::new();
    for (name, sign) in [("turn-low", 1.0), ("turn-high", 1.0)] {
        let g = Gait::preset(name, &d).unwrap();
        let s = swim(&m, &g, &h, 10.0, None);
        let (ang, path) = turn(&s, 2.0, 1.0);
        let r = path / ang.abs();
        println!(
            "{name}: C_O = {}, turned {:.3} rad over 8 s, path {path:.3} m, radius {r:.3} m",
            g.c_o, ang
        );
        assert!(
            ang * sign * g.c_o.signum() > 0.2,
            "{name} must turn toward the sign of C_O"
        );
        radius.push(r);
        // mirror: negative C_O turns the other way
        let g_neg = Gait {
            c_o: -g.c_o,
            ..g.clone()
        };
        let (ang_n, _) = turn(&swim(&m, &g_neg, &h, 10.0, None), 2.0, 1.0);
        assert!(ang_n < -0.2, "{name} with C_O < 0 must turn right: {ang_n}");
    }
    let (g_lin, lin) = {
        let g = Gait::preset("linear", &d).unwrap();
        let s = swim(&m, &g, &h, 10.0, None);
        (g, turn(&s, 2.0, 1.0))
    };
    println!("linear: C_O = {}, turned {:.3} rad", g_lin.c_o, lin.0);
    assert!(
        radius[1] < radius[0],
        "turn-high must turn tighter: {radius:?}"
    );
}

/// Forward speed (along the pre-switch swimming direction) over 8..10 s after switching at 6 s
/// to `braking` (true) or continuing the linear gait (false); also the speed over 4..6 s.
fn braking_run(hydro: HydroParams) -> (f64, f64, f64) {
    let mut d = FishDesign::preset("paper-sim-5").unwrap();
    d.hydro = hydro;
    let m = Model::new(&d).unwrap();
    let h = [1.0; 5];
    let g = Gait::preset("linear", &d).unwrap();
    let brake = g.braking();
    let mut sp = Stepper::new(&m, 0.01);
    let mut st = m.initial_state();
    let pre = run_with(&m, &mut sp, &mut st, 0.0, 6.0, |_| g.clone(), &h);
    let s0 = stats(&pre, 4.0);
    let (ex, ey) = (s0.direction.cos(), s0.direction.sin());
    let mut st_b = st.clone();
    let mut sp_b = sp.clone();
    let cont = run_with(&m, &mut sp, &mut st, 6.0, 4.0, |_| g.clone(), &h);
    let brk = run_with(&m, &mut sp_b, &mut st_b, 6.0, 4.0, |_| brake.clone(), &h);
    let fwd = |s: &[common::Sample], t0: f64, t1: f64| {
        let a = s.iter().find(|x| x.t >= t0 - 1e-9).unwrap();
        let b = s.iter().find(|x| x.t >= t1 - 1e-9).unwrap();
        ((b.com[0] - a.com[0]) * ex + (b.com[1] - a.com[1]) * ey) / (t1 - t0)
    };
    (
        fwd(&pre, 4.0, 6.0),
        fwd(&cont, 8.0, 10.0),
        fwd(&brk, 8.0, 10.0),
    )
}

#[test]
fn braking_slows_the_fish() {
    // Resistive (Morison) hydrodynamics: the reversed wave pushes backwards, the fish slows and
    // reverses.
    let (before, cont, brake) = braking_run(HydroParams::morison_only());
    println!(
        "braking, Morison-only: speed before {before:.4} m/s; over 8..10 s: linear {cont:.4}, braking {brake:.4}"
    );
    assert!(brake < 0.5 * cont);
    assert!(brake < 0.5 * before);
    // Full model (documented finding, not a pass/fail criterion of this test): the Lighthill
    // tail thrust 1/2 m_a w^2 does not depend on the direction of the body wave, so the
    // reversed wave does not brake there (docs/design/model.md section 3: even a standing wave swims).
    let (before, cont, brake) = braking_run(HydroParams::default());
    println!(
        "braking, full model: speed before {before:.4} m/s; over 8..10 s: linear {cont:.4}, braking {brake:.4}"
    );
    let tail_off = HydroParams {
        lighthill_tail: false,
        ..HydroParams::default()
    };
    let (before, cont, brake) = braking_run(tail_off);
    println!(
        "braking, full model without the tail term: speed before {before:.4} m/s; over 8..10 s: linear {cont:.4}, braking {brake:.4}"
    );
}

#[test]
fn failed_actuator_loses_its_bend() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let g = Gait::preset("linear", &d).unwrap();
    let healthy = stats(&swim(&m, &g, &[1.0; 5], 8.0, None), 4.0);
    for k in 0..5 {
        let mut h = [1.0; 5];
        h[k] = 0.0;
        let failed = stats(&swim(&m, &g, &h, 8.0, None), 4.0);
        let ratio = failed.bend_amp[k] / healthy.bend_amp[k];
        println!(
            "A{} failed: bend amplitude {:.4} rad vs healthy {:.4} rad (ratio {ratio:.3})",
            k + 1,
            failed.bend_amp[k],
            healthy.bend_amp[k]
        );
        assert!(
            ratio <= 0.2,
            "A{} keeps {ratio} of its bend amplitude",
            k + 1
        );
    }
}

#[test]
fn structural_damping_dissipates_and_conserves_momentum() {
    // Released arc in vacuum with Kelvin-Voigt damping: the energy never rises (beyond the
    // Verlet fluctuation bound of T6), is dissipated at least as fast as the fundamental mode
    // alone would lose it (rate beta*omega_1^2; higher modes decay faster), and the damping
    // forces, being internal, leave linear and angular momentum at zero.
    let m = paper(HydroParams::off());
    let beta = m.structural_damping();
    assert!(beta > 0.0, "the presets are viscoelastic");
    let omega1 = 2.0 * PI * 2.7518; // dry lumped f1 (T2)
    let g = Gait::paper_default(5);
    let h = [0.0; 5];
    let st0 = m.arc_state(0.5);
    let e0 = m.kinetic_energy(&st0) + m.strain_energy(&st0);
    let mut st = st0.clone();
    let mut sp = Stepper::new(&m, 0.01);
    let (mut run_min, mut worst_rise, mut pmax, mut lmax) = (e0, 0.0f64, 0.0f64, 0.0f64);
    for k in 0..200 {
        sp.step(&m, &g, &h, &mut st, k as f64 * 0.01);
        let e = m.kinetic_energy(&st) + m.strain_energy(&st);
        worst_rise = worst_rise.max((e - run_min) / e0);
        run_min = run_min.min(e);
        let p = m.linear_momentum(&st);
        pmax = pmax.max(p[0].hypot(p[1]));
        lmax = lmax.max(m.angular_momentum(&st).abs());
    }
    let e_end = m.kinetic_energy(&st) + m.strain_energy(&st);
    let bound = (-beta * omega1 * omega1 * 2.0).exp();
    println!(
        "damping beta = {beta:e} s: E(2 s)/E0 = {:.4} (fundamental-only bound {bound:.4}), worst rise {worst_rise:.2e}, |P| {pmax:.1e}, |Lz| {lmax:.1e}",
        e_end / e0
    );
    assert!(worst_rise < 5e-3);
    assert!(e_end / e0 < bound + 5e-3);
    assert!(pmax <= 1e-12 && lmax <= 1e-12);
}
