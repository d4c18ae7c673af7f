//! [`Scenario::resolve`]: a [`ScenarioFile`] checked field by field into a fully specified
//! [`Scenario`], its errors naming the field; and what a resolved scenario gives the estimator
//! and the simulation.

use std::path::Path;

use assrsim::{
    FishDesign, Gait, HealthSchedule, ImplicitSettings, Integrator, ModelOptions, Scheme, Sensor,
    SensorKind,
};
pub use reach::config::{FilterSettings, SigmaKind};
use reach::error::Num;
use reach::{ConsistencySettings, EstimatorConfig, SimulationConfig};

use super::file::{check_tables, default_file, integer_beyond_toml};
use super::*;

/// `[filter_model] integrator`, `iterations`, `fail_tol` as an [`Integrator`]; a key the chosen
/// integrator does not use is refused, not ignored. Errors are (field, message).
fn filter_integrator(sec: &ResolutionSection) -> Result<Integrator, (String, String)> {
    let name = sec.integrator.as_deref().unwrap_or("explicit");
    let scheme = match name {
        "explicit" => None,
        "bathe" => Some(Scheme::Bathe),
        "trapezoidal" => Some(Scheme::Trapezoidal),
        other => {
            return Err((
                "filter_model.integrator".into(),
                format!("unknown integrator {other:?}: expected explicit, bathe or trapezoidal"),
            ));
        }
    };
    let Some(scheme) = scheme else {
        for (key, given) in [
            ("iterations", sec.iterations.is_some()),
            ("fail_tol", sec.fail_tol.is_some()),
        ] {
            if given {
                return Err((
                    format!("filter_model.{key}"),
                    "only the implicit integrators (bathe, trapezoidal) iterate".into(),
                ));
            }
        }
        return Ok(Integrator::Explicit);
    };
    if sec.substeps.is_some() {
        return Err((
            "filter_model.substeps".into(),
            format!("the {name} integrator takes the whole filter step; substeps is explicit only"),
        ));
    }
    let d = ImplicitSettings::default();
    Ok(Integrator::Implicit(ImplicitSettings {
        scheme,
        iterations: sec.iterations.unwrap_or(d.iterations),
        fail_tol: sec.fail_tol.unwrap_or(d.fail_tol),
    }))
}

impl Scenario {
    /// The embedded default scenario.
    pub fn default_scenario() -> Scenario {
        Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>")
            .expect("the embedded default scenario is valid (checked by a unit test)")
    }

    /// Read and resolve a scenario file.
    pub fn from_path(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        // `read_to_string` named no line ("stream did not contain valid UTF-8"), as for a log.
        let text =
            crate::samples::utf8_text(bytes).map_err(|(line, why)| ScenarioError::Parse {
                file: file.clone(),
                message: format!("line {line}: {why}"),
            })?;
        // A file of no key (empty, blank, comments only: a copy that failed, a file cut to
        // nothing) ran as the embedded default, silently: without --config a run says on
        // stderr which embedded scenario it took, with such a file nothing did.
        if holds_no_key(&text) {
            return Err(ScenarioError::Parse {
                file,
                message: "the file holds no section or key (it is empty, or comments only), so \
                          every value would be the embedded default's without a word: leave out \
                          --config for the embedded default, or start from `reach scenario \
                          default`"
                    .into(),
            });
        }
        Scenario::from_toml(&text, &file)
    }

