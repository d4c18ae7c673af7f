//! The implicit trajectory stepper (`assrsim::trajectory`) against the explicit reference and
//! the physics tests: its step count against the mesh, T2 in time (the third bending mode's
//! period), T5 momentum, T6 work balance, T8/T9 swimming, and the dry rod's bends at 40
//! elements.

use crate::common::{relative_rms, sample, stats};

use assrsim::{
    FishDesign, Gait, HydroParams, ImplicitTrajectory, Model, State, Stepper, TrajectorySettings,
};

fn paper(k: usize, hydro: HydroParams, damping: Option<f64>) -> Model {
    let mut d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(k);
    d.hydro = hydro;
    if let Some(b) = damping {
        d.structural_damping = b;
    }
    Model::new(&d).unwrap()
}

/// `duration` s of `gait` from `state`, by either integrator at the 0.01 s output step.
fn run(
    m: &Model,
    gait: &Gait,
    state: &mut State,
    duration: f64,
    implicit: bool,
    each: impl FnMut(&State, f64),
) -> Option<ImplicitTrajectory> {
    run_with(
        m,
        gait,
        state,
        duration,
        implicit.then(TrajectorySettings::default),
        each,
    )
}

/// [`run`] with the implicit trajectory's settings (`None`: explicit).
fn run_with(
    m: &Model,
    gait: &Gait,
    state: &mut State,
    duration: f64,
    settings: Option<TrajectorySettings>,
    mut each: impl FnMut(&State, f64),
) -> Option<ImplicitTrajectory> {
    let implicit = settings.is_some();
    let h = vec![1.0; m.n_actuators()];
    let mut tr = ImplicitTrajectory::new(m, 0.01, settings.unwrap_or_default());
    let mut ex = Stepper::new(m, 0.01);
    for k in 0..(duration / 0.01).round() as usize {
        let t = k as f64 * 0.01;
        if implicit {
            tr.step(m, gait, &h, state, t);
        } else {
            ex.step(m, gait, &h, state, t);
        }
        assert!(state.q.iter().chain(&state.v).all(|x| x.is_finite()));
        each(state, t + 0.01);
    }
    implicit.then_some(tr)
}

/// The lever's point: the explicit sub-steps grow as the square of the mesh, the implicit
/// steps not at all (they follow the third bending frequency, which converges), and the force
/// evaluations per output step, which set the cost with the linear banded solves, stay the
/// same. Work counts, not timings (the bench times it).
#[test]
fn implicit_steps_do_not_grow_with_the_mesh() {
    let mut rows = Vec::new();
    for k in [2usize, 4, 8] {
        let m = paper(k, HydroParams::default(), None);
        let mut st = m.initial_state();
        let tr = run(&m, &Gait::paper_default(5), &mut st, 2.0, true, |_, _| {}).unwrap();
        let c = *tr.counters();
        // each rebuild takes 19 force evaluations (`IterationMatrix::refresh`)
        let evals = (c.force_evals + 19 * c.refreshes) as f64 / c.steps as f64;
        let explicit = Stepper::new(&m, 0.01).substeps();
        println!(
            "{} elements: explicit {explicit} sub-steps, implicit {} steps, {evals:.2} force \
             evaluations per 0.01 s; {c:?}",
            m.n_elements(),
            tr.substeps()
        );
        assert_eq!(c.explicit_fallbacks, 0);
        rows.push((explicit, tr.substeps(), evals));
    }
    assert!(rows[2].0 >= 4 * rows[1].0, "explicit: {rows:?}");
    assert!(rows.iter().all(|r| r.1 == rows[0].1), "implicit: {rows:?}");
    // 1 + 2 x 2 evaluations per step, 3 steps, one rebuild per output step: 34; the retries
    // after a missed tolerance add some in water (measured 40 and 43 at 20 and 40 elements).
    // With the cost of an evaluation linear in the mesh, goal 2's "40 elements cost at most
    // 2.5 times what 20 cost" allows at most 1.25 times the evaluations.
    assert!(rows[2].2 <= 1.25 * rows[1].2, "{rows:?}");
    assert!(rows[1].2 <= 1.25 * rows[0].2, "{rows:?}");
}

