//! The laboratory fish `ucsd-3` (`docs/design/experiment.md`): its embedded replay scenario, the pump
//! flow-to-torque mapping, per-actuator stiffness scales, and synthetic trial logs
//! (`reach generate-trial`) with a matching calibration markers file.
//!
//! # Synthetic trials
//! A generated log has what a laboratory log has:
//! * **stiffness differing from nominal**: every actuator's Young's modulus is scaled by a factor
//!   drawn uniformly from `1 ± STIFFNESS_SPREAD`, seeded by the *robot* seed (one physical fish,
//!   so every trial of the same robot shares the scales);
//! * **quadratic sensor nonlinearity**: each sensor has a generating calibration
//!   `theta = c1 x² + c2 x + c3` (x in volts, seeded by the robot seed); the log holds
//!   `raw = x(theta)`, the inverse of that quadratic, plus Gaussian noise in volts;
//! * **measurement delay** `delay_s` (default [`DEFAULT_DELAY_S`], about one frame): the sample
//!   stamped t holds the bend at t - delay;
//! * **pump ramp-up**: the gait's `ramp_s`;
//! * **12 Hz sampling** (the scenario's `dt`).
//!
//! The truth is integrated at a tenth of the frame period so the delay need not be a whole
//! number of frames. The true stiffness scales, the generating quadratics, the delay and the
//! seeds go to a sidecar `FILE.truth.toml` (a comment line in the CSV would break readers).

use reach::error::Num;
use std::f64::consts::PI;
use std::path::Path;

use assrsim::{FishDesign, Model, SensorNoise, Stepper};
use serde::{Deserialize, Serialize};

use crate::calibrate::{SensorCalibration, markers_header};
use crate::run::{RunError, derive_seed};
use crate::scenario::Scenario;
pub use reach::stiffness::scale_stiffness;

/// The embedded `ucsd-3` replay scenario (printed by `reach scenario ucsd-3`).
pub const UCSD3_SCENARIO: &str = include_str!("ucsd3_scenario.toml");

/// Full-capacity pump flows of A1, A2, A3 (paper). Units: ml/min.
pub const FULL_FLOW_ML_MIN: [f64; 3] = [575.0, 345.0, 115.0];

/// Half-width of the spread of the generated stiffness scales (uniform in `1 ± this`).
pub const STIFFNESS_SPREAD: f64 = 0.15;

/// Default measurement delay of a generated log. Units: s (1.2 frames at 12 Hz).
pub const DEFAULT_DELAY_S: f64 = 0.1;

/// Default sensor noise of a generated log (on the raw output). Units: V.
pub const DEFAULT_RAW_NOISE_V: f64 = 0.01;

/// Largest raw sensor noise a generated log takes (`--raw-noise`). The generated sensors sit
/// at 1.5-1.8 V at zero bend and swing about 0.7 V peak to peak over a gait cycle (about 1 rad/V),
/// so a noise sd of 1 V already buries the signal; a larger value is a unit slip (mV for V)
/// or a typo, and 1e300 wrote cells of 300 digits. Units: V.
pub const MAX_RAW_NOISE_V: f64 = 1.0;

/// Most frames (log rows) a generated trial has. Its log and markers file are built in memory
/// (about 300 bytes a frame) so that they are written all or none, and it simulates about a
/// hundred frames in 10 ms: 1e6 frames, 23 h at the lab fish's 12 Hz, are about 300 MB and 15
/// minutes. The scenarios' former bound of 1e8 steps let `--duration 8e6` ask for 96 million frames,
/// tens of gigabytes. A laboratory trial lasts minutes.
pub const MAX_TRIAL_FRAMES: u64 = 1_000_000;

/// Default marker-position noise of a generated markers file. Units: m.
pub const DEFAULT_MARKER_NOISE_M: f64 = 2e-4;

/// Lateral offset of the markers from the centre line (half the 40 mm width). Units: m.
pub const MARKER_HALF_WIDTH_M: f64 = 0.020;

/// Truth integration points per frame of a generated log.
const FINE_PER_FRAME: usize = 10;

/// The embedded `ucsd-3` scenario, resolved.
pub fn ucsd3_scenario() -> Scenario {
    Scenario::from_toml(UCSD3_SCENARIO, "<embedded ucsd-3>")
        .expect("the embedded ucsd-3 scenario is valid (checked by a unit test)")
}

/// Whether `design` is the laboratory fish's body (ucsd-3, whose pumps [`FULL_FLOW_ML_MIN`]
/// lists), whatever its element counts and stiffness: the fish a trial log's `flow_i` columns
/// are written for.
pub fn has_lab_pumps(design: &FishDesign) -> bool {
    FishDesign::preset("ucsd-3").is_ok_and(|lab| {
        crate::scenario::body_mismatch(design, "", &lab, "").is_none()
            && design.n_actuators() == FULL_FLOW_ML_MIN.len()
    })
}

