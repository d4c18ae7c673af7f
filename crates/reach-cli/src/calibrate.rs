//! Bend-sensor calibration from a marker video (`docs/design/experiment.md`, "Calibrate the bend sensors").
//!
//! Markers CSV: `t, m1L_x, m1L_y, m1R_x, m1R_y, ..., m{n+1}R_x, m{n+1}R_y, raw_1..raw_n` with a
//! left/right marker pair on either side of each of the n actuators. The bend of actuator i is
//! the signed angle between the pair vectors `v_i = m_i^L - m_i^R` and `v_{i+1}`:
//! `theta_i = atan2(v_i x v_{i+1}, v_i . v_{i+1})`; a least-squares quadratic
//! `theta_i = C1 x_i^2 + C2 x_i + C3` maps the sensor output `x_i` to the angle.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// One sensor's calibration curve and its fit quality.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorCalibration {
    /// 1-based actuator the sensor sits on.
    pub actuator: usize,
    /// Quadratic coefficient. Units: rad per (output unit)².
    pub c1: f64,
    /// Linear coefficient. Units: rad per output unit.
    pub c2: f64,
    /// Offset. Units: rad.
    pub c3: f64,
    /// Residual RMS of the fit. Units: rad.
    #[serde(default)]
    pub residual_rms: f64,
    /// Coefficient of determination of the fit.
    #[serde(default)]
    pub r2: f64,
}

impl SensorCalibration {
    /// Bend angle for a sensor output. Units: rad.
    pub fn angle(&self, x: f64) -> f64 {
        (self.c1 * x + self.c2) * x + self.c3
    }
}

/// A calibration file: one entry per sensor, as written by `reach calibrate` and read by
/// `reach replay --calibration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Per-sensor curves, A1 first.
    pub sensor: Vec<SensorCalibration>,
}

/// A calibration problem (names the file and the line or field).
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// File name.
        file: String,
        /// Underlying error.
        message: String,
    },
    /// The markers file is malformed.
    #[error("{file}: line {line}: {message}")]
    Markers {
        /// File name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The fit cannot be made (too few samples, constant sensor output).
    #[error("{file}: sensor raw_{sensor}: {message}")]
    Fit {
        /// File name.
        file: String,
        /// 1-based sensor.
        sensor: usize,
        /// What is wrong.
        message: String,
    },
    /// A calibration file is malformed.
    #[error("{file}: {message}")]
    File {
        /// File name.
        file: String,
        /// What is wrong (the TOML message names line and key).
        message: String,
    },
}

/// Marker samples: time, marker pairs and raw outputs per row.
#[derive(Debug, Clone)]
pub struct Markers {
    /// Number of actuators (n); there are n + 1 marker pairs.
    pub n: usize,
    /// Sample times. Units: s.
    pub t: Vec<f64>,
    /// Per row, per pair: (left x, left y, right x, right y). Any consistent unit.
    pub pairs: Vec<Vec<[f64; 4]>>,
    /// Per row, per sensor: raw output.
    pub raw: Vec<Vec<f64>>,
}

/// The largest raw output a markers file may hold, in size: the calibration fit sums the
/// squares of the outputs' deviations from their mean, which overflows a double beyond about
/// 1e154. A raw output is a voltage or an ADC count, far below.
pub const MAX_RAW: f64 = 1e150;

/// Signed bend angle between two marker-pair vectors. Units: rad.
pub fn pair_angle(a: [f64; 4], b: [f64; 4]) -> f64 {
    let v = [a[0] - a[2], a[1] - a[3]];
    let w = [b[0] - b[2], b[1] - b[3]];
    (v[0] * w[1] - v[1] * w[0]).atan2(v[0] * w[0] + v[1] * w[1])
}

/// The expected header for n actuators.
pub fn markers_header(n: usize) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    for i in 1..=n + 1 {
        for side in ["L", "R"] {
            h.push(format!("m{i}{side}_x"));
            h.push(format!("m{i}{side}_y"));
        }
    }
    h.extend((1..=n).map(|i| format!("raw_{i}")));
    h
}

