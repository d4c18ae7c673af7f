//! assrsim: a planar co-rotational FEM model of a free-floating soft eel with nonlinear
//! hydrodynamics (see `docs/design/model.md`).
//!
//! Layout (rapier style): a [`FishDesign`] (data) builds an immutable [`Model`] (parameters);
//! a [`State`] holds generalized coordinates and velocities; a [`Stepper`] owns the
//! preallocated workspace and advances the state with fixed-sub-step velocity Verlet.
//!
//! # Module map
//! - [`design`]: fish designs (segment table, sections, hydrodynamic coefficients) and presets.
//! - [`element`]: the co-rotational beam element, as pure functions of its six DOF.
//! - [`model`]: the built [`Model`] (nodes, masses, rigid groups, DOF map), its [`State`], and
//!   the model's matrices, frequencies and energies.
//! - `forces` (private): the force kernel's preallocated workspace (elastic, gait, hydro loads
//!   to accelerations); `trig` (private): its libm-matched fast trigonometry.
//! - [`gait`]: the gait law; [`health`]: actuator health schedules.
//! - [`sensors`]: noise-free sensor outputs and their seeded noise.
//! - [`stepper`]: fixed-sub-step velocity Verlet, the reference integrator.
//! - [`implicit`] and [`trajectory`]: Bathe's implicit step for the filter model, and a
//!   trajectory by a few implicit steps per output step.
//! - [`batch`] over [`lanes`]: four states in SIMD lanes, to the bit of the stepper.
//! - [`modal`]: normal modes about a state, without allocating.
//! - [`error`]: typed errors naming the field; [`num`]: how messages print numbers.
//! - [`diagnostics`]: the [`Model`]'s diagnostics as free functions.
//!
//! # Physics and integration choices
//! * Structure: 2D co-rotational Euler–Bernoulli beam ([`element`]), lumped translational mass
//!   `rho*A*l/2` and rotary inertia `rho*I*l/2` per node; straight reference configuration.
//! * Hydrodynamics (per element, two Gauss points): quadratic normal drag on the projected
//!   height, quadratic tangential friction on the wetted perimeter, lateral added mass
//!   `C_A*rho_w*pi*(h/2)^2` lumped into the nodal 2x2 mass, Lighthill slice terms and the
//!   Lighthill tail force at the last node; each switchable in [`HydroParams`]. No water current.
//! * Actuation: `+u_k` on the tail-side end node's theta, `-u_k` on the head-side one.
//! * Stiff passive segments (E > 1e3 x the largest actuator E, e.g. the lab fish's 1e12 Pa)
//!   are reduced to rigid bodies (x_c, y_c, phi) (`docs/design/model.md` section 4.3 A): nodal loads are
//!   projected (force and moment about the dry centre of mass), the added mass enters as a 3x3
//!   matrix with the centripetal term `m_a phi_dot^2 (rho.n) n`; internal forces of rigid
//!   elements are skipped.
//! * Time integration: velocity Verlet (kick–drift–kick) with a fixed number of sub-steps
//!   `ceil(dt / stable_substep)`, `stable_substep = 0.5 * 2/omega_max`, omega_max from a dense
//!   eigen-solve of the dry lumped `M^-1 K` at rest (its Gershgorin upper bound above
//!   `OMEGA_MAX_DENSE_DOF`, so the sub-step is stable by construction).
//!   paper-sim-5: omega_max = 2711 rad/s, 28 sub-steps per 0.01 s. The reference for the truth.
//! * [`implicit`]: for the filter model, Bathe's L-stable implicit step (or the trapezoidal
//!   rule) over the whole output step, with one iteration matrix shared by many callers
//!   ([`IterationMatrix`], [`ImplicitStepper`]).
//! * [`trajectory`]: one trajectory (a truth, a dry rod) by a few implicit steps per output
//!   step, chosen from the model's third bending frequency, at a cost linear in the mesh
//!   ([`ImplicitTrajectory`]); an option, the explicit stepper stays the reference.
//! * [`batch`]: four states in SIMD lanes ([`BatchStepper`], over the [`lanes`] kernels), to
//!   the bit of [`Stepper::step`], for a filter's sigma points.
//! * Kernel: one `atan2` per flexible element (chord angle) and series sin/cos of the small
//!   local angles for the nodal normals; no allocation in [`Stepper::step`] and
//!   [`Stepper::accelerations`].
//!
//! ```
//! use assrsim::{FishDesign, Gait, Model, Stepper};
//! let design = FishDesign::preset("paper-sim-5").unwrap();
//! let model = Model::new(&design).unwrap();
//! let gait = Gait::paper_default(model.n_actuators());
//! let health = vec![1.0; model.n_actuators()];
//! let mut state = model.initial_state();
//! let mut stepper = Stepper::new(&model, 0.01);
//! for k in 0..10 {
//!     stepper.step(&model, &gait, &health, &mut state, k as f64 * 0.01);
//! }
//! assert!(model.head_position(&state)[0].is_finite());
//! ```

