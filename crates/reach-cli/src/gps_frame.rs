//! The check that a log's GPS is in the simulation's world frame, shared by `reach replay`,
//! `reach stream` and the Python `Estimator.push` (a `UserWarning` there).
//!
//! The filter's fish starts at rest with its head at the origin, facing +x
//! (`docs/design/formats-mcap.md`). A lab's motion-capture frame, or a `gps_origin` given for
//! another place, puts every fix metres away from where the model swims. The filter then
//! explains the offset with health and process noise: a replay of the GPS fixture shifted by
//! (3, -2) m recovered 3 times and ended with A2 at 0.43 of a true 1.0, and said nothing of the
//! cause. Positions beyond 10 km are refused as a reading (`samples::implausible_measurement`);
//! this is the warning for the frames in between.
//!
//! The test: the median of the fixes in the first [`WINDOW_S`] after the first one lies farther
//! from the origin than the head can swim from rest in that time plus five standard errors of
//! the median under the filter's own GPS noise. The head's reach is taken as one body length:
//! from rest the fish covers a fraction of its length in a second (0.1-0.3 body lengths per
//! second once swimming on the paper gaits), and the head's sideways swing is less than half of
//! it. So a fix that a working setup can produce does not warn, and an offset of a body length
//! plus a few noise sds does.

use assrsim::SensorKind;

use crate::scenario::Scenario;

/// How long after the first fix the fixes are gathered. Units: s.
pub const WINDOW_S: f64 = 1.0;

/// The most fixes gathered (a GPS at a high rate decides on its first ones): the buffers are
/// sized for it once, so no sample allocates. Units: fixes.
pub const MAX_FIXES: usize = 256;

/// Standard errors of the median beyond the head's reach that count as another frame.
const SIGMAS: f64 = 5.0;

/// Gathers the first fixes of a log and says once whether they sit in another frame.
#[derive(Debug, Clone)]
pub struct GpsFrameCheck {
    /// Measurement indices of `gps_x` and `gps_y` (None: no GPS, nothing to check).
    columns: Option<(usize, usize)>,
    /// The filter's GPS standard deviation, the larger of x and y. Units: m.
    sd: f64,
    /// How far the head can be from the origin in the window: one body length. Units: m.
    reach: f64,
    first: Option<f64>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    done: bool,
}

impl GpsFrameCheck {
    /// The check for a scenario's sensors (the filter's noise and fish).
    pub fn new(sc: &Scenario) -> GpsFrameCheck {
        let mut off = 0;
        let mut found = None;
        for (s, r) in sc.sensors.iter().zip(&sc.filter_covariance) {
            if s.kind == SensorKind::Gps && found.is_none() {
                found = Some(((off, off + 1), r[0].max(r[1]).sqrt()));
            }
            off += s.dim();
        }
        GpsFrameCheck {
            columns: found.map(|f| f.0),
            sd: found.map_or(0.0, |f| f.1),
            reach: sc.filter_design.length(),
            first: None,
            xs: Vec::with_capacity(MAX_FIXES),
            ys: Vec::with_capacity(MAX_FIXES),
            done: found.is_none(),
        }
    }

    /// Takes one sample (`z` in the estimator's measurement order, `present` its mask).
    /// Returns the warning, named by `source`, once the window is over and the fixes lie in
    /// another frame; None otherwise, and always after the first decision.
    pub fn push(&mut self, source: &str, t: f64, z: &[f64], present: &[bool]) -> Option<String> {
        let (ix, iy) = self.columns.filter(|_| !self.done)?;
        if !(present.get(ix) == Some(&true) && present.get(iy) == Some(&true)) {
            return None;
        }
        let first = *self.first.get_or_insert(t);
        if t - first > WINDOW_S || self.xs.len() == MAX_FIXES {
            return self.finish(source);
        }
        self.xs.push(z[ix]);
        self.ys.push(z[iy]);
        None
    }

    /// The warning for a whole log (`reach replay`), named by its file.
    pub fn of_log(mut self, log: &crate::samples::SampleLog) -> Option<String> {
        let mut present = vec![false; log.names.len()];
        for (&t, z) in log.t.iter().zip(&log.z) {
            for (p, v) in present.iter_mut().zip(z) {
                *p = v.is_finite();
            }
            if let Some(w) = self.push(&log.file, t, z, &present) {
                return Some(w);
            }
            if self.done {
                return None;
            }
        }
        self.finish(&log.file)
    }

