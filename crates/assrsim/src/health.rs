//! Actuator health schedules: piecewise-constant or ramped health factors H_i(t).

use serde::{Deserialize, Serialize};

use crate::error::HealthError;

/// One change of an actuator's health.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthEvent {
    /// Actuator number, 1-based (A1 is the head-most actuator).
    pub actuator: usize,
    /// Time at which the change starts. Units: s.
    pub time: f64,
    /// Health value reached at the end of the change. Units: dimensionless (1 = healthy).
    pub value: f64,
    /// Duration of the linear transition from the previous value (0 = instantaneous). Units: s.
    #[serde(default)]
    pub ramp_s: f64,
}

fn default_bounds() -> (f64, f64) {
    (0.0, 1.5)
}

/// A set of health events. Every actuator starts at health 1.0; the result is clamped to
/// `bounds`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthSchedule {
    /// Events in any order (applied in time order; ties in the order given).
    #[serde(default)]
    pub events: Vec<HealthEvent>,
    /// Lower and upper clamp of the health values. Units: dimensionless. Default (0, 1.5).
    #[serde(default = "default_bounds")]
    pub bounds: (f64, f64),
}

impl Default for HealthSchedule {
    fn default() -> Self {
        HealthSchedule {
            events: Vec::new(),
            bounds: default_bounds(),
        }
    }
}

impl HealthSchedule {
    /// A schedule where actuator `actuator` (1-based) drops to `value` at `time`.
    pub fn single(actuator: usize, time: f64, value: f64) -> Self {
        HealthSchedule {
            events: vec![HealthEvent {
                actuator,
                time,
                value,
                ramp_s: 0.0,
            }],
            bounds: default_bounds(),
        }
    }

    /// Checks actuator numbers against `n` actuators and every value's range.
    pub fn validate(&self, n: usize) -> Result<(), HealthError> {
        let (lo, hi) = self.bounds;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(HealthError::InvalidValue {
                field: "health.bounds".into(),
                value: format!("({}, {})", crate::Num(lo), crate::Num(hi)),
                reason: "must be finite with lower <= upper".into(),
            });
        }
        for (i, e) in self.events.iter().enumerate() {
            if e.actuator == 0 || e.actuator > n {
                return Err(HealthError::InvalidValue {
                    field: format!("health[{i}].actuator"),
                    value: e.actuator.to_string(),
                    reason: format!("must be between 1 and {n} (1-based)"),
                });
            }
            if !(e.time.is_finite() && e.time >= 0.0) {
                return Err(HealthError::InvalidValue {
                    field: format!("health[{i}].time"),
                    value: crate::Num(e.time).to_string(),
                    reason: "must be a finite number >= 0".into(),
                });
            }
            if !e.value.is_finite() {
                return Err(HealthError::InvalidValue {
                    field: format!("health[{i}].value"),
                    value: crate::Num(e.value).to_string(),
                    reason: "must be finite".into(),
                });
            }
            if !(e.ramp_s.is_finite() && e.ramp_s >= 0.0) {
                return Err(HealthError::InvalidValue {
                    field: format!("health[{i}].ramp_s"),
                    value: crate::Num(e.ramp_s).to_string(),
                    reason: "must be a finite number >= 0".into(),
                });
            }
        }
        Ok(())
    }

    /// Health of every actuator at time `t` (s), written into `out` (one entry per actuator,
    /// 0-based). Does not allocate. Units: dimensionless.
    pub fn at(&self, t: f64, out: &mut [f64]) {
        let (lo, hi) = self.bounds;
        for (k, h_out) in out.iter_mut().enumerate() {
            let act = k + 1;
            // Walk this actuator's events in (time, index) order without sorting.
            let mut h = 1.0;
            let mut last: Option<(f64, usize)> = None;
            // (start value, event) of the most recent event that has started
            let mut current: Option<(f64, &HealthEvent)> = None;
            loop {
                let mut next: Option<(f64, usize)> = None;
                for (i, e) in self.events.iter().enumerate() {
                    if e.actuator != act || e.time > t {
                        continue;
                    }
                    let key = (e.time, i);
                    let after = match last {
                        None => true,
                        Some(l) => key.0 > l.0 || (key.0 == l.0 && key.1 > l.1),
                    };
                    let better = match next {
                        None => true,
                        Some(n) => key.0 < n.0 || (key.0 == n.0 && key.1 < n.1),
                    };
                    if after && better {
                        next = Some(key);
                    }
                }
                let Some((te, ie)) = next else { break };
                let start = match current {
                    Some((s, ev)) => ramp_value(s, ev, te),
                    None => h,
                };
                current = Some((start, &self.events[ie]));
                last = Some((te, ie));
            }
            if let Some((s, ev)) = current {
                h = ramp_value(s, ev, t);
            }
            *h_out = if lo <= hi { h.clamp(lo, hi) } else { h };
        }
    }
}

fn ramp_value(start: f64, ev: &HealthEvent, t: f64) -> f64 {
    if ev.ramp_s <= 0.0 || t >= ev.time + ev.ramp_s {
        ev.value
    } else {
        start + (ev.value - start) * ((t - ev.time) / ev.ramp_s).clamp(0.0, 1.0)
    }
}
