//! The gait law (`model.md` sections 2.4 and 6):
//! `u_i(t) = H_i * [C_A * A_i * w(C_w*omega*t + phi_i) * ramp(t) + C_O * tauO_i]`.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::design::FishDesign;
use crate::error::GaitError;

/// Shape of the periodic drive `w(.)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Waveform {
    /// `w = sin(phase)`.
    #[default]
    Sine,
    /// Square wave in phase with the sine (+1 on the first half period), smoothed: each edge is
    /// an S-shaped (C1, cubic) transition lasting `rise_s` seconds centred on the sine's zero
    /// crossing, so the integrator never sees a step.
    Square {
        /// Duration of one -1 -> +1 transition. Units: s.
        rise_s: f64,
    },
}

/// Gait parameters for all actuators (0-based vectors, head to tail).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gait {
    /// Amplitude gain C_A. Units: dimensionless.
    pub c_a: f64,
    /// Frequency gain C_w. Units: dimensionless.
    pub c_w: f64,
    /// Offset gain C_O. Units: dimensionless.
    pub c_o: f64,
    /// Base angular frequency omega. Units: rad/s.
    pub omega: f64,
    /// Torque amplitudes A_i. Units: N*m.
    pub amplitude: Vec<f64>,
    /// Phases phi_i. Units: rad.
    pub phase: Vec<f64>,
    /// Offset torques tauO_i (multiplied by C_O). Units: N*m.
    pub tau_offset: Vec<f64>,
    /// Linear ramp-in duration of the oscillating part (0 = no ramp). Units: s.
    #[serde(default)]
    pub ramp_s: f64,
    /// Waveform (default sine).
    #[serde(default)]
    pub waveform: Waveform,
}

const GAIT_PRESETS: &[&str] = &["linear", "turn-low", "turn-high"];

/// Target static bend per actuator used to size preset amplitudes. Units: rad.
pub const PRESET_BEND: f64 = 0.3;