    /// Decides on the fixes gathered so far (a log that ends within the window). None once
    /// decided, or without a fix.
    pub fn finish(&mut self, source: &str) -> Option<String> {
        if self.done || self.xs.is_empty() {
            self.done = true;
            return None;
        }
        self.done = true;
        let k = self.xs.len();
        let median = |v: &[f64]| crate::log_input::median(v).unwrap_or(f64::NAN);
        let (x, y) = (median(&self.xs), median(&self.ys));
        let distance = x.hypot(y);
        // The median of k Gaussian draws has a standard error of about 1.25 sd / sqrt(k).
        let allowed = self.reach + SIGMAS * 1.2533 * self.sd / (k as f64).sqrt();
        (distance > allowed).then(|| {
            format!(
                "{source}: warning: the GPS fixes of the first {} s lie at ({:.3}, {:.3}) m (the \
                 median of {k}), {:.3} m from the origin where the filter's fish starts, beyond \
                 the {:.3} m its head can reach by then (a body length plus {SIGMAS} standard \
                 errors of the filter's GPS noise): is the log in the simulation's world frame \
                 (head at the origin at t = 0, facing +x; docs/design/formats-mcap.md)?",
                WINDOW_S, x, y, distance, allowed
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gps_scenario() -> Scenario {
        let text = "[[sensors]]\nkind = \"gps\"\n[[sensors]]\nkind = \"bend\"\nactuators = [1]\n";
        Scenario::from_toml(text, "gps").unwrap()
    }

    /// Fixes about the origin under the filter's noise do not warn; the same shifted by a body
    /// length and a half do, once, with the median named. A log that ends inside the window is
    /// decided by `finish`.
    #[test]
    fn an_offset_frame_warns_once_and_a_right_one_never() {
        let sc = gps_scenario();
        let length = sc.filter_design.length();
        let sd = sc.filter_covariance[0][0].sqrt();
        // Deterministic noise of the filter's size: a full sd, alternating in sign.
        let fix = |k: usize, dx: f64| {
            let e = if k % 2 == 0 { sd } else { -sd };
            [dx + 0.01 * k as f64 + e, -e]
        };
        for (dx, warns) in [(0.0, false), (1.5 * length + 1.0, true)] {
            let mut c = GpsFrameCheck::new(&sc);
            let mut said = Vec::new();
            for k in 1..=300 {
                let [x, y] = fix(k, dx);
                let z = [x, y, 0.1];
                if let Some(w) = c.push("log.csv", k as f64 * 0.01, &z, &[true, true, true]) {
                    said.push((k, w));
                }
            }
            assert_eq!(said.len(), usize::from(warns), "dx {dx}: {said:?}");
            // No sample grew the buffers past the size they were given.
            assert_eq!((c.xs.capacity(), c.ys.capacity()), (MAX_FIXES, MAX_FIXES));
            if let Some((k, w)) = said.first() {
                // Decided on the first fix after the window: 1 s after the first at 100 Hz.
                assert!((101..=102).contains(k), "{k}: {w}");
                assert!(
                    w.starts_with("log.csv: warning: the GPS fixes of the first 1 s"),
                    "{w}"
                );
                assert!(w.contains(&format!("(the median of {})", k - 1)), "{w}");
            }
            assert!(c.finish("log.csv").is_none());
        }
        // A GPS faster than the window: the check decides on its first MAX_FIXES fixes.
        let mut c = GpsFrameCheck::new(&sc);
        let mut said = None;
        for k in 1..=1000 {
            let [x, y] = fix(k, 100.0);
            let t = k as f64 * 1e-3;
            said = said.or(c.push("s", t, &[x, y, 0.0], &[true; 3]).map(|w| (k, w)));
        }
        let (k, w) = said.expect("decided");
        assert_eq!(k, MAX_FIXES + 1, "{w}");
        assert!(w.contains(&format!("(the median of {MAX_FIXES})")), "{w}");
        assert_eq!(c.xs.capacity(), MAX_FIXES);
        let mut c = GpsFrameCheck::new(&sc);
        for k in 1..=10 {
            let [x, y] = fix(k, 100.0);
            assert!(
                c.push("s", k as f64 * 0.01, &[x, y, 0.0], &[true; 3])
                    .is_none()
            );
        }
        let w = c.finish("s").expect("a short log is decided at its end");
        assert!(w.contains("(the median of 10)"), "{w}");
    }

    /// Samples without a fix do not count, and a scenario without a GPS checks nothing.
    #[test]
    fn missing_fixes_and_no_gps_check_nothing() {
        let sc = gps_scenario();
        let mut c = GpsFrameCheck::new(&sc);
        for k in 1..=300 {
            let t = k as f64 * 0.01;
            assert!(
                c.push("s", t, &[50.0, 50.0, 0.0], &[false, false, true])
                    .is_none()
            );
        }
        assert!(c.finish("s").is_none());
        let bend = Scenario::from_toml("", "default").unwrap();
        let mut c = GpsFrameCheck::new(&bend);
        assert!(c.push("s", 0.01, &[50.0; 5], &[true; 5]).is_none());
        assert!(c.finish("s").is_none());
    }
}
