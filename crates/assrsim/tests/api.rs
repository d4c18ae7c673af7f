//! API behaviour: validation errors, serde, presets, gait law, health schedules, sensors,
//! stepping determinism.

use assrsim::{
    CrossSection, DesignError, FishDesign, Gait, GaitError, HealthEvent, HealthSchedule, Model,
    Sensor, SensorKind, SensorNoise, Stepper, Waveform,
};

#[test]
fn bad_designs_give_typed_errors_naming_the_field() {
    let good = FishDesign::preset("paper-sim-5").unwrap();
    assert!(good.validate().is_ok());
    let mut d = good.clone();
    d.segments[2].length = -0.1;
    let e = d.validate().unwrap_err();
    assert!(matches!(&e, DesignError::InvalidValue { field, .. } if field == "segments[2].length"));
    assert!(
        e.to_string().contains("segments[2].length") && e.to_string().contains("-0.1"),
        "{e}"
    );
    let mut d = good.clone();
    d.segments[1].elements = 0;
    assert!(
        d.validate()
            .unwrap_err()
            .to_string()
            .contains("segments[1].elements")
    );
    let mut d = good.clone();
    d.segments[4].youngs_modulus = f64::NAN;
    assert!(
        d.validate()
            .unwrap_err()
            .to_string()
            .contains("segments[4].youngs_modulus")
    );
    let mut d = good.clone();
    d.segments[0].density = 0.0;
    assert!(
        d.validate()
            .unwrap_err()
            .to_string()
            .contains("segments[0].density")
    );
    // Outside the physical range of densities (1e-300 failed later as `omega_max = 0`); at
    // its ends, accepted.
    let (lo, hi) = assrsim::DENSITY_RANGE;
    for (v, ok) in [
        (1e-300, false),
        (lo * 0.99, false),
        (lo, true),
        (hi, true),
        (hi * 1.01, false),
    ] {
        let mut d = good.clone();
        d.segments[2].density = v;
        match d.validate() {
            Ok(()) => assert!(ok, "density {v} accepted"),
            Err(e) => {
                assert!(!ok, "density {v}: {e}");
                assert!(
                    matches!(&e, DesignError::InvalidValue { field, .. } if field == "segments[2].density"),
                    "{e}"
                );
                assert!(e.to_string().contains("kg/m^3"), "{e}");
            }
        }
    }
    // A modulus below any gel's (1e-300 ran as a limp actuator, sweep 13); at the bound, accepted.
    for (v, ok) in [
        (1e-300, false),
        (assrsim::MIN_YOUNGS_MODULUS * 0.99, false),
        (assrsim::MIN_YOUNGS_MODULUS, true),
    ] {
        let mut d = good.clone();
        d.segments[1].youngs_modulus = v;
        match d.validate() {
            Ok(()) => assert!(ok, "youngs_modulus {v} accepted"),
            Err(e) => {
                assert!(!ok, "youngs_modulus {v}: {e}");
                assert!(
                    matches!(&e, DesignError::InvalidValue { field, .. } if field == "segments[1].youngs_modulus"),
                    "{e}"
                );
                assert!(e.to_string().contains("must be at least 1 Pa"), "{e}");
            }
        }
    }
    let mut d = good.clone();
    d.segments[3].section = CrossSection::Ellipse {
        height: 0.05,
        width: -1.0,
    };
    assert!(
        d.validate()
            .unwrap_err()
            .to_string()
            .contains("segments[3].section.width")
    );
    let mut d = good.clone();
    d.hydro.c_d = -1.0;
    assert!(d.validate().unwrap_err().to_string().contains("hydro.c_d"));
    // Above the physical ceilings (1e300 blew the truth up at run time); at them, accepted.
    for (set, field) in [
        (
            (|h: &mut assrsim::HydroParams, v| h.water_density = v) as fn(&mut _, f64),
            "hydro.water_density",
        ),
        (|h, v| h.c_d = v, "hydro.c_d"),
        (|h, v| h.c_f = v, "hydro.c_f"),
        (|h, v| h.c_a = v, "hydro.c_a"),
    ] {
        let max = if field == "hydro.water_density" {
            assrsim::MAX_WATER_DENSITY
        } else {
            assrsim::MAX_HYDRO_COEFFICIENT
        };
        let mut d = good.clone();
        set(&mut d.hydro, max);
        assert!(d.validate().is_ok(), "{field} = {max}");
        set(&mut d.hydro, max * 1.01);
        let e = d.validate().unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("at most"), "{e}");
    }
    let mut d = good.clone();
    d.structural_damping = assrsim::MAX_STRUCTURAL_DAMPING;
    assert!(d.validate().is_ok());
    d.structural_damping = assrsim::MAX_STRUCTURAL_DAMPING * 1.01;
    let e = d.validate().unwrap_err().to_string();
    assert!(
        e.contains("structural_damping") && e.contains("at most"),
        "{e}"
    );
    let mut d = good.clone();
    for s in &mut d.segments {
        s.kind = assrsim::SegmentKind::Connection;
    }
    assert_eq!(d.validate().unwrap_err(), DesignError::NoActuator);
    assert!(Model::new(&d).is_err());
    let mut d = good.clone();
    d.segments.clear();
    assert_eq!(Model::new(&d).unwrap_err(), DesignError::NoSegments);
    let e = FishDesign::preset("nope").unwrap_err();
    assert!(e.to_string().contains("nope") && e.to_string().contains("paper-sim-5"));
}