/// Torque amplitude per unit pump flow of each actuator: the preset amplitude at full flow
/// divided by the full-capacity flow (the model maps flow amplitude to torque linearly).
/// Units: N·m per ml/min.
pub fn torque_per_flow(amplitude: &[f64]) -> Vec<f64> {
    amplitude
        .iter()
        .zip(FULL_FLOW_ML_MIN)
        .map(|(a, q)| a / q)
        .collect()
}

/// Health of actuator `i` (0-based) whose pump runs at flow amplitude `flow` (ml/min): the pump
/// fraction `flow / FULL_FLOW_ML_MIN[i]`. Units: 1.
pub fn health_from_flow(i: usize, flow: f64) -> f64 {
    flow / FULL_FLOW_ML_MIN[i]
}

/// Per-actuator stiffness scales: actuator i's Young's modulus is `scale[i]` times nominal.
/// Written by `reach fit-stiffness` and read by `reach replay --stiffness`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stiffness {
    /// Scale per actuator, A1 first. Units: 1.
    pub scale: Vec<f64>,
}

/// A stiffness-file problem (names the file and field).
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct StiffnessError {
    /// File name.
    pub file: String,
    /// What is wrong.
    pub message: String,
}

impl Stiffness {
    /// Read a stiffness TOML file (`scale = [s1, s2, s3]`).
    pub fn from_path(path: &Path) -> Result<Stiffness, StiffnessError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| StiffnessError {
            file: file.clone(),
            message: format!("cannot read: {e}"),
        })?;
        let text = crate::samples::utf8_text(bytes).map_err(|(line, why)| StiffnessError {
            file: file.clone(),
            message: format!("line {line}: {why}"),
        })?;
        let s: Stiffness = toml::from_str(&text).map_err(|e| StiffnessError {
            file: file.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        for (i, &v) in s.scale.iter().enumerate() {
            if let Some(why) = reach::stiffness::scale_problem(v) {
                return Err(StiffnessError {
                    file,
                    message: format!("field `scale[{i}]`: {why}"),
                });
            }
        }
        Ok(s)
    }

    /// As TOML with a comment.
    pub fn to_toml(&self, comment: &str) -> String {
        let body = toml::to_string(self).expect("always serialises");
        format!(
            "# Actuator stiffness scales: E_i = scale[i] * nominal E_i (A1 first).\n# {comment}\n{body}"
        )
    }
}

/// One sensor's generating quadratic and its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorMap {
    /// Centre output (zero bend). Units: V.
    pub x0: f64,
    /// Sensitivity at zero bend. Units: rad/V.
    pub k: f64,
    /// Curvature. Units: rad/V².
    pub q: f64,
}

impl SensorMap {
    /// The map as `theta = c1 x² + c2 x + c3` (the calibration's form).
    pub fn as_calibration(&self, actuator: usize) -> SensorCalibration {
        SensorCalibration {
            actuator,
            c1: self.q,
            c2: self.k - 2.0 * self.q * self.x0,
            c3: self.q * self.x0 * self.x0 - self.k * self.x0,
            residual_rms: 0.0,
            r2: 1.0,
        }
    }

    /// Sensor output for a bend angle (inverse of the quadratic on its increasing branch; an
    /// angle beyond the branch's end saturates there). Units: V.
    pub fn raw(&self, theta: f64) -> f64 {
        let disc = self.k * self.k + 4.0 * self.q * theta;
        let u = if self.q == 0.0 {
            theta / self.k
        } else {
            (-self.k + disc.max(0.0).sqrt()) / (2.0 * self.q)
        };
        self.x0 + u
    }

    /// Angle for an output. Units: rad.
    pub fn angle(&self, x: f64) -> f64 {
        let u = x - self.x0;
        self.k * u + self.q * u * u
    }
}

/// The robot: stiffness scales and sensor maps drawn from the robot seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Stiffness scale per actuator. Units: 1.
    pub stiffness: Vec<f64>,
    /// Generating sensor map per actuator.
    pub sensors: Vec<SensorMap>,
}

