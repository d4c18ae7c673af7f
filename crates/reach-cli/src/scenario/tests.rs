use super::*;
use assrsim::{ImplicitSettings, Scheme, SensorKind};

/// An IMU on a filter-model segment of fewer than two elements is warned about by
/// actuator, whether the coarse resolution is uniform or per segment; the default
/// resolution, a fine enough one and bend sensors on a coarse one are not.
#[test]
fn an_imu_on_a_coarse_filter_segment_is_warned_about() {
    let imu = "[[sensors]]\nkind = \"imu\"\nactuators = [1, 4]\n";
    let warning = |toml: &str| {
        Scenario::from_toml(toml, "x.toml")
            .unwrap()
            .imu_resolution_warning()
    };
    assert_eq!(warning(imu), None);
    let w = warning(&format!("{imu}[filter_model]\nelements_per_segment = 1\n")).unwrap();
    assert!(
        w.starts_with("x.toml: warning: the IMU on A1, A4 sits"),
        "{w}"
    );
    let w = warning(&format!(
        "{imu}[filter_model]\nelements = [2, 1, 1, 1, 2]\n"
    ))
    .unwrap();
    assert!(w.contains("the IMU on A4 sits"), "{w}");
    assert_eq!(
        warning(&format!(
            "{imu}[filter_model]\nelements = [2, 1, 1, 3, 1]\n"
        )),
        None
    );
    assert_eq!(warning("[filter_model]\nelements_per_segment = 1\n"), None);
}

/// A left-out filter resolution follows the sensors; an explicit one holds.
#[test]
fn filter_resolution_follows_the_sensors_unless_given() {
    let els = |s: &Scenario| -> Vec<usize> {
        s.filter_design
            .segments
            .iter()
            .map(|x| x.elements)
            .collect()
    };
    let bend = Scenario::from_toml("", "x.toml").unwrap();
    assert!(bend.filter_resolution_default);
    assert_eq!(els(&bend), vec![DEFAULT_FILTER_ELEMENTS; 5]);
    let imu_toml = "[[sensors]]\nkind = \"imu\"\nactuators = [1, 4]\n";
    let imu = Scenario::from_toml(imu_toml, "x.toml").unwrap();
    assert_eq!(els(&imu), vec![IMU_FILTER_ELEMENTS; 5]);
    assert_eq!(imu.filter_resolution(), "2 (corrected ends)");
    let given = Scenario::from_toml(
        &format!("{imu_toml}[filter_model]\nelements_per_segment = 1\n"),
        "x.toml",
    )
    .unwrap();
    assert_eq!(els(&given), vec![1; 5]);
    // Swapping the sensors re-derives a default resolution, and keeps a given one.
    let mut swapped = bend.clone();
    swapped.set_sensors(imu.sensors.clone());
    assert_eq!(els(&swapped), vec![IMU_FILTER_ELEMENTS; 5]);
    assert_eq!(swapped.filter_covariance.len(), 2);
    let mut kept = given.clone();
    kept.set_sensors(bend.sensors.clone());
    assert_eq!(els(&kept), vec![1; 5]);
}

#[test]
fn embedded_default_resolves() {
    let s = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").unwrap();
    assert_eq!(s.n_actuators(), 5);
    assert_eq!(s.sensors.len(), 5);
    assert!(s.sensors.iter().all(|x| x.kind == SensorKind::Bend));
    assert_eq!(s.n_steps(), 1000);
    assert_eq!(s.health.events.len(), 1);
    assert_eq!(s.filter_options, assrsim::ModelOptions::default());
    assert_eq!(s.truth_options, assrsim::ModelOptions::default());
}

/// The embedded default's rule, "what is left out takes the value shown here", holds for
/// the arrays: a one-key file gets the default sensors and failure.
#[test]
fn left_out_arrays_take_the_default() {
    let d = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").unwrap();
    let one = Scenario::from_toml("[filter_model]\nelements_per_segment = 4\n", "x.toml").unwrap();
    assert_eq!(one.sensors, d.sensors);
    assert_eq!(one.filter_covariance, d.filter_covariance);
    assert_eq!(one.health, d.health);
    assert_eq!(one.health.events.len(), 1);
    assert_eq!(
        one.filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .sum::<usize>(),
        20
    );
    // Every other section too: the one-key file differs from the default only there.
    assert_eq!(one.filter, d.filter);
    assert_eq!((one.duration, one.dt, one.seed), (d.duration, d.dt, d.seed));
    assert_eq!((one.window, one.alpha), (d.window, d.alpha));
    assert_eq!(one.alarm, d.alarm);
    assert_eq!(one.divergence, d.divergence);
    assert_eq!(one.gait, d.gait);
    // `health = []` means no failure; a left-out [[sensors]] on another fish is a bend
    // sensor on each of its actuators.
    let none = Scenario::from_toml("health = []\n", "x.toml").unwrap();
    assert!(none.health.events.is_empty());
    let lab = Scenario::from_toml("[fish]\npreset = \"ucsd-3\"\nhealth = []\n", "x.toml");
    assert!(lab.is_err(), "`health` after [fish] belongs to [fish]");
    let lab = Scenario::from_toml("health = []\n[fish]\npreset = \"ucsd-3\"\n", "x.toml").unwrap();
    let on: Vec<Option<usize>> = lab.sensors.iter().map(|s| s.actuator).collect();
    assert_eq!(on, vec![Some(1), Some(2), Some(3)]);
    assert!(lab.sensors.iter().all(|s| s.kind == SensorKind::Bend));
}

