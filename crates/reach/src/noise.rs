//! Noise derived from the filter model's own error against the truth.
//!
//! The filter's Q stands for what its model gets wrong in one step, and its R for the sensor
//! noise plus what its measurement model gets wrong. Both can be measured instead of guessed:
//! swim the truth model, project its state onto the filter model's coordinates at every sample
//! (the filter nodes sit at truth nodes, so the projection is exact for free nodes), run one
//! filter-model step from there on the same torques (the true health times the gait), and
//! compare with the projected truth one sample later. The mean square of that discrepancy per
//! block of the state (nodal positions, angles, their rates) is the Q block; the mean square of
//! `h_filter(projected truth) - h_truth(truth)` per measurement row is the model part of R.
//!
//! The mean square (not the variance about the mean) is taken on purpose: the filter cannot
//! tell a bias from noise, and a bias it is not told about is exactly what makes it
//! over-confident. No sensor noise enters, so the result does not depend on the seed.

use assrsim::{Body, Model, State, Stepper, wrap_angle};
use reach_filter::{MeasurementModel, ProcessModel};

use crate::config::EstimatorConfig;
use crate::model::ReachModel;
use crate::simulation::SimulationConfig;
use crate::stiffness::scale_stiffness;

/// Why the noise could not be derived.
#[derive(Debug, thiserror::Error)]
pub enum NoiseError {
    /// The truth or the filter design could not be built into a model.
    #[error("building the {which} model: {source}")]
    Model {
        /// `truth` or `filter`.
        which: &'static str,
        /// The design's error.
        source: assrsim::DesignError,
    },
    /// The estimator configuration is invalid.
    #[error(transparent)]
    Config(#[from] crate::ConfigError),
    /// A filter-model body has no counterpart in the truth model (its node is at no truth
    /// node, or a rigid group of one is free in the other).
    #[error(
        "filter body {body} (node at arc length {arc_length_m} m) has no counterpart in the truth model"
    )]
    Projection {
        /// Index of the filter body.
        body: usize,
        /// Arc length of its first node. Units: m.
        arc_length_m: f64,
    },
    /// The window holds no sample.
    #[error("the window [{from_s}, {to_s}] s holds no sample of the run (dt = {dt_s} s)")]
    EmptyWindow {
        /// Window start. Units: s.
        from_s: f64,
        /// Window end. Units: s.
        to_s: f64,
        /// Sample period. Units: s.
        dt_s: f64,
    },
    /// The truth's and the filter's sensors do not have the same rows.
    #[error("the truth's sensors have {truth} measurement rows, the filter's {filter}")]
    Sensors {
        /// Rows of the truth's sensors.
        truth: usize,
        /// Rows of the filter's sensors.
        filter: usize,
    },
    /// The model error came out non-finite (a model blew up).
    #[error("the model error is not finite (a model blew up in the window)")]
    NonFinite,
}

/// The noise levels measured from the filter model's error.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DerivedNoise {
    /// RMS one-step error of nodal positions per filter step. Units: m.
    pub q_position_sd: f64,
    /// RMS one-step error of the angle DOF per filter step. Units: rad.
    pub q_angle_sd: f64,
    /// RMS one-step error of nodal rates per filter step. Units: m/s.
    pub q_rate_sd: f64,
    /// RMS one-step error of the angular rates per filter step. Units: rad/s.
    pub q_angular_rate_sd: f64,
    /// Mean square measurement-model error per measurement row, in the sensors' order.
    /// Units: the rows' units squared.
    pub r_model: Vec<f64>,
    /// Samples the means are over.
    pub samples: usize,
    /// The window. Units: s.
    pub window_s: [f64; 2],
}

impl DerivedNoise {
    /// Put the derived noise into an estimator configuration: the four body process-noise sds
    /// (health's random walk is a choice about how fast health changes, not a model error, and
    /// is kept), and `r_model` added to each sensor's covariance (the filter's R). Scales
    /// `q_scale` and `r_scale` multiply the derived variances (1 for the derived values).
    pub fn apply(&self, cfg: &mut EstimatorConfig, q_scale: f64, r_scale: f64) {
        let k = q_scale.sqrt();
        let f = &mut cfg.filter;
        f.q_position_sd = k * self.q_position_sd;
        f.q_angle_sd = k * self.q_angle_sd;
        f.q_rate_sd = k * self.q_rate_sd;
        f.q_angular_rate_sd = k * self.q_angular_rate_sd;
        let mut row = 0;
        for s in &mut cfg.sensors {
            for c in &mut s.covariance {
                *c += r_scale * self.r_model[row];
                row += 1;
            }
        }
    }
}