impl Robot {
    /// The robot of `robot_seed` with `n` actuators.
    pub fn from_seed(robot_seed: u64, n: usize) -> Robot {
        // Uniform draws in [0, 1) from independent seeded streams (53-bit mantissa).
        let u =
            |label: String| (derive_seed(robot_seed, &label) >> 11) as f64 / (1u64 << 53) as f64;
        let stiffness = (0..n)
            .map(|i| 1.0 + STIFFNESS_SPREAD * (2.0 * u(format!("stiffness-{i}")) - 1.0))
            .collect();
        let sensors = (0..n)
            .map(|i| SensorMap {
                x0: 1.5 + 0.3 * u(format!("sensor-x0-{i}")),
                k: 0.9 + 0.2 * u(format!("sensor-k-{i}")),
                q: 0.08 + 0.07 * u(format!("sensor-q-{i}")),
            })
            .collect();
        Robot { stiffness, sensors }
    }
}

/// Options of `reach generate-trial`.
#[derive(Debug, Clone)]
pub struct TrialOptions {
    /// Pump fraction (health) per actuator. Units: 1.
    pub health: Vec<f64>,
    /// Seed of the noise draws of this trial.
    pub seed: u64,
    /// Seed of the robot (stiffness scales, sensor maps).
    pub robot_seed: u64,
    /// Trial length. Units: s.
    pub duration: f64,
    /// Measurement delay. Units: s.
    pub delay_s: f64,
    /// Raw sensor noise standard deviation. Units: V.
    pub raw_noise_v: f64,
    /// Marker-position noise standard deviation. Units: m.
    pub marker_noise_m: f64,
}

/// A generated trial: the log, the markers file and the truth sidecar, as text.
#[derive(Debug, Clone)]
pub struct GeneratedTrial {
    /// The trial log CSV.
    pub log: String,
    /// The markers CSV (frames aligned with the sensor samples, no delay).
    pub markers: String,
    /// The truth sidecar TOML.
    pub truth: String,
    /// The robot used.
    pub robot: Robot,
}

fn fmt_row(out: &mut String, v: &[f64]) {
    use std::fmt::Write;
    for (j, x) in v.iter().enumerate() {
        if j > 0 {
            out.push(',');
        }
        let _ = write!(out, "{x}");
    }
    out.push('\n');
}

/// Round to `d` decimals (keeps fixture files small; the noise is far larger).
fn round(x: f64, d: i32) -> f64 {
    let p = 10f64.powi(d);
    // `+ 0.0` turns -0 into 0: a flow whose wave crosses zero at a frame rounds to -0 or 0 by
    // the sign of a 1e-16 residue, so the same command wrote `-0` or `0` from build to build.
    (x * p).round() / p + 0.0
}

/// The number of frames (log rows) of a generated trial of `duration` at the frame period
/// `dt`, the length of [`generate_trial`]'s progress: one at t = 0 and one per period.
/// Units: frames.
pub fn trial_frames(duration: f64, dt: f64) -> u64 {
    (duration / dt).round() as u64 + 1
}