#![forbid(unsafe_code)]

pub mod batch;
pub mod design;
pub mod element;
pub mod error;
mod forces;
pub mod gait;
pub mod health;
pub mod implicit;
pub mod lanes;
pub mod modal;
pub mod model;
pub mod num;
pub mod sensors;
pub mod stepper;
pub mod trajectory;
mod trig;

pub use batch::{BatchCounters, BatchStepper};
pub use design::{
    BendPlane, CrossSection, DENSITY_RANGE, FishDesign, HydroParams, MAX_HYDRO_COEFFICIENT,
    MAX_STRUCTURAL_DAMPING, MAX_WATER_DENSITY, MIN_YOUNGS_MODULUS, Segment, SegmentKind,
};
pub use error::{DesignError, GaitError, HealthError, SensorError, StepError};
pub use gait::{Gait, Waveform};
pub use health::{HealthEvent, HealthSchedule};
pub use implicit::{
    ImplicitCounters, ImplicitError, ImplicitSettings, ImplicitStepper, Integrator,
    IterationMatrix, Scheme,
};
pub use lanes::LANES;
pub use modal::{ModalAnalysis, ModalError};
pub use model::{
    Body, EndMass, Model, ModelOptions, NodeKinematics, OMEGA_MAX_DENSE_DOF, State, wrap_angle,
};
pub use num::Num;
pub use sensors::{Sensor, SensorKind, SensorNoise};
pub use stepper::{StepCounters, Stepper};
pub use trajectory::{ImplicitTrajectory, TrajectoryCounters, TrajectorySettings};

/// Diagnostics are methods on [`Model`] taking a [`State`]; this module re-exports them as
/// free functions for callers that prefer that style.
pub mod diagnostics {
    use crate::model::{Model, State};

    /// See [`Model::node_positions`]. Units: m, m, rad.
    pub fn node_positions(m: &Model, s: &State, out: &mut [f64]) {
        m.node_positions(s, out)
    }
    /// See [`Model::node_velocities`]. Units: m/s, m/s, rad/s.
    pub fn node_velocities(m: &Model, s: &State, out: &mut [f64]) {
        m.node_velocities(s, out)
    }
    /// See [`Model::head_position`]. Units: m.
    pub fn head_position(m: &Model, s: &State) -> [f64; 2] {
        m.head_position(s)
    }
    /// See [`Model::heading`]. Units: rad.
    pub fn heading(m: &Model, s: &State) -> f64 {
        m.heading(s)
    }
    /// See [`Model::center_of_mass`]. Units: m.
    pub fn center_of_mass(m: &Model, s: &State) -> [f64; 2] {
        m.center_of_mass(s)
    }
    /// See [`Model::com_velocity`]. Units: m/s.
    pub fn com_velocity(m: &Model, s: &State) -> [f64; 2] {
        m.com_velocity(s)
    }
    /// See [`Model::bends`]. Units: rad.
    pub fn bends(m: &Model, s: &State, out: &mut [f64]) {
        m.bends(s, out)
    }
    /// See [`Model::kinetic_energy`]. Units: J.
    pub fn kinetic_energy(m: &Model, s: &State) -> f64 {
        m.kinetic_energy(s)
    }
    /// See [`Model::strain_energy`]. Units: J.
    pub fn strain_energy(m: &Model, s: &State) -> f64 {
        m.strain_energy(s)
    }
    /// See [`Model::linear_momentum`]. Units: kg*m/s.
    pub fn linear_momentum(m: &Model, s: &State) -> [f64; 2] {
        m.linear_momentum(s)
    }
    /// See [`Model::angular_momentum`]. Units: kg*m^2/s.
    pub fn angular_momentum(m: &Model, s: &State) -> f64 {
        m.angular_momentum(s)
    }
}