#[test]
fn no_sensors_and_negative_health_are_refused() {
    let e = err("sensors = []\n");
    assert!(e.contains("x.toml") && e.contains("field `sensors`"), "{e}");
    let e = err("[[health]]\nactuator = 1\ntime = 1.0\nvalue = -3.0\n");
    assert!(e.contains("health[0].value") && e.contains("-3"), "{e}");
    let e = err("[[health]]\nactuator = 1\ntime = 1.0\nvalue = nan\n");
    assert!(e.contains("health[0].value"), "{e}");
}

#[test]
fn safety_reaches_the_model_options() {
    let s = Scenario::from_toml("[filter_model]\nsafety = 0.9\n", "x.toml").unwrap();
    assert_eq!(s.filter_options.safety, 0.9);
    assert_eq!(s.truth_options.safety, ModelOptions::default().safety);
}

fn err(text: &str) -> String {
    Scenario::from_toml(text, "x.toml").unwrap_err().to_string()
}

/// `[health_noise]`: left out, the random walk is the paper's fixed one; given with only
/// `adaptive = true`, it takes the documented memory and bounds, and they reach the
/// estimator's configuration; bad values and unknown keys are refused by name.
#[test]
fn the_health_noise_section() {
    use reach::health_noise::HealthNoiseSettings;
    let d = Scenario::from_toml("", "x.toml")
        .unwrap()
        .estimator_config();
    assert_eq!(d.health_noise, HealthNoiseSettings::default());
    assert!(!d.health_noise.adaptive);
    let on = Scenario::from_toml("[health_noise]\nadaptive = true\n", "x.toml")
        .unwrap()
        .estimator_config()
        .health_noise;
    assert!(on.adaptive);
    assert_eq!((on.memory, on.min_sd, on.max_sd), (0.98, 1e-3, 0.1));
    let set = Scenario::from_toml(
        "[health_noise]\nadaptive = true\nmemory = 0.9\nmin_sd = 1e-4\nmax_sd = 0.05\n",
        "x.toml",
    )
    .unwrap()
    .estimator_config()
    .health_noise;
    assert_eq!((set.memory, set.min_sd, set.max_sd), (0.9, 1e-4, 0.05));
    for (text, field) in [
        ("memory = 1.0", "health_noise.memory"),
        ("memory = 0", "health_noise.memory"),
        ("min_sd = 0", "health_noise.min_sd"),
        ("min_sd = nan", "health_noise.min_sd"),
        ("max_sd = 1e-4", "health_noise.max_sd"),
        ("max_sd = 1e300", "health_noise.max_sd"),
    ] {
        let e = err(&format!("[health_noise]\nadaptive = true\n{text}\n"));
        assert!(e.contains("x.toml") && e.contains(field), "{text}: {e}");
    }
    let e = err("[health_noise]\nadaptve = true\n");
    assert!(e.contains("adaptve"), "{e}");
    let e = err("[health_noise]\nadaptive = true\nmemory = 0.9999999999999999\n");
    assert!(
        e.contains("health_noise.memory") && e.contains("never move"),
        "{e}"
    );
    // With the adaptive walk, q_health_sd is where it starts, so it must lie within the
    // walk's bounds; with the fixed walk those bounds say nothing about it.
    for q in ["0.5", "1e-4", "0"] {
        let e = err(&format!(
            "[filter]\nq_health_sd = {q}\n[health_noise]\nadaptive = true\n"
        ));
        assert!(
            e.contains("filter.q_health_sd") && e.contains("[0.001, 0.1]"),
            "{q}: {e}"
        );
    }
    Scenario::from_toml("[filter]\nq_health_sd = 0.5\n", "x.toml").unwrap();
}