/// Generate a synthetic trial of the scenario's fish (`sc.truth_design`, `sc.gait`, `sc.dt`).
/// `progress` is called after each frame with the frames done ([`trial_frames`] in all).
pub fn generate_trial(
    sc: &Scenario,
    opts: &TrialOptions,
    progress: Option<&dyn Fn(u64)>,
) -> Result<GeneratedTrial, RunError> {
    let n = sc.n_actuators();
    let robot = Robot::from_seed(opts.robot_seed, n);
    let design = scale_stiffness(&sc.truth_design, &robot.stiffness)
        .expect("one scale per actuator by construction");
    let model = Model::new(&design).map_err(RunError::Truth)?;
    let frame = sc.dt;
    let h = frame / FINE_PER_FRAME as f64;
    let mut stepper = Stepper::new(&model, h);
    let mut state = model.initial_state();
    let n_frames = trial_frames(opts.duration, frame) as usize - 1;
    let delay_fine = (opts.delay_s / h).round() as usize;
    let mut noise = SensorNoise::new(derive_seed(opts.seed, "trial-noise"));
    let mut mnoise = SensorNoise::new(derive_seed(opts.seed, "marker-noise"));

    // Bends at the fine points (index j = time j*h), the last `delay_fine + 1` of them: a row
    // reads the bend of now and of `delay_fine` fine points before. All of them, allocated up
    // front, were 24 GB at the longest trial the duration bound allowed (an abort, not an
    // error: the sweep of 2026-12-24).
    let ring = delay_fine + 1;
    let mut bends_fine: Vec<Vec<f64>> = Vec::with_capacity(ring);
    let mut b = vec![0.0; n];
    model.bends(&state, &mut b);
    bends_fine.push(b.clone());
    let mut fine = 0usize;
    let mut nodes = vec![0.0; 3 * model.n_nodes()];
    let mut marker_nodes: Vec<usize> = (0..n).map(|k| model.actuator_nodes(k).0).collect();
    marker_nodes.push(model.actuator_nodes(n - 1).1);

    let mut log = String::new();
    let mut header = vec!["t".to_string()];
    header.extend((1..=n).map(|i| format!("raw_{i}")));
    header.extend((1..=n).map(|i| format!("health_{i}")));
    // The pump capacities are those of the lab fish (ucsd-3); any other fish has pumps of
    // unknown capacity (or fewer actuators than the table, whose flows would then be another
    // actuator's), so the optional flow columns are left out rather than written in the lab's
    // ml/min.
    let flows = has_lab_pumps(&sc.truth_design);
    if flows {
        header.extend((1..=n).map(|i| format!("flow_{i}")));
    }
    log.push_str(&header.join(","));
    log.push('\n');
    let mut markers = markers_header(n).join(",");
    markers.push('\n');

    for k in 0..=n_frames {
        if k > 0 {
            for j in 0..FINE_PER_FRAME {
                let t0 = ((k - 1) * FINE_PER_FRAME + j) as f64 * h;
                stepper.step(&model, &sc.gait, &opts.health, &mut state, t0);
                model.bends(&state, &mut b);
                fine += 1;
                if bends_fine.len() < ring {
                    bends_fine.push(b.clone());
                } else {
                    bends_fine[fine % ring].clone_from(&b);
                }
            }
        }
        let t = k as f64 * frame;
        let now = k * FINE_PER_FRAME;
        debug_assert_eq!(now, fine);
        let delayed = &bends_fine[now.saturating_sub(delay_fine) % ring];
        let mut row = vec![round(t, 6)];
        let mut raw_now = Vec::with_capacity(n);
        for i in 0..n {
            let map = &robot.sensors[i];
            let e = opts.raw_noise_v * noise.standard_normal();
            row.push(round(map.raw(delayed[i]) + e, 5));
            raw_now.push(round(map.raw(bends_fine[now % ring][i]) + e, 5));
        }
        row.extend(opts.health.iter().copied());
        for i in (0..n).filter(|_| flows) {
            let wave = sc
                .gait
                .wave(sc.gait.c_w * sc.gait.omega * t + sc.gait.phase[i]);
            let flow = opts.health[i] * FULL_FLOW_ML_MIN[i] * wave * sc.gait.ramp(t);
            row.push(round(flow, 2));
        }
        fmt_row(&mut log, &row);

        // Markers: a left/right pair at the head end of A1, at each coupling and at the tail
        // start, +-half-width along the body's left normal; the raw outputs of the same instant.
        model.node_positions(&state, &mut nodes);
        let mut mrow = vec![round(t, 6)];
        for &nd in &marker_nodes {
            let (x, y, th) = (nodes[3 * nd], nodes[3 * nd + 1], nodes[3 * nd + 2]);
            // Forward is -tangent; its left normal is (sin th, -cos th).
            let (nx, ny) = (th.sin(), -th.cos());
            for side in [1.0, -1.0] {
                let mx = x
                    + side * MARKER_HALF_WIDTH_M * nx
                    + opts.marker_noise_m * mnoise.standard_normal();
                let my = y
                    + side * MARKER_HALF_WIDTH_M * ny
                    + opts.marker_noise_m * mnoise.standard_normal();
                mrow.push(round(mx, 6));
                mrow.push(round(my, 6));
            }
        }
        mrow.extend(raw_now);
        fmt_row(&mut markers, &mrow);
        if let Some(p) = progress {
            p(k as u64 + 1);
        }
    }

    let truth = TruthFile {
        comment: "synthetic trial generated by `reach generate-trial`; replay does not read this"
            .into(),
        seed: opts.seed,
        robot_seed: opts.robot_seed,
        health: opts.health.clone(),
        duration_s: opts.duration,
        period_s: frame,
        delay_s: delay_fine as f64 * h,
        raw_noise_v: opts.raw_noise_v,
        marker_noise_m: opts.marker_noise_m,
        stiffness_scale: robot.stiffness.clone(),
        sensor: robot
            .sensors
            .iter()
            .enumerate()
            .map(|(i, m)| m.as_calibration(i + 1))
            .collect(),
    };
    Ok(GeneratedTrial {
        log,
        markers,
        truth: toml::to_string(&truth).expect("always serialises"),
        robot,
    })
}

