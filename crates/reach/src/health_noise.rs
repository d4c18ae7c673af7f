//! Adaptive health noise (beyond the paper): the health random walk's variance follows the
//! corrections the updates make to health, by covariance matching.
//!
//! **Why.** A fixed `q_health_sd` does two jobs that pull apart (see [`crate::change`]): it
//! must be large to follow a step failure within a second, and on an actuator whose health is
//! constant that same variance widens every innovation covariance, so the windowed NIS test
//! calls the filter conservative. On the embedded default (five bend sensors) a constant robot
//! was 80 % consistent on held-out seeds with the paper's 0.03 (`docs/results/noise.md`,
//! "Adaptive health noise").
//!
//! **Law** (Akhlaghi, Zhou and Huang 2017, "Adaptive adjustment of noise covariance in Kalman
//! filter for dynamic state estimation", arXiv:1702.00884: their update of Q, restricted to
//! the health block and its diagonal). After every update with rows, for each actuator `i`,
//!
//! ```text
//! d_i = H_i(k|k) - H_i(k|k-1)                         (the update's correction, = (K v)_i)
//! q_i(k+1) = clamp(a q_i(k) + (1 - a) d_i^2,  min_sd^2,  max_sd^2)
//! ```
//!
//! starting from `q_i = q_health_sd^2`. Why it matches: for a consistent filter in steady state
//! `E[K v v^T K^T] = K S K^T = P(k|k-1) - P(k|k)`, and with a random walk that difference is
//! the process noise `Q`; so `Q` is a fixed point of the law exactly when the corrections have
//! the size the filter predicts. Corrections smaller than predicted (a constant robot) shrink
//! `q_i`; a failure's large corrections raise it, and the filter follows the failure faster.
//! The health prediction is the identity, so `H(k|k-1)` is the previous step's estimate.
//!
//! **Bounds.** `min_sd` keeps the random walk open: with `q_i -> 0` the health variance, its
//! gain and so its corrections would shrink together and a later failure would never raise
//! `q_i` again. `max_sd` caps one step's variance; the default is the paper's `p0_health_sd`.
//!
//! Steps without rows (predict-only, coasting) leave `q_i` alone, and so does a step that
//! needed a recovery; a recovery puts `q_i` back to `q_health_sd^2`, since the corrections
//! before it followed a broken filter.
//!
//! **Which filters.** Measured on held-out seeds (`docs/results/noise.md`): with five bend
//! sensors it raised the mean consistent fraction on every case and gait run and cut the
//! health RMS by a quarter to a half, with the same rise times. On the shipped IMU presets it helped or
//! harmed by seed, with `[health_change] response = "health-and-body"` it diverged, and on the
//! laboratory fish's replays (12 Hz, a walk tuned for that log) its RMS was higher on every
//! trial. It also leaves more sparse bend placements over-confident against the Cramér–Rao
//! bound (`docs/results/placement.md`). So it is off by default, as in the paper.
//!
//! **Its pull is weak.** On a health that does not move, `E[d_i^2] = q_i 2(1 - g)/(2 - g)`,
//! where `g` is the share of the prior health variance one update removes. So each update
//! lowers `q_i` by only about `(1 - a) g / 2` of itself: 1e-4 with `a = 0.98` and `g = 0.01`.
//! The walk settles where the model error holds it (five bend sensors at one element per
//! segment), or, with an exact model, stays about where the start-up's corrections left it
//! (five IMUs at the truth's resolution: conservative in every window; `docs/results/noise.md`).
//!
//! Scenario section (`reach-cli` resolves it into [`HealthNoiseSettings`]; every key optional):
//!
//! ```toml
//! [health_noise]
//! adaptive = false  # default off: the paper's fixed q_health_sd
//! memory = 0.98     # a: the law's memory, about 1 / (1 - a) = 50 updates
//! min_sd = 1e-3     # per step
//! max_sd = 0.1      # per step
//! ```

use serde::Serialize;

use reach_filter::Covariance;

/// Resolved adaptive-health-noise settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HealthNoiseSettings {
    /// Whether the health random walk's variance adapts.
    pub adaptive: bool,
    /// The law's memory `a`, in (0, 1). Units: 1.
    pub memory: f64,
    /// Lower bound of the adapted sd per filter step, > 0. Units: 1 (health).
    pub min_sd: f64,
    /// Upper bound of the adapted sd per filter step, >= `min_sd`. Units: 1 (health).
    pub max_sd: f64,
}