    /// Parse and resolve scenario TOML; `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Scenario, ScenarioError> {
        let parse = |e: toml::de::Error| ScenarioError::Parse {
            file: source.to_string(),
            message: e.to_string().trim_end().to_string(),
        };
        let value: toml::Table = toml::from_str(text)
            .map_err(|e| integer_beyond_toml(text, source, &e).unwrap_or_else(|| parse(e)))?;
        check_tables(&value).map_err(|(field, message)| ScenarioError::Invalid {
            file: source.to_string(),
            field,
            message,
        })?;
        let raw: ScenarioFile = toml::from_str(text).map_err(parse)?;
        Scenario::resolve(raw, text, source)
    }

    /// Fill defaults in and validate. Errors name the field.
    pub fn resolve(raw: ScenarioFile, text: &str, source: &str) -> Result<Scenario, ScenarioError> {
        let invalid = |field: &str, message: String| ScenarioError::Invalid {
            file: source.to_string(),
            field: field.to_string(),
            message,
        };
        let positive = |field: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    field,
                    format!("must be a positive number, got {}", Num(v)),
                ))
            }
        };
        let non_negative = |field: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    field,
                    format!("must be a non-negative number, got {}", Num(v)),
                ))
            }
        };

        let duration = positive("run.duration", raw.run.duration.unwrap_or(10.0))?;
        let dt = positive("run.dt", raw.run.dt.unwrap_or(0.01))?;
        // Checked here, not only where a ROS 2 bag reads them: a bad `[log]` in a scenario
        // replayed on a CSV log was accepted, and refused only once the same scenario met a bag.
        if let Some(log) = &raw.log {
            log.sync_window_ns(dt)
                .map_err(|e| invalid("log.sync_window_s", e))?;
            if let Some(p) = log.gps_origin.and_then(|o| o.problem()) {
                return Err(invalid("log.gps_origin", p));
            }
            if let Some(p) = log.ignore_problem() {
                return Err(invalid("log.ignore", p));
            }
        }
        if dt > duration {
            return Err(invalid(
                "run.dt",
                format!(
                    "step {} s is longer than the run ({} s)",
                    Num(dt),
                    Num(duration)
                ),
            ));
        }
        if duration / dt > MAX_STEPS {
            return Err(invalid(
                "run.duration",
                format!(
                    "{} s at dt = {} s is {:e} steps, more than {MAX_STEPS:e} ({MAX_STEPS_WHY})",
                    Num(duration),
                    Num(dt),
                    duration / dt
                ),
            ));
        }
        // A step below a nanosecond passed while `duration` kept the steps under the bound
        // (`dt = duration = 1e-300` ran, writing times of 300 digits).
        reach::config::check_dt(dt).map_err(|reason| invalid("run.dt", reason))?;
        let seed = raw.run.seed.unwrap_or(1);

        // Fish design: preset or inline segments, never both.
        if raw.fish.name.is_some() && raw.fish.segments.is_none() {
            // It named nothing: a preset carries its own name, and the summary showed that one.
            return Err(invalid(
                "fish.name",
                format!(
                    "names an inline design (`[[fish.segments]]`); the fish here is the preset \
                     `{}`, which carries its own name",
                    raw.fish.preset.as_deref().unwrap_or("paper-sim-5")
                ),
            ));
        }
        let mut design = match (&raw.fish.preset, &raw.fish.segments) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "fish",
                    "give either `preset` or `segments`, not both".into(),
                ));
            }
            (Some(p), None) => {
                FishDesign::preset(p).map_err(|e| invalid("fish.preset", e.to_string()))?
            }
            (None, Some(segs)) => FishDesign {
                name: raw.fish.name.clone().unwrap_or_else(|| "custom".into()),
                segments: segs.clone(),
                ..FishDesign::preset("paper-sim-5").expect("built-in preset")
            },
            (None, None) => FishDesign::preset("paper-sim-5").expect("built-in preset"),
        };
        if let Some(h) = &raw.fish.hydro {
            design.hydro = h.clone();
        }
        design
            .validate()
            .map_err(|e| invalid("fish", e.to_string()))?;
        let n_act = design.n_actuators();

        let resolution = |sec: &ResolutionSection, name: &str, default: Option<usize>| {
            let mut d = design.clone();
            if let Some(list) = &sec.elements {
                if sec.elements_per_segment.is_some() {
                    return Err(invalid(
                        &format!("{name}.elements"),
                        "give either `elements` or `elements_per_segment`, not both".into(),
                    ));
                }
                if list.len() != d.segments.len() {
                    return Err(invalid(
                        &format!("{name}.elements"),
                        format!(
                            "{} entries for a fish of {} segments",
                            list.len(),
                            d.segments.len()
                        ),
                    ));
                }
                for (i, (&k, s)) in list.iter().zip(&mut d.segments).enumerate() {
                    if k == 0 || k > MAX_ELEMENTS_PER_SEGMENT {
                        return Err(invalid(
                            &format!("{name}.elements[{i}]"),
                            format!("must lie in 1..={MAX_ELEMENTS_PER_SEGMENT}, got {k}"),
                        ));
                    }
                    s.elements = k;
                }
            } else if let Some(k) = sec.elements_per_segment.or(default) {
                if k == 0 || k > MAX_ELEMENTS_PER_SEGMENT {
                    return Err(invalid(
                        &format!("{name}.elements_per_segment"),
                        format!("must lie in 1..={MAX_ELEMENTS_PER_SEGMENT}, got {k}"),
                    ));
                }
                d = d.with_elements_per_segment(k);
            }
            if let Some(n) = sec.substeps.filter(|&n| n == 0 || n > 100_000) {
                return Err(invalid(
                    &format!("{name}.substeps"),
                    format!("must lie in 1..=100000, got {n}"),
                ));
            }
            let mut opts = ModelOptions::default();
            if let Some(f) = sec.safety {
                if !(f.is_finite() && f > 0.0 && f <= 1.0) {
                    return Err(invalid(
                        &format!("{name}.safety"),
                        format!("must lie in (0, 1], got {}", Num(f)),
                    ));
                }
                opts.safety = f;
            }
            opts.end_mass = match sec.end_mass.as_deref() {
                None | Some("lumped") => assrsim::EndMass::Lumped,
                Some("corrected") => assrsim::EndMass::Corrected,
                Some(other) => {
                    return Err(invalid(
                        &format!("{name}.end_mass"),
                        format!("must be \"lumped\" or \"corrected\", got \"{other}\""),
                    ));
                }
            };
            Ok((d, opts))
        };
        let (truth_design, truth_options) = resolution(&raw.truth, "truth", None)?;
        if raw.truth.structural_damping.is_some() {
            return Err(invalid(
                "truth.structural_damping",
                "the truth keeps the fish's material damping; a different one is a filter-model \
                 option ([filter_model])"
                    .into(),
            ));
        }
        for (key, given) in [
            ("integrator", raw.truth.integrator.is_some()),
            ("iterations", raw.truth.iterations.is_some()),
            ("fail_tol", raw.truth.fail_tol.is_some()),
        ] {
            if given {
                return Err(invalid(
                    &format!("truth.{key}"),
                    "the truth keeps the explicit reference integrator; the implicit one is a \
                     filter-model option ([filter_model])"
                        .into(),
                ));
            }
        }
        let filter_integrator =
            filter_integrator(&raw.filter_model).map_err(|(f, m)| invalid(&f, m))?;
        let (filter_design, filter_options) = resolution(
            &raw.filter_model,
            "filter_model",
            Some(DEFAULT_FILTER_ELEMENTS),
        )?;

        // Gait: preset, then overrides.
        let g = &raw.gait;
        let preset = g.preset.as_deref().unwrap_or("linear");
        let mut gait =
            Gait::preset(preset, &design).map_err(|e| invalid("gait.preset", e.to_string()))?;
        if let Some(v) = g.c_a {
            gait.c_a = v;
        }
        if let Some(v) = g.c_w {
            gait.c_w = v;
        }
        if let Some(v) = g.c_o {
            gait.c_o = v;
        }
        if let Some(v) = g.omega {
            gait.omega = v;
        }
        if let Some(v) = &g.amplitude {
            gait.amplitude = v.clone();
        }
        if let Some(v) = &g.phase {
            gait.phase = v.clone();
        }
        if let Some(v) = &g.tau_offset {
            gait.tau_offset = v.clone();
        }
        if let Some(v) = g.ramp_s {
            gait.ramp_s = non_negative("gait.ramp_s", v)?;
        }
        if let Some(w) = &g.waveform {
            gait.waveform = *w;
        }
        if g.braking == Some(true) {
            gait = gait.braking();
        }
        gait.validate(n_act)
            .map_err(|e| invalid("gait", e.to_string()))?;
        // The offset enters the law as c_o × tau_offset: with c_o = 0 (the linear preset's) a
        // given tau_offset, even 1e300, ran as if left out.
        if g.tau_offset.is_some() && gait.c_o == 0.0 {
            return Err(invalid(
                "gait.tau_offset",
                format!(
                    "has no effect with gait.c_o = 0 (the torque is c_a A w + c_o tau_offset; \
                     {}): set c_o, or leave tau_offset out",
                    if g.c_o.is_some() {
                        "c_o given as 0".to_string()
                    } else {
                        format!("the `{preset}` preset's c_o")
                    }
                ),
            ));
        }
        // Found by the sweep of 2026-12-24, each of which ran: a gait that drives no torque, one
        // of zero frequency, and a ramp longer than the run (1e300 s), under which the torque
        // stayed near zero all run. The estimator then had nothing to see health by.
        let drives = gait.amplitude.iter().any(|a| gait.c_a * a != 0.0)
            || gait.tau_offset.iter().any(|o| gait.c_o * o != 0.0);
        if !drives {
            return Err(invalid(
                "gait",
                "drives no torque: c_a x amplitude and c_o x tau_offset are zero on every \
                 actuator, so the fish does not move and no measurement depends on health"
                    .into(),
            ));
        }
        // The same, and its opposite, by the static bend each torque gives (torque times the
        // actuator's compliance; a preset's amplitude bends by PRESET_BEND): `c_a = 5e-324` or
        // an amplitude of 1e-300 N*m passed the test for zero and ran a fish that never moved,
        // and `c_a = 1e300` ran until the truth blew up (exit 1, as a failure of the machine's).
        let bend = |k: usize| {
            let c = design.actuator_compliance(k).unwrap_or(f64::NAN);
            let a = gait.amplitude.get(k).map_or(0.0, |a| (gait.c_a * a).abs());
            let o = gait.tau_offset.get(k).map_or(0.0, |o| (gait.c_o * o).abs());
            (a * c, o * c)
        };
        let bends: Vec<(f64, f64)> = (0..n_act).map(bend).collect();
        let largest = bends
            .iter()
            .enumerate()
            .map(|(k, &(a, o))| (k, a.max(o)))
            .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m });
        if largest.1 < MIN_GAIT_BEND {
            return Err(invalid(
                "gait",
                format!(
                    "drives no measurable torque: the largest static bend it gives (torque times \
                     the actuator's compliance; the preset's gives {} rad) is {} rad, on A{}, \
                     below {} rad: the fish would not move",
                    Num(assrsim::gait::PRESET_BEND),
                    Num(largest.1),
                    largest.0 + 1,
                    Num(MIN_GAIT_BEND)
                ),
            ));
        }
        if largest.1 > MAX_GAIT_BEND {
            let field = match (bends[largest.0].0 >= bends[largest.0].1, g) {
                (true, GaitSection { c_a: Some(_), .. }) if g.amplitude.is_none() => "gait.c_a",
                (true, _) => "gait.amplitude",
                (false, GaitSection { c_o: Some(_), .. }) if g.tau_offset.is_none() => "gait.c_o",
                (false, _) => "gait.tau_offset",
            };
            return Err(invalid(
                field,
                format!(
                    "bends A{} by {} rad statically (torque times the actuator's compliance; the \
                     preset's gives {} rad), more than {} rad, a full turn, as a log's bend may \
                     not be: is the torque in N*mm, or c_a or c_o too large?",
                    largest.0 + 1,
                    Num(largest.1),
                    Num(assrsim::gait::PRESET_BEND),
                    Num(MAX_GAIT_BEND)
                ),
            ));
        }
        // The key a frequency error names: the one the scenario set of c_w x omega.
        let frequency_field = if g.omega.is_some() {
            "gait.omega"
        } else {
            "gait.c_w"
        };
        // Zero to a run's precision: the wave turns by less than 1e-12 rad a step, so even
        // the longest run (MAX_STEPS) sees it turn by a few millionths of a radian
        // (`omega = 5e-324` passed the test for zero). By the step, not the run: a run of a
        // few steps is short, not constant.
        let advance = (gait.c_w * gait.omega).abs() * dt;
        if advance < MIN_GAIT_STEP_ADVANCE && gait.amplitude.iter().any(|a| gait.c_a * a != 0.0) {
            return Err(invalid(
                frequency_field,
                format!(
                    "the gait's angular frequency c_w x omega is 0 (c_w = {}, omega = {} rad/s) \
                     or so small that the wave turns by {} rad a step of run.dt (at least {} \
                     rad): the wave would be a constant torque c_a A sin(phi); for a static bend \
                     set c_a = 0 and give c_o and tau_offset",
                    Num(gait.c_w),
                    Num(gait.omega),
                    Num(advance),
                    Num(MIN_GAIT_STEP_ADVANCE)
                ),
            ));
        }
        // Only a ramp given: the default half second is a convenience a short test run
        // keeps.
        if g.ramp_s.is_some_and(|r| r >= duration) {
            return Err(invalid(
                "gait.ramp_s",
                format!(
                    "the amplitude ramp of {} s is not shorter than the run ({} s: run.duration, \
                     or --duration): the gait would never reach its amplitude",
                    Num(gait.ramp_s),
                    Num(duration)
                ),
            ));
        }
        // A gait at or above the Nyquist frequency of the step cannot be followed by samples
        // one step apart (and `omega = 1e300` ran on as noise).
        let w = (gait.c_w * gait.omega).abs();
        if w >= std::f64::consts::PI / dt {
            return Err(invalid(
                frequency_field,
                format!(
                    "the gait's angular frequency c_w × omega = {} rad/s is at or above the \
                     Nyquist frequency of run.dt = {} s, π / dt = {} rad/s: samples one step \
                     apart cannot follow it",
                    Num(w),
                    Num(dt),
                    Num(std::f64::consts::PI / dt)
                ),
            ));
        }

        // Filter settings (validated before health, whose bounds they carry).
        let f = &raw.filter;
        let bounds = match f.health_bounds.as_deref() {
            None => [0.0, 1.5],
            Some(&[lo, hi]) => [lo, hi],
            Some(v) => {
                return Err(invalid(
                    "filter.health_bounds",
                    format!("must be [low, high], got {} values", v.len()),
                ));
            }
        };
        reach::config::check_health_bounds(bounds[0], bounds[1])
            .map_err(|reason| invalid("filter.health_bounds", reason))?;
        // A scaling key of another scheme would be ignored: refuse it rather than let a user
        // believe `kappa = 3` changed the paper points (the sweep of 2026-12-23).
        let sigma_kind = f.sigma.unwrap_or(SigmaKind::Paper);
        let (scheme, used): (&str, &[&str]) = match sigma_kind {
            SigmaKind::Paper => ("paper", &["n_sigma"]),
            SigmaKind::Julier => ("julier", &["kappa"]),
            SigmaKind::Merwe => ("merwe", &["alpha", "beta", "kappa"]),
            SigmaKind::Simplex => ("simplex", &[]),
            SigmaKind::PairedSimplex => ("paired-simplex", &[]),
            SigmaKind::HealthFirst => ("health-first", &[]),
        };
        for (key, given) in [
            ("n_sigma", f.n_sigma.is_some()),
            ("alpha", f.alpha.is_some()),
            ("beta", f.beta.is_some()),
            ("kappa", f.kappa.is_some()),
        ] {
            if given && !used.contains(&key) {
                return Err(invalid(
                    &format!("filter.{key}"),
                    format!(
                        "has no effect with sigma = \"{scheme}\", which takes {} (remove it, or choose the scheme it belongs to)",
                        if used.is_empty() {
                            "no scaling key".to_string()
                        } else {
                            format!("only {}", used.join(", "))
                        }
                    ),
                ));
            }
        }
        let sd =
            |field: &str, v: Option<f64>, default: f64| non_negative(field, v.unwrap_or(default));
        let filter = FilterSettings {
            sigma: f.sigma.unwrap_or(SigmaKind::Paper),
            n_sigma: f
                .n_sigma
                .map(|v| positive("filter.n_sigma", v))
                .transpose()?,
            alpha: positive("filter.alpha", f.alpha.unwrap_or(1e-3))?,
            beta: non_negative("filter.beta", f.beta.unwrap_or(2.0))?,
            kappa: f.kappa.unwrap_or(0.0),
            p0_position_sd: sd("filter.p0_position_sd", f.p0_position_sd, 1e-3)?,
            p0_rate_sd: sd("filter.p0_rate_sd", f.p0_rate_sd, 1e-3)?,
            p0_health_sd: sd("filter.p0_health_sd", f.p0_health_sd, 0.1)?,
            q_position_sd: sd("filter.q_position_sd", f.q_position_sd, 1e-5)?,
            q_rate_sd: sd("filter.q_rate_sd", f.q_rate_sd, 1e-3)?,
            p0_angle_sd: 0.0,
            p0_angular_rate_sd: 0.0,
            q_angle_sd: 0.0,
            q_angular_rate_sd: 0.0,
            reset_modes_below_hz: f
                .reset_modes_below_hz
                .map(|v| positive("filter.reset_modes_below_hz", v))
                .transpose()?,
            modal_sigma_points: f.modal_sigma_points.unwrap_or(false),
            reset_body_covariance: f
                .reset_body_covariance
                .unwrap_or(f.reset_modes_below_hz.is_some()),
            restart_health_after_ramp: f.restart_health_after_ramp.unwrap_or(false),
            q_health_sd: sd("filter.q_health_sd", f.q_health_sd, 0.03)?,
            initial_health: f.initial_health.unwrap_or(1.0),
            health_bounds: bounds,
            parallel: f.parallel.unwrap_or(true),
            batch_sigma_points: f.batch_sigma_points.unwrap_or(true),
        };
        // The angle DOF default to the position / rate values.
        let mut filter = filter;
        filter.p0_angle_sd = sd("filter.p0_angle_sd", f.p0_angle_sd, filter.p0_position_sd)?;
        filter.p0_angular_rate_sd = sd(
            "filter.p0_angular_rate_sd",
            f.p0_angular_rate_sd,
            filter.p0_rate_sd,
        )?;
        filter.q_angle_sd = sd("filter.q_angle_sd", f.q_angle_sd, filter.q_position_sd)?;
        filter.q_angular_rate_sd = sd(
            "filter.q_angular_rate_sd",
            f.q_angular_rate_sd,
            filter.q_rate_sd,
        )?;
        if !f.kappa.unwrap_or(0.0).is_finite() {
            return Err(invalid("filter.kappa", "must be finite".into()));
        }
        if !(filter.initial_health >= bounds[0] && filter.initial_health <= bounds[1]) {
            return Err(invalid(
                "filter.initial_health",
                format!(
                    "{} lies outside filter.health_bounds [{}, {}]",
                    Num(filter.initial_health),
                    Num(bounds[0]),
                    Num(bounds[1])
                ),
            ));
        }

        // Health schedule: left out, the embedded default's failure; `health = []`, none.
        let events = match &raw.health {
            Some(h) => h.clone(),
            None => default_file().health.clone().unwrap_or_default(),
        };
        for (i, ev) in events.iter().enumerate() {
            if ev.actuator == 0 || ev.actuator > n_act {
                return Err(invalid(
                    &format!("health[{i}].actuator"),
                    format!(
                        "actuator {} does not exist (the fish has A1..A{n_act})",
                        ev.actuator
                    ),
                ));
            }
            non_negative(&format!("health[{i}].time"), ev.time)?;
            non_negative(&format!("health[{i}].ramp_s"), ev.ramp_s)?;
            if !(ev.value.is_finite() && ev.value >= 0.0) {
                return Err(invalid(
                    &format!("health[{i}].value"),
                    format!(
                        "must be a finite number >= 0 (0 = failed, 1 = full torque), got {}",
                        Num(ev.value)
                    ),
                ));
            }
            // The truth's health is clamped to the filter's bounds: outside them the value
            // would be replaced silently (2.0 swam at 1.5).
            if !(bounds[0]..=bounds[1]).contains(&ev.value) {
                return Err(invalid(
                    &format!("health[{i}].value"),
                    format!(
                        "{} lies outside filter.health_bounds [{}, {}], which the true health is clamped to",
                        Num(ev.value),
                        Num(bounds[0]),
                        Num(bounds[1])
                    ),
                ));
            }
        }
        // Two events of one actuator at one time contradict each other (the sweep of
        // 2026-12-23 found the last one taken silently).
        for (j, b) in events.iter().enumerate() {
            if let Some(i) = events[..j]
                .iter()
                .position(|a| a.actuator == b.actuator && a.time == b.time)
            {
                return Err(invalid(
                    &format!("health[{j}]"),
                    format!(
                        "A{} already has an event at t = {} s (health[{i}]): one value per actuator and time",
                        b.actuator,
                        Num(b.time)
                    ),
                ));
            }
        }
        let health = HealthSchedule {
            events,
            bounds: (bounds[0], bounds[1]),
        };
        health
            .validate(n_act)
            .map_err(|e| invalid("health", e.to_string()))?;

        // Sensors: one entry per physical sensor. Left out, the embedded default's: a bend
        // sensor on every actuator (the default lists all five of the paper fish).
        let sections = match &raw.sensors {
            Some(list) if list.is_empty() => {
                return Err(invalid(
                    "sensors",
                    "the list is empty: the filter would run blind (give at least one \
                     [[sensors]] entry, or leave the key out for a bend sensor on every actuator)"
                        .into(),
                ));
            }
            Some(list) => list.clone(),
            None => vec![SensorSection {
                kind: SensorKind::Bend,
                actuators: (1..=n_act).collect(),
                covariance: None,
                rate: None,
                filter_covariance: None,
            }],
        };
        let mut sensors = Vec::new();
        let mut filter_covariance = Vec::new();
        for (i, s) in sections.iter().enumerate() {
            let field = |k: &str| format!("sensors[{i}].{k}");
            if let Some(r) = s.rate {
                positive(&field("rate"), r)?;
                if r > 1.0 / dt * (1.0 + 1e-9) {
                    return Err(invalid(
                        &field("rate"),
                        format!(
                            "{} Hz is faster than the step rate {} Hz",
                            Num(r),
                            Num(1.0 / dt)
                        ),
                    ));
                }
            }
            let actuators: Vec<Option<usize>> = match s.kind {
                SensorKind::Gps => {
                    if !s.actuators.is_empty() {
                        return Err(invalid(
                            &field("actuators"),
                            "a gps sensor sits on the head; give no actuators".into(),
                        ));
                    }
                    vec![None]
                }
                _ => {
                    if s.actuators.is_empty() {
                        return Err(invalid(
                            &field("actuators"),
                            "list at least one actuator".into(),
                        ));
                    }
                    let mut seen = Vec::new();
                    for &a in &s.actuators {
                        if a == 0 || a > n_act {
                            return Err(invalid(
                                &field("actuators"),
                                format!("actuator {a} does not exist (the fish has A1..A{n_act})"),
                            ));
                        }
                        if seen.contains(&a) {
                            return Err(invalid(
                                &field("actuators"),
                                format!("actuator {a} listed twice"),
                            ));
                        }
                        seen.push(a);
                    }
                    s.actuators.iter().map(|&a| Some(a)).collect()
                }
            };
            let default_cov = Sensor::default_covariance(s.kind);
            let check_cov = |name: &str, c: &Vec<f64>| -> Result<Vec<f64>, ScenarioError> {
                if c.len() != default_cov.len() {
                    return Err(invalid(
                        &field(name),
                        format!(
                            "{} has {} components, got {} values",
                            match s.kind {
                                SensorKind::Gps => "a GPS",
                                SensorKind::Imu => "an IMU",
                                SensorKind::Bend => "a bend sensor",
                            },
                            default_cov.len(),
                            c.len()
                        ),
                    ));
                }
                let units = match s.kind {
                    SensorKind::Gps => ["m", "m", ""],
                    SensorKind::Imu => ["m/s^2", "m/s^2", "rad/s"],
                    SensorKind::Bend => ["rad", "", ""],
                };
                let min_sd = Sensor::min_noise_sd(s.kind);
                for (i, (&v, sd)) in c.iter().zip(Sensor::max_noise_sd(s.kind)).enumerate() {
                    positive(&field(name), v)?;
                    if v < min_sd[i] * min_sd[i] {
                        return Err(invalid(
                            &field(name),
                            format!(
                                "component {i}: a variance of {} (an sd of {} {}) is less than \
                                 the smallest noise such a sensor can have, an sd of {:.1e} {} \
                                 (a double's resolution over its full range; \
                                 docs/design/formats.md)",
                                Num(v),
                                Num(v.sqrt()),
                                units[i],
                                min_sd[i],
                                units[i]
                            ),
                        ));
                    }
                    // A noise larger than the quantity's full range measures nothing; a
                    // covariance of 1e300 was accepted, and its readings were 1e150.
                    if v > sd * sd {
                        return Err(invalid(
                            &field(name),
                            format!(
                                "component {i}: a variance of {} (an sd of {} {}) is more than the \
                                 largest noise such a sensor can have, an sd of {} {} \
                                 (docs/design/formats.md)",
                                Num(v),
                                Num(v.sqrt()),
                                units[i],
                                Num(sd),
                                units[i]
                            ),
                        ));
                    }
                }
                Ok(c.clone())
            };
            let covariance = match &s.covariance {
                Some(c) => check_cov("covariance", c)?,
                None => default_cov.clone(),
            };
            let r = match &s.filter_covariance {
                Some(c) => check_cov("filter_covariance", c)?,
                None => covariance.clone(),
            };
            for a in actuators {
                let covariance = covariance.clone();
                filter_covariance.push(r.clone());
                sensors.push(Sensor {
                    kind: s.kind,
                    actuator: a,
                    covariance,
                    rate_hz: s.rate,
                });
            }
        }
        for (i, s) in sensors.iter().enumerate() {
            if sensors[..i]
                .iter()
                .any(|o| o.kind == s.kind && o.actuator == s.actuator)
            {
                return Err(invalid(
                    "sensors",
                    format!(
                        "{:?} sensor on {} is listed twice",
                        s.kind,
                        s.actuator
                            .map(|a| format!("A{a}"))
                            .unwrap_or("the head".into())
                    ),
                ));
            }
        }

        // Checked with the rest of the estimator's settings by `EstimatorConfig::validate`
        // below, which names the same fields.
        let window = raw.consistency.window.unwrap_or(50);
        let alpha = raw.consistency.alpha.unwrap_or(0.05);

        let formats = raw
            .output
            .formats
            .clone()
            .unwrap_or_else(|| vec![OutputFormat::Csv, OutputFormat::Mcap]);

        let alarm = raw
            .alarm
            .resolve()
            .map_err(|(field, message)| invalid(&field, message))?;
        let divergence = raw
            .divergence
            .resolve()
            .map_err(|(field, message)| invalid(&field, message))?;
        let change = raw.health_change.resolve();
        let health_noise = raw.health_noise.resolve();

        let filter_resolution_default =
            raw.filter_model.elements.is_none() && raw.filter_model.elements_per_segment.is_none();
        let filter_design = if filter_resolution_default {
            filter_design.with_elements_per_segment(default_filter_elements(&sensors))
        } else {
            filter_design
        };
        let filter_end_mass_default = raw.filter_model.end_mass.is_none();
        let mut filter_options = filter_options;
        if filter_end_mass_default {
            filter_options.end_mass = default_filter_end_mass(&sensors);
        }
        let filter_damping_default = raw.filter_model.structural_damping.is_none();
        let mut filter_design = filter_design;
        filter_design.structural_damping = match raw.filter_model.structural_damping {
            None => default_filter_damping(
                truth_design.structural_damping,
                &filter_design,
                filter_options,
                &sensors,
            ),
            Some(b) if b.is_finite() && (0.0..=assrsim::MAX_STRUCTURAL_DAMPING).contains(&b) => b,
            Some(b) => {
                return Err(invalid(
                    "filter_model.structural_damping",
                    format!(
                        "must lie in [0, {}] s (above, the bending modes are overdamped), got {}",
                        assrsim::MAX_STRUCTURAL_DAMPING,
                        Num(b)
                    ),
                ));
            }
        };
        let scenario = Scenario {
            name: raw.run.name.clone().unwrap_or_else(|| "unnamed".into()),
            source: source.to_string(),
            text: text.to_string(),
            duration,
            dt,
            seed,
            truth_design,
            filter_design,
            filter_resolution_default,
            filter_end_mass_default,
            filter_damping_default,
            truth_substeps: raw.truth.substeps,
            filter_substeps: raw.filter_model.substeps,
            filter_integrator,
            truth_options,
            filter_options,
            gait,
            health,
            sensors,
            filter_covariance,
            filter,
            window,
            alpha,
            formats,
            alarm,
            divergence,
            change,
            health_noise,
        };
        scenario
            .estimator_config()
            .validate()
            .map_err(|e| invalid(&e.field, e.message))?;
        scenario
            .simulation_config()
            .validate()
            .map_err(|e| invalid(&e.field, e.message))?;
        // As the rest of `[log]`: a `[log.topics]` naming a measurement the scenario does not
        // have (`bend_9`), or feeding one twice or not at all, ran `simulate` and the CSV
        // replays with exit 0, and was refused only once the scenario met a ROS 2 bag.
        // Without `[log.topics]` the default topics are checked against `[log] ignore`.
        if let Some(log) = &raw.log {
            if let Some(e) = crate::mcap_in::topics_problem(&scenario, log) {
                let e = e.strip_prefix(&format!("{source}: ")).unwrap_or(&e);
                let field = if log.topics.is_empty() {
                    "log.ignore"
                } else {
                    "log.topics"
                };
                return Err(invalid(field, e.to_string()));
            }
        }
        Ok(scenario)
    }

    /// The estimator's configuration: the filter model, the gait, the sensors with the
    /// filter's R, and every policy. Front ends add the lab options (delay, stiffness scales,
    /// steps per sample) on top.
    pub fn estimator_config(&self) -> EstimatorConfig {
        let sensors = self
            .sensors
            .iter()
            .zip(&self.filter_covariance)
            .map(|(s, r)| Sensor {
                covariance: r.clone(),
                ..s.clone()
            })
            .collect();
        EstimatorConfig {
            design: self.filter_design.clone(),
            model_options: self.filter_options,
            substeps: self.filter_substeps,
            integrator: self.filter_integrator,
            filter: self.filter.clone(),
            consistency: ConsistencySettings {
                window: self.window,
                alpha: self.alpha,
            },
            alarm: self.alarm,
            divergence: self.divergence,
            change: self.change,
            health_noise: self.health_noise,
            ..EstimatorConfig::new(
                self.filter_design.clone(),
                self.gait.clone(),
                sensors,
                self.dt,
            )
        }
    }

    /// The truth side of `reach simulate`: truth model, health schedule, sensors with their
    /// true noise, seed.
    pub fn simulation_config(&self) -> SimulationConfig {
        SimulationConfig {
            design: self.truth_design.clone(),
            model_options: self.truth_options,
            substeps: self.truth_substeps,
            gait: self.gait.clone(),
            health: self.health.clone(),
            sensors: self.sensors.clone(),
            dt: self.dt,
            duration: self.duration,
            seed: self.seed,
        }
    }

    /// Replaces the sensors; the filter's measurement noise becomes theirs, and a default
    /// filter resolution and end mass follow them ([`default_filter_elements`],
    /// [`default_filter_end_mass`]).
    pub fn set_sensors(&mut self, sensors: Vec<Sensor>) {
        self.filter_covariance = sensors.iter().map(|s| s.covariance.clone()).collect();
        if self.filter_resolution_default {
            self.filter_design = self
                .filter_design
                .clone()
                .with_elements_per_segment(default_filter_elements(&sensors));
        }
        if self.filter_end_mass_default {
            self.filter_options.end_mass = default_filter_end_mass(&sensors);
        }
        self.sensors = sensors;
        self.refresh_filter_damping();
    }

    /// With `[filter_model] structural_damping` left out, the filter model's damping for its
    /// present resolution and sensors ([`default_filter_damping`]); to call after either
    /// changes (as `--filter-elements` does).
    pub fn refresh_filter_damping(&mut self) {
        if self.filter_damping_default {
            self.filter_design.structural_damping = default_filter_damping(
                self.truth_design.structural_damping,
                &self.filter_design,
                self.filter_options,
                &self.sensors,
            );
        }
    }

    /// Filter-model elements per segment, as a summary states it: `2` when uniform, else the
    /// list (`1,2,3,2,1`), followed by ` (corrected ends)` with `end_mass = "corrected"`.
    pub fn filter_resolution(&self) -> String {
        let ends = match self.filter_options.end_mass {
            assrsim::EndMass::Lumped => "",
            assrsim::EndMass::Corrected => " (corrected ends)",
        };
        format!("{}{ends}", self.filter_elements_text())
    }

    fn filter_elements_text(&self) -> String {
        let e: Vec<usize> = self
            .filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .collect();
        if e.windows(2).all(|w| w[0] == w[1]) {
            e.first().map(|k| k.to_string()).unwrap_or_default()
        } else {
            e.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(",")
        }
    }

    /// The warnings for health events at or after the run's end, which never happen: given by
    /// `reach simulate` on stderr (with or without `--quiet`: they change what the run means)
    /// and by Python's `reach.simulate` through `warnings.warn`, which gave none.
    pub fn late_health_warnings(&self) -> Vec<String> {
        // The end of the steps run: for a duration between two steps (which
        // `duration_steps_warning` names) the nearest step's, else the duration as given, so
        // that an event at exactly the end is still one that never happens. An event at
        // 0.016 s of `--duration 0.015` at dt 0.01 was said never to happen while the run,
        // to 0.02 s, failed A1 in its last step.
        let end = if self.duration_steps_warning().is_some() {
            self.n_steps() as f64 * self.dt
        } else {
            self.duration
        };
        self.health
            .events
            .iter()
            .enumerate()
            .filter_map(|(i, ev)| {
                if ev.time >= end {
                    return Some(format!(
                        "warning: {}: health[{i}] (A{} at t = {} s) is at or after the run's end \
                         ({} s): it never happens",
                        self.source,
                        ev.actuator,
                        Num(ev.time),
                        Num(end)
                    ));
                }
                // The same by its ramp: `ramp_s = 1e300` started in the run but moved the health
                // by nothing before its end, without a word.
                let reached = (end - ev.time) / ev.ramp_s;
                (ev.ramp_s > 0.0 && reached < MIN_RAMP_REACHED).then(|| {
                    format!(
                        "warning: {}: health[{i}] (A{} from t = {} s, ramp_s = {} s) reaches {} % \
                         of its change by the run's end ({} s): it hardly happens",
                        self.source,
                        ev.actuator,
                        Num(ev.time),
                        Num(ev.ramp_s),
                        Num(reached * 100.0),
                        Num(end)
                    )
                })
            })
            .collect()
    }

    /// The stderr warning for an IMU on an actuator whose filter-model segment has fewer than
    /// [`IMU_FILTER_ELEMENTS`] elements: a resolution given explicitly (a left-out one is
    /// already [`default_filter_elements`]). Such a filter runs, but it cannot predict the
    /// acceleration the IMU reads, so its health is that of a model error, not of the robot.
    pub fn imu_resolution_warning(&self) -> Option<String> {
        let actuator_elements: Vec<usize> = self
            .filter_design
            .segments
            .iter()
            .filter(|s| s.kind == assrsim::SegmentKind::Actuator)
            .map(|s| s.elements)
            .collect();
        let coarse: Vec<String> = self
            .sensors
            .iter()
            .filter(|s| s.kind == SensorKind::Imu)
            .filter_map(|s| s.actuator)
            .filter(|&a| {
                actuator_elements
                    .get(a.wrapping_sub(1))
                    .is_some_and(|&k| k < IMU_FILTER_ELEMENTS)
            })
            .map(|a| format!("A{a}"))
            .collect();
        (!coarse.is_empty()).then(|| {
            format!(
                "{}: warning: the IMU on {} sits on a filter-model segment of fewer than {IMU_FILTER_ELEMENTS} elements, which cannot predict the acceleration it reads; leave `[filter_model] elements_per_segment` out (the cheapest resolution the sensors need) or give at least {IMU_FILTER_ELEMENTS}",
                self.source,
                coarse.join(", ")
            )
        })
    }

    /// Number of actuators.
    pub fn n_actuators(&self) -> usize {
        self.truth_design.n_actuators()
    }

    /// Number of output steps (excluding t = 0).
    pub fn n_steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }

    /// The warning for a `run.duration` (or `--duration`) that is not a whole number of steps
    /// of `run.dt`: the run has [`Scenario::n_steps`] steps, the nearest count, and so ends
    /// before or after the time asked for. `--duration 0.015` at dt 0.01 ran to 0.02 s, and
    /// 1.005 stopped at 1 s, without a word, while `summary.json` recorded the time asked for
    /// as `duration_s`. A millionth of a step is rounding (1/12 s written to 13 digits).
    pub fn duration_steps_warning(&self) -> Option<String> {
        let steps = self.duration / self.dt;
        let whole = steps.round();
        ((steps - whole).abs() > 1e-6 * whole.max(1.0)).then(|| {
            format!(
                "warning: {}: run.duration {} s is {} steps of run.dt = {} s, not a whole \
                 number: the run takes {} steps, to t = {} s",
                self.source,
                Num(self.duration),
                Num(steps),
                Num(self.dt),
                self.n_steps(),
                Num(self.n_steps() as f64 * self.dt)
            )
        })
    }
}