/// The truth sidecar of a generated trial (`FILE.truth.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthFile {
    /// What this is.
    pub comment: String,
    /// Noise seed of the trial.
    pub seed: u64,
    /// Robot seed (stiffness, sensor maps).
    pub robot_seed: u64,
    /// Pump fraction per actuator. Units: 1.
    pub health: Vec<f64>,
    /// Trial length. Units: s.
    pub duration_s: f64,
    /// Sample period. Units: s.
    pub period_s: f64,
    /// Measurement delay. Units: s.
    pub delay_s: f64,
    /// Raw noise standard deviation. Units: V.
    pub raw_noise_v: f64,
    /// Marker noise standard deviation. Units: m.
    pub marker_noise_m: f64,
    /// True stiffness scale per actuator. Units: 1.
    pub stiffness_scale: Vec<f64>,
    /// The generating quadratics `theta = c1 x² + c2 x + c3`.
    pub sensor: Vec<SensorCalibration>,
}

/// Fundamental Fourier coefficient `(2/N) sum y(t) exp(-i w t)` as (re, im).
fn fourier(t: &[f64], y: &[f64], w: f64) -> (f64, f64) {
    let n = t.len().max(1) as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (&ti, &yi) in t.iter().zip(y) {
        re += yi * (w * ti).cos();
        im -= yi * (w * ti).sin();
    }
    (2.0 * re / n, 2.0 * im / n)
}

/// Grid intervals of the coarse stiffness search (per actuator, on the log scale).
const FIT_GRID_POINTS: usize = 12;

/// Sweeps of the coarse stiffness search over all actuators.
const FIT_SWEEPS: usize = 2;

/// Most Levenberg-Marquardt iterations of the stiffness fit.
const FIT_LM_ITERATIONS: usize = 12;

/// The number of simulations [`fit_stiffness`] runs at most for `n` actuators, the length of
/// its progress: one at the nominal point, `FIT_GRID_POINTS + 1` per actuator and sweep
/// (the grid point equal to the current scale is skipped but counted), and `n + 1` per
/// Levenberg-Marquardt iteration (the Jacobian and the candidate step). Units: simulations.
pub fn fit_evaluations(n: usize) -> u64 {
    (1 + FIT_SWEEPS * n * (FIT_GRID_POINTS + 1) + FIT_LM_ITERATIONS * (n + 1)) as u64
}

/// Half-width of the coarse stiffness search on the log scale (ln 1.35: scales 0.74-1.35,
/// twice the generated spread). Units: 1.
const FIT_GRID_HALF_WIDTH: f64 = 0.3;

/// Result of [`fit_stiffness`].
#[derive(Debug, Clone)]
pub struct StiffnessFit {
    /// Fitted scale per actuator. Units: 1.
    pub scale: Vec<f64>,
    /// Levenberg-Marquardt iterations used (after the grid search).
    pub iterations: usize,
    /// Final residual norm (log-amplitude and relative-phase units).
    pub residual: f64,
    /// Measured fundamental amplitude per sensor. Units: rad.
    pub measured_amplitude: Vec<f64>,
    /// Simulated fundamental amplitude per sensor at the fit. Units: rad.
    pub fitted_amplitude: Vec<f64>,
}

/// How far a fitted amplitude may lie from the measured one before the fit is said not to
/// explain that sensor: a factor of 2. A fit that explains its log matches each amplitude to
/// a few per cent (T1: 0.1 %; T6, with two actuators off and their passive bends 1 % of the
/// driven one's, 7 %, though [`check_fit_health`] now refuses it), while a dead or disconnected sensor, or a log of another fish,
/// leaves a factor no stiffness in the search closes (a constant `raw_2`: 0 rad measured).
pub const FIT_AMPLITUDE_FACTOR: f64 = 2.0;

impl StiffnessFit {
    /// The sensor (0-based) whose fitted fundamental amplitude is furthest off its measured
    /// one, if that is more than [`FIT_AMPLITUDE_FACTOR`]: the fit explains nothing and must
    /// not be written. The worst one is named because one dead sensor drags its neighbours'
    /// scales off too (a constant `raw_2` left A1 a factor 2.6 off, A2 a factor 1e299).
    pub fn unexplained(&self) -> Option<usize> {
        let off: Vec<f64> = self
            .measured_amplitude
            .iter()
            .zip(&self.fitted_amplitude)
            .map(|(&m, &f)| {
                let r = (f.max(1e-300) / m.max(1e-300)).ln().abs();
                if r.is_nan() { f64::INFINITY } else { r }
            })
            .collect();
        let worst = (0..off.len()).max_by(|&a, &b| off[a].total_cmp(&off[b]))?;
        (off[worst] > FIT_AMPLITUDE_FACTOR.ln()).then_some(worst)
    }
}