/// Where each filter body's DOF come from in the truth model.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// A truth node's kinematics (a free filter node at the same arc length).
    Node(usize),
    /// A truth body's three DOF (a rigid group in both).
    Body(usize),
}

/// The map from the truth model's state to the filter model's coordinates.
#[derive(Debug, Clone)]
pub struct Projection {
    sources: Vec<Source>,
}

impl Projection {
    /// Match every filter body to the truth: a free node to the truth node at the same arc
    /// length, a rigid group to the rigid truth body owning the node at its first node's arc
    /// length.
    pub fn new(truth: &Model, filter: &Model) -> Result<Projection, NoiseError> {
        let tol = 1e-9 * filter.length().max(1e-12);
        let truth_node =
            |s: f64| (0..truth.n_nodes()).find(|&j| (truth.node_arc_length(j) - s).abs() <= tol);
        let mut sources = Vec::with_capacity(filter.bodies().len());
        for (b, body) in filter.bodies().iter().enumerate() {
            let first = (0..filter.n_nodes())
                .find(|&i| filter.node_body(i) == b)
                .expect("every body owns a node");
            let s = filter.node_arc_length(first);
            let missing = NoiseError::Projection {
                body: b,
                arc_length_m: s,
            };
            let j = truth_node(s).ok_or(missing)?;
            let src = match body {
                Body::Free(_) => match truth.bodies()[truth.node_body(j)] {
                    Body::Free(_) => Source::Node(j),
                    Body::Rigid(_) => {
                        return Err(NoiseError::Projection {
                            body: b,
                            arc_length_m: s,
                        });
                    }
                },
                Body::Rigid(_) => match truth.bodies()[truth.node_body(j)] {
                    Body::Rigid(_) => Source::Body(truth.node_body(j)),
                    Body::Free(_) => {
                        return Err(NoiseError::Projection {
                            body: b,
                            arc_length_m: s,
                        });
                    }
                },
            };
            sources.push(src);
        }
        Ok(Projection { sources })
    }

    /// Write the truth state in the filter's coordinates into `out` (`[q; v]`, length at least
    /// twice the filter's DOF). Units: m, m, rad per body, then m/s, m/s, rad/s.
    pub fn project(&self, truth: &Model, state: &State, out: &mut [f64]) {
        let nd = 3 * self.sources.len();
        for (b, src) in self.sources.iter().enumerate() {
            let (q, v) = match *src {
                Source::Node(j) => {
                    let k = truth.node_kinematics(state, j);
                    ([k.x, k.y, k.theta], [k.vx, k.vy, k.omega])
                }
                Source::Body(tb) => {
                    let d = 3 * tb;
                    (
                        [state.q[d], state.q[d + 1], state.q[d + 2]],
                        [state.v[d], state.v[d + 1], state.v[d + 2]],
                    )
                }
            };
            out[3 * b..3 * b + 3].copy_from_slice(&q);
            out[nd + 3 * b..nd + 3 * b + 3].copy_from_slice(&v);
        }
    }
}