#[test]
fn designs_round_trip_through_toml_and_reject_unknown_keys() {
    for name in FishDesign::preset_names() {
        let d = FishDesign::preset(name).unwrap();
        let s = toml::to_string(&d).unwrap();
        let back: FishDesign = toml::from_str(&s).unwrap();
        assert_eq!(back, d);
    }
    let text = r#"
name = "mini"
[[segments]]
kind = "actuator"
length = 0.2
elements = 2
youngs_modulus = 1e6
density = 1000.0
section = { shape = "circle", diameter = 0.1 }
"#;
    let d: FishDesign = toml::from_str(text).unwrap();
    assert!(d.hydro.lighthill_tail && d.hydro.c_d == 1.0);
    assert!(Model::new(&d).is_ok());
    let bad = text.replace("density = 1000.0", "density = 1000.0\ncolour = \"red\"");
    let err = toml::from_str::<FishDesign>(&bad).unwrap_err().to_string();
    assert!(err.contains("colour"), "{err}");
    let g = Gait::paper_default(5);
    let back: Gait = toml::from_str(&toml::to_string(&g).unwrap()).unwrap();
    assert_eq!(back, g);
    assert!(toml::from_str::<Gait>("c_a = 1.0\nbogus = 2").is_err());
}

#[test]
fn presets_and_sizes() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    assert_eq!(d.n_actuators(), 5);
    assert!((d.length() - 1.0).abs() < 1e-12);
    let m = Model::new(&d).unwrap();
    assert_eq!((m.n_nodes(), m.n_dof(), m.state_len()), (21, 63, 126));
    assert_eq!(m.actuator_nodes(0), (0, 4));
    assert_eq!(m.actuator_nodes(4), (16, 20));
    assert!((m.total_mass() - 7.853981633974483).abs() < 1e-9);
    let m1 = Model::new(&d.clone().with_elements_per_segment(1)).unwrap();
    assert_eq!(m1.n_dof(), 18);
    let u = FishDesign::preset("ucsd-3").unwrap();
    assert_eq!(u.n_actuators(), 3);
    assert!((u.length() - 0.506).abs() < 1e-12);
    let mu = Model::new(&u).unwrap();
    assert_eq!(mu.n_nodes(), 29);
    let mu1 = Model::new(&u.with_elements_per_segment(1)).unwrap();
    assert_eq!(
        mu1.n_dof(),
        12,
        "docs/design/model.md section 7: 12 DOF with rigid reduction"
    );
    // initial state: straight, head at origin, facing +x
    let st = m.initial_state();
    assert_eq!(m.head_position(&st), [0.0, 0.0]);
    assert!((m.tail_position(&st)[0] + 1.0).abs() < 1e-12);
    assert_eq!(m.heading(&st), 0.0);
    let stu = mu.initial_state();
    assert!(
        mu.head_position(&stu)[0].abs() < 1e-12
            && (mu.tail_position(&stu)[0] + 0.506).abs() < 1e-12
    );
    // stepper sub-step rule
    let sp = Stepper::new(&m, 0.01);
    assert_eq!(sp.substeps(), (0.01 / m.stable_substep()).ceil() as usize);
    assert!(sp.substep() <= m.stable_substep());
    assert!(Stepper::try_new(&m, -1.0).is_err());
}

