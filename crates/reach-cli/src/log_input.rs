//! What `reach replay` and `reach stream` share: the lab options that turn a scenario into the
//! estimator's configuration for a log, the scenario chosen for a log when none is given, and
//! the mapping of a trial-log row to the estimator's measurement vector.

use reach::EstimatorConfig;

use crate::calibrate::Calibration;
use crate::scenario::{DEFAULT_SCENARIO, Scenario};
use crate::trial::{SignalKind, TrialHeader, TrialRow};

/// Relative difference between a log's sample period and the scenario's `run.dt` beyond which
/// replay and stream refuse the log: the estimator steps on the scenario's time grid, so a log
/// at another rate needs a scenario written for it. The period is read by [`clock_period`],
/// whose jitter error [`CLOCK_INTERVALS`] bounds; 1 % is then the rate itself (a 12 Hz log
/// stamped to the millisecond, 83 ms for 83.3 ms, is 0.4 % off per interval but not in rate).
pub const PERIOD_TOLERANCE: f64 = 0.01;

/// Sample intervals (the first ones between accepted rows) from which `reach replay`,
/// `reach stream` and the Python `Estimator.push` judge the log's clock, with one function
/// ([`check_clock`]) on the same intervals: a stream cannot wait for the whole log, so replay
/// judges the same beginning, and one log gets one answer (a jittery clock passed replay's
/// whole-log median and failed the stream's median of five). A shorter log is judged on all
/// its intervals, at its end in a stream.
///
/// Why 20: a lab clock is a DAQ or driver on a host that is not real time, which stamps each
/// sample when its thread runs: scheduling latency of 0.1 to 1 ms, i.e. up to 10 % of a period
/// at 100 Hz (about 1 % of the lab fish's 12 Hz), while its crystal drifts by under 100 ppm.
/// The period over N intervals errs by at most twice the stamps' jitter over N, so with 20 a
/// clock at the right rate whose every stamp lies anywhere within ±10 % of a period of its
/// nominal time reads within 1 % (accepted), and a rate 3 % off is refused whatever such
/// jitter does. A stream emits at most these many rows before refusing a wrong rate.
pub const CLOCK_INTERVALS: usize = 20;

/// A gap between two rows of this many sample periods or more gets a warning on stderr (the
/// filter predicts through it; the missing samples are counted as `gap_samples`).
pub const GAP_WARNING_PERIODS: f64 = 5.0;

/// The sample period of a clock from consecutive intervals: their whole span over the number of
/// periods it holds, each interval counted as `round(interval / median)` periods (at least one).
/// The median of a few jittery intervals is as jittery as one of them; the span's error is only
/// that of its two end stamps, shared out over all the periods, and a gap (missing samples)
/// counts its missing periods rather than stretching the estimate. `None` when empty.
pub fn clock_period(intervals: &[f64]) -> Option<f64> {
    let m = median(intervals)?;
    let periods: f64 = intervals.iter().map(|d| (d / m).round().max(1.0)).sum();
    Some(intervals.iter().sum::<f64>() / periods)
}

/// The one clock check of replay, stream and the Python estimator: the period of the log's first
/// (at most [`CLOCK_INTERVALS`]) `intervals` ([`clock_period`]) must lie within
/// [`PERIOD_TOLERANCE`] of the scenario's step. The reason names the intervals it judged.
pub fn check_clock(intervals: &[f64], sc: &Scenario) -> Result<(), String> {
    let intervals = &intervals[..intervals.len().min(CLOCK_INTERVALS)];
    let Some(period) = clock_period(intervals) else {
        return Ok(());
    };
    check_period(period, sc)
        .or_else(|m| {
            if on_sensor_schedule(intervals, sc) {
                return Ok(());
            }
            let most = sample_steps(sc);
            let rates = if most > 1.0 {
                format!(
                    "; its sensors all read slower than the step, so rows a whole number of \
                     steps apart, up to {} s, are read too",
                    reach::error::Num(most * sc.dt)
                )
            } else {
                String::new()
            };
            Err(format!("{m}{rates}"))
        })
        .map_err(|m| format!("the first {} sample intervals: {m}", intervals.len()))
}

/// The steps of `run.dt` between two samples of the scenario's fastest sensor
/// ([`reach::simulation::sample_steps`]; 1 when one of them reads every step).
pub fn sample_steps(sc: &Scenario) -> f64 {
    reach::simulation::sample_steps(&sc.sensors, sc.dt)
}

/// The interval at which the robot's log has samples: `run.dt`, or a whole number of steps
/// when every sensor reads slower than the step. Gaps are counted in it.
pub fn sample_interval(sc: &Scenario) -> f64 {
    sample_steps(sc) * sc.dt
}

