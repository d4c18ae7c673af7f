//! The bounds a scenario's values must keep, and the check of a `--duration` override against
//! them.

use reach::error::Num;

use super::{Scenario, ScenarioFile};

/// Largest `elements_per_segment` a scenario may ask for (the paper uses 4).
pub const MAX_ELEMENTS_PER_SEGMENT: usize = 1000;

/// Largest number of steps (`duration / dt`) of one run: 2e6, 5.6 h at 100 Hz. A run holds
/// its records in memory until it writes them all or none, about 1.3 kB a step with the
/// default fish (measured: 19 MB at 5 000 steps, 39 MB at 20 000), so 2e6 steps take about
/// 2.6 GB. The former 1e8 would have taken 130 GB, and `simulate --duration 9e5` aborted
/// allocating. A longer run is a stream (`reach stream`), which keeps nothing per sample.
pub const MAX_STEPS: f64 = 2e6;

/// Why [`MAX_STEPS`] bounds a run, said with the refusal.
pub const MAX_STEPS_WHY: &str = "a run holds its records in memory, about 1.3 kB a step; \
                             `reach stream` takes a longer log";

/// Smallest static bend (torque times compliance) a gait must give some actuator: below, the
/// fish does not move measurably (a bend sensor's noise is about 0.01 rad). Units: rad.
pub const MIN_GAIT_BEND: f64 = 1e-9;

/// Share of a health event's change its ramp must reach by the run's end not to be warned
/// about as hardly happening ([`Scenario::late_health_warnings`]).
pub const MIN_RAMP_REACHED: f64 = 1e-3;

/// Largest static bend a gait may give an actuator: a full turn, the bend a log's angle may not
/// pass either. Units: rad.
pub const MAX_GAIT_BEND: f64 = 2.0 * std::f64::consts::PI;

/// Smallest angle the gait's wave must turn by in a step (`c_w` x `omega` x `run.dt`): over
/// the longest run, [`MAX_STEPS`] steps, a few millionths of a radian. Units: rad.
pub const MIN_GAIT_STEP_ADVANCE: f64 = 1e-12;

/// Check a `--duration` override of a run at step `dt` (s) against the bound a scenario's own
/// `run.duration` has: at least one step and at most [`MAX_STEPS`], which every command must
/// enforce before it allocates a run's records. The error is the option's message.
pub fn check_duration_override(duration: f64, dt: f64) -> Result<(), String> {
    if duration.is_finite() && duration >= dt && duration / dt <= MAX_STEPS {
        Ok(())
    } else {
        Err(format!(
            "--duration: must be a number of seconds from the step ({} s) to {MAX_STEPS:e} steps, got {} ({MAX_STEPS_WHY})",
            Num(dt),
            Num(duration)
        ))
    }
}

/// The error of a `--duration` override, `duration` (s), of the scenario `sc`: the bound
/// [`check_duration_override`] enforces, then every check the scenario's own `run.duration`
/// goes through, by resolving its text again with the override in place (`[gait] ramp_s = 10`
/// with `--duration 5` ran a gait that never reached its amplitude, while `run.duration = 5`
/// was refused). `None` when the override is valid.
pub fn duration_override_problem(sc: &Scenario, duration: f64) -> Option<String> {
    if let Err(e) = check_duration_override(duration, sc.dt) {
        return Some(e);
    }
    let mut raw: ScenarioFile = match toml::from_str(&sc.text) {
        Ok(raw) => raw,
        // The text was resolved once already, so this is no input's fault.
        Err(e) => {
            return Some(format!(
                "--duration: the scenario's text no longer parses: {e}"
            ));
        }
    };
    raw.run.duration = Some(duration);
    Scenario::resolve(raw, &sc.text, &sc.source)
        .err()
        .map(|e| format!("--duration {}: {e}", Num(duration)))
}