#[test]
fn gait_law_presets_and_braking() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let g = Gait::paper_default(5);
    assert_eq!(g.amplitude, vec![7.36; 5]);
    assert!((g.phase[1] + 2.0 * std::f64::consts::PI / 5.0).abs() < 1e-15);
    // ramp: zero at t = 0, half at 0.25 s, full after 0.5 s
    assert_eq!(g.torque(0, 0.0), 0.0);
    let t = 0.8;
    let expect = 7.36 * (g.omega * t + g.phase[2]).sin();
    assert!((g.torque(2, t) - expect).abs() < 1e-12);
    assert!((g.torque(2, 0.25) - 0.5 * 7.36 * (g.omega * 0.25 + g.phase[2]).sin()).abs() < 1e-12);
    assert_eq!(g.torque(99, 1.0), 0.0);
    // The ramp scales the offset too: a turning gait starts from zero torque (model.md 4.2 of
    // the specification: u(0) != 0 is an impulsive start) and is at half its law mid-ramp.
    let turn = Gait::preset("turn-high", &d).unwrap();
    let full = |i: usize, t: f64| {
        turn.c_a * turn.amplitude[i] * (turn.omega * t + turn.phase[i]).sin()
            + turn.c_o * turn.tau_offset[i]
    };
    for i in 0..5 {
        assert_eq!(turn.torque(i, 0.0), 0.0, "actuator {i} at t = 0");
        assert!((turn.torque(i, 0.25) - 0.5 * full(i, 0.25)).abs() < 1e-12);
        assert!((turn.torque(i, 0.8) - full(i, 0.8)).abs() < 1e-12);
    }
    let lin = Gait::preset("linear", &d).unwrap();
    assert!(
        (lin.amplitude[0] - 7.363).abs() < 1e-3,
        "theta* EI / L = {}",
        lin.amplitude[0]
    );
    let tl = Gait::preset("turn-low", &d).unwrap();
    let th = Gait::preset("turn-high", &d).unwrap();
    assert_eq!((tl.c_a, tl.c_w, tl.c_o), (0.8, 1.0, 0.3));
    assert_eq!((th.c_a, th.c_w, th.c_o), (0.8, 1.0, 0.8));
    assert!(matches!(
        Gait::preset("zig", &d),
        Err(GaitError::UnknownPreset { .. })
    ));
    let u = FishDesign::preset("ucsd-3").unwrap();
    let gu = Gait::preset("linear", &u).unwrap();
    let want = [0.771, 0.00818, 0.672];
    for k in 0..3 {
        assert!(
            (gu.amplitude[k] / want[k] - 1.0).abs() < 2e-3,
            "{:?}",
            gu.amplitude
        );
    }
    let b = lin.braking();
    let mut ra = lin.amplitude.clone();
    ra.reverse();
    let mut rp = lin.phase.clone();
    rp.reverse();
    assert_eq!(b.amplitude, ra);
    assert_eq!(b.phase, rp);
    assert!(lin.validate(5).is_ok());
    assert!(matches!(
        lin.validate(4),
        Err(GaitError::LengthMismatch { .. })
    ));
    let mut bad = lin.clone();
    bad.ramp_s = -1.0;
    assert!(
        bad.validate(5)
            .unwrap_err()
            .to_string()
            .contains("gait.ramp_s")
    );
    // A phase beyond a million turns names no angle in f64 (1e20 and 1e300 were accepted);
    // at the bound, and at minus it, it is accepted.
    for (p, ok) in [
        (1e20, false),
        (-1e300, false),
        (assrsim::gait::MAX_PHASE_RAD * 1.0001, false),
        (assrsim::gait::MAX_PHASE_RAD, true),
        (-assrsim::gait::MAX_PHASE_RAD, true),
        (-4.0 * std::f64::consts::PI, true),
    ] {
        let mut g = lin.clone();
        g.phase[3] = p;
        match g.validate(5) {
            Ok(()) => assert!(ok, "phase {p} accepted"),
            Err(e) => {
                let e = e.to_string();
                assert!(!ok, "phase {p} refused: {e}");
                assert!(
                    e.starts_with("gait.phase[3] = ") && e.contains("a million turns"),
                    "{e}"
                );
            }
        }
    }
    // An edge shorter than a nanosecond made the law's inverse edge width infinite and the
    // torque NaN (`rise_s = 5e-324`: the truth blew up, exit 1); a nanosecond is accepted.
    for (rise_s, ok) in [
        (5e-324, false),
        (1e-300, false),
        (0.99e-9, false),
        (1e-9, true),
    ] {
        let g = Gait {
            waveform: Waveform::Square { rise_s },
            ..lin.clone()
        };
        match g.validate(5) {
            Ok(()) => {
                assert!(ok, "rise_s {rise_s} accepted");
                assert!(g.torque(0, 0.3).is_finite() && g.torque(0, 0.0).is_finite());
            }
            Err(e) => {
                let e = e.to_string();
                assert!(!ok, "rise_s {rise_s} refused: {e}");
                assert!(
                    e.starts_with("gait.waveform.rise_s = ") && e.contains("at least 1e-9 s"),
                    "{e}"
                );
            }
        }
    }
    // smoothed square wave: +-1 plateaus, continuous edges of the requested duration
    let sq = Gait {
        waveform: Waveform::Square { rise_s: 0.1 },
        ramp_s: 0.0,
        ..Gait::paper_default(1)
    };
    assert!(sq.validate(1).is_ok());
    assert_eq!(sq.torque(0, 0.25), 7.36);
    assert_eq!(sq.torque(0, 0.75), -7.36);
    assert_eq!(sq.torque(0, 0.0), 0.0);
    assert!(sq.torque(0, 0.03) > 0.0 && sq.torque(0, 0.03) < 7.36);
    assert_eq!(sq.torque(0, 0.05), 7.36);
    let mut prev = sq.torque(0, 0.0);
    for k in 1..=2000 {
        let v = sq.torque(0, k as f64 * 5e-4);
        assert!(
            (v - prev).abs() < 7.36 * 2.0 / 0.1 * 5e-4 * 1.6,
            "square wave jumps at {k}"
        );
        prev = v;
    }
}