/// `[filter_model] integrator`: left out it is the explicit reference, as the field's doc
/// says; an implicit one takes the documented iteration defaults; a key the chosen
/// integrator cannot use, or one in `[truth]`, is refused with its field named.
#[test]
fn the_filter_integrator_and_its_keys() {
    let d = Scenario::from_toml("", "x.toml").unwrap();
    assert_eq!(d.filter_integrator, Integrator::Explicit);
    assert_eq!(d.estimator_config().integrator, Integrator::Explicit);
    let b = Scenario::from_toml("[filter_model]\nintegrator = \"bathe\"\n", "x.toml").unwrap();
    assert_eq!(
        b.estimator_config().integrator,
        Integrator::Implicit(ImplicitSettings::default())
    );
    let t = Scenario::from_toml(
        "[filter_model]\nintegrator = \"trapezoidal\"\niterations = 5\nfail_tol = 0.01\n",
        "x.toml",
    )
    .unwrap();
    assert_eq!(
        t.filter_integrator,
        Integrator::Implicit(ImplicitSettings {
            scheme: Scheme::Trapezoidal,
            iterations: 5,
            fail_tol: 0.01,
        })
    );
    let e = err("[filter_model]\nintegrator = \"rk4\"\n");
    assert!(
        e.contains("x.toml") && e.contains("filter_model.integrator") && e.contains("rk4"),
        "{e}"
    );
    let e = err("[filter_model]\niterations = 4\n");
    assert!(e.contains("filter_model.iterations"), "{e}");
    let e = err("[filter_model]\nintegrator = \"explicit\"\nfail_tol = 1e-3\n");
    assert!(e.contains("filter_model.fail_tol"), "{e}");
    let e = err("[filter_model]\nintegrator = \"bathe\"\nsubsteps = 10\n");
    assert!(e.contains("filter_model.substeps"), "{e}");
    let e = err("[filter_model]\nintegrator = \"bathe\"\niterations = 0\n");
    assert!(e.contains("filter_model.iterations"), "{e}");
    let e = err("[truth]\nintegrator = \"bathe\"\n");
    assert!(e.contains("truth.integrator"), "{e}");
}

/// `end_mass`: left out it is lumped in the truth and in a bend filter and corrected in
/// an IMU filter, also after a study swaps the sensors, as the field's doc says; an
/// explicit value holds; `"corrected"` reaches the model that is built; anything else is
/// refused by name.
#[test]
fn the_end_mass_key() {
    let d = Scenario::from_toml("", "x.toml").unwrap();
    assert_eq!(d.truth_options.end_mass, assrsim::EndMass::Lumped);
    assert_eq!(d.filter_options.end_mass, assrsim::EndMass::Lumped);
    let c = Scenario::from_toml("[filter_model]\nend_mass = \"corrected\"\n", "x.toml").unwrap();
    assert_eq!(c.filter_options.end_mass, assrsim::EndMass::Corrected);
    assert_eq!(c.truth_options.end_mass, assrsim::EndMass::Lumped);
    assert_eq!(d.filter_resolution(), "1");
    assert_eq!(c.filter_resolution(), "1 (corrected ends)");
    let m = assrsim::Model::with_options(&c.filter_design, c.filter_options).unwrap();
    assert!(m.end_moment(0) > 0.0 && m.end_moment(m.n_nodes() - 1) < 0.0);
    // the per-sensor default, also after the sensors are swapped; an explicit key holds
    let imu = "[[sensors]]\nkind = \"imu\"\nactuators = [1]\n";
    let i = Scenario::from_toml(imu, "x.toml").unwrap();
    assert_eq!(i.filter_options.end_mass, assrsim::EndMass::Corrected);
    assert_eq!(i.truth_options.end_mass, assrsim::EndMass::Lumped);
    let mut swapped = d.clone();
    swapped.set_sensors(i.sensors.clone());
    assert_eq!(swapped.filter_options.end_mass, assrsim::EndMass::Corrected);
    let pinned = format!("{imu}[filter_model]\nend_mass = \"lumped\"\n");
    let mut p = Scenario::from_toml(&pinned, "x.toml").unwrap();
    assert_eq!(p.filter_options.end_mass, assrsim::EndMass::Lumped);
    p.set_sensors(d.sensors.clone());
    p.set_sensors(i.sensors.clone());
    assert_eq!(p.filter_options.end_mass, assrsim::EndMass::Lumped);
    let t = Scenario::from_toml("[truth]\nend_mass = \"lumped\"\n", "x.toml").unwrap();
    assert_eq!(t.truth_options, assrsim::ModelOptions::default());
    let e = err("[truth]\nend_mass = \"consistent\"\n");
    assert!(
        e.contains("x.toml") && e.contains("truth.end_mass") && e.contains("consistent"),
        "{e}"
    );
}