/// Parse a markers CSV.
pub fn parse_markers(text: &str, file: &str) -> Result<Markers, CalibrationError> {
    let err = |line: usize, message: String| CalibrationError::Markers {
        file: file.into(),
        line,
        message,
    };
    // The harmless variants a lab produces, as the trial logs accept them: a UTF-8 byte-order
    // mark, CRLF endings (`lines` drops the CR; cells are trimmed) and blank lines, also before
    // the header.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .skip_while(|(_, l)| l.trim().is_empty());
    let (header_index, header_line) = lines
        .next()
        .ok_or_else(|| err(1, "the file is empty".into()))?;
    let hl = header_index + 1;
    if header_line.contains('\r') {
        return Err(err(hl, crate::trial::CR_ONLY.into()));
    }
    let header: Vec<String> = header_line
        .split(',')
        .map(|c| crate::trial::csv_cell(c).to_string())
        .collect();
    // The trial log's hints for the other dialects (`;`, tabs, single-quoted or upper-case names).
    let hint = crate::trial::header_hint(&header[0]);
    let n_raw = header.iter().filter(|c| c.starts_with("raw_")).count();
    if n_raw == 0 {
        return Err(err(hl, format!("no raw_i columns{hint}")));
    }
    let expected = markers_header(n_raw);
    if header != expected {
        // Which column differs: the header alone left the reader to compare 20 names by eye
        // (an extra `frame` column at the end was "expected the header t,m1L_x,...").
        let why = match header.iter().zip(&expected).position(|(h, e)| h != e) {
            Some(j) => format!(
                "column {} is `{}` where `{}` belongs",
                j + 1,
                header[j],
                expected[j]
            ),
            None if header.len() > expected.len() => {
                let extra = &header[expected.len()..];
                format!(
                    "after `{}` {} `{}`, {} of the format",
                    expected[expected.len() - 1],
                    if extra.len() == 1 { "comes" } else { "come" },
                    extra.join("`, `"),
                    if extra.len() == 1 {
                        "which is not a column"
                    } else {
                        "which are not columns"
                    }
                )
            }
            None => format!(
                "it ends at `{}`, before `{}`",
                header[header.len() - 1],
                expected[header.len()]
            ),
        };
        return Err(err(
            hl,
            format!(
                "expected the header {} (of {n_raw} raw_i column{}): {why}{hint}",
                expected.join(","),
                if n_raw == 1 { "" } else { "s" }
            ),
        ));
    }
    let mut m = Markers {
        n: n_raw,
        t: vec![],
        pairs: vec![],
        raw: vec![],
    };
    let mut last_frame: Option<(f64, usize)> = None;
    let mut frame_lines = Vec::new();
    for (i, line) in lines {
        let ln = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(crate::trial::csv_cell).collect();
        if f.len() != header.len() {
            return Err(err(
                ln,
                format!("expected {} columns, got {}", header.len(), f.len()),
            ));
        }
        let mut v = Vec::with_capacity(f.len());
        for (j, x) in f.iter().enumerate() {
            let y: f64 = x
                .parse()
                .ok()
                .filter(|y: &f64| y.is_finite())
                .ok_or_else(|| {
                    err(
                        ln,
                        format!(
                            "column {}: not a finite number: {}",
                            header[j],
                            crate::trial::quoted_cell(x)
                        ),
                    )
                })?;
            // Beyond this the fit's sums of squares overflow, and the sensor was refused as
            // one "with no varying output", naming no line (the sweep of 2026-12-24).
            if j > 4 * (n_raw + 1) && y.abs() > MAX_RAW {
                return Err(err(
                    ln,
                    format!(
                        "column {}: {} is too large a raw output (at most {MAX_RAW:e} in size: \
                         beyond, the least-squares fit overflows; a raw output is a voltage or \
                         an ADC count)",
                        header[j],
                        reach::error::Num(y)
                    ),
                ));
            }
            v.push(y);
        }
        let pairs: Vec<[f64; 4]> = (0..=n_raw)
            .map(|p| [v[1 + 4 * p], v[2 + 4 * p], v[3 + 4 * p], v[4 + 4 * p]])
            .collect();
        // A pair at one point has no direction: its angle came out 0, a bend that was never
        // measured (a marker the tracker lost, written as 0,0 for both).
        if let Some(p) = pairs.iter().position(|q| q[0] == q[2] && q[1] == q[3]) {
            return Err(err(
                ln,
                format!(
                    "markers m{0}L and m{0}R are at the same point ({1}, {2}): the pair has no \
                     direction to measure a bend from",
                    p + 1,
                    pairs[p][0],
                    pairs[p][1]
                ),
            ));
        }
        // A repeated frame counted twice in the fit, and frames out of order read as a video
        // that ran backwards (the sweep of 2026-12-24 found both accepted).
        if let Some(&(prev, prev_line)) = last_frame.as_ref()
            && v[0] <= prev
        {
            return Err(err(
                ln,
                format!(
                    "t = {} s is not after the previous frame's t = {} s (line {prev_line}): \
                     frames must be in time order, each once",
                    reach::error::Num(v[0]),
                    reach::error::Num(prev)
                ),
            ));
        }
        last_frame = Some((v[0], ln));
        m.t.push(v[0]);
        m.pairs.push(pairs);
        m.raw.push(v[1 + 4 * (n_raw + 1)..].to_vec());
        frame_lines.push(ln);
    }
    check_pair_spans(&m, &frame_lines).map_err(|(line, message)| err(line, message))?;
    Ok(m)
}