#[test]
fn logged_torques_are_the_applied_torques() {
    // truth.csv logs health[i] * gait.torque(i, t); the integrator must have applied exactly
    // that, for every waveform, during and after the ramp, with offsets, braking and health < 1.
    let d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(1);
    let m = Model::new(&d).unwrap();
    let n = m.n_actuators();
    let health = [1.0, 0.6, 0.25, 0.9, 0.75];
    // a ramp end off the sub-step grid, nonzero offsets (C_O = 0.8, tauO = -A)
    let sine = Gait {
        ramp_s: 0.37,
        ..Gait::preset("turn-high", &d).unwrap()
    };
    let square = Gait {
        c_w: 1.3,
        waveform: Waveform::Square { rise_s: 0.1 },
        ..sine.clone()
    };
    // the documented missing-value rule: an actuator without its offset is undriven
    let mut short = sine.clone();
    short.tau_offset.pop();
    let close = |logged: f64, applied: f64, what: &str| {
        assert!(
            (logged - applied).abs() <= 1e-12 * logged.abs().max(applied.abs()),
            "{what}: logged {logged:e}, applied {applied:e}"
        );
    };
    let mut out = vec![0.0; n];
    for (label, gait) in [("sine", &sine), ("square", &square), ("short", &short)] {
        assert_eq!(gait.validate(n).is_ok(), label != "short");
        let braking = gait.braking();
        let mut st = m.initial_state();
        let mut sp = Stepper::new(&m, 0.01);
        let (mut in_ramp, mut plateau) = (0, 0);
        for k in 0..100 {
            let t = k as f64 * 0.01;
            // braking from 0.6 s: the stepper's cached phase factors must follow the gait
            let g = if t < 0.6 { gait } else { &braking };
            sp.step(&m, g, &health, &mut st, t);
            let tu = sp.last_torques_time();
            assert!((tu - (t + 0.01)).abs() < 1e-12, "{label}: torques at {tu}");
            // the last sub-step of the step, and probes between output times
            let mut check = |sp: &Stepper, tu: f64, where_: &str| {
                g.torques_into(tu, &health, &mut out);
                for i in 0..n {
                    let logged = health[i] * g.torque(i, tu);
                    let what = format!("{label} {where_} t = {tu} actuator {i}");
                    close(logged, sp.last_torques()[i], &what);
                    close(out[i], sp.last_torques()[i], &what);
                }
                let r = g.ramp(tu);
                if r > 0.0 && r < 1.0 && sp.last_torques()[2] != 0.0 {
                    in_ramp += 1;
                }
                if label == "square" && g.wave(g.c_w * g.omega * tu + g.phase[0]).abs() == 1.0 {
                    plateau += 1;
                }
            };
            check(&sp, tu, "step");
            for probe in [t + 0.0037, t + 0.01] {
                sp.accelerations(&m, g, &health, &st, probe);
                assert_eq!(sp.last_torques_time(), probe);
                check(&sp, probe, "accelerations");
            }
        }
        assert!(
            in_ramp > 50,
            "{label}: only {in_ramp} samples inside the ramp"
        );
        assert_eq!(
            plateau > 0,
            label == "square",
            "{label}: {plateau} plateau samples"
        );
        if label == "short" {
            assert_eq!(sp.last_torques()[n - 1], 0.0);
            assert_eq!(short.torque(n - 1, 0.9), 0.0);
            assert!(sp.last_torques()[0] != 0.0);
        }
    }
}

