//! Sensors: pure, noise-free output functions (safe to call on sigma points) and a separate
//! seeded noise source.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::SensorError;
use crate::model::{Model, State, wrap_angle};

/// Kind of sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorKind {
    /// Head position (x, y). Units: m.
    Gps,
    /// IMU at an actuator's midpoint: (a_x, a_y) in the sensor frame (m/s^2) and yaw rate
    /// (rad/s).
    Imu,
    /// Bend of an actuator, `wrap(theta_b - theta_a)`. Units: rad.
    Bend,
}

/// One sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Kind.
    pub kind: SensorKind,
    /// Actuator (1-based) for IMU and bend sensors; `None` for GPS.
    #[serde(default)]
    pub actuator: Option<usize>,
    /// Diagonal noise covariance, one entry per component (empty = the kind's default,
    /// [`Sensor::default_covariance`]). Units: component unit squared.
    #[serde(default)]
    pub covariance: Vec<f64>,
    /// Sample rate (None = every output step). Units: Hz.
    #[serde(default)]
    pub rate_hz: Option<f64>,
}

impl Sensor {
    /// GPS on the head with the default covariance.
    pub fn gps() -> Sensor {
        Sensor {
            kind: SensorKind::Gps,
            actuator: None,
            covariance: Sensor::default_covariance(SensorKind::Gps),
            rate_hz: None,
        }
    }
    /// IMU on actuator `k` (1-based) with the default covariance.
    pub fn imu(k: usize) -> Sensor {
        Sensor {
            kind: SensorKind::Imu,
            actuator: Some(k),
            covariance: Sensor::default_covariance(SensorKind::Imu),
            rate_hz: None,
        }
    }
    /// Bend sensor on actuator `k` (1-based) with the default covariance.
    pub fn bend(k: usize) -> Sensor {
        Sensor {
            kind: SensorKind::Bend,
            actuator: Some(k),
            covariance: Sensor::default_covariance(SensorKind::Bend),
            rate_hz: None,
        }
    }

    /// The paper's covariances: GPS 1 m^2 per axis; IMU 0.0061 m^2/s^4 per acceleration axis and
    /// 0.002 rad^2/s^2 for the yaw rate; bend 0.001 rad^2.
    pub fn default_covariance(kind: SensorKind) -> Vec<f64> {
        match kind {
            SensorKind::Gps => vec![1.0, 1.0],
            SensorKind::Imu => vec![0.0061, 0.0061, 0.002],
            SensorKind::Bend => vec![0.001],
        }
    }

    /// The largest noise sd per component that a sensor of `kind` can have while still
    /// measuring something, each set by the quantity's full range rather than by any one
    /// device: GPS 10 km per axis (past a test site's size); IMU 1000 m/s^2 per acceleration
    /// axis and 100 rad/s for the yaw rate (beyond any IMU's full scale, about 160 m/s^2 and
    /// 35 rad/s); bend 2π rad (a full turn of the actuator). Units: m; m/s^2, m/s^2, rad/s;
    /// rad.
    pub fn max_noise_sd(kind: SensorKind) -> Vec<f64> {
        match kind {
            SensorKind::Gps => vec![1e4, 1e4],
            SensorKind::Imu => vec![1e3, 1e3, 1e2],
            SensorKind::Bend => vec![std::f64::consts::TAU],
        }
    }

    /// The smallest noise sd per component: the resolution of a double over the quantity's
    /// full range, `f64::EPSILON` times [`Sensor::max_noise_sd`] (1.4e-15 rad for a bend
    /// sensor, 2.2e-13 m/s^2, 2.2e-14 rad/s and 2.2e-12 m). A smaller noise changes no bit of a
    /// reading at that range, so it is no noise; as the filter's R it lies far below the
    /// rounding of the filter's own predicted measurement covariance, whose factorisation then
    /// fails (a variance of 1e-300 was accepted, and every update then needed the filter's
    /// jitter, whatever the value). Units: as [`Sensor::max_noise_sd`].
    pub fn min_noise_sd(kind: SensorKind) -> Vec<f64> {
        Sensor::max_noise_sd(kind)
            .into_iter()
            .map(|sd| sd * f64::EPSILON)
            .collect()
    }

    /// Number of output components: GPS 2, IMU 3, bend 1.
    pub fn dim(&self) -> usize {
        match self.kind {
            SensorKind::Gps => 2,
            SensorKind::Imu => 3,
            SensorKind::Bend => 1,
        }
    }

    /// Column names: `gps_x, gps_y` / `imu_3_ax, imu_3_ay, imu_3_wz` / `bend_2`.
    pub fn component_names(&self) -> Vec<String> {
        let k = self.actuator.unwrap_or(0);
        match self.kind {
            SensorKind::Gps => vec!["gps_x".into(), "gps_y".into()],
            SensorKind::Imu => vec![
                format!("imu_{k}_ax"),
                format!("imu_{k}_ay"),
                format!("imu_{k}_wz"),
            ],
            SensorKind::Bend => vec![format!("bend_{k}")],
        }
    }

    /// Variance of component `c` (the explicit covariance, or the default when empty).
    pub fn variance(&self, c: usize) -> f64 {
        if self.covariance.is_empty() {
            match (self.kind, c) {
                (SensorKind::Gps, _) => 1.0,
                (SensorKind::Imu, 0 | 1) => 0.0061,
                (SensorKind::Imu, _) => 0.002,
                (SensorKind::Bend, _) => 0.001,
            }
        } else {
            self.covariance.get(c).copied().unwrap_or(f64::NAN)
        }
    }