/// How the body of `log` (the robot a log was recorded on, `log_label` such as "the recorded
/// robot") differs from that of `model` (the scenario it is read with, `model_label` such as
/// "the fish of robot.toml"), or None when they are the same robot: the same number of
/// actuators and, segment by segment from the head, the same kind, length, cross-section and
/// tapers (lengths and sizes to a relative 1e-9). The element counts and the material are the
/// model's choice (`[truth]`, `[filter_model]`, `--stiffness`) and are not compared.
pub fn body_mismatch(
    log: &FishDesign,
    log_label: &str,
    model: &FishDesign,
    model_label: &str,
) -> Option<String> {
    let (na, nb) = (log.n_actuators(), model.n_actuators());
    if na != nb {
        return Some(format!(
            "{log_label} has {na} actuators, {model_label} {nb}"
        ));
    }
    if log.segments.len() != model.segments.len() {
        return Some(format!(
            "{log_label} has {} segments, {model_label} {}",
            log.segments.len(),
            model.segments.len()
        ));
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let section = |s: &assrsim::CrossSection| match *s {
        assrsim::CrossSection::Circle { diameter } => vec![diameter],
        assrsim::CrossSection::Ellipse { height, width } => vec![f64::NAN, height, width],
    };
    let taper = |t: Option<f64>| t.unwrap_or(1.0);
    for (i, (a, b)) in log.segments.iter().zip(&model.segments).enumerate() {
        let (sa, sb) = (section(&a.section), section(&b.section));
        let same_section = sa.len() == sb.len()
            && sa
                .iter()
                .zip(&sb)
                .all(|(x, y)| (x.is_nan() && y.is_nan()) || close(*x, *y));
        let what = if a.kind != b.kind {
            format!("kind {:?} against {:?}", a.kind, b.kind)
        } else if !close(a.length, b.length) {
            format!("length {} m against {} m", Num(a.length), Num(b.length))
        } else if !same_section {
            format!("section {:?} against {:?}", a.section, b.section)
        } else if !close(taper(a.taper), taper(b.taper))
            || !close(taper(a.lateral_taper), taper(b.lateral_taper))
        {
            format!(
                "taper {:?}/{:?} against {:?}/{:?}",
                a.taper, a.lateral_taper, b.taper, b.lateral_taper
            )
        } else {
            continue;
        };
        return Some(format!(
            "segment {} (head first) differs between {log_label} and {model_label}: {what}",
            i + 1
        ));
    }
    None
}
