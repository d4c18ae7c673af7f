//! The gait law (`docs/design/model.md` sections 2.4 and 6):
//! `u_i(t) = H_i * ramp(t) * [C_A * A_i * w(C_w*omega*t + phi_i) + C_O * tauO_i]`.
//!
//! The ramp scales the offset as well as the oscillation, so every torque starts from zero
//! (the specification's model.md section 4.2: `u(0) != 0` gives an impulsive start; a
//! turning gait's unramped offset was a 5.9 N*m step at t = 0 on `turn-high`).
//!
//! The law is written once ([`Gait::torque`]); the integrator evaluates the same code with its
//! per-step factors hoisted, so a logged `H_i * torque(i, t)` is the applied torque exactly.
//! Missing values: an actuator without all of `A_i`, `phi_i`, `tauO_i` gets 0 (undriven), a
//! missing `H_i` counts as 1; [`Gait::validate`] rejects such gaits in the first place.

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
    /// Linear ramp-in duration of the whole torque, oscillation and offset (0 = no ramp).
    /// Units: s.
    #[serde(default)]
    pub ramp_s: f64,
    /// Waveform (default sine).
    #[serde(default)]
    pub waveform: Waveform,
}

const GAIT_PRESETS: &[&str] = &["linear", "turn-low", "turn-high"];

/// Target static bend per actuator used to size preset amplitudes. Units: rad.
pub const PRESET_BEND: f64 = 0.3;

/// Shortest edge of the square wave (`gait.waveform.rise_s`): a nanosecond. Time is resolved
/// to the nanosecond everywhere (a recording stamps it in integer ns, and no run steps by
/// less, `reach::config::MIN_DT`), so a shorter edge is a sharp one to every run, and the
/// law divides by the edge's width in phase: `rise_s = 5e-324` made that inverse infinite,
/// the torque NaN and the truth blow up at its first step (exit 1). Units: s.
pub const MIN_RISE_S: f64 = 1e-9;

/// Largest magnitude of a gait phase (`gait.phase`): a million turns, 2π·1e6 rad. Whole turns
/// change nothing, so a phase is a lag within a turn or a few (actuator i lags i Δφ), or at
/// most a clock offset folded in (an hour of a 1 Hz gait is 3 600 turns). The phase is only as
/// precise as its f64 spacing, which is 9.3e-10 rad here and grows with it: at 1e20 rad it is
/// 16 384 rad, so the phase written names no angle (its neighbours in f64 point anywhere on
/// the circle) and its sine and cosine are those of an arbitrary one. Units: rad.
pub const MAX_PHASE_RAD: f64 = 2.0 * PI * 1e6;