/// The damping ratios `beta * omega_k / 2` of a scenario's filter model's first two
/// flexible wet modes, straight and at rest.
fn filter_mode_ratios(s: &Scenario) -> [f64; 2] {
    let m = assrsim::Model::with_options(&s.filter_design, s.filter_options).unwrap();
    let mut a = assrsim::ModalAnalysis::new(&m);
    a.compute(&m, &m.initial_state(), true).unwrap();
    let f = &a.frequencies()[assrsim::modal::RIGID_BODY_MODES..];
    let beta = m.structural_damping();
    [0, 1].map(|k| beta * 2.0 * std::f64::consts::PI * f[k] / 2.0)
}

/// `[filter_model] structural_damping`: left out it is the fish's with a bend sensor or an
/// IMU; with positions only it gives the filter model's second wet mode the damping ratio
/// 3 %, and the first less, on either preset fish and at any resolution, also after the
/// sensors are swapped, as the field's doc says; the truth keeps the fish's; an explicit
/// value holds and reaches the model; one outside [0, 0.1] s, or the key in `[truth]`, is
/// refused by name.
#[test]
fn the_filter_damping_key() {
    let fish = assrsim::design::PRESET_STRUCTURAL_DAMPING;
    let bend = Scenario::from_toml("", "x.toml").unwrap();
    assert_eq!(bend.filter_design.structural_damping, fish);
    assert_eq!(bend.truth_design.structural_damping, fish);
    let gps = "[[sensors]]\nkind = \"gps\"\n";
    let g = Scenario::from_toml(gps, "x.toml").unwrap();
    assert!(g.filter_design.structural_damping > 5.0 * fish);
    assert_eq!(g.truth_design.structural_damping, fish);
    for extra in [
        "",
        "[filter_model]\nelements_per_segment = 2\n",
        "[fish]\npreset = \"ucsd-3\"\n",
    ] {
        let s = Scenario::from_toml(&format!("{gps}{extra}"), "x.toml").unwrap();
        let [first, second] = filter_mode_ratios(&s);
        assert!(
            (second - POSITION_ONLY_DAMPING_RATIO).abs() < 1e-12 && first < second,
            "{extra}: {first} {second}"
        );
    }
    let imu = "[[sensors]]\nkind = \"imu\"\nactuators = [1]\n";
    let i = Scenario::from_toml(&format!("{gps}{imu}"), "x.toml").unwrap();
    assert_eq!(i.filter_design.structural_damping, fish);
    let mut swapped = bend.clone();
    swapped.set_sensors(g.sensors.clone());
    assert_eq!(
        swapped.filter_design.structural_damping,
        g.filter_design.structural_damping
    );
    swapped.set_sensors(bend.sensors.clone());
    assert_eq!(swapped.filter_design.structural_damping, fish);
    // A fish so soft that 3 % on its second mode needs more than the largest damping gets
    // the largest; a design that cannot be built keeps the fish's (building it reports why).
    let mut soft = g.filter_design.clone();
    for s in &mut soft.segments {
        s.youngs_modulus *= 1e-4;
    }
    let opts = g.filter_options;
    assert_eq!(
        default_filter_damping(fish, &soft, opts, &g.sensors),
        assrsim::MAX_STRUCTURAL_DAMPING
    );
    let mut none = soft.clone();
    none.segments.clear();
    assert_eq!(default_filter_damping(fish, &none, opts, &g.sensors), fish);
    // a resolution changed afterwards (`--filter-elements`) gets its own
    let mut two = g.clone();
    two.filter_design = two.filter_design.clone().with_elements_per_segment(2);
    two.refresh_filter_damping();
    let [_, second] = filter_mode_ratios(&two);
    assert!(
        (second - POSITION_ONLY_DAMPING_RATIO).abs() < 1e-12,
        "{second}"
    );
    assert_ne!(
        two.filter_design.structural_damping,
        g.filter_design.structural_damping
    );
    let pinned = format!("{gps}[filter_model]\nstructural_damping = 2e-4\n");
    let mut p = Scenario::from_toml(&pinned, "x.toml").unwrap();
    assert_eq!(p.filter_design.structural_damping, 2e-4);
    p.set_sensors(bend.sensors.clone());
    assert_eq!(p.filter_design.structural_damping, 2e-4);
    let m = assrsim::Model::with_options(&p.filter_design, p.filter_options).unwrap();
    assert_eq!(m.structural_damping(), 2e-4);
    for ok in ["0.0", "0.1"] {
        let s = Scenario::from_toml(
            &format!("[filter_model]\nstructural_damping = {ok}\n"),
            "x.toml",
        );
        assert!(s.is_ok(), "{ok}: {:?}", s.err());
    }
    for bad in ["-1e-4", "nan", "inf", "0.1000001", "1e300"] {
        let e = err(&format!("[filter_model]\nstructural_damping = {bad}\n"));
        assert!(
            e.contains("x.toml") && e.contains("filter_model.structural_damping"),
            "{bad}: {e}"
        );
    }
    let e = err("[truth]\nstructural_damping = 1e-4\n");
    assert!(e.contains("truth.structural_damping"), "{e}");
}