impl Gait {
    /// Names accepted by [`Gait::preset`].
    pub fn preset_names() -> &'static [&'static str] {
        GAIT_PRESETS
    }

    /// The default gait of `model.md` section 6: A_i = 7.36 N*m, phi_i = -(i-1)*2*pi/n,
    /// omega = 2*pi rad/s (1 Hz), C_A = C_w = 1, C_O = 0, no offsets, ramp 0.5 s, sine.
    pub fn paper_default(n_actuators: usize) -> Gait {
        let n = n_actuators.max(1) as f64;
        Gait {
            c_a: 1.0,
            c_w: 1.0,
            c_o: 0.0,
            omega: 2.0 * PI,
            amplitude: vec![7.36; n_actuators],
            phase: (0..n_actuators)
                .map(|i| -(i as f64) * 2.0 * PI / n)
                .collect(),
            tau_offset: vec![0.0; n_actuators],
            ramp_s: 0.5,
            waveform: Waveform::Sine,
        }
    }

    /// Gait presets for a design: `linear` (C_A, C_w, C_O) = (1, 1, 0), `turn-low` (0.8, 1, 0.3),
    /// `turn-high` (0.8, 1, 0.8).
    ///
    /// * `A_i = theta* / int(ds/EI)` over actuator i with theta* = 0.3 rad (= theta*EI/L for a
    ///   uniform actuator: 7.363 N*m on `paper-sim-5`, [0.771, 0.0082, 0.672] N*m on `ucsd-3`).
    /// * `phi_i = -(i-1)*dphi` with `dphi = min(2*pi/n, pi/2)` (72 deg for five actuators, one wave
    ///   per body; 90 deg for the three-actuator lab fish, `model.md` section 6).
    /// * `tauO_i = -A_i`: with C_O > 0 every actuator is biased to bend the tail to the fish's
    ///   left, and the fish turns left (counter-clockwise, heading increasing). So the turn has
    ///   the sign of C_O.
    /// * omega = 2*pi rad/s, ramp 0.5 s, sine.
    pub fn preset(name: &str, design: &FishDesign) -> Result<Gait, GaitError> {
        let (c_a, c_w, c_o) = match name {
            "linear" => (1.0, 1.0, 0.0),
            "turn-low" => (0.8, 1.0, 0.3),
            "turn-high" => (0.8, 1.0, 0.8),
            _ => {
                return Err(GaitError::UnknownPreset {
                    name: name.into(),
                    known: GAIT_PRESETS.join(", "),
                });
            }
        };
        let n = design.n_actuators();
        if n == 0 {
            return Err(GaitError::InvalidValue {
                field: "fish.segments".into(),
                value: "0 actuators".into(),
                reason: "a gait needs at least one actuator".into(),
            });
        }
        let mut amplitude = Vec::with_capacity(n);
        for k in 0..n {
            let c = design.actuator_compliance(k).unwrap_or(f64::NAN);
            if !(c.is_finite() && c > 0.0) {
                return Err(GaitError::InvalidValue {
                    field: format!("fish.actuator[{}]", k + 1),
                    value: format!("{c}"),
                    reason: "bending compliance must be finite and positive (validate the design)"
                        .into(),
                });
            }
            amplitude.push(PRESET_BEND / c);
        }
        let dphi = (2.0 * PI / n as f64).min(PI / 2.0);
        Ok(Gait {
            c_a,
            c_w,
            c_o,
            omega: 2.0 * PI,
            tau_offset: amplitude.iter().map(|a| -a).collect(),
            amplitude,
            phase: (0..n).map(|i| -(i as f64) * dphi).collect(),
            ramp_s: 0.5,
            waveform: Waveform::Sine,
        })
    }

    /// The braking gait: the order of the amplitudes and of the phases is reversed, so the wave
    /// travels tail -> head and pushes the fish backwards. Offsets are kept.
    pub fn braking(&self) -> Gait {
        let mut g = self.clone();
        g.amplitude.reverse();
        g.phase.reverse();
        g
    }

    /// Checks lengths and ranges against a fish with `n_actuators` actuators.
    pub fn validate(&self, n_actuators: usize) -> Result<(), GaitError> {
        for (field, v) in [
            ("gait.amplitude", &self.amplitude),
            ("gait.phase", &self.phase),
            ("gait.tau_offset", &self.tau_offset),
        ] {
            if v.len() != n_actuators {
                return Err(GaitError::LengthMismatch {
                    field: field.into(),
                    expected: n_actuators,
                    found: v.len(),
                });
            }
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Err(GaitError::InvalidValue {
                        field: format!("{field}[{i}]"),
                        value: format!("{x}"),
                        reason: "must be finite".into(),
                    });
                }
            }
        }
        for (field, v) in [
            ("gait.c_a", self.c_a),
            ("gait.c_w", self.c_w),
            ("gait.c_o", self.c_o),
            ("gait.omega", self.omega),
        ] {
            if !v.is_finite() {
                return Err(GaitError::InvalidValue {
                    field: field.into(),
                    value: format!("{v}"),
                    reason: "must be finite".into(),
                });
            }
        }
        if !(self.ramp_s.is_finite() && self.ramp_s >= 0.0) {
            return Err(GaitError::InvalidValue {
                field: "gait.ramp_s".into(),
                value: format!("{}", self.ramp_s),
                reason: "must be a finite number >= 0".into(),
            });
        }
        if let Waveform::Square { rise_s } = self.waveform {
            let period = if self.omega * self.c_w != 0.0 {
                2.0 * PI / (self.omega * self.c_w).abs()
            } else {
                f64::INFINITY
            };
            if !(rise_s.is_finite() && rise_s > 0.0 && rise_s <= 0.5 * period) {
                return Err(GaitError::InvalidValue {
                    field: "gait.waveform.rise_s".into(),
                    value: format!("{rise_s}"),
                    reason: format!(
                        "must be > 0 and at most half a period ({:.6} s)",
                        0.5 * period
                    ),
                });
            }
        }
        Ok(())
    }

    /// Ramp factor in [0, 1] at time t (linear over `ramp_s`). Units: dimensionless.
    #[inline]
    pub fn ramp(&self, t: f64) -> f64 {
        if self.ramp_s > 0.0 {
            (t / self.ramp_s).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// Waveform value at phase `x` (rad). Units: dimensionless, in [-1, 1].
    #[inline]
    pub fn wave(&self, x: f64) -> f64 {
        match self.waveform {
            Waveform::Sine => x.sin(),
            Waveform::Square { rise_s } => {
                let half = 0.5 * (rise_s * self.omega * self.c_w).abs();
                smooth_square(x, half)
            }
        }
    }

    /// Torque of actuator `i` (0-based) at time `t`, without health:
    /// `C_A*A_i*w(C_w*omega*t + phi_i)*ramp(t) + C_O*tauO_i`. Returns 0 for an out-of-range `i`.
    /// Units: N*m.
    #[inline]
    pub fn torque(&self, i: usize, t: f64) -> f64 {
        let (Some(a), Some(p), Some(o)) = (
            self.amplitude.get(i),
            self.phase.get(i),
            self.tau_offset.get(i),
        ) else {
            return 0.0;
        };
        self.c_a * a * self.wave(self.c_w * self.omega * t + p) * self.ramp(t) + self.c_o * o
    }
}

/// Smoothed square wave: +1 on (0, pi), -1 on (pi, 2pi), with C1 cubic edges of half-width
/// `half` (rad of phase) centred on 0 and pi.
fn smooth_square(x: f64, half: f64) -> f64 {
    let psi = x.rem_euclid(2.0 * PI);
    let (d, sign) = if psi < PI {
        (psi.min(PI - psi), 1.0)
    } else {
        ((psi - PI).min(2.0 * PI - psi), -1.0)
    };
    if half <= 0.0 || d >= half {
        return sign;
    }
    let r = d / half; // 0 at the crossing, 1 at the end of the edge
    sign * (1.5 * r - 0.5 * r * r * r)
}

/// [`smooth_square`] for the integrator's inner loop: `inv_half` = 1/half (0 for a sharp
/// edge) and a floor-based phase reduction instead of the (exact but slow, software) fmod;
/// equal to it to round-off.
#[inline]
pub(crate) fn smooth_square_fast(x: f64, half: f64, inv_half: f64) -> f64 {
    const TAU: f64 = 2.0 * PI;
    // truncation by the integer cast: f64::floor is a libm call on baseline x86-64
    let mut psi = x - TAU * ((x * (1.0 / TAU)) as i64) as f64;
    if psi < 0.0 {
        psi += TAU;
    } else if psi >= TAU {
        psi -= TAU;
    }
    let (d, sign) = if psi < PI {
        (psi.min(PI - psi), 1.0)
    } else {
        ((psi - PI).min(TAU - psi), -1.0)
    };
    if d >= half {
        return sign;
    }
    let r = d * inv_half;
    sign * (1.5 * r - 0.5 * r * r * r)
}

#[cfg(test)]
mod tests {
    #[test]
    fn fast_square_matches_the_reference() {
        for half in [0.0, 0.1, 0.6283] {
            let inv = if half > 0.0 { 1.0 / half } else { 0.0 };
            for k in -20_000..=20_000 {
                let x = k as f64 * 3.7e-3;
                let a = super::smooth_square(x, half);
                let b = super::smooth_square_fast(x, half, inv);
                assert!((a - b).abs() < 1e-12, "{x} {half}: {a} {b}");
            }
        }
    }
}