impl Gait {
    /// Names accepted by [`Gait::preset`].
    pub fn preset_names() -> &'static [&'static str] {
        GAIT_PRESETS
    }

    /// The default gait of `docs/design/model.md` section 6: A_i = 7.36 N*m, phi_i = -(i-1)*2*pi/n,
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
    ///   per body; 90 deg for the three-actuator lab fish, `docs/design/model.md` section 6).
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
                    value: crate::Num(c).to_string(),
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
                        value: crate::Num(*x).to_string(),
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
                    value: crate::Num(v).to_string(),
                    reason: "must be finite".into(),
                });
            }
        }
        if let Some((i, p)) = self
            .phase
            .iter()
            .enumerate()
            .find(|(_, p)| p.abs() > MAX_PHASE_RAD)
        {
            return Err(GaitError::InvalidValue {
                field: format!("gait.phase[{i}]"),
                value: crate::Num(*p).to_string(),
                reason: format!(
                    "must lie within ±{} rad (a million turns): whole turns change nothing, \
                     and beyond it the f64 spacing of the phase exceeds a nanoradian, so the \
                     angle written is not the one used (at 1e20 rad the spacing is 16 384 rad)",
                    short(MAX_PHASE_RAD)
                ),
            });
        }
        if !(self.ramp_s.is_finite() && self.ramp_s >= 0.0) {
            return Err(GaitError::InvalidValue {
                field: "gait.ramp_s".into(),
                value: crate::Num(self.ramp_s).to_string(),
                reason: "must be a finite number >= 0".into(),
            });
        }
        if let Waveform::Square { rise_s } = self.waveform {
            let period = if self.omega * self.c_w != 0.0 {
                2.0 * PI / (self.omega * self.c_w).abs()
            } else {
                f64::INFINITY
            };
            if rise_s > 0.0 && rise_s < MIN_RISE_S {
                return Err(GaitError::InvalidValue {
                    field: "gait.waveform.rise_s".into(),
                    value: crate::Num(rise_s).to_string(),
                    reason: format!(
                        "must be at least {MIN_RISE_S:e} s: time is resolved to the nanosecond, \
                         so a shorter edge is a sharp one to any run (and its inverse width \
                         overflows the gait law)"
                    ),
                });
            }
            if !(rise_s.is_finite() && rise_s > 0.0 && rise_s <= 0.5 * period) {
                return Err(GaitError::InvalidValue {
                    field: "gait.waveform.rise_s".into(),
                    value: crate::Num(rise_s).to_string(),
                    // The period comes from two other keys; name them, since a wild omega
                    // shows up here first.
                    reason: format!(
                        "must be > 0 and at most half a period of the gait (pi/|omega*c_w| = \
                         {} s, with gait.omega = {} rad/s and gait.c_w = {})",
                        short(0.5 * period),
                        short(self.omega),
                        short(self.c_w)
                    ),
                });
            }
        }
        Ok(())
    }

    /// Ramp factor in [0, 1] at time t: `t / ramp_s` clamped, exactly 1 from `t = ramp_s` on
    /// (and always 1 for `ramp_s = 0`). Units: dimensionless.
    #[inline]
    pub fn ramp(&self, t: f64) -> f64 {
        self.ramp_with(&LawScalars::of(self), t)
    }

    /// Waveform value at phase `x` (rad). Units: dimensionless, in [-1, 1].
    ///
    /// For the sine the torque law evaluates `sin(x + phi_i)` by angle addition, so
    /// [`Gait::torque`] may differ from `ramp(t)*(C_A*A_i*wave(x) + C_O*tauO_i)` by round-off.
    #[inline]
    pub fn wave(&self, x: f64) -> f64 {
        match self.waveform {
            Waveform::Sine => x.sin(),
            Waveform::Square { .. } => {
                let s = LawScalars::of(self);
                smooth_square(x, s.sq_half, s.sq_inv_half)
            }
        }
    }

    /// Torque of actuator `i` (0-based) at time `t`, without health:
    /// `ramp(t)*(C_A*A_i*w(C_w*omega*t + phi_i) + C_O*tauO_i)`. An actuator lacking any of
    /// `A_i`, `phi_i`, `tauO_i` (an out-of-range `i`, or a gait [`Gait::validate`] would reject)
    /// is undriven: 0. This is the integrator's law, value for value: `health[i] * torque(i, t)`
    /// is the torque [`Stepper`](crate::Stepper) applies at `t`. Units: N*m.
    #[inline]
    pub fn torque(&self, i: usize, t: f64) -> f64 {
        let s = LawScalars::of(self);
        self.actuator_torque(&s, &self.instant(&s, t), i, f64::sin_cos)
    }

    /// `out[i] = health[i] * torque(i, t)` for every `i < out.len()`, with a missing `health[i]`
    /// taken as 1 (the integrator's convention). Does not allocate. Units: N*m.
    pub fn torques_into(&self, t: f64, health: &[f64], out: &mut [f64]) {
        self.torques_with(&LawScalars::of(self), t, health, out, |_, p| p.sin_cos());
    }

    /// Ramp with the division hoisted into `s` (sub-steps must not divide).
    #[inline(always)]
    fn ramp_with(&self, s: &LawScalars, t: f64) -> f64 {
        // Branches rather than a clamp of t * (1/ramp_s): the end of the ramp is exactly 1 (the
        // product may round to just below it), t = 0 exactly 0 even for a subnormal ramp_s
        // (1/ramp_s = inf, 0 * inf = NaN), and `min` keeps that case finite.
        if self.ramp_s > 0.0 && t < self.ramp_s {
            if t > 0.0 {
                (t * s.inv_ramp).min(1.0)
            } else {
                0.0
            }
        } else {
            1.0
        }
    }

    /// The actuator-independent part of the law at time `t`.
    #[inline(always)]
    fn instant(&self, s: &LawScalars, t: f64) -> Instant {
        let base = self.c_w * self.omega * t;
        let (sin_base, cos_base) = match self.waveform {
            Waveform::Sine => base.sin_cos(),
            Waveform::Square { .. } => (0.0, 0.0),
        };
        let ramp = self.ramp_with(s, t);
        Instant {
            amp: self.c_a * ramp,
            off: self.c_o * ramp,
            base,
            sin_base,
            cos_base,
        }
    }

    /// The gait law for one actuator, the only place it is written down. `phase_sin_cos(phi_i)`
    /// must return `phi_i.sin_cos()` (the integrator passes its cached values); the sine's
    /// `sin(base + phi_i)` is taken by angle addition so that a sub-step costs one `sin_cos`
    /// for all actuators.
    #[inline(always)]
    fn actuator_torque(
        &self,
        s: &LawScalars,
        at: &Instant,
        i: usize,
        phase_sin_cos: impl FnOnce(f64) -> (f64, f64),
    ) -> f64 {
        let (Some(&a), Some(&p), Some(&o)) = (
            self.amplitude.get(i),
            self.phase.get(i),
            self.tau_offset.get(i),
        ) else {
            return 0.0;
        };
        let w = match self.waveform {
            Waveform::Sine => {
                let (sp, cp) = phase_sin_cos(p);
                at.sin_base * cp + at.cos_base * sp
            }
            Waveform::Square { .. } => smooth_square(at.base + p, s.sq_half, s.sq_inv_half),
        };
        // (C_A ramp) A w + (C_O ramp) tauO: with C_O = 0 the bits of the law before the offset
        // was ramped, so gaits without an offset are unchanged to the bit.
        at.amp * a * w + at.off * o
    }

    /// [`Gait::torques_into`] with the phase sine source of the caller.
    #[inline(always)]
    fn torques_with(
        &self,
        s: &LawScalars,
        t: f64,
        health: &[f64],
        out: &mut [f64],
        phase_sin_cos: impl Fn(usize, f64) -> (f64, f64),
    ) {
        let at = self.instant(s, t);
        for (i, u) in out.iter_mut().enumerate() {
            let hi = health.get(i).copied().unwrap_or(1.0);
            *u = hi * self.actuator_torque(s, &at, i, |p| phase_sin_cos(i, p));
        }
    }
}