/// Whether `intervals` are the clock of a robot whose every sensor reads slower than the step
/// (all `rate`s below 1 / `run.dt`): such a robot logs only when a sensor reads, so a ROS 2
/// bag or a logger's CSV of its 50 Hz IMUs at `run.dt = 0.01` has rows 0.02 s apart, which
/// the period check refused while the same samples in `simulate`'s own recording (a row every
/// step, most of them empty) replayed. Its intervals are whole steps: their span over the
/// steps they hold must be `run.dt` within [`PERIOD_TOLERANCE`] (a clock 3 % off still fails,
/// whatever the rates), and the log may be no sparser than its fastest sensor (the median
/// interval at most that sensor's steps, so times in milliseconds still fail).
fn on_sensor_schedule(intervals: &[f64], sc: &Scenario) -> bool {
    let most = sample_steps(sc);
    if most <= 1.0 {
        return false;
    }
    let steps: Vec<f64> = intervals
        .iter()
        .map(|d| (d / sc.dt).round().max(1.0))
        .collect();
    let Some(typical) = median(&steps) else {
        return false;
    };
    let span: f64 = intervals.iter().sum();
    typical <= most && (span / steps.iter().sum::<f64>() - sc.dt).abs() <= PERIOD_TOLERANCE * sc.dt
}

/// Refuse a sample period more than [`PERIOD_TOLERANCE`] away from the scenario's step.
pub fn check_period(period: f64, sc: &Scenario) -> Result<(), String> {
    if (period - sc.dt).abs() > PERIOD_TOLERANCE * sc.dt {
        // A logger that stamps milliseconds or microseconds is the common cause of a period
        // 10^3 or 10^6 times the step; say so rather than ask for a scenario at that rate.
        let unit = [(1e3, "milliseconds"), (1e6, "microseconds")]
            .into_iter()
            .find(|(f, _)| (period / f - sc.dt).abs() <= PERIOD_TOLERANCE * sc.dt)
            .map_or(String::new(), |(_, u)| {
                format!(" (the times look like {u}: `t` is in seconds)")
            });
        return Err(format!(
            "sample period {} s differs from the scenario's run.dt = {} s ({}) by more than {} %{unit}; give a scenario written for this rate (--config)",
            reach::error::Num(period),
            reach::error::Num(sc.dt),
            sc.source,
            100.0 * PERIOD_TOLERANCE
        ));
    }
    Ok(())
}

/// The median of a few positive intervals (`None` when empty).
pub fn median(values: &[f64]) -> Option<f64> {
    let mut d = values.to_vec();
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied()
}

/// The stderr warning for a gap of `GAP_WARNING_PERIODS` or more sample periods (`period`, the
/// robot's [`sample_interval`]) between rows at `t_prev` and `t` (`line` names the later row
/// where known). None for a gap beyond
/// [`reach::config::MAX_GAP_S`]: that row is refused ([`crate::row_times`] for a whole log,
/// the estimator's time check in `stream`), and the error or the bad-row report says so; a
/// warning that the filter predicts through it would contradict it.
pub fn gap_warning(
    file: &str,
    line: Option<usize>,
    t_prev: f64,
    t: f64,
    period: f64,
) -> Option<String> {
    let periods = (t - t_prev) / period;
    (periods >= GAP_WARNING_PERIODS && t - t_prev <= reach::config::MAX_GAP_S).then(|| {
        let at = line.map_or(String::new(), |l| format!("line {l}: "));
        format!(
            "{file}: {at}warning: a gap of {:.3} s ({:.0} sample periods) before t = {} s; the filter predicts through it (counted as gap_samples)",
            t - t_prev,
            periods,
            reach::error::Num(t)
        )
    })
}

/// The stderr warning for a log whose first sample (stamped `t`) lies more than the
/// estimator's longest gap after the gait's t = 0 (a lab clock that did not start with the
/// gait, as a DAQ's uptime): the estimator then starts there, at rest, with the gait law that
/// far in and its ramp over, which is silently wrong unless the robot really swam that long.
pub fn late_start_warning(
    file: &str,
    cfg: &reach::config::EstimatorConfig,
    t: f64,
) -> Option<String> {
    let start = cfg.start_time(t);
    (start > 0.0).then(|| {
        format!(
            "{file}: warning: the log starts at t = {} s, more than {} s after the gait's t = 0: the estimator starts there, at rest, with the gait law {} s in (its {} s ramp over); if the log's clock did not start with the gait, subtract its first time",
            reach::error::Num(t),
            reach::error::Num(cfg.max_gap_s),
            reach::error::Num(start),
            reach::error::Num(cfg.gait.ramp_s),
        )
    })
}