/// `[filter] batch_sigma_points`: left out it is true, as its field's doc says; false
/// holds; a value that is not a boolean is refused by name.
#[test]
fn the_batch_sigma_points_key() {
    assert!(
        Scenario::from_toml("", "x.toml")
            .unwrap()
            .filter
            .batch_sigma_points
    );
    let off = Scenario::from_toml("[filter]\nbatch_sigma_points = false\n", "x.toml").unwrap();
    assert!(!off.filter.batch_sigma_points);
    assert!(!off.estimator_config().filter.batch_sigma_points);
    let e = err("[filter]\nbatch_sigma_points = 4\n");
    assert!(
        e.contains("x.toml") && e.contains("batch_sigma_points"),
        "{e}"
    );
}

#[test]
fn per_segment_elements_and_angle_variances() {
    let sc = Scenario::from_toml(
        "[filter_model]\nelements = [1, 2, 3, 2, 1]\n[filter]\np0_position_sd = 1e-4\n",
        "x.toml",
    )
    .unwrap();
    let counts: Vec<usize> = sc
        .filter_design
        .segments
        .iter()
        .map(|s| s.elements)
        .collect();
    assert_eq!(counts, vec![1, 2, 3, 2, 1]);
    // unset angle sds take the position / rate values
    assert_eq!(sc.filter.p0_angle_sd, 1e-4);
    assert_eq!(sc.filter.p0_angular_rate_sd, sc.filter.p0_rate_sd);
    assert_eq!(sc.filter.q_angle_sd, sc.filter.q_position_sd);
}