/// Residual features of a bend record: log fundamental amplitude per sensor, then the phase of
/// sensors 2..n relative to sensor 1 (delay-invariant).
fn features(t: &[f64], bends: &[Vec<f64>], w: f64) -> (Vec<f64>, Vec<f64>) {
    let n = bends.first().map_or(0, |b| b.len());
    let mut amp = Vec::with_capacity(n);
    let mut ph = Vec::with_capacity(n);
    for i in 0..n {
        let y: Vec<f64> = bends.iter().map(|b| b[i]).collect();
        let (re, im) = fourier(t, &y, w);
        amp.push((re * re + im * im).sqrt());
        ph.push(im.atan2(re));
    }
    let mut f: Vec<f64> = amp.iter().map(|a| a.max(1e-12).ln()).collect();
    for i in 1..n {
        f.push(assrsim::wrap_angle(ph[i] - ph[0]));
    }
    (f, amp)
}

/// Simulated bends of `design` with `health` at the times `t` (s, from the pump start).
fn simulate_bends(
    design: &FishDesign,
    sc: &Scenario,
    health: &[f64],
    period: f64,
    t: &[f64],
) -> Result<Vec<Vec<f64>>, RunError> {
    let model = Model::new(design).map_err(RunError::Truth)?;
    let mut stepper = Stepper::new(&model, period);
    let mut state = model.initial_state();
    let n = model.n_actuators();
    let mut out = Vec::with_capacity(t.len());
    // Start on the samples' own grid (the fish rests until the pump starts at t = 0), so every
    // sample is taken at its time and not up to half a period away.
    let first = t.first().copied().unwrap_or(0.0);
    let mut now = if first < 0.0 {
        first
    } else {
        first - (first / period).floor() * period
    };
    let mut b = vec![0.0; n];
    for &ti in t {
        while now + 0.5 * period < ti {
            stepper.step(&model, &sc.gait, health, &mut state, now);
            now += period;
        }
        model.bends(&state, &mut b);
        out.push(b.clone());
    }
    Ok(out)
}

/// What [`fit_stiffness`] fits a trial log with, besides its measured angles.
#[derive(Debug, Clone)]
pub struct FitInputs {
    /// The health of the log's first row (full health when the log has none). Units: 1.
    pub health: Vec<f64>,
    /// The sample times, corrected for the measurement delay. Units: s.
    pub t: Vec<f64>,
    /// Start of the fitted window: after the pump ramp-up and one more wave period of
    /// transient. Units: s.
    pub t_start: f64,
}

/// Refuse a log whose known health the fit cannot use: [`fit_inputs`] simulates the fish at
/// the first row's health for the whole log, so an empty `health_i` cell (NaN) made every
/// fitted amplitude NaN, blamed on the sensor, and a health that changes during the log
/// (a failure at t = 12.5 s) was fitted as constant, silently; a log with a failed actuator
/// (health below [`FIT_MIN_HEALTH`], T3) was fitted to scales that mean nothing, with exit 0.
pub fn check_fit_health(log: &crate::trial::TrialLog) -> Result<(), String> {
    let Some(first) = log.rows.first().and_then(|r| r.health.as_ref()) else {
        return Ok(());
    };
    for row in &log.rows {
        let Some(h) = &row.health else { continue };
        for (i, (&v, &v0)) in h.iter().zip(first).enumerate() {
            if v.is_nan() {
                return Err(format!(
                    "{}: column health_{}: empty at t = {} s: the fit simulates the fish at the \
                     log's known health; fill it in, or leave the health_i columns out (full \
                     health)",
                    log.file,
                    i + 1,
                    Num(row.t)
                ));
            }
            if v != v0 {
                return Err(format!(
                    "{}: column health_{}: changes from {} to {} at t = {} s: the fit simulates \
                     the fish at one health for the whole log; fit a trial at constant health \
                     (normally full health)",
                    log.file,
                    i + 1,
                    Num(v0),
                    Num(v),
                    Num(row.t)
                ));
            }
        }
    }
    if let Some((i, &v)) = first.iter().enumerate().find(|(_, v)| **v < FIT_MIN_HEALTH) {
        return Err(format!(
            "{}: column health_{}: {} at t = {} s: actuator A{} is failed (health below \
             {FIT_MIN_HEALTH}), so it drives no bend of its own and the log holds nothing its \
             stiffness scale could be fitted to; its neighbours' scales come out wrong with it. \
             Fit a trial where every actuator works (normally full health, T1)",
            log.file,
            i + 1,
            Num(v),
            Num(log.rows[0].t),
            i + 1
        ));
    }
    Ok(())
}