/// The lab options of `replay` and `stream` (one clap struct in the binary).
#[derive(Debug, Clone)]
pub struct LabOptions {
    /// Sensor calibration (required for `raw_i` logs).
    pub calibration: Option<Calibration>,
    /// Per-actuator stiffness scales of the filter model.
    pub stiffness: Option<Vec<f64>>,
    /// The file the scales came from, named by an error about them (a scale count that does
    /// not fit the scenario's fish is only found once the scenario is known).
    pub stiffness_source: Option<String>,
    /// Measurement delay to correct. Units: s.
    pub delay_s: f64,
    /// Filter steps per log sample (>= 1).
    pub steps_per_sample: usize,
    /// Turn the scenario's body-covariance reset off (`--keep-body-covariance`).
    pub keep_body_covariance: bool,
    /// Turn the scenario's health restart after the ramp off (`--no-health-restart`).
    pub no_health_restart: bool,
}

impl Default for LabOptions {
    fn default() -> Self {
        LabOptions {
            calibration: None,
            stiffness: None,
            stiffness_source: None,
            delay_s: 0.0,
            steps_per_sample: 1,
            keep_body_covariance: false,
            no_health_restart: false,
        }
    }
}

impl LabOptions {
    /// A configuration error with the file to name in front of it: the stiffness file for an
    /// error about the stiffness scales, under that file's key `scale` (the estimator's field
    /// `stiffness_scale` is no key of it), else `default` (the log or the scenario).
    pub fn config_error(&self, c: &reach::error::ConfigError, default: &str) -> String {
        match (
            &self.stiffness_source,
            c.field.strip_prefix("stiffness_scale"),
        ) {
            (Some(s), Some(index)) => format!("{s}: field `scale{index}`: {}", c.message),
            _ => format!("{default}: {c}"),
        }
    }

    /// The estimator's configuration: the scenario's, with these options on top.
    pub fn estimator_config(&self, sc: &Scenario) -> EstimatorConfig {
        let mut cfg = sc.estimator_config();
        cfg.delay_s = self.delay_s;
        cfg.stiffness_scale = self.stiffness.clone();
        cfg.steps_per_sample = self.steps_per_sample;
        if self.keep_body_covariance {
            cfg.filter.reset_body_covariance = false;
        }
        if self.no_health_restart {
            cfg.filter.restart_health_after_ramp = false;
        }
        cfg
    }
}

/// The embedded scenario for a log with `n` sensor columns when no `--config` is given: the
/// laboratory fish `ucsd-3` for three, else the default (paper fish, five), with a line for
/// stderr saying which.
pub fn scenario_for_columns(n: usize) -> (Scenario, String) {
    if n == 3 {
        (
            crate::lab::ucsd3_scenario(),
            "no --config: the log has 3 sensor columns, using the embedded ucsd-3 scenario (`reach scenario ucsd-3`)".into(),
        )
    } else {
        (
            Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>")
                .expect("the embedded default scenario is valid"),
            format!(
                "no --config: the log has {n} sensor columns, using the embedded default scenario (`reach scenario default`)"
            ),
        )
    }
}

/// Maps a trial-log row to the scenario's measurement vector.
#[derive(Debug, Clone)]
pub struct Feed {
    /// For each measurement row of the scenario, the log's sensor index (0-based).
    source: Vec<usize>,
    calibration: Option<Calibration>,
}

impl Feed {
    /// Check that the scenario can be fed from a log with this header (every sensor a bend
    /// sensor on an actuator the log has; raw logs need a calibration covering every sensor).
    pub fn new(
        sc: &Scenario,
        header: &TrialHeader,
        calibration: Option<&Calibration>,
    ) -> Result<Feed, String> {
        if header.n != sc.n_actuators() {
            return Err(format!(
                "{} sensor columns but the fish of {} has {} actuators (give the scenario of \
                 the robot that wrote the log)",
                header.n,
                sc.source,
                sc.n_actuators()
            ));
        }
        let mut source = Vec::new();
        for (i, s) in sc.sensors.iter().enumerate() {
            match (s.kind, s.actuator) {
                (assrsim::SensorKind::Bend, Some(a)) if a <= header.n => source.push(a - 1),
                (assrsim::SensorKind::Bend, Some(a)) => {
                    return Err(format!(
                        "the scenario's bend sensor on A{a} has no column in the log (it has {} sensors)",
                        header.n
                    ));
                }
                (kind, _) => {
                    return Err(format!(
                        "the scenario's sensor {} is {kind:?}; a trial log carries bend sensors only",
                        i + 1
                    ));
                }
            }
        }
        let calibration = match header.signal {
            SignalKind::Raw => {
                let c = calibration.ok_or(
                    "the log has raw_i columns: give --calibration FILE (from `reach calibrate`) to map them to angles",
                )?;
                if c.sensor.len() != header.n {
                    return Err(format!(
                        "{} raw columns but the calibration (--calibration) has {} sensors",
                        header.n,
                        c.sensor.len()
                    ));
                }
                Some(c.clone())
            }
            SignalKind::Bend => None,
        };
        Ok(Feed {
            source,
            calibration,
        })
    }