/// Found by the per-key sweep of scenario values (2026-12-23): each was accepted with a
/// meaning the file did not say, or refused later under another key or as a runtime error.
#[test]
fn values_the_key_sweep_found_are_refused_by_name() {
    for (text, key, what) in [
        // serde's structs took arrays positionally: water density 1, every other default
        ("[fish]\nhydro = [1.0]\n", "fish.hydro", "must be a table"),
        ("health = [[1, 0.5, 0.0]]\n", "health[0]", "must be a table"),
        (
            "[fish]\nsegments = [[\"actuator\", 0.2, 4, 1e6, 1000.0, { shape = \"circle\", diameter = 0.1 }]]\n",
            "fish.segments[0]",
            "must be a table",
        ),
        (
            "[fish]\nsegments = [{ kind = \"actuator\", length = 0.2, elements = 4, youngs_modulus = 1e6, density = 1000.0, section = [\"circle\", 0.1] }]\n",
            "fish.segments[0].section",
            "must be a table",
        ),
        (
            "[gait]\nwaveform = [\"sine\"]\n",
            "gait.waveform",
            "must be a table",
        ),
        ("filter = [\"paper\"]\n", "filter", "must be a table"),
        // clamped to the bounds without a word
        (
            "[[health]]\nactuator = 1\ntime = 0.5\nvalue = 2.0\n",
            "health[0].value",
            "filter.health_bounds",
        ),
        // the variance overflows: the filter failed at init or on every step
        (
            "[filter]\np0_health_sd = 1e300\n",
            "filter.p0_health_sd",
            "variance",
        ),
        (
            "[filter]\nq_angle_sd = 1e200\n",
            "filter.q_angle_sd",
            "variance",
        ),
        // no valid sigma points for the filter's dimension (was a runtime error)
        (
            "[filter]\nn_sigma = 1e300\n",
            "filter.n_sigma",
            "sigma points",
        ),
        (
            "[filter]\nsigma = \"julier\"\nkappa = -1000.0\n",
            "filter.kappa",
            "n + kappa",
        ),
        (
            "[filter]\nsigma = \"merwe\"\nalpha = 1e300\n",
            "filter.alpha",
            "sigma points",
        ),
        // found by the fifth sweep: named `truth` and blamed the material
        (
            "[truth]\nsafety = 5e-324\n",
            "truth.safety",
            "at the default 0.6 it needs",
        ),
        // found by the fifth sweep of 2026-12-24, each of which ran
        (
            "[filter]\nreset_modes_below_hz = 1e300\n",
            "filter.reset_modes_below_hz",
            "1 / (2 dt) = 50 Hz at dt = 0.01 s",
        ),
        (
            "[filter]\nreset_modes_below_hz = 5e-324\n",
            "filter.reset_modes_below_hz",
            "so the reset would keep no mode",
        ),
        (
            "[filter]\nsigma = \"merwe\"\nalpha = 1e-300\n",
            "filter.alpha",
            "1e-300 is below 1e-4",
        ),
        (
            "[filter]\nsigma = \"merwe\"\nalpha = 1e-5\n",
            "filter.alpha",
            "lose 10 of an f64's 16 digits",
        ),
        // an alarm that could never be raised, or never cleared
        (
            "[alarm]\nthreshold = -0.5\n",
            "alarm.threshold",
            "health_bounds",
        ),
        (
            "[alarm]\nthreshold = 1e300\n",
            "alarm.threshold",
            "health_bounds",
        ),
        // found by the sweep of 2026-12-24, each of which ran
        (
            "[fish]\npreset = \"paper-sim-5\"\nname = \"my eel\"\n",
            "fish.name",
            "carries its own name",
        ),
        ("[fish]\nname = \"my eel\"\n", "fish.name", "paper-sim-5"),
        ("[gait]\nomega = 0.0\n", "gait.omega", "constant torque"),
        ("[gait]\nc_w = 0.0\n", "gait.c_w", "constant torque"),
        ("[gait]\nc_a = 0.0\n", "gait", "drives no torque"),
        (
            "[gait]\namplitude = [0.0, 0.0, 0.0, 0.0, 0.0]\n",
            "gait",
            "drives no torque",
        ),
        ("[gait]\nramp_s = 1e300\n", "gait.ramp_s", "never reach"),
        // found by the fifth sweep of 2026-12-24: ran on the sine of an arbitrary angle
        (
            "[gait]\nphase = [1e300, 0.0, 0.0, 0.0, 0.0]\n",
            "gait",
            "gait.phase[0] = 1e300: must lie within ±6.283e6 rad (a million turns)",
        ),
        (
            "[gait]\nphase = [0.0, 0.0, 0.0, 0.0, -1e20]\n",
            "gait",
            "gait.phase[4] = -1e20",
        ),
        // found by the fourth sweep of 2026-12-24, each of which ran (or blew up, exit 1)
        (
            "[gait]\nc_a = 5e-324\n",
            "gait",
            "drives no measurable torque",
        ),
        (
            "[gait]\namplitude = [0.0, 0.0, 0.0, 0.0, 1e-300]\n",
            "gait",
            "below 1e-9 rad",
        ),
        ("[gait]\nomega = 5e-324\n", "gait.omega", "constant torque"),
        (
            "[gait]\nc_w = 5e-324\n",
            "gait.c_w",
            "so small that the wave turns",
        ),
        ("[gait]\nc_a = 1e300\n", "gait.c_a", "a full turn"),
        (
            "[gait]\namplitude = [1e300, 1.0, 1.0, 1.0, 1.0]\n",
            "gait.amplitude",
            "bends A1 by",
        ),
        (
            "[gait]\npreset = \"turn-high\"\nc_o = 1e3\n",
            "gait.c_o",
            "bends A1 by 300 rad",
        ),
        (
            "[gait]\nramp_s = 10.0\n",
            "gait.ramp_s",
            "not shorter than the run",
        ),
        (
            "[divergence]\nnis_factor = 1e300\n",
            "divergence.nis_factor",
            "enabled = false",
        ),
        (
            "[filter_model]\nintegrator = \"bathe\"\nfail_tol = 1e300\n",
            "filter_model.fail_tol",
            "swimming speed",
        ),
        (
            "[filter_model]\nintegrator = \"bathe\"\nfail_tol = 1e-300\n",
            "filter_model.fail_tol",
            "round-off",
        ),
        ("[fish.hydro]\nwater_density = 1e300\n", "fish", "mercury"),
        ("[fish.hydro]\nc_d = 1e300\n", "fish", "hydro.c_d"),
        // a section overflowing its element: was refused as `gait.preset`
        (
            "[fish]\nsegments = [{ kind = \"actuator\", length = 0.2, elements = 4, youngs_modulus = 1e6, density = 1000.0, section = { shape = \"circle\", diameter = 1e300 } }]\n",
            "fish",
            "segments[0]",
        ),
    ] {
        let e = err(text);
        assert!(
            e.contains("x.toml") && e.contains(&format!("field `{key}`")) && e.contains(what),
            "{text}: {e}"
        );
    }
    // Values with a meaning stay accepted: a stronger-than-nominal actuator within the
    // bounds, noiseless process noise, an alarm at the lower bound, a phase of a million turns.
    for ok in [
        "[[health]]\nactuator = 1\ntime = 0.5\nvalue = 1.2\n",
        "[filter]\nq_position_sd = 0.0\nq_rate_sd = 0.0\n",
        "[alarm]\nthreshold = 0.0\n",
        "[fish.hydro]\nc_d = 0.5\n",
        "[fish]\nhydro = { c_d = 0.5 }\n",
        "[gait]\nwaveform = { shape = \"square\", rise_s = 0.05 }\nphase = [6e6, 0.0, 0.0, 0.0, -6e6]\n",
        // a static bend (no wave, an offset torque), and a ramp within the run
        "[gait]\npreset = \"turn-low\"\nc_a = 0.0\nomega = 0.0\n",
        "[gait]\nramp_s = 9.9\n",
        "[filter]\nreset_modes_below_hz = 50.0\n",
        "[filter]\nsigma = \"merwe\"\nalpha = 1e-4\n",
        "[fish]\nname = \"my eel\"\nsegments = [{ kind = \"actuator\", length = 0.2, elements = 4, youngs_modulus = 1e6, density = 1000.0, section = { shape = \"circle\", diameter = 0.05 } }]\n",
        "[fish.hydro]\nwater_density = 13534.0\nc_d = 2.0\n",
    ] {
        Scenario::from_toml(ok, "x.toml").expect(ok);
    }
}