/// The lowest health of any actuator in a log [`fit_stiffness`] fits. The fit finds an
/// actuator's stiffness scale from the fundamental of its own driven bend, whose amplitude is
/// proportional to health / stiffness; a failed actuator (health 0) bends only as its
/// neighbours force it through the body (0.0027 rad in T3, under the 0.01 rad sensor noise),
/// a bend its own stiffness hardly changes. Measured on logs of the fixture fish (seed 3 with
/// A1's health changed): at health 0.1 (a 0.039 rad bend, four times the noise) A1's scale
/// comes out 1.0 % from the truth, as close as at health 0.5 (T2: 0.5 %); at health 0 (T3,
/// T6) it is 19 % and 32 % off and drags A2's 20 % and 11 % with it, the residual 60 times
/// T2's. The fit refuses such a log rather than leave the actuator out: the failed actuator's
/// passive bend still shapes its neighbours', so no subset of the scales is fitted right. Units: 1.
pub const FIT_MIN_HEALTH: f64 = 0.1;

/// The [`FitInputs`] of a trial log whose measurements lag by `delay_s` (s).
pub fn fit_inputs(sc: &Scenario, log: &crate::trial::TrialLog, delay_s: f64) -> FitInputs {
    let health = log
        .rows
        .first()
        .and_then(|r| r.health.clone())
        .unwrap_or_else(|| vec![1.0; sc.n_actuators()]);
    let period_wave = 2.0 * PI / (sc.gait.c_w * sc.gait.omega).abs();
    FitInputs {
        health,
        t: log.rows.iter().map(|r| r.t - delay_s).collect(),
        t_start: sc.gait.ramp_s + period_wave,
    }
}

/// Estimate each actuator's stiffness scale from a trial with known health (normally full
/// health) on log scales, by a per-actuator grid search and then Levenberg-Marquardt: the
/// residuals are the differences between simulated
/// and measured fundamental bend amplitudes (log) and relative phases, over the samples after
/// `t_start` (s). The model is the scenario's truth-resolution design. `t` are the sample times
/// (s, already delay-corrected), `bends` the measured angles (rad). `progress` is called
/// after each simulation (a skipped grid point counts as one) with the count done and
/// [`fit_evaluations`]; a fit that converges early reports that length as done when it
/// ends.
pub fn fit_stiffness(
    sc: &Scenario,
    health: &[f64],
    t: &[f64],
    bends: &[Vec<f64>],
    period: f64,
    t_start: f64,
    progress: Option<&dyn Fn(u64, u64)>,
) -> Result<StiffnessFit, RunError> {
    let n = sc.n_actuators();
    let total = fit_evaluations(n);
    let done = std::cell::Cell::new(0u64);
    let tick = || {
        done.set(done.get() + 1);
        if let Some(p) = progress {
            p(done.get(), total);
        }
    };
    let w = sc.gait.c_w * sc.gait.omega;
    let keep: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= t_start).collect();
    // A whole number of periods in the window, so the fundamental is not leaked into.
    let per = 2.0 * PI / w.abs().max(1e-12);
    let span = t[*keep.last().unwrap_or(&0)] - t_start;
    let whole = (span / per).floor() * per;
    let keep: Vec<usize> = keep
        .into_iter()
        .filter(|&k| t[k] < t_start + whole.max(per))
        .collect();
    let tw: Vec<f64> = keep.iter().map(|&k| t[k]).collect();
    let bw: Vec<Vec<f64>> = keep.iter().map(|&k| bends[k].clone()).collect();
    let (target, measured_amplitude) = features(&tw, &bw, w);
    let resid = |p: &[f64]| -> Result<(Vec<f64>, Vec<f64>), RunError> {
        let scale: Vec<f64> = p.iter().map(|v| v.exp()).collect();
        let d = scale_stiffness(&sc.truth_design, &scale).expect("n scales");
        let sim = simulate_bends(&d, sc, health, period, t)?;
        tick();
        let sw: Vec<Vec<f64>> = keep.iter().map(|&k| sim[k].clone()).collect();
        let (f, amp) = features(&tw, &sw, w);
        let r = f
            .iter()
            .zip(&target)
            .enumerate()
            .map(|(j, (a, b))| {
                if j < n {
                    a - b
                } else {
                    assrsim::wrap_angle(a - b)
                }
            })
            .collect();
        Ok((r, amp))
    };
    let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
    // Coarse search first: the soft hinge's response is not monotonic in its stiffness, and it
    // depends on its stiff neighbours' stiffness too, so Gauss-Newton from the nominal point
    // stalls. Each actuator's scale is searched on a log-scale grid against its own features
    // only (its log amplitude and, but for A1, its phase relative to A1), which depend mainly
    // on that scale; two sweeps settle the coupling; Levenberg-Marquardt then refines on all.
    let own = |r: &[f64], c: usize| -> f64 {
        let a = r[c] * r[c];
        if c > 0 {
            a + r[n + c - 1] * r[n + c - 1]
        } else {
            a
        }
    };
    let mut p = vec![0.0; n];
    let (mut r, mut amp) = resid(&p)?;
    for _sweep in 0..FIT_SWEEPS {
        for c in 0..n {
            for g in 0..=FIT_GRID_POINTS {
                let v = -FIT_GRID_HALF_WIDTH
                    + 2.0 * FIT_GRID_HALF_WIDTH * g as f64 / FIT_GRID_POINTS as f64;
                if (v - p[c]).abs() < 1e-12 {
                    tick();
                    continue;
                }
                let mut pp = p.clone();
                pp[c] = v;
                let (rc, ac) = resid(&pp)?;
                if own(&rc, c) < own(&r, c) {
                    p = pp;
                    r = rc;
                    amp = ac;
                }
            }
        }
    }
    let mut iterations = 0;
    let mut lambda = 1e-3;
    for _ in 0..FIT_LM_ITERATIONS {
        iterations += 1;
        let eps = 0.03;
        let m = r.len();
        let mut jac = vec![vec![0.0; n]; m];
        for c in 0..n {
            let mut pp = p.clone();
            pp[c] += eps;
            let (rc, _) = resid(&pp)?;
            for j in 0..m {
                jac[j][c] = (rc[j] - r[j]) / eps;
            }
        }
        // Levenberg-Marquardt step: (J^T J + lambda diag) dp = -J^T r.
        let mut a = lm_step(&jac, &r, lambda);
        let step_norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        if step_norm > 0.5 {
            a.iter_mut().for_each(|v| *v *= 0.5 / step_norm);
        }
        let cand: Vec<f64> = p.iter().zip(&a).map(|(x, d)| x + d).collect();
        let (rc, ac) = resid(&cand)?;
        if norm(&rc) < norm(&r) {
            p = cand;
            r = rc;
            amp = ac;
            lambda = (lambda * 0.3).max(1e-6);
            if step_norm < 2e-3 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e3 {
                break;
            }
        }
    }
    if let (Some(report), true) = (progress, done.get() < total) {
        report(total, total);
    }
    Ok(StiffnessFit {
        scale: p.iter().map(|v| v.exp()).collect(),
        iterations,
        residual: norm(&r),
        measured_amplitude,
        fitted_amplitude: amp,
    })
}