impl Default for HealthNoiseSettings {
    /// Off; the bounds and memory are the ones measured in `docs/results/noise.md`.
    fn default() -> Self {
        HealthNoiseSettings {
            adaptive: false,
            memory: 0.98,
            min_sd: 1e-3,
            max_sd: 0.1,
        }
    }
}

/// Largest `max_sd`: the widest health bound's magnitude ([`crate::config::MAX_HEALTH_BOUND`]).
/// A random walk whose sd per step spans every health an actuator may have is no model of a
/// health that changes. Units: 1.
pub const MAX_SD: f64 = crate::config::MAX_HEALTH_BOUND;

impl HealthNoiseSettings {
    /// Check the values; the error is `(field, reason)`.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        use crate::error::Num;
        let a = self.memory;
        if !(a > 0.0 && a < 1.0) {
            return Err((
                "health_noise.memory",
                format!("must lie strictly between 0 and 1, got {}", Num(a)),
            ));
        }
        // The law remembers about 1 / (1 - a) updates: beyond MAX_WINDOW (a million, 2.8 h at
        // 100 Hz) it never moves in any run and only disguises `adaptive = false`
        // (`memory = 0.9999999999999999` was accepted).
        if 1.0 / (1.0 - a) > crate::config::MAX_WINDOW as f64 {
            return Err((
                "health_noise.memory",
                format!(
                    "{} remembers about {} updates, more than {} (the largest NIS window): the \
                     walk would never move; use adaptive = false for a fixed walk",
                    Num(a),
                    Num(1.0 / (1.0 - a)),
                    crate::config::MAX_WINDOW
                ),
            ));
        }
        if self.min_sd.is_nan() || self.min_sd <= 0.0 {
            return Err((
                "health_noise.min_sd",
                format!(
                    "must be a positive number, got {} (at 0 the random walk closes and a \
                     later failure is never followed)",
                    Num(self.min_sd)
                ),
            ));
        }
        // Above MAX_SD no max_sd can lie above it: `min_sd = 20` (or inf) was refused naming
        // `max_sd`, a key the file may not give, within the empty range [20, 10].
        if self.min_sd > MAX_SD {
            return Err((
                "health_noise.min_sd",
                format!(
                    "must be at most {MAX_SD} (the largest max_sd), got {}",
                    Num(self.min_sd)
                ),
            ));
        }
        // The law clamps to `min_sd^2`: below about 1e-162 the square underflows to 0, the
        // floor the check above refuses (`min_sd = 1e-200` was accepted and closed the walk).
        if self.min_sd * self.min_sd == 0.0 {
            return Err((
                "health_noise.min_sd",
                format!(
                    "{} is too small: its square, the variance floor of the law, is 0, so the \
                     random walk could close and a later failure never be followed (give an sd \
                     above 1e-154)",
                    Num(self.min_sd)
                ),
            ));
        }
        if !(self.max_sd.is_finite() && self.max_sd >= self.min_sd && self.max_sd <= MAX_SD) {
            return Err((
                "health_noise.max_sd",
                format!(
                    "must lie in [min_sd, {MAX_SD}] = [{}, {MAX_SD}], got {}",
                    Num(self.min_sd),
                    Num(self.max_sd)
                ),
            ));
        }
        Ok(())
    }
}

/// The law's state: the health estimate before the step, to form the update's correction.
#[derive(Debug, Clone)]
pub struct HealthNoise {
    settings: HealthNoiseSettings,
    /// `q_health_sd^2`, where the law starts and a recovery puts it back.
    start: f64,
    before: Vec<f64>,
}

impl HealthNoise {
    /// For `n_health` actuators whose configured random walk is `q_health_sd` per step.
    pub fn new(settings: HealthNoiseSettings, q_health_sd: f64, n_health: usize) -> Self {
        HealthNoise {
            settings,
            start: (q_health_sd * q_health_sd).clamp(
                settings.min_sd * settings.min_sd,
                settings.max_sd * settings.max_sd,
            ),
            before: vec![0.0; n_health],
        }
    }

    /// The variance the law starts from: `q_health_sd^2` within the bounds.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// Note the health estimate before a step (`health`: the state's health entries).
    pub fn record(&mut self, health: &[f64]) {
        self.before.copy_from_slice(health);
    }

    /// One step of the law from the health estimate after the update (`health`); `q` is the
    /// filter's process noise with the health block from `offset`.
    pub fn adapt(&self, q: &mut Covariance, offset: usize, health: &[f64]) {
        let (a, lo, hi) = (
            self.settings.memory,
            self.settings.min_sd * self.settings.min_sd,
            self.settings.max_sd * self.settings.max_sd,
        );
        for (i, (&after, &before)) in health.iter().zip(&self.before).enumerate() {
            let d = after - before;
            let j = offset + i;
            let v = (a * q.get(j, j) + (1.0 - a) * d * d).clamp(lo, hi);
            set_diagonal(q, j, v);
        }
    }