#[test]
fn health_schedule_steps_ramps_and_clamps() {
    let s = HealthSchedule {
        events: vec![
            HealthEvent {
                actuator: 2,
                time: 3.0,
                value: 0.2,
                ramp_s: 2.0,
            },
            HealthEvent {
                actuator: 1,
                time: 1.0,
                value: 0.0,
                ramp_s: 0.0,
            },
            HealthEvent {
                actuator: 2,
                time: 4.0,
                value: 2.0,
                ramp_s: 0.0,
            },
        ],
        bounds: (0.0, 1.5),
    };
    assert!(s.validate(3).is_ok());
    let mut h = [0.0; 3];
    s.at(0.5, &mut h);
    assert_eq!(h, [1.0, 1.0, 1.0]);
    s.at(1.0, &mut h);
    assert_eq!(h, [0.0, 1.0, 1.0]);
    s.at(3.5, &mut h);
    assert!((h[1] - 0.8).abs() < 1e-12, "{h:?}");
    s.at(4.5, &mut h);
    assert_eq!(h[1], 1.5, "clamped to the upper bound");
    let bad = HealthSchedule::single(4, 1.0, 0.5);
    assert!(
        bad.validate(3)
            .unwrap_err()
            .to_string()
            .contains("health[0].actuator")
    );
    let toml_text = "[[events]]\nactuator = 1\ntime = 1.0\nvalue = 0.0\n";
    let parsed: HealthSchedule = toml::from_str(toml_text).unwrap();
    assert_eq!(parsed.bounds, (0.0, 1.5));
    assert_eq!(parsed.events[0].ramp_s, 0.0);
}