/// Measure the filter model's one-step and measurement error against the truth over the
/// samples in `window_s` (s) of the truth run `sim` (its gait and health schedule; its sensor
/// noise is not drawn). The filter side is `est`'s model at its resolution, stiffness scales,
/// sub-steps and filter step; with several filter steps per sample the one-sample error's mean
/// square is split evenly over them (a random walk), since Q is per filter step.
pub fn derive_noise(
    sim: &SimulationConfig,
    est: &EstimatorConfig,
    window_s: [f64; 2],
) -> Result<DerivedNoise, NoiseError> {
    est.validate()?;
    let truth = Model::with_options(&sim.design, sim.model_options).map_err(|source| {
        NoiseError::Model {
            which: "truth",
            source,
        }
    })?;
    let design = match &est.stiffness_scale {
        Some(s) => scale_stiffness(&est.design, s)?,
        None => est.design.clone(),
    };
    let fmodel =
        Model::with_options(&design, est.model_options).map_err(|source| NoiseError::Model {
            which: "filter",
            source,
        })?;
    let proj = Projection::new(&truth, &fmodel)?;
    let mut rm = ReachModel::new(
        fmodel,
        est.gait.clone(),
        est.sensors.clone(),
        est.filter_dt(),
        est.substeps,
        est.filter.health_bounds,
    );
    rm.set_integrator(est.integrator);
    let mut fws = ProcessModel::workspace(&rm);
    let mut hws = MeasurementModel::workspace(&rm);
    let mut tstep = match sim.substeps {
        Some(n) => Stepper::with_substeps(&truth, sim.dt, n),
        None => Stepper::new(&truth, sim.dt),
    };
    let (n, off, nd) = (rm.state_dim(), rm.health_offset(), rm.n_dof());
    let m = rm.measurement_dim();
    let truth_rows: usize = sim.sensors.iter().map(|s| s.dim()).sum();
    if truth_rows != m {
        return Err(NoiseError::Sensors {
            truth: truth_rows,
            filter: m,
        });
    }
    let steps = est.steps_per_sample.max(1);
    let fdt = est.filter_dt();
    let mut state = truth.initial_state();
    let mut health = vec![1.0; truth.n_actuators()];
    let (mut x, mut xf, mut next) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut zf, mut zt) = (vec![0.0; m], vec![0.0; m]);
    // Sums of squares: position, angle, rate, angular rate; and per measurement row.
    let mut q_sum = [0.0f64; 4];
    let mut q_count = [0usize; 4];
    let mut r_sum = vec![0.0; m];
    let mut samples = 0;
    for k in 1..=sim.n_steps() {
        let t_prev = (k - 1) as f64 * sim.dt;
        let t = k as f64 * sim.dt;
        if t_prev > window_s[1] + 1e-9 * sim.dt {
            break;
        }
        sim.health.at(t_prev, &mut health);
        let in_window = t_prev >= window_s[0] - 1e-9 * sim.dt && t <= window_s[1] + 1e-9 * sim.dt;
        if in_window {
            // The filter model from the projected truth, on the truth's torques.
            proj.project(&truth, &state, &mut x[..off]);
            x[off..].copy_from_slice(&health);
            for s in 0..steps {
                rm.prepare(&x, t_prev + s as f64 * fdt);
                ProcessModel::f(&rm, &mut fws, &x, t_prev + s as f64 * fdt, fdt, &mut xf);
                x.copy_from_slice(&xf);
            }
        }
        tstep.step(&truth, &sim.gait, &health, &mut state, t_prev);
        if !in_window {
            continue;
        }
        sim.health.at(t, &mut health);
        proj.project(&truth, &state, &mut next[..off]);
        for i in 0..off {
            let angle = i % 3 == 2;
            let d = if angle {
                wrap_angle(xf[i] - next[i])
            } else {
                xf[i] - next[i]
            };
            let block = match (i < nd, angle) {
                (true, false) => 0,
                (true, true) => 1,
                (false, false) => 2,
                (false, true) => 3,
            };
            q_sum[block] += d * d;
            q_count[block] += 1;
        }
        // The measurement models on the same body: the filter's on the projection, the
        // truth's (noise-free) on the truth.
        next[off..].copy_from_slice(&health);
        MeasurementModel::h(&rm, &mut hws, &next, t, &mut zf);
        let accel = tstep.accelerations(&truth, &sim.gait, &health, &state, t);
        let mut row = 0;
        for s in &sim.sensors {
            let d = s.dim();
            s.output(&truth, &state, accel, &mut zt[row..row + d]);
            row += d;
        }
        for (r, sum) in r_sum.iter_mut().enumerate() {
            let d = zf[r] - zt[r];
            *sum += d * d;
        }
        samples += 1;
    }
    if samples == 0 {
        return Err(NoiseError::EmptyWindow {
            from_s: window_s[0],
            to_s: window_s[1],
            dt_s: sim.dt,
        });
    }
    let sd = |b: usize| (q_sum[b] / (q_count[b].max(1) * steps) as f64).sqrt();
    let out = DerivedNoise {
        q_position_sd: sd(0),
        q_angle_sd: sd(1),
        q_rate_sd: sd(2),
        q_angular_rate_sd: sd(3),
        r_model: r_sum.iter().map(|s| s / samples as f64).collect(),
        samples,
        window_s,
    };
    let finite = [
        out.q_position_sd,
        out.q_angle_sd,
        out.q_rate_sd,
        out.q_angular_rate_sd,
    ]
    .iter()
    .chain(&out.r_model)
    .all(|v| v.is_finite());
    if finite {
        Ok(out)
    } else {
        Err(NoiseError::NonFinite)
    }
}