    /// Put the health block of `q` back to where the law starts.
    pub fn restart(&self, q: &mut Covariance, offset: usize) {
        for i in 0..self.before.len() {
            set_diagonal(q, offset + i, self.start);
        }
    }
}

fn set_diagonal(q: &mut Covariance, j: usize, v: f64) {
    match q {
        Covariance::Diagonal(d) => d[j] = v,
        Covariance::Full(m) => m[(j, j)] = v,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(memory: f64) -> HealthNoise {
        let s = HealthNoiseSettings {
            adaptive: true,
            memory,
            ..Default::default()
        };
        HealthNoise::new(s, 0.03, 2)
    }

    #[test]
    fn a_steady_correction_is_the_fixed_point() {
        // Corrections of 0.02 on actuator 1 and none on 2: q_1 -> 0.02^2 geometrically with
        // ratio a, q_2 -> the floor.
        let h = law(0.9);
        let mut q = Covariance::Diagonal(vec![7.0, h.start(), h.start()]);
        let mut x = [1.0, 1.0];
        let mut h = h;
        for _ in 0..400 {
            h.record(&x);
            x[0] -= 0.02;
            h.adapt(&mut q, 1, &x);
        }
        assert!((q.get(1, 1) - 4e-4).abs() < 1e-12, "{}", q.get(1, 1));
        assert_eq!(q.get(2, 2), 1e-3 * 1e-3);
        assert_eq!(q.get(0, 0), 7.0, "the body block is not touched");
        h.restart(&mut q, 1);
        assert_eq!((q.get(1, 1), q.get(2, 2)), (0.03 * 0.03, 0.03 * 0.03));
    }

    #[test]
    fn one_step_follows_the_equation_and_the_bounds() {
        let mut h = law(0.98);
        let mut q = Covariance::Diagonal(vec![9e-4, 9e-4]);
        h.record(&[1.0, 1.0]);
        h.adapt(&mut q, 0, &[0.9, 1.0]);
        assert!((q.get(0, 0) - (0.98 * 9e-4 + 0.02 * 0.01)).abs() < 1e-15);
        assert!((q.get(1, 1) - 0.98 * 9e-4).abs() < 1e-15);
        // A correction of 10 would give 2.0; the cap is max_sd^2 = 0.01.
        h.record(&[1.0, 1.0]);
        h.adapt(&mut q, 0, &[11.0, 1.0]);
        assert_eq!(q.get(0, 0), 0.1 * 0.1);
    }

    #[test]
    fn bad_settings_name_their_field() {
        let ok = HealthNoiseSettings::default();
        assert!(ok.check().is_ok());
        for (s, field) in [
            (
                HealthNoiseSettings { memory: 1.0, ..ok },
                "health_noise.memory",
            ),
            (
                HealthNoiseSettings {
                    memory: f64::NAN,
                    ..ok
                },
                "health_noise.memory",
            ),
            // A memory of 1e16 updates: the walk never moves.
            (
                HealthNoiseSettings {
                    memory: 0.9999999999999999,
                    ..ok
                },
                "health_noise.memory",
            ),
            (
                HealthNoiseSettings { min_sd: 0.0, ..ok },
                "health_noise.min_sd",
            ),
            // Positive, but its square underflows to a floor of 0.
            (
                HealthNoiseSettings {
                    min_sd: 1e-200,
                    max_sd: 1e-200,
                    ..ok
                },
                "health_noise.min_sd",
            ),
            (
                HealthNoiseSettings { max_sd: 1e-4, ..ok },
                "health_noise.max_sd",
            ),
            // Beyond every max_sd: the fault is min_sd's, whatever max_sd is.
            (
                HealthNoiseSettings { min_sd: 20.0, ..ok },
                "health_noise.min_sd",
            ),
            (
                HealthNoiseSettings {
                    min_sd: 20.0,
                    max_sd: 20.0,
                    ..ok
                },
                "health_noise.min_sd",
            ),
            (
                HealthNoiseSettings {
                    min_sd: f64::INFINITY,
                    ..ok
                },
                "health_noise.min_sd",
            ),
            (
                HealthNoiseSettings { max_sd: 11.0, ..ok },
                "health_noise.max_sd",
            ),
        ] {
            assert_eq!(s.check().unwrap_err().0, field);
        }
    }
}