#[test]
fn sensors_outputs_names_and_noise() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let st = m.initial_state();
    let gps = Sensor::gps();
    let imu = Sensor::imu(3);
    let bend = Sensor::bend(2);
    assert_eq!((gps.dim(), imu.dim(), bend.dim()), (2, 3, 1));
    assert_eq!(
        imu.component_names(),
        vec!["imu_3_ax", "imu_3_ay", "imu_3_wz"]
    );
    assert_eq!(bend.component_names(), vec!["bend_2"]);
    assert_eq!(gps.component_names(), vec!["gps_x", "gps_y"]);
    assert_eq!(
        Sensor::default_covariance(SensorKind::Imu),
        vec![0.0061, 0.0061, 0.002]
    );
    assert!(Sensor::imu(6).validate(5).is_err());
    assert!(
        Sensor {
            covariance: vec![1.0],
            ..Sensor::gps()
        }
        .validate(5)
        .is_err()
    );
    let s: Sensor = toml::from_str("kind = \"imu\"\nactuator = 2\n").unwrap();
    assert!(s.validate(5).is_ok());
    assert_eq!(s.variance(2), 0.002);
    let mut out = [0.0; 3];
    gps.output(&m, &st, &[], &mut out);
    assert_eq!(&out[..2], &[0.0, 0.0]);
    // seeded noise: reproducible, right variance
    let mut n1 = SensorNoise::new(7);
    let mut n2 = SensorNoise::new(7);
    let mut a = [0.0; 2];
    let mut b = [0.0; 2];
    n1.corrupt(&gps, &mut a);
    n2.corrupt(&gps, &mut b);
    assert_eq!(a, b);
    let mut acc = 0.0;
    let n = 20000;
    let mut noise = SensorNoise::new(1);
    for _ in 0..n {
        let mut o = [0.0];
        noise.corrupt(&bend, &mut o);
        acc += o[0] * o[0];
    }
    let var = acc / n as f64;
    assert!((var / 0.001 - 1.0).abs() < 0.05, "sample variance {var}");
}

/// IMU and node accelerations against finite differences of the stepped velocities, on a free
/// model (IMU at a node) and on the rigid-reduced lab fish with one element per segment (IMU
/// interpolated between two slave nodes of rigid bodies).
#[test]
fn imu_matches_finite_difference_of_velocities() {
    for (name, k) in [("paper-sim-5", 4usize), ("ucsd-3", 1)] {
        let d = FishDesign::preset(name)
            .unwrap()
            .with_elements_per_segment(k);
        let m = Model::new(&d).unwrap();
        let g = Gait::preset("linear", &d).unwrap();
        let h = vec![1.0; m.n_actuators()];
        let mut st = m.initial_state();
        let mut sp = Stepper::new(&m, 0.01);
        for j in 0..150 {
            sp.step(&m, &g, &h, &mut st, j as f64 * 0.01);
        }
        let t = 1.5;
        let acc = sp.accelerations(&m, &g, &h, &st, t).to_vec();
        let sensor = Sensor::imu(2);
        let mut out = [0.0; 3];
        sensor.output(&m, &st, &acc, &mut out);
        // finite difference: tiny forward and backward Verlet steps
        let dt = 1e-6;
        let mut fwd = st.clone();
        Stepper::with_substeps(&m, dt, 1).step(&m, &g, &h, &mut fwd, t);
        let (na, xi) = assrsim::sensors::imu_site(&m, 1);
        let vel = |s: &assrsim::State| {
            let a = m.node_kinematics(s, na);
            let b = m.node_kinematics(s, na + 1);
            [
                (1.0 - xi) * a.vx + xi * b.vx,
                (1.0 - xi) * a.vy + xi * b.vy,
                (1.0 - xi) * a.omega + xi * b.omega,
            ]
        };
        let (v0, v1) = (vel(&st), vel(&fwd));
        let ka = m.node_kinematics(&st, na);
        let kb = m.node_kinematics(&st, na + 1);
        let th = ka.theta + xi * assrsim::wrap_angle(kb.theta - ka.theta);
        let (s, c) = th.sin_cos();
        let ax = (v1[0] - v0[0]) / dt;
        let ay = (v1[1] - v0[1]) / dt;
        let fd = [-c * ax - s * ay, s * ax - c * ay];
        let scale = fd[0].hypot(fd[1]);
        println!(
            "{name} k={k}: IMU a = ({:.5}, {:.5}) vs FD ({:.5}, {:.5}); wz {:.5} vs {:.5}",
            out[0], out[1], fd[0], fd[1], out[2], v0[2]
        );
        assert!(scale > 0.01);
        assert!((out[0] - fd[0]).abs() < 1e-3 * scale + 1e-6);
        assert!((out[1] - fd[1]).abs() < 1e-3 * scale + 1e-6);
        assert!((out[2] - v0[2]).abs() < 1e-12);
        // bend sensor output equals the diagnostics
        let mut b = [0.0];
        Sensor::bend(2).output(&m, &st, &[], &mut b);
        assert_eq!(b[0], m.bend(&st, 1));
    }
}