/// Factors of the law that depend on the gait only, so that neither [`Gait::torque`] nor a
/// sub-step divides per actuator.
#[derive(Debug, Clone, Copy, Default)]
struct LawScalars {
    // 1/ramp_s (unused without a ramp)
    inv_ramp: f64,
    // square wave edge half-width (rad of phase) and its inverse (0: sharp edge)
    sq_half: f64,
    sq_inv_half: f64,
}

impl LawScalars {
    #[inline]
    fn of(g: &Gait) -> LawScalars {
        let inv_ramp = if g.ramp_s > 0.0 { 1.0 / g.ramp_s } else { 0.0 };
        let (sq_half, sq_inv_half) = match g.waveform {
            Waveform::Square { rise_s } => {
                let half = 0.5 * (rise_s * g.omega * g.c_w).abs();
                (half, if half > 0.0 { 1.0 / half } else { 0.0 })
            }
            Waveform::Sine => (0.0, 0.0),
        };
        LawScalars {
            inv_ramp,
            sq_half,
            sq_inv_half,
        }
    }
}

/// The law at one time, shared by all actuators.
#[derive(Debug, Clone, Copy)]
struct Instant {
    // C_A * ramp(t)
    amp: f64,
    // C_O * ramp(t)
    off: f64,
    // C_w * omega * t and, for the sine, its sine and cosine
    base: f64,
    sin_base: f64,
    cos_base: f64,
}

/// The gait law's per-step factors for the integrator: the [`LawScalars`] and the phases'
/// sines and cosines, kept between steps and re-evaluated only for phases that changed, so
/// that a sub-step costs one `sin_cos` whatever the number of actuators. Evaluates exactly
/// [`Gait::torque`].
#[derive(Debug, Clone)]
pub(crate) struct GaitFactors {
    s: LawScalars,
    // bits of the phi_i the sines below belong to (NaN: none yet)
    ph_key: Vec<f64>,
    ph_sin: Vec<f64>,
    ph_cos: Vec<f64>,
}

impl GaitFactors {
    /// Factors for `n_actuators` actuators, to be [`prepared`](GaitFactors::prepare).
    pub(crate) fn new(n_actuators: usize) -> GaitFactors {
        GaitFactors {
            s: LawScalars::default(),
            ph_key: vec![f64::NAN; n_actuators],
            ph_sin: vec![0.0; n_actuators],
            ph_cos: vec![0.0; n_actuators],
        }
    }