    /// Checks the actuator index, covariance and rate for a fish with `n_actuators`.
    pub fn validate(&self, n_actuators: usize) -> Result<(), SensorError> {
        let name = match self.kind {
            SensorKind::Gps => "gps",
            SensorKind::Imu => "imu",
            SensorKind::Bend => "bend",
        };
        match (self.kind, self.actuator) {
            (SensorKind::Gps, _) => {}
            (_, None) => {
                return Err(SensorError::InvalidValue {
                    field: format!("sensors.{name}.actuator"),
                    value: "none".into(),
                    reason: "an imu or bend sensor needs an actuator (1-based)".into(),
                });
            }
            (_, Some(k)) if k == 0 || k > n_actuators => {
                return Err(SensorError::InvalidValue {
                    field: format!("sensors.{name}.actuator"),
                    value: k.to_string(),
                    reason: format!("must be between 1 and {n_actuators}"),
                });
            }
            _ => {}
        }
        if !self.covariance.is_empty() && self.covariance.len() != self.dim() {
            return Err(SensorError::InvalidValue {
                field: format!("sensors.{name}.covariance"),
                value: format!("{:?}", self.covariance),
                reason: format!("needs {} entries (or none for the default)", self.dim()),
            });
        }
        for (i, c) in self.covariance.iter().enumerate() {
            if !(c.is_finite() && *c >= 0.0) {
                return Err(SensorError::InvalidValue {
                    field: format!("sensors.{name}.covariance[{i}]"),
                    value: crate::Num(*c).to_string(),
                    reason: "must be a finite number >= 0".into(),
                });
            }
        }
        if let Some(r) = self.rate_hz
            && !(r.is_finite() && r > 0.0)
        {
            return Err(SensorError::InvalidValue {
                field: format!("sensors.{name}.rate_hz"),
                value: crate::Num(r).to_string(),
                reason: "must be a finite number > 0".into(),
            });
        }
        Ok(())
    }

    /// Noise-free output into `out` (length >= `dim()`). `accel` are the generalized
    /// accelerations from [`crate::Stepper::accelerations`] at the same state and time (only read
    /// by the IMU; pass an empty slice otherwise). Pure; does not allocate. An invalid actuator
    /// index (see [`Sensor::validate`]) yields NaN instead of panicking.
    ///
    /// IMU: at the actuator's arc-length midpoint (a node when the actuator has an even number
    /// of elements, otherwise linear interpolation of the two nodes of the middle element);
    /// `a_x` along the body axis towards the head, `a_y` to the fish's left, `w_z = d theta/dt`.
    pub fn output(&self, model: &Model, state: &State, accel: &[f64], out: &mut [f64]) {
        match self.kind {
            SensorKind::Gps => {
                let p = model.head_position(state);
                out[0] = p[0];
                out[1] = p[1];
            }
            SensorKind::Bend => {
                out[0] = match self.actuator {
                    Some(k) if k >= 1 && k <= model.n_actuators() => model.bend(state, k - 1),
                    _ => f64::NAN,
                };
            }
            SensorKind::Imu => {
                let Some(k) = self
                    .actuator
                    .filter(|&k| k >= 1 && k <= model.n_actuators())
                else {
                    out[..3].fill(f64::NAN);
                    return;
                };
                if accel.len() < model.n_dof() {
                    out[..3].fill(f64::NAN);
                    return;
                }
                let (na, xi) = imu_site(model, k - 1);
                let ka = model.node_kinematics(state, na);
                let aa = model.node_acceleration(state, accel, na);
                let (ax, ay, th, wz) = if xi == 0.0 {
                    (aa[0], aa[1], ka.theta, ka.omega)
                } else {
                    let kb = model.node_kinematics(state, na + 1);
                    let ab = model.node_acceleration(state, accel, na + 1);
                    (
                        (1.0 - xi) * aa[0] + xi * ab[0],
                        (1.0 - xi) * aa[1] + xi * ab[1],
                        ka.theta + xi * wrap_angle(kb.theta - ka.theta),
                        (1.0 - xi) * ka.omega + xi * kb.omega,
                    )
                };
                let (s, c) = th.sin_cos();
                // x axis: -tangent (towards the head); y axis: x rotated +90 deg (left)
                out[0] = -c * ax - s * ay;
                out[1] = s * ax - c * ay;
                out[2] = wz;
            }
        }
    }
}

/// Node at or before the IMU site of actuator `k` (0-based) and the fraction towards the next
/// node.
pub fn imu_site(model: &Model, k: usize) -> (usize, f64) {
    let (a, b) = model.actuator_nodes(k);
    let ne = b - a;
    if ne % 2 == 0 {
        (a + ne / 2, 0.0)
    } else {
        (a + ne / 2, 0.5)
    }
}

/// Seeded Gaussian measurement noise (ChaCha8 from `rand_chacha`).
#[derive(Debug, Clone)]
pub struct SensorNoise {
    rng: ChaCha8Rng,
}

impl SensorNoise {
    /// A noise source seeded from `seed` (`ChaCha8Rng::seed_from_u64`).
    pub fn new(seed: u64) -> SensorNoise {
        SensorNoise {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Adds zero-mean Gaussian noise with the sensor's diagonal covariance to `out[..dim]`.
    pub fn corrupt(&mut self, sensor: &Sensor, out: &mut [f64]) {
        for (c, o) in out.iter_mut().enumerate().take(sensor.dim()) {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            *o += sensor.variance(c).max(0.0).sqrt() * z;
        }
    }

    /// One standard normal draw (for callers that need extra noise from the same stream).
    pub fn standard_normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }
}