#[test]
fn bad_inputs_name_the_field() {
    // Found by the sweep of 2026-12-23: each was accepted and silently ignored in part.
    let e = err("[filter]\nhealth_bounds = [0.0, 1.5, 0.2]\n");
    assert!(
        e.contains("filter.health_bounds") && e.contains("3 values"),
        "{e}"
    );
    let e = err("[filter]\nhealth_bounds = [0.5]\n");
    assert!(e.contains("filter.health_bounds"), "{e}");
    for (text, key) in [
        ("sigma = \"paper\"\nkappa = 3.0", "filter.kappa"),
        ("alpha = 0.5", "filter.alpha"),
        ("sigma = \"merwe\"\nn_sigma = 3.0", "filter.n_sigma"),
        ("sigma = \"julier\"\nbeta = 2.0", "filter.beta"),
        ("sigma = \"simplex\"\nn_sigma = 3.0", "filter.n_sigma"),
        (
            "sigma = \"paired-simplex\"\nn_sigma = 3.0",
            "filter.n_sigma",
        ),
        ("sigma = \"health-first\"\nalpha = 0.5", "filter.alpha"),
    ] {
        let e = err(&format!("[filter]\n{text}\n"));
        assert!(e.contains(key) && e.contains("no effect"), "{text}: {e}");
    }
    let e = err("[filter]\nsigma = \"simplex\"\nkappa = 1.0\n");
    assert!(e.contains("takes no scaling key"), "{e}");
    for ok in [
        "sigma = \"merwe\"\nalpha = 0.3\nbeta = 2.0\nkappa = 0.0",
        "sigma = \"julier\"\nkappa = 1.0",
        "n_sigma = 6.0",
        "sigma = \"simplex\"",
        "sigma = \"paired-simplex\"",
        "sigma = \"health-first\"",
    ] {
        Scenario::from_toml(&format!("[filter]\n{ok}\n"), "x.toml").expect(ok);
    }
    // The two health-first sets resolve to the filter's scheme with the fish's actuators
    // (or every coordinate) as pairs.
    for (kind, pairs) in [("paired-simplex", 5), ("health-first", 1000)] {
        let sc =
            Scenario::from_toml(&format!("[filter]\nsigma = \"{kind}\"\n"), "x.toml").expect(kind);
        let n = 1000;
        assert_eq!(
            sc.filter.sigma_scheme(n, 5),
            reach_filter::SigmaScheme::PairedSimplex { pairs },
            "{kind}"
        );
    }
    let e = err("[[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.0\n\
         [[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.5\n");
    assert!(e.contains("health[1]") && e.contains("health[0]"), "{e}");
    let e = err("[[sensors]]\nkind = \"imu\"\nactuators = [1]\ncovariance = [1e-4]\n");
    assert!(e.contains("an IMU has 3 components"), "{e}");
    let e = err("[run]\nduratoin = 3\n");
    assert!(e.contains("x.toml") && e.contains("duratoin"), "{e}");
    let e = err("[run]\nduration = -1\n");
    assert!(e.contains("run.duration") && e.contains("-1"), "{e}");
    let e = err("[[sensors]]\nkind = \"bend\"\nactuators = [6]\n");
    assert!(e.contains("sensors[0].actuators") && e.contains('6'), "{e}");
    let e = err("[consistency]\nwindow = 0\n");
    assert!(
        e.contains("x.toml") && e.contains("consistency.window"),
        "{e}"
    );
    let e = err("[consistency]\nalpha = 1.5\n");
    assert!(e.contains("consistency.alpha") && e.contains("1.5"), "{e}");
    let e = err("[[health]]\nactuator = 9\ntime = 1.0\nvalue = 0.0\n");
    assert!(e.contains("health[0].actuator"), "{e}");
    let e = err("[filter_model]\nelements_per_segment = 1000000000\n");
    assert!(e.contains("filter_model.elements_per_segment"), "{e}");
    let e = err("[filter_model]\nelements = [1, 2]\n");
    assert!(
        e.contains("filter_model.elements") && e.contains("5 segments"),
        "{e}"
    );
    let e = err("[truth]\nelements = [1, 1, 0, 1, 1]\n");
    assert!(e.contains("truth.elements[2]"), "{e}");
    let e = err("[truth]\nelements = [1, 1, 1, 1, 1]\nelements_per_segment = 2\n");
    assert!(e.contains("not both"), "{e}");
    let e = err("[filter]\nreset_modes_below_hz = -1\n");
    assert!(e.contains("filter.reset_modes_below_hz"), "{e}");
    let e = err("[run]\nduration = 1e300\ndt = 1e-300\n");
    assert!(e.contains("run.duration") && e.contains("steps"), "{e}");
    let e = err("[alarm]\nalpha = 0\n");
    assert!(e.contains("x.toml") && e.contains("alarm.alpha"), "{e}");
    let e = err("[alarm]\nthreshhold = 0.5\n");
    assert!(e.contains("threshhold"), "{e}");
    let e = err("[filter_model]\nsafety = 1.5\n");
    assert!(
        e.contains("filter_model.safety") && e.contains("1.5"),
        "{e}"
    );
    let e = err("[truth]\nsafety = 0\n");
    assert!(e.contains("truth.safety"), "{e}");
    let e = err("[divergence]\nnis_updates = 0\n");
    assert!(e.contains("divergence.nis_updates"), "{e}");
    let e = err("[filter_model]\nelements_per_segment = 1000\n");
    assert!(
        e.contains("filter_model") && e.contains("5000 elements"),
        "{e}"
    );
    let e = err("[consistency]\nwindow = 100000000000\n");
    assert!(
        e.contains("consistency.window") && e.contains("at most"),
        "{e}"
    );
    let e = err("[health_change]\nwindow = 100000000000\n");
    assert!(
        e.contains("health_change.window") && e.contains("at most"),
        "{e}"
    );
    let e = err("[health_change]\nwindow = 0\n");
    assert!(e.contains("health_change.window"), "{e}");
    let e = err("[health_change]\nalpha = nan\n");
    assert!(e.contains("health_change.alpha"), "{e}");
    let e = err("[health_change]\nalpha = 0.7\n");
    assert!(e.contains("health_change.alpha"), "{e}");
    let e = err("[health_change]\nwindw = 5\n");
    assert!(e.contains("windw"), "{e}");
    // Left out, the detector is off; given with only `enabled`, it takes the defaults.
    let off = Scenario::from_toml("[run]\nname = \"x\"\n", "t").unwrap();
    assert_eq!(off.estimator_config().change, ChangeSettings::default());
    let on = Scenario::from_toml("[health_change]\nenabled = true\n", "t").unwrap();
    let c = on.estimator_config().change;
    assert!(c.enabled);
    assert_eq!((c.window, c.alpha), (5, 1e-3));
    let both = Scenario::from_toml("[health_change]\nresponse = \"health-and-body\"\n", "t")
        .unwrap()
        .estimator_config()
        .change;
    assert_eq!(both.response, reach::change::ChangeResponse::HealthAndBody);
    let e = err("[health_change]\nresponse = \"body\"\n");
    assert!(
        e.contains("response") && e.contains("health-and-body"),
        "{e}"
    );
    let e = err("[filter]\nmodal_sigma_points = true\n");
    assert!(
        e.contains("filter.modal_sigma_points") && e.contains("reset_modes_below_hz"),
        "{e}"
    );
}