    /// Brings the factors up to date with `gait`; needed whenever the gait may have changed
    /// (the stepper: once per step). Does not allocate.
    #[inline]
    pub(crate) fn prepare(&mut self, gait: &Gait) {
        self.s = LawScalars::of(gait);
        for (k, &p) in gait.phase.iter().enumerate().take(self.ph_key.len()) {
            if p.to_bits() != self.ph_key[k].to_bits() {
                let (s, c) = p.sin_cos();
                self.ph_key[k] = p;
                self.ph_sin[k] = s;
                self.ph_cos[k] = c;
            }
        }
    }

    /// [`Gait::torques_into`] with the factors of the last [`prepare`](GaitFactors::prepare)
    /// (`gait` must be that one); `out` at most `n_actuators` long. Units: N*m.
    #[inline]
    pub(crate) fn torques_into(&self, gait: &Gait, t: f64, health: &[f64], out: &mut [f64]) {
        debug_assert!(out.len() <= self.ph_key.len());
        gait.torques_with(&self.s, t, health, out, |k, p| {
            debug_assert_eq!(
                p.to_bits(),
                self.ph_key[k].to_bits(),
                "GaitFactors not prepared"
            );
            (self.ph_sin[k], self.ph_cos[k])
        });
    }
}

/// Smoothed square wave: +1 on (0, pi), -1 on (pi, 2pi), with C1 cubic edges of half-width
/// `half` (rad of phase) centred on 0 and pi; `inv_half` = 1/half (0 for a sharp edge) so that
/// the integrator's inner loop does not divide. The phase is reduced by truncation rather than
/// the exact but slow (software) fmod, equal to it to round-off (tested below).
#[inline]
fn smooth_square(x: f64, half: f64, inv_half: f64) -> f64 {
    const TAU: f64 = 2.0 * PI;
    // truncation by the integer cast: f64::floor is a libm call on baseline x86-64. The cast
    // saturates beyond i64 (|x| above about 5.8e19 rad, e.g. `phase = [1e20, ...]`), which left
    // psi huge, the cubic edge at -inf and the truth blown up; such a phase reduces exactly.
    let turns = x * (1.0 / TAU);
    let mut psi = if turns.abs() < 4e18 {
        x - TAU * (turns as i64) as f64
    } else {
        x.rem_euclid(TAU)
    };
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

/// A value for a message: exponent form outside 1e-3..1e6, where `{}` would print hundreds of
/// digits (1e300) or a row of zeros (`{:.6}` of 1e-300).
fn short(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e6).contains(&x.abs()) {
        format!("{x:.3e}")
    } else {
        format!("{x}")
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    /// The smoothed square wave with the exact phase reduction.
    fn reference(x: f64, half: f64) -> f64 {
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

    #[test]
    fn square_matches_the_exact_phase_reduction() {
        for half in [0.0, 0.1, 0.6283] {
            let inv = if half > 0.0 { 1.0 / half } else { 0.0 };
            for k in -20_000..=20_000 {
                let x = k as f64 * 3.7e-3;
                let a = reference(x, half);
                let b = super::smooth_square(x, half, inv);
                assert!((a - b).abs() < 1e-12, "{x} {half}: {a} {b}");
            }
        }
    }

    /// A rise time refused because of a wild frequency names the frequency, in a few digits.
    #[test]
    fn a_rise_time_beyond_half_a_period_names_omega_shortly() {
        let design = crate::FishDesign::preset("paper-sim-5").unwrap();
        let mut g = super::Gait::preset("linear", &design).unwrap();
        g.waveform = super::Waveform::Square { rise_s: 0.05 };
        g.validate(5).unwrap();
        g.omega = 1e300;
        let e = g.validate(5).unwrap_err().to_string();
        assert!(e.contains("gait.omega = 1.000e300"), "{e}");
        assert!(e.len() < 300, "{e}");
    }

    /// Beyond the integer cast's range the reduction is the exact one: a phase of 1e20 rad
    /// gave -inf and blew the truth up.
    #[test]
    fn square_of_a_huge_phase_is_the_exact_reduction() {
        for x in [6e19, -6e19, 1e20, 1e300, -1e300, f64::MAX] {
            let b = super::smooth_square(x, 0.1, 10.0);
            assert!(b.abs() <= 1.0, "{x}: {b}");
            assert_eq!(b, reference(x, 0.1), "{x}");
        }
    }
}