/// How far a frame's distance between a pair's two markers may lie from that pair's median
/// distance over the file: a factor of 2. The two markers of a pair sit across the body at
/// one station (the lab's: ±20 mm along the normal), fixed to it, so their distance is the
/// same in every frame up to the tracker's noise (0.2 mm of 40 mm) whatever the bend; a
/// frame where it halves or doubles has a marker the tracker lost or swapped, and its angle
/// is no bend (`m2L_y = 1e300` in one frame read as a 90° bend and moved A1's fitted c1 by
/// 2 %, exit 0). A ratio, not a length, so a file in millimetres is read as one in metres.
/// Units: 1.
pub const MAX_PAIR_SPAN_RATIO: f64 = 2.0;

/// The first frame (its line) and pair whose marker distance lies more than
/// [`MAX_PAIR_SPAN_RATIO`] from the pair's median distance, with the message.
fn check_pair_spans(m: &Markers, lines: &[usize]) -> Result<(), (usize, String)> {
    let pairs = m.pairs.first().map_or(0, |p| p.len());
    let span = |q: &[f64; 4]| (q[0] - q[2]).hypot(q[1] - q[3]);
    for p in 0..pairs {
        let mut d: Vec<f64> = m.pairs.iter().map(|f| span(&f[p])).collect();
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        for (k, f) in m.pairs.iter().enumerate() {
            let r = span(&f[p]) / median;
            if !(1.0 / MAX_PAIR_SPAN_RATIO..=MAX_PAIR_SPAN_RATIO).contains(&r) {
                return Err((
                    lines[k],
                    format!(
                        "markers m{0}L and m{0}R are {1} apart, {2} times their median \
                         distance over the file ({3}): the two markers of a pair are fixed \
                         across the body, so a frame more than a factor {MAX_PAIR_SPAN_RATIO} \
                         off has a marker the tracker lost or swapped",
                        p + 1,
                        reach::error::Num(span(&f[p])),
                        reach::error::Num(r),
                        reach::error::Num(median)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Least-squares quadratic `y = c1 x^2 + c2 x + c3`, with x centred and scaled before solving
/// so the normal equations stay well conditioned for any output unit (volts or ADC counts).
/// Returns (c1, c2, c3), or `None` for fewer than 3 samples or a degenerate x.
pub fn fit_quadratic(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let scale = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    // Normal equations in u = (x - mean)/scale: [Σu⁴ Σu³ Σu²; Σu³ Σu² Σu; Σu² Σu n] a = [Σu²y; Σuy; Σy].
    let mut s = [0.0f64; 5];
    let mut b = [0.0f64; 3];
    for (&xi, &yi) in x.iter().zip(y) {
        let u = (xi - mean) / scale;
        let mut p = 1.0;
        for k in s.iter_mut() {
            *k += p;
            p *= u;
        }
        b[0] += u * u * yi;
        b[1] += u * yi;
        b[2] += yi;
    }
    let a = [[s[4], s[3], s[2]], [s[3], s[2], s[1]], [s[2], s[1], s[0]]];
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(&a);
    if d.abs() < 1e-12 * s[0].powi(3) {
        return None;
    }
    let mut sol = [0.0; 3];
    for (c, out) in sol.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *out = det3(&m) / d;
    }
    // Back to x: y = q2 u² + q1 u + q0 with u = (x - mean)/scale.
    let (q2, q1, q0) = (sol[0], sol[1], sol[2]);
    let c1 = q2 / (scale * scale);
    let c2 = q1 / scale - 2.0 * q2 * mean / (scale * scale);
    let c3 = q0 - q1 * mean / scale + q2 * mean * mean / (scale * scale);
    Some((c1, c2, c3))
}

/// An R² below which `calibrate` warns that a sensor's fit explains little of its marker angle.
/// The committed markers fit at 0.97-0.997; markers recorded while an actuator was failed
/// (a trial at health 0) barely bend it, and its fit came out at 0.064, written without a word,
/// so that a later replay was refused for outputs across the curve's turning point.
pub const MIN_GOOD_R2: f64 = 0.9;

/// The stderr warnings for the sensors of `cal` whose fit explains little (R² below
/// [`MIN_GOOD_R2`]), naming each; the calibration is still written.
pub fn fit_warnings(cal: &Calibration, file: &str) -> Vec<String> {
    cal.sensor
        .iter()
        .filter(|s| s.r2 < MIN_GOOD_R2)
        .map(|s| {
            format!(
                "{file}: warning: A{}'s fit has r2 = {:.3} (below {MIN_GOOD_R2}): its output \
                 explains little of its marker angle, as when the markers were recorded with \
                 that actuator failed or still; calibrate from frames in which it bends",
                s.actuator, s.r2
            )
        })
        .collect()
}

/// Fewest marker frames `calibrate` fits. A quadratic has 3 coefficients: 3 frames fit it
/// exactly (residual 0 and r2 = 1 whatever the noise; the sweep of 2026-12-24 found c1 =
/// -1542 written so), and the residual's relative sd is about 1 / sqrt(2 (n - 3)), 27 % at 10
/// frames. A lab calibration records hundreds. Units: frames.
pub const MIN_CALIBRATION_FRAMES: usize = 10;

/// Fit every sensor of a markers file (at least [`MIN_CALIBRATION_FRAMES`] frames).
pub fn calibrate(markers: &Markers, file: &str) -> Result<Calibration, CalibrationError> {
    let frames = markers.pairs.len();
    if frames < MIN_CALIBRATION_FRAMES {
        return Err(CalibrationError::File {
            file: file.into(),
            message: format!(
                "{frames} frames: a calibration needs at least {MIN_CALIBRATION_FRAMES}. A \
                 quadratic has 3 coefficients, so 3 frames fit it exactly (residual 0, r2 = 1, \
                 whatever the noise) and a few more leave its residual a guess"
            ),
        });
    }
    let mut sensor = Vec::with_capacity(markers.n);
    for i in 0..markers.n {
        let theta: Vec<f64> = markers
            .pairs
            .iter()
            .map(|p| pair_angle(p[i], p[i + 1]))
            .collect();
        let x: Vec<f64> = markers.raw.iter().map(|r| r[i]).collect();
        let (c1, c2, c3) = fit_quadratic(&x, &theta).ok_or_else(|| CalibrationError::Fit {
            file: file.into(),
            sensor: i + 1,
            message: format!(
                "cannot fit a quadratic to {} samples (need at least 3 with varying output)",
                x.len()
            ),
        })?;
        let c = SensorCalibration {
            actuator: i + 1,
            c1,
            c2,
            c3,
            residual_rms: 0.0,
            r2: 0.0,
        };
        let mean = theta.iter().sum::<f64>() / theta.len() as f64;
        let ss_res: f64 = x
            .iter()
            .zip(&theta)
            .map(|(&xi, &yi)| (yi - c.angle(xi)).powi(2))
            .sum();
        let ss_tot: f64 = theta.iter().map(|y| (y - mean).powi(2)).sum();
        // An actuator that never bent gives a curve of c1 = c2 = 0, every output read as one
        // angle, and an R² of NaN, which the TOML was written with. (The mean of equal angles
        // need not equal them, so `ss_tot` alone can be a rounding error above 0.)
        if ss_tot <= 0.0 || theta.iter().all(|&y| y == theta[0]) {
            return Err(CalibrationError::Fit {
                file: file.into(),
                sensor: i + 1,
                message: format!(
                    "the marker angle of A{} is {} rad in all {} frames: the markers show no \
                     bending to calibrate against",
                    i + 1,
                    theta[0],
                    theta.len()
                ),
            });
        }
        sensor.push(SensorCalibration {
            residual_rms: (ss_res / x.len() as f64).sqrt(),
            // Least squares with a constant term gives ss_res <= ss_tot; the max only keeps a
            // rounding below 0 out of a file that `from_path` would then refuse.
            r2: (1.0 - ss_res / ss_tot).max(0.0),
            ..c
        });
    }
    Ok(Calibration { sensor })
}

impl Calibration {
    /// Read a calibration TOML file.
    pub fn from_path(path: &Path) -> Result<Calibration, CalibrationError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| CalibrationError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let text =
            crate::samples::utf8_text(bytes).map_err(|(line, why)| CalibrationError::File {
                file: file.clone(),
                message: format!("line {line}: {why}"),
            })?;
        let c: Calibration = toml::from_str(&text).map_err(|e| CalibrationError::File {
            file: file.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        for (i, s) in c.sensor.iter().enumerate() {
            if s.actuator != i + 1 {
                return Err(CalibrationError::File {
                    file,
                    message: format!(
                        "sensor[{i}].actuator: expected {}, got {} (list A1 first, in order)",
                        i + 1,
                        s.actuator
                    ),
                });
            }
            if let Some((name, v)) = [("c1", s.c1), ("c2", s.c2), ("c3", s.c3)]
                .into_iter()
                .find(|(_, v)| !v.is_finite())
            {
                return Err(CalibrationError::File {
                    file,
                    message: format!(
                        "sensor[{i}].{name}: coefficients must be finite, got {}",
                        reach::error::Num(v)
                    ),
                });
            }
            // A curve without slope maps every output to c3: the replay then estimated from a
            // sensor that shows no bend, as `calibrate` refuses to fit markers that show none.
            if s.c1 == 0.0 && s.c2 == 0.0 {
                return Err(CalibrationError::File {
                    file,
                    message: format!(
                        "sensor[{i}]: c1 = c2 = 0 maps every raw output to one angle (c3 = {}), \
                         so the sensor would show no bend",
                        reach::error::Num(s.c3)
                    ),
                });
            }
            // The same when the slope is not 0 but negligible: `c1 = 0, c2 = 1e-300` passed the
            // test for zero and replayed a sensor fixed at c3 (the fifth sweep of 2026-12-24).
            // Over every raw output a file may hold (|x| <= MAX_RAW) such a curve moves the angle
            // by less than the smallest bend REACH calls one (scenario::MIN_GAIT_BEND).
            let swing = s.c1.abs() * MAX_RAW * MAX_RAW + s.c2.abs() * MAX_RAW;
            if swing < crate::scenario::MIN_GAIT_BEND {
                return Err(CalibrationError::File {
                    file,
                    message: format!(
                        "sensor[{i}]: c1 = {} and c2 = {} move the angle by less than {} rad over \
                         every raw output a file may hold (|x| up to {MAX_RAW:e}), so the sensor \
                         would show no bend (c3 = {} throughout)",
                        reach::error::Num(s.c1),
                        reach::error::Num(s.c2),
                        reach::error::Num(crate::scenario::MIN_GAIT_BEND),
                        reach::error::Num(s.c3)
                    ),
                });
            }
            // Only reported, but a fit quality no fit can have marks a file that was edited or
            // written by something else. `calibrate` fits by least squares with a constant
            // term (c3), so its residual sum is at most the angles' own (0 <= r2 <= 1), and
            // its RMS is at most their spread, which for angles in [-pi, pi] is at most pi.
            // Hence `residual_rms = 1e300` or `r2 = -1` are refused, not just NaN.
            if !(s.residual_rms.is_finite()
                && (0.0..=std::f64::consts::PI).contains(&s.residual_rms))
            {
                return Err(CalibrationError::File {
                    file,
                    message: format!(
                        "sensor[{i}].residual_rms: must lie in [0, pi] rad (a least-squares fit \
                         of angles in [-pi, pi] has no larger RMS), got {}",
                        reach::error::Num(s.residual_rms)
                    ),
                });
            }
            if !(s.r2.is_finite() && (0.0..=1.0).contains(&s.r2)) {
                return Err(CalibrationError::File {
                    file,
                    message: format!(
                        "sensor[{i}].r2: must lie in [0, 1] (a least-squares fit with a \
                         constant term), got {}",
                        reach::error::Num(s.r2)
                    ),
                });
            }
        }
        Ok(c)
    }

    /// As TOML, with a comment saying what it is.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("a calibration always serialises");
        format!(
            "# Bend-sensor calibration: theta = c1*x^2 + c2*x + c3 (rad), x = raw sensor output.\n# residual_rms (rad) and r2 describe the least-squares fit.\n{body}"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_pair_angle() {
        // Pair vectors along +y then rotated by +0.3 rad: angle +0.3; reversed: -0.3.
        let a = [0.0, 1.0, 0.0, 0.0];
        let b = [-(0.3f64).sin(), 0.3f64.cos(), 0.0, 0.0];
        assert!((pair_angle(a, b) - 0.3).abs() < 1e-12);
        assert!((pair_angle(b, a) + 0.3).abs() < 1e-12);
    }

    #[test]
    fn quadratic_fit_is_exact_on_exact_data_in_any_unit() {
        // ADC-count-sized outputs: the centring keeps the fit exact.
        let x: Vec<f64> = (0..50).map(|i| 2000.0 + 10.0 * i as f64).collect();
        let y: Vec<f64> = x.iter().map(|&v| 1e-7 * v * v - 3e-4 * v + 0.2).collect();
        let (c1, c2, c3) = fit_quadratic(&x, &y).unwrap();
        assert!((c1 - 1e-7).abs() < 1e-13, "{c1}");
        assert!((c2 + 3e-4).abs() < 1e-9, "{c2}");
        assert!((c3 - 0.2).abs() < 1e-6, "{c3}");
        assert!(fit_quadratic(&[1.0, 1.0, 1.0], &[0.0, 1.0, 2.0]).is_none());
    }

    /// The fit-quality bounds that `from_path` checks are closed: a fit can have r2 = 0 (no
    /// better than the mean), residual 0 (exact) or pi (angles at both ends of [-pi, pi]).
    #[test]
    fn fit_quality_bounds_are_closed() {
        let dir = std::env::temp_dir().join(format!("reach-cal-bounds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = |name: &str, rms: f64, r2: f64| {
            let p = dir.join(name);
            let text = format!(
                "[[sensor]]\nactuator = 1\nc1 = 0.0\nc2 = 1.0\nc3 = 0.0\n\
                 residual_rms = {rms:?}\nr2 = {r2:?}\n"
            );
            std::fs::write(&p, text).unwrap();
            Calibration::from_path(&p)
        };
        for (rms, r2) in [(0.0, 0.0), (std::f64::consts::PI, 1.0), (0.01, 0.5)] {
            assert!(file("ok.toml", rms, r2).is_ok(), "rms {rms}, r2 {r2}");
        }
        for (rms, r2) in [
            (-1e-12, 0.5),
            (3.15, 0.5),
            (0.01, -1e-12),
            (0.01, 1.0 + 1e-12),
        ] {
            assert!(file("bad.toml", rms, r2).is_err(), "rms {rms}, r2 {r2}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