#[test]
fn stepping_is_deterministic_and_independent_of_call_pattern() {
    let d = FishDesign::preset("paper-sim-5").unwrap();
    let m = Model::new(&d).unwrap();
    let g = Gait::paper_default(5);
    let h = [1.0, 0.5, 1.0, 1.0, 1.0];
    let mut a = m.initial_state();
    let mut b = m.initial_state();
    let mut sa = Stepper::new(&m, 0.01);
    let mut sb = Stepper::new(&m, 0.01);
    for k in 0..100 {
        let t = k as f64 * 0.01;
        sa.step(&m, &g, &h, &mut a, t);
        // b: round-trip through the packed vector each step (as a filter does) and a fresh
        // stepper clone: the FSAL cache must not change results beyond round-off
        let mut x = vec![0.0; m.state_len()];
        b.write_to(&mut x);
        b.read_from(&x);
        sb.step(&m, &g, &h, &mut b, t);
    }
    assert_eq!(a, b);
    assert_eq!(sa.counters().fsal_hits, 99);
    // a fresh stepper (no cache) gives the same trajectory to round-off
    let mut c = m.initial_state();
    for k in 0..100 {
        let mut sc = Stepper::new(&m, 0.01);
        sc.step(&m, &g, &h, &mut c, k as f64 * 0.01);
    }
    let diff =
        a.q.iter()
            .zip(&c.q)
            .fold(0.0f64, |s, (x, y)| s.max((x - y).abs()));
    println!("fresh-stepper vs cached trajectory: max |dq| = {diff:.2e}");
    assert!(diff < 1e-3, "FSAL reuse vs recomputation differ by {diff}");
}

/// Values far outside the ordinary print in exponent form (`assrsim::Num`), not with the
/// hundreds of digits Rust's `{}` gives `1e300` (the sweep of 2026-12-24): a refused design
/// value and a refused sensor covariance.
#[test]
fn refused_values_print_extreme_numbers_in_exponent_form() {
    let mut d = FishDesign::preset("paper-sim-5").unwrap();
    d.segments[2].youngs_modulus = -1e300;
    let e = d.validate().unwrap_err().to_string();
    assert!(e.contains("= -1e300:") && e.len() < 120, "{e}");
    let s = Sensor {
        kind: SensorKind::Bend,
        actuator: Some(1),
        covariance: vec![-2.5e-300],
        rate_hz: None,
    };
    let e = s.validate(5).unwrap_err().to_string();
    assert!(e.contains("= -2.5e-300:") && e.len() < 120, "{e}");
}