/// Solve `(J^T J + lambda diag(J^T J)) x = -J^T r` (the Levenberg-Marquardt step) with faer's
/// Cholesky factorisation: the damped normal matrix is symmetric positive definite (each
/// diagonal entry is kept at least `1e-9` before the damping), so the factorisation only
/// fails on non-finite residuals, and then the step is zero and the caller raises `lambda`.
fn lm_step(jac: &[Vec<f64>], r: &[f64], lambda: f64) -> Vec<f64> {
    use faer::linalg::solvers::Solve;
    let n = jac.first().map_or(0, |j| j.len());
    let mut a = faer::Mat::<f64>::from_fn(n, n, |i, c| jac.iter().map(|row| row[i] * row[c]).sum());
    for i in 0..n {
        a[(i, i)] += lambda * a[(i, i)].max(1e-9);
    }
    let b = faer::Mat::<f64>::from_fn(n, 1, |i, _| {
        -jac.iter().zip(r).map(|(row, v)| row[i] * v).sum::<f64>()
    });
    match a.llt(faer::Side::Lower) {
        Ok(l) => {
            let x = l.solve(&b);
            (0..n).map(|i| x[(i, 0)]).collect()
        }
        Err(_) => vec![0.0; n],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_ucsd3_resolves() {
        let sc = ucsd3_scenario();
        assert_eq!(sc.n_actuators(), 3);
        assert!((sc.dt - 1.0 / 12.0).abs() < 1e-12);
        let tpf = torque_per_flow(&sc.gait.amplitude);
        assert!((tpf[0] * 575.0 - sc.gait.amplitude[0]).abs() < 1e-12);
        assert!((health_from_flow(2, 57.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn sensor_map_inverts() {
        let r = Robot::from_seed(1, 3);
        for m in &r.sensors {
            for th in [-0.8, -0.2, 0.0, 0.3, 0.9] {
                assert!((m.angle(m.raw(th)) - th).abs() < 1e-12);
                let c = m.as_calibration(1);
                assert!((c.angle(m.raw(th)) - th).abs() < 1e-9);
            }
        }
        assert!(
            r.stiffness
                .iter()
                .all(|s| (s - 1.0).abs() <= STIFFNESS_SPREAD)
        );
    }
}