    /// Number of measurement rows.
    pub fn dim(&self) -> usize {
        self.source.len()
    }

    /// The calibration raw columns go through.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// The measurement vector of a row (angles, rad), NaN where it has no sample.
    pub fn values(&self, row: &TrialRow) -> Vec<f64> {
        let mut z = vec![0.0; self.dim()];
        let mut present = vec![false; self.dim()];
        self.fill(row, &mut z, &mut present);
        for (v, p) in z.iter_mut().zip(&present) {
            if !p {
                *v = f64::NAN;
            }
        }
        z
    }

    /// Fill `z` (angles, rad) from a row; `present` is true where the value is finite.
    pub fn fill(&self, row: &TrialRow, z: &mut [f64], present: &mut [bool]) {
        for ((zj, pj), &i) in z.iter_mut().zip(present.iter_mut()).zip(&self.source) {
            let x = row.signal[i];
            let v = match &self.calibration {
                Some(c) => c.sensor[i].angle(x),
                None => x,
            };
            *zj = v;
            *pj = v.is_finite();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A period a thousand or a million times the step is named as a clock in ms or µs.
    #[test]
    fn a_period_in_other_units_is_named() {
        let (sc, _) = scenario_for_columns(3);
        check_period(sc.dt, &sc).unwrap();
        for (factor, unit) in [(1e3, "milliseconds"), (1e6, "microseconds")] {
            let e = check_period(sc.dt * factor, &sc).unwrap_err();
            assert!(e.contains(unit) && e.contains("run.dt"), "{e}");
        }
        let e = check_period(sc.dt * 2.0, &sc).unwrap_err();
        assert!(!e.contains("look like"), "{e}");
    }

    /// The lab flags only turn the scenario's policies off; delay, stiffness and steps per
    /// sample land in the estimator's configuration.
    #[test]
    fn lab_options_reach_the_estimator_config() {
        let (sc, note) = scenario_for_columns(3);
        assert!(note.contains("ucsd-3"), "{note}");
        let on = LabOptions::default().estimator_config(&sc);
        assert!(on.filter.reset_body_covariance && on.filter.restart_health_after_ramp);
        let off = LabOptions {
            delay_s: 0.1,
            stiffness: Some(vec![1.1, 0.9, 1.0]),
            steps_per_sample: 2,
            keep_body_covariance: true,
            no_health_restart: true,
            ..LabOptions::default()
        }
        .estimator_config(&sc);
        assert!(!off.filter.reset_body_covariance && !off.filter.restart_health_after_ramp);
        assert_eq!(off.delay_s, 0.1);
        assert_eq!(off.stiffness_scale, Some(vec![1.1, 0.9, 1.0]));
        assert_eq!(off.steps_per_sample, 2);
        assert_eq!(off.filter_dt(), sc.dt / 2.0);
        let (five, note) = scenario_for_columns(5);
        assert_eq!(five.n_actuators(), 5);
        assert!(note.contains("default"), "{note}");
    }

    /// The clock's period is the span over the periods it holds: stamps alternating ±10 % of a
    /// period off read the period to within 2 × 10 % / 10 over ten intervals, where their
    /// median is off by a fifth of a period; a gap counts its missing samples; a log at twice
    /// the period is no gap.
    #[test]
    fn the_clock_period_is_the_span_over_its_periods() {
        let t: Vec<f64> = (0..11)
            .map(|k| k as f64 + if k % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        assert!((median(&d).unwrap() - 1.0).abs() >= 0.2 - 1e-12);
        assert!((clock_period(&d).unwrap() - 1.0).abs() <= 0.02 + 1e-12);
        assert_eq!(clock_period(&[1.0, 1.0, 6.0, 1.0, 1.0]), Some(1.0));
        assert_eq!(clock_period(&[2.0; 5]), Some(2.0));
        assert_eq!(clock_period(&[]), None);
    }

    /// A log at another rate than the scenario's `run.dt` is refused by replay, naming it.
    #[test]
    fn replay_refuses_a_log_at_another_rate() {
        let (sc, _) = scenario_for_columns(3);
        let mut text = String::from("t,bend_1,bend_2,bend_3\n");
        for k in 0..50 {
            text.push_str(&format!("{},0,0,0\n", k as f64 * 0.01));
        }
        let log = crate::trial::parse_trial(&text, "fast.csv", false).unwrap();
        let e = crate::replay::replay(&sc, &log, &LabOptions::default())
            .err()
            .expect("refused");
        let m = e.to_string();
        assert!(matches!(e, crate::replay::ReplayError::Input(_)), "{m}");
        assert!(
            m.contains("fast.csv") && m.contains("run.dt") && m.contains("0.01"),
            "{m}"
        );
    }
}