/// T2 in time: free vibration of the dry, undamped 20- and 40-element rod in its third
/// bending mode (about 14 Hz, the mode that sets the implicit step) keeps the eigenfrequency's
/// period within T2's 0.5 %. Its amplitude falls by Bathe's numerical damping, stated here.
#[test]
fn third_mode_keeps_its_period_within_t2() {
    for k in [4usize, 8] {
        let m = paper(k, HydroParams::off(), Some(0.0));
        let rest = m.initial_state();
        let (freqs, shapes) = m.modes(&rest, false);
        let k3 = freqs.iter().position(|&f| f > 1.0).unwrap() + 2;
        let f3 = freqs[k3];
        let n = m.n_dof();
        let amp = 1e-4 / (0..n).map(|i| shapes[(i, k3)].abs()).fold(0.0, f64::max);
        let mut st = rest.clone();
        for i in 0..n {
            st.q[i] += amp * shapes[(i, k3)];
        }
        let zero_g = Gait {
            amplitude: vec![0.0; 5],
            ..Gait::paper_default(5)
        };
        // the mode's bend at the actuator where it is largest
        let a = (0..5)
            .max_by(|&i, &j| m.bend(&st, i).abs().total_cmp(&m.bend(&st, j).abs()))
            .unwrap();
        let mut s = Vec::new();
        let tr = run(&m, &zero_g, &mut st, 2.0, true, |x, t| {
            s.push((t, m.bend(x, a)))
        })
        .unwrap();
        let ups: Vec<f64> = s
            .windows(2)
            .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
            .map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1) / (w[1].1 - w[0].1))
            .collect();
        let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
        let first = s[..10].iter().fold(0.0f64, |x, y| x.max(y.1.abs()));
        let last = s[s.len() - 10..]
            .iter()
            .fold(0.0f64, |x, y| x.max(y.1.abs()));
        println!(
            "{} elements, mode 3 at {f3:.3} Hz, {} steps per 0.01 s: period error {:+.3} %, \
             amplitude after 2 s {:.3} of the first period's",
            m.n_elements(),
            tr.substeps(),
            100.0 * (period * f3 - 1.0),
            last / first
        );
        assert!((period * f3 - 1.0).abs() < 0.005);
        assert!(last > 0.5 * first, "the mode must not be damped away");
    }
}

/// T5: no water, internal torques only. Linear momentum and the centre of mass hold to
/// round-off as with the explicit stepper (`dynamics::t5_momentum_and_com_without_hydro`):
/// every update of the iteration keeps `Σ m a = 0` (see
/// `implicit::implicit_step_conserves_momentum_to_round_off`), and so does the linearised
/// guess, whose right-hand side is a force evaluation plus Jacobian products with
/// `1ᵀ M G = 0`. Angular momentum does not: the scheme's positions are not those of a
/// momentum-conserving integrator, so it drifts by the truncation error, and it must fall as
/// h² (second order) when the step is halved.
#[test]
fn trajectory_conserves_momentum() {
    let m = paper(4, HydroParams::off(), None);
    let mut lz = Vec::new();
    for substeps in [3usize, 6] {
        let mut st = m.initial_state();
        let c0 = m.center_of_mass(&st);
        let (mut pmax, mut cmax, mut lmax, mut bmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let settings = TrajectorySettings {
            substeps,
            ..TrajectorySettings::default()
        };
        run_with(
            &m,
            &Gait::paper_default(5),
            &mut st,
            2.0,
            Some(settings),
            |s, _| {
                let p = m.linear_momentum(s);
                let c = m.center_of_mass(s);
                pmax = pmax.max(p[0].hypot(p[1]));
                cmax = cmax.max((c[0] - c0[0]).hypot(c[1] - c0[1]));
                lmax = lmax.max(m.angular_momentum(s).abs());
                bmax = bmax.max(m.bend(s, 0).abs());
            },
        );
        println!(
            "trajectory T5, {substeps} steps per 0.01 s: max |P| {pmax:.2e} kg m/s, COM drift \
             {cmax:.2e} m, max |Lz| {lmax:.2e} kg m^2/s"
        );
        assert!(bmax > 0.1);
        assert!(pmax <= 1e-12);
        assert!(cmax <= 1e-12);
        lz.push(lmax);
    }
    assert!(
        lz[0] > 3.0 * lz[1],
        "angular momentum drift {lz:?} must fall as h^2"
    );
}

/// T6's work balance, `E(t) - E(0) = ∫ Σ u_k (ω_b - ω_a) dt`, on the elastic dry fish: the
/// numerical damping of the driven motion stays below T6's 1 % of the energy swing. The power
/// is integrated by the trapezoidal rule at the output step (its own error at 0.01 s on a 1 Hz
/// drive is about 1e-4 of the swing).
#[test]
fn trajectory_balances_the_driven_work() {
    let m = paper(4, HydroParams::off(), Some(0.0));
    let g = Gait::paper_default(5);
    let power = |st: &State, t: f64| -> f64 {
        (0..5)
            .map(|k| {
                let (a, b) = m.actuator_nodes(k);
                g.torque(k, t) * (m.node_kinematics(st, b).omega - m.node_kinematics(st, a).omega)
            })
            .sum()
    };
    let mut st = m.initial_state();
    let e0 = m.kinetic_energy(&st) + m.strain_energy(&st);
    let (mut work, mut p_prev, mut worst, mut e_max) = (0.0, power(&st, 0.0), 0.0f64, 0.0f64);
    run(&m, &g, &mut st, 2.0, true, |s, t| {
        let p = power(s, t);
        work += 0.5 * 0.01 * (p + p_prev);
        p_prev = p;
        let e = m.kinetic_energy(s) + m.strain_energy(s) - e0;
        e_max = e_max.max(e.abs());
        worst = worst.max((e - work).abs());
    });
    println!(
        "trajectory T6 driven: max |dE - W| = {worst:.3e} J of max |dE| = {e_max:.3} J ({:.2e})",
        worst / e_max
    );
    assert!(e_max > 0.1);
    assert!(worst < 0.01 * e_max);
}

/// T8/T9 in water on the default gait, 20 elements: the implicit trajectory swims at the
/// explicit reference's speed (T9's 1 %) with its bend amplitudes (1 %), head-first.
#[test]
fn trajectory_swims_like_the_explicit_reference() {
    let m = paper(4, HydroParams::default(), None);
    let g = Gait::paper_default(5);
    let mut out = [Vec::new(), Vec::new()];
    for (i, implicit) in [false, true].into_iter().enumerate() {
        let mut st = m.initial_state();
        out[i].push(sample(&m, &st, 0.0));
        let tr = run(&m, &g, &mut st, 10.0, implicit, |s, t| {
            out[i].push(sample(&m, s, t))
        });
        if let Some(tr) = tr {
            assert_eq!(tr.counters().explicit_fallbacks, 0);
        }
    }
    let (e, i) = (stats(&out[0], 6.0), stats(&out[1], 6.0));
    println!(
        "T9 implicit trajectory: U {:.5} m/s against explicit {:.5} ({:+.3} %), bend amplitudes \
         {:?} against {:?}",
        i.speed,
        e.speed,
        100.0 * (i.speed / e.speed - 1.0),
        i.bend_amp,
        e.bend_amp
    );
    assert!(out[1].last().unwrap().com[0] > 0.5, "head-first");
    assert!((i.speed / e.speed - 1.0).abs() < 0.01);
    for (a, b) in i.bend_amp.iter().zip(&e.bend_amp) {
        assert!((a / b - 1.0).abs() < 0.01, "bend amplitude {a} against {b}");
    }
}

/// The dry rod of the PyElastica comparison at 40 elements (where the implicit trajectory is
/// the cheaper one): over 10 s of the linear gait its bends follow the explicit run's to 1 % of
/// their RMS (measured 0.3 % at 10 to 80 elements, the time discretisation of the 1 Hz
/// response at h = 3.3 ms).
#[test]
fn dry_rod_at_40_elements_follows_the_explicit_bends() {
    let m = paper(8, HydroParams::off(), None);
    let g = Gait::preset("linear", m.design()).unwrap();
    let mut traces = [Vec::new(), Vec::new()];
    for (i, implicit) in [false, true].into_iter().enumerate() {
        let mut st = m.initial_state();
        run(&m, &g, &mut st, 10.0, implicit, |s, _| {
            traces[i].extend((0..5).map(|a| m.bend(s, a)))
        });
    }
    let rel = relative_rms(&traces[1], &traces[0]);
    println!("dry rod, 40 elements: bends differ by {rel:.2e} of their RMS");
    assert!(rel < 0.01);
}

/// T6's released arc on the elastic dry fish (`dynamics::t6_energy_released_arc_and_drag_dissipation`):
/// a uniform bend let go excites every mode. The explicit run keeps the energy within 0.5 %;
/// Bathe's L-stable step removes the energy of the modes above the step's resolution and
/// keeps that of the resolved ones. So this is where the implicit trajectory fails T6, and
/// the test bounds the loss by physics: the energy never rises above E0 (no spurious
/// growth), and what is left after 2 s is at least the arc's linearised energy in its first
/// three bending modes (those the step is chosen for), less their own 2 % numerical damping
/// (`third_mode_keeps_its_period_within_t2`: amplitude 0.983 after 2 s).
#[test]
fn released_arc_keeps_the_energy_of_the_resolved_modes() {
    let m = paper(4, HydroParams::off(), Some(0.0));
    let rest = m.initial_state();
    let mut st = m.arc_state(0.5);
    let e0 = m.kinetic_energy(&st) + m.strain_energy(&st);
    // the arc's modal energies, linearised about rest (the arc is centred on the rest frame)
    let (freqs, shapes) = m.modes(&rest, false);
    let mass = m.mass_matrix(&rest, false);
    let n = m.n_dof();
    let dq: Vec<f64> = (0..n).map(|i| st.q[i] - rest.q[i]).collect();
    let first = freqs.iter().position(|&f| f > 1.0).unwrap();
    let mut e_res = 0.0;
    for k in first..first + 3 {
        let c: f64 = (0..n)
            .map(|i| shapes[(i, k)] * (0..n).map(|j| mass[(i, j)] * dq[j]).sum::<f64>())
            .sum();
        let w = 2.0 * std::f64::consts::PI * freqs[k];
        e_res += 0.5 * w * w * c * c;
    }
    let g = Gait {
        amplitude: vec![0.0; 5],
        ..Gait::paper_default(5)
    };
    let mut es = Vec::new();
    run(&m, &g, &mut st, 2.0, true, |s, _| {
        es.push(m.kinetic_energy(s) + m.strain_energy(s))
    });
    let top = es.iter().fold(0.0f64, |a, &e| a.max(e));
    println!(
        "released arc: modes 1-3 hold {:.4} of E0 (linearised); E/E0 at 0.1 s {:.4}, 1 s {:.4}, \
         2 s {:.4}; largest E/E0 {:.6}",
        e_res / e0,
        es[9] / e0,
        es[99] / e0,
        es[199] / e0,
        top / e0
    );
    assert!(top <= e0 * (1.0 + 1e-3));
    assert!(
        es[199] >= 0.983f64.powi(2) * e_res,
        "the resolved modes lost energy"
    );
}

/// The lab fish, whose stiff segments are rigid bodies (the band then joins a rigid body to
/// its neighbours' nodes), and the corrected end mass, which couples an end node's translation
/// and rotation: 10 s in water on the linear gait follow the explicit run, the bends to 1 %
/// of their RMS, with no step left to the explicit fallback.
#[test]
fn rigid_segments_and_corrected_ends_follow_the_explicit_run() {
    for (preset, k, end_mass) in [
        ("ucsd-3", 2, assrsim::EndMass::Lumped),
        ("paper-sim-5", 2, assrsim::EndMass::Corrected),
    ] {
        let d = FishDesign::preset(preset)
            .unwrap()
            .with_elements_per_segment(k);
        let opts = assrsim::ModelOptions {
            end_mass,
            ..assrsim::ModelOptions::default()
        };
        let m = Model::with_options(&d, opts).unwrap();
        let g = Gait::preset("linear", &d).unwrap();
        let na = m.n_actuators();
        let mut traces = [Vec::new(), Vec::new()];
        let mut fallbacks = 0;
        for (i, implicit) in [false, true].into_iter().enumerate() {
            let mut st = m.initial_state();
            let tr = run(&m, &g, &mut st, 10.0, implicit, |s, _| {
                traces[i].extend((0..na).map(|a| m.bend(s, a)))
            });
            if let Some(tr) = tr {
                let c = tr.counters();
                fallbacks = c.explicit_fallbacks;
                // the default rebuilds once per output step, and again before each retry
                assert_eq!(c.refreshes, c.steps + c.retries, "{c:?}");
                println!(
                    "{preset} {end_mass:?}: {} steps per 0.01 s, {:?}",
                    tr.substeps(),
                    tr.counters()
                );
            }
        }
        let rel = relative_rms(&traces[1], &traces[0]);
        println!("{preset} {end_mass:?}: bends differ by {rel:.2e} of their RMS");
        assert!(rel < 0.01, "{preset}: {rel:e}");
        assert_eq!(fallbacks, 0, "{preset}");
    }
}

/// `ImplicitTrajectory::try_new` refuses what no step count or tolerance can serve, naming the
/// field, and takes 0 iterations as 1 (as `ImplicitStepper::new` documents).
#[test]
fn bad_settings_are_refused_by_name() {
    let m = paper(1, HydroParams::off(), None);
    let base = TrajectorySettings::default();
    // the defaults as `TrajectorySettings::default` documents them
    assert_eq!(
        (base.substeps, base.period_error, base.refresh_every),
        (0, 0.005, 0)
    );
    assert_eq!(base.implicit.scheme, assrsim::Scheme::Bathe);
    assert_eq!(
        (base.implicit.iterations, base.implicit.fail_tol),
        (2, 1e-3)
    );
    let mut cases: Vec<(&str, f64, TrajectorySettings)> = Vec::new();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        cases.push(("dt", bad, base));
        cases.push((
            "period_error",
            0.01,
            TrajectorySettings {
                period_error: bad,
                ..base
            },
        ));
        let mut s = base;
        s.implicit.fail_tol = bad;
        cases.push(("fail_tol", 0.01, s));
    }
    for (field, dt, s) in cases {
        let e = ImplicitTrajectory::try_new(&m, dt, s)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(field), "{field}: {e}");
    }
    // a fixed step count needs no period error
    let fixed = TrajectorySettings {
        substeps: 4,
        period_error: f64::NAN,
        ..base
    };
    assert_eq!(
        ImplicitTrajectory::try_new(&m, 0.01, fixed)
            .unwrap()
            .substeps(),
        4
    );
    let mut zero = base;
    zero.implicit.iterations = 0;
    let mut one = base;
    one.implicit.iterations = 1;
    let (mut a, mut b) = (m.initial_state(), m.initial_state());
    let g = Gait::paper_default(5);
    let h = [1.0; 5];
    let (mut ta, mut tb) = (
        ImplicitTrajectory::new(&m, 0.01, zero),
        ImplicitTrajectory::new(&m, 0.01, one),
    );
    for k in 0..20 {
        ta.step(&m, &g, &h, &mut a, k as f64 * 0.01);
        tb.step(&m, &g, &h, &mut b, k as f64 * 0.01);
    }
    assert_eq!(a.q, b.q);
    assert_eq!(ta.counters(), tb.counters());
}
