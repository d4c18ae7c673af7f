//! The built model: nodes, elements, lumped masses, rigid groups and the DOF map, with its
//! matrices, frequencies and energies (the force kernel they share with the
//! [`crate::Stepper`] is `crate::forces`).
//!
//! Generalized coordinates: the model is a list of *bodies* from head to tail, three DOF each.
//! A free node is a body with DOF (x, y, theta) (m, m, rad). A rigid group (every node of a
//! passive segment with E > [`ModelOptions::rigid_ratio`] x the largest actuator E, with
//! consecutive such segments merged) is one body with DOF (x_c, y_c, phi): its dry centre of
//! mass and the tangent angle of its (straight) centre line (`docs/design/model.md` section 4.3 A). Every
//! node of such a group is a slave: `p_j = c + R(phi) rho_j`, `theta_j = phi`.

use std::f64::consts::PI;
use std::ops::IndexMut;

use nalgebra::{DMatrix, DVector};

use crate::design::{FishDesign, SegmentKind};
use crate::element::{element_forces, element_tangent};
use crate::error::DesignError;
use crate::forces::Workspace;

/// Options for building a [`Model`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// A passive segment with E > `rigid_ratio` x (largest actuator E) is reduced to a rigid
    /// body. `f64::INFINITY` disables the reduction. Units: dimensionless. Default 1e3.
    pub rigid_ratio: f64,
    /// Safety factor applied to the explicit (damped) stability limit. Default 0.6: the linear
    /// limit is exact for the straight fish and `docs/design/model.md` section 4.1 reports stability up to ~1.1x it.
    pub safety: f64,
    /// Mass of a free end node (`docs/design/model.md` section 2.3). Default
    /// [`EndMass::Lumped`], the specification's.
    pub end_mass: EndMass,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            rigid_ratio: 1e3,
            safety: 0.6,
            end_mass: EndMass::Lumped,
        }
    }
}

/// How the mass of a free end of the beam (a head or tail node joined to a flexible element) is
/// lumped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EndMass {
    /// Half the end element's mass and rotary inertia on the node, as everywhere else. The
    /// free-free bending frequencies then converge as `l^2` (-2.9 % on the first mode of
    /// `paper-sim-5` at 10 elements): the half element's mass sits on the node although it
    /// lies on one side of it.
    #[default]
    Lumped,
    /// The node also carries the end half element's first moment of mass about it, `S =
    /// rho*A*l^2/12` along the node's tangent (outwards), coupling its translation and
    /// rotation as in a rigid body whose centre of mass is offset from the node. 1/12 cancels the
    /// `l^2` term of the free end's moment equation (the interior equations are already
    /// accurate to `l^4`), so the frequencies converge as `l^4`: within 0.11 % of the continuum
    /// limit on the first three modes of `paper-sim-5` at 10 elements. Where the element is so
    /// coarse that `J < 2 S^2/m` (`l > sqrt(18) r`, r the radius of gyration), the node's
    /// rotary inertia is raised to `2 S^2/m`, keeping the block positive definite, and the
    /// accuracy falls to `l^3`. Rigid-group ends are exact rigid bodies already and keep
    /// their mass.
    Corrected,
}

/// One body of the generalized-coordinate layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Body {
    /// A free node (index), DOF (x, y, theta).
    Free(usize),
    /// A rigid group (index into the rigid groups), DOF (x_c, y_c, phi).
    Rigid(usize),
}

/// A rigid group of slave nodes `first..=last`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RigidGroup {
    pub first: usize,
    pub last: usize,
    pub mass: f64,
    pub inertia: f64,
    /// 1 / mass.
    pub inv_mass: f64,
    /// Lower-right 2x2 block `[nn, na, aa]` of the inverse body-frame mass matrix (axes:
    /// tangent, normal, rotation) without and with the lateral added mass. Every slave's normal
    /// is the body's normal and its lever arm about it is `rho_x`, so the matrix is constant in
    /// the body frame and the per-sub-step 3x3 assembly and solve reduce to two rotations.
    pub inv_dry: [f64; 3],
    pub inv_wet: [f64; 3],
    /// `[sum m_a rho_y, sum m_a rho_y rho_x]`: the added-mass centripetal force (along the
    /// normal) and moment per phi_dot^2; zero for a straight group.
    pub centripetal: [f64; 2],
}

/// Kinematics of one node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeKinematics {
    /// Position x. Units: m.
    pub x: f64,
    /// Position y. Units: m.
    pub y: f64,
    /// Tangent angle (points head -> tail; pi at t = 0). Units: rad.
    pub theta: f64,
    /// Velocity x. Units: m/s.
    pub vx: f64,
    /// Velocity y. Units: m/s.
    pub vy: f64,
    /// Angular velocity. Units: rad/s.
    pub omega: f64,
}

/// Generalized state: coordinates `q` and velocities `v` (`n_dof` each). See the module docs for
/// the layout; units per DOF are (m, m, rad) and (m/s, m/s, rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Generalized coordinates. Units: m, m, rad per body.
    pub q: Vec<f64>,
    /// Generalized velocities. Units: m/s, m/s, rad/s per body.
    pub v: Vec<f64>,
}

impl State {
    /// Packs `[q; v]` into `out` (length at least `2*n_dof`). No allocation.
    pub fn write_to(&self, out: &mut [f64]) {
        let n = self.q.len();
        out[..n].copy_from_slice(&self.q);
        out[n..2 * n].copy_from_slice(&self.v);
    }
    /// Unpacks `[q; v]` from `x` (length at least `2*n_dof`). No allocation.
    pub fn read_from(&mut self, x: &[f64]) {
        let n = self.q.len();
        self.q.copy_from_slice(&x[..n]);
        self.v.copy_from_slice(&x[n..2 * n]);
    }
}

/// The immutable discretised model.
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) design: FishDesign,
    pub(crate) n_nodes: usize,
    // elements (element e joins nodes e and e+1)
    pub(crate) el_l0: Vec<f64>,
    pub(crate) el_inv_l0: Vec<f64>,
    pub(crate) el_ea: Vec<f64>,
    pub(crate) el_ei: Vec<f64>,
    pub(crate) el_ea_l0: Vec<f64>,
    pub(crate) el_k2: Vec<f64>,
    pub(crate) el_flex: Vec<bool>,
    pub(crate) el_cd: Vec<f64>,
    pub(crate) el_cf: Vec<f64>,
    pub(crate) el_slice: Vec<f64>,
    pub(crate) el_hydro: bool,
    // nodes
    pub(crate) node_s: Vec<f64>,
    pub(crate) node_m: Vec<f64>,
    pub(crate) node_j: Vec<f64>,
    pub(crate) node_ma: Vec<f64>,
    pub(crate) node_inv_m: Vec<f64>,
    pub(crate) node_inv_j: Vec<f64>,
    pub(crate) node_ma_ratio: Vec<f64>,
    pub(crate) node_body: Vec<usize>,
    pub(crate) node_rho: Vec<[f64; 2]>,
    pub(crate) bodies: Vec<Body>,
    pub(crate) rigid: Vec<RigidGroup>,
    pub(crate) all_free: bool,
    pub(crate) node_free: Vec<bool>,
    // actuators
    pub(crate) act_nodes: Vec<(usize, usize)>,
    pub(crate) act_len: Vec<f64>,
    pub(crate) tail_ma: f64,
    pub(crate) total_mass: f64,
    pub(crate) length: f64,
    pub(crate) omega_max: f64,
    pub(crate) safety: f64,
    pub(crate) damping: f64,
    pub(crate) q0: Vec<f64>,
    /// First moment of mass of each free end's half element about its node, `[head, tail]`,
    /// signed along the node's tangent (the tail's half element lies behind it), zero unless
    /// [`EndMass::Corrected`]. Units: kg*m.
    pub(crate) end_s: [f64; 2],
}

pub(crate) const GAUSS: [f64; 2] = [
    0.5 - 0.288_675_134_594_812_9, // 1/(2 sqrt 3)
    0.5 + 0.288_675_134_594_812_9,
];

impl Model {
    /// Builds the model with default [`ModelOptions`] (validates the design first).
    pub fn new(design: &FishDesign) -> Result<Model, DesignError> {
        Model::with_options(design, ModelOptions::default())
    }

    /// Builds the model with explicit options.
    pub fn with_options(design: &FishDesign, opts: ModelOptions) -> Result<Model, DesignError> {
        design.validate()?;
        if !(opts.safety.is_finite() && opts.safety > 0.0 && opts.safety <= 1.0) {
            return Err(DesignError::InvalidValue {
                field: "options.safety".into(),
                value: crate::Num(opts.safety).to_string(),
                reason: "must be in (0, 1]".into(),
            });
        }
        if opts.rigid_ratio.is_nan() || opts.rigid_ratio <= 0.0 {
            return Err(DesignError::InvalidValue {
                field: "options.rigid_ratio".into(),
                value: crate::Num(opts.rigid_ratio).to_string(),
                reason: "must be > 0 (infinity disables the rigid reduction)".into(),
            });
        }
        let h = &design.hydro;
        let rw = h.water_density;
        let max_act_e = design
            .segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Actuator)
            .map(|s| s.youngs_modulus)
            .fold(0.0, f64::max);
        let n_el: usize = design.segments.iter().map(|s| s.elements).sum();
        let n_nodes = n_el + 1;
        let mut m = Model {
            design: design.clone(),
            n_nodes,
            el_l0: Vec::with_capacity(n_el),
            el_inv_l0: Vec::with_capacity(n_el),
            el_ea: Vec::with_capacity(n_el),
            el_ei: Vec::with_capacity(n_el),
            el_ea_l0: Vec::with_capacity(n_el),
            el_k2: Vec::with_capacity(n_el),
            el_flex: Vec::with_capacity(n_el),
            el_cd: Vec::with_capacity(n_el),
            el_cf: Vec::with_capacity(n_el),
            el_slice: Vec::with_capacity(n_el),
            el_hydro: h.drag_normal || h.drag_tangential || h.lighthill_slice,
            node_s: vec![0.0; n_nodes],
            node_m: vec![0.0; n_nodes],
            node_j: vec![0.0; n_nodes],
            node_ma: vec![0.0; n_nodes],
            node_inv_m: Vec::new(),
            node_inv_j: Vec::new(),
            node_ma_ratio: Vec::new(),
            node_body: vec![0; n_nodes],
            node_rho: vec![[0.0; 2]; n_nodes],
            bodies: Vec::new(),
            rigid: Vec::new(),
            all_free: true,
            node_free: vec![true; n_nodes],
            act_nodes: Vec::new(),
            act_len: Vec::new(),
            tail_ma: 0.0,
            total_mass: 0.0,
            length: design.length(),
            omega_max: 0.0,
            safety: opts.safety,
            damping: design.structural_damping,
            q0: Vec::new(),
            end_s: [0.0; 2],
        };
        // rigid flags per node
        let mut node_rigid_seg: Vec<Option<usize>> = vec![None; n_nodes];
        let mut e0 = 0usize;
        let mut s0 = 0.0;
        let mut last_ma = 0.0;
        // rho*A of the first and the last element, for EndMass::Corrected
        let mut end_rho_a = [0.0; 2];
        for (si, seg) in design.segments.iter().enumerate() {
            let ne = seg.elements;
            let l0 = seg.length / ne as f64;
            let rigid = seg.kind != SegmentKind::Actuator
                && seg.youngs_modulus > opts.rigid_ratio * max_act_e;
            for k in 0..ne {
                let xi = (k as f64 + 0.5) / ne as f64;
                let p = seg.props_at(design.bend_plane, xi);
                let ea = seg.youngs_modulus * p.area;
                let ei = seg.youngs_modulus * p.second_moment;
                let rho_a = seg.density * p.area;
                let ma = h.c_a * rw * PI * 0.25 * p.height * p.height;
                let w = 0.5 * l0;
                m.el_l0.push(l0);
                m.el_inv_l0.push(1.0 / l0);
                m.el_ea.push(ea);
                m.el_ei.push(ei);
                m.el_ea_l0.push(ea / l0);
                m.el_k2.push(2.0 * ei / l0);
                m.el_flex.push(!rigid);
                m.el_cd.push(if h.drag_normal {
                    w * 0.5 * rw * h.c_d * p.height
                } else {
                    0.0
                });
                m.el_cf.push(if h.drag_tangential {
                    w * 0.5 * rw * h.c_f * p.perimeter
                } else {
                    0.0
                });
                m.el_slice
                    .push(if h.lighthill_slice { w * ma } else { 0.0 });
                let e = e0 + k;
                if e == 0 {
                    end_rho_a[0] = rho_a;
                }
                if e + 1 == n_el {
                    end_rho_a[1] = rho_a;
                }
                for node in [e, e + 1] {
                    m.node_m[node] += rho_a * w;
                    m.node_j[node] += seg.density * p.second_moment * w;
                    if h.added_mass {
                        m.node_ma[node] += ma * w;
                    }
                }
                m.node_s[e + 1] = s0 + (k + 1) as f64 * l0;
                if rigid {
                    for node in [e, e + 1] {
                        // consecutive rigid segments share a node: keep the first group id
                        if node_rigid_seg[node].is_none() {
                            node_rigid_seg[node] = Some(si);
                        }
                    }
                }
            }
            // tip added mass (for the Lighthill tail term): section at the tail-side end
            let p_end = seg.props_at(design.bend_plane, 1.0);
            last_ma = h.c_a * rw * PI * 0.25 * p_end.height * p_end.height;
            if seg.kind == SegmentKind::Actuator {
                m.act_nodes.push((e0, e0 + ne));
                m.act_len.push(seg.length);
            }
            e0 += ne;
            s0 += seg.length;
        }
        m.node_s[n_nodes - 1] = s0;
        m.tail_ma = if h.lighthill_tail { last_ma } else { 0.0 };
        if opts.end_mass == EndMass::Corrected {
            m.correct_end_masses(n_el, &node_rigid_seg, end_rho_a);
        }
        m.total_mass = m.node_m.iter().sum();
        m.node_inv_m = m.node_m.iter().map(|x| 1.0 / x).collect();
        m.node_inv_j = m.node_j.iter().map(|x| 1.0 / x).collect();
        m.node_ma_ratio = (0..n_nodes)
            .map(|i| m.node_ma[i] / (m.node_m[i] + m.node_ma[i]))
            .collect();
        // merge consecutive rigid segments: a node flagged rigid whose predecessor is rigid and
        // joined by a rigid element belongs to the same group.
        let mut node = 0;
        while node < n_nodes {
            let is_rigid = node_rigid_seg[node].is_some();
            if !is_rigid {
                m.node_body[node] = m.bodies.len();
                m.bodies.push(Body::Free(node));
                node += 1;
                continue;
            }
            let first = node;
            let mut last = node;
            while last < n_el && !m.el_flex[last] {
                last += 1;
            }
            // `last` is now the last node reached through rigid elements
            let gi = m.rigid.len();
            let b = m.bodies.len();
            m.bodies.push(Body::Rigid(gi));
            let mut mass = 0.0;
            let mut cx = 0.0;
            for j in first..=last {
                mass += m.node_m[j];
                cx += m.node_m[j] * (-m.node_s[j]);
                m.node_body[j] = b;
                m.node_free[j] = false;
            }
            cx /= mass;
            let mut inertia = 0.0;
            for j in first..=last {
                let dx = -m.node_s[j] - cx;
                inertia += m.node_m[j] * dx * dx + m.node_j[j];
                // body frame: world offset = R(phi) rho with phi = pi at rest, so rho = -offset
                m.node_rho[j] = [-dx, 0.0];
            }
            let (mut ma, mut mx, mut mxx, mut my, mut myx) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for j in first..=last {
                let [ox, oy] = m.node_rho[j];
                let a = m.node_ma[j];
                ma += a;
                mx += a * ox;
                mxx += a * ox * ox;
                my += a * oy;
                myx += a * oy * ox;
            }
            let inv2 = |mn: f64, b: f64, ja: f64| {
                let det = mn * ja - b * b;
                [ja / det, -b / det, mn / det]
            };
            m.rigid.push(RigidGroup {
                first,
                last,
                mass,
                inertia,
                inv_mass: 1.0 / mass,
                inv_dry: inv2(mass, 0.0, inertia),
                inv_wet: inv2(mass + ma, mx, inertia + mxx),
                centripetal: [my, myx],
            });
            m.all_free = false;
            node = last + 1;
        }
        // initial generalized coordinates
        let mut q0 = vec![0.0; 3 * m.bodies.len()];
        for (b, body) in m.bodies.iter().enumerate() {
            match *body {
                Body::Free(i) => {
                    q0[3 * b] = -m.node_s[i];
                    q0[3 * b + 2] = PI;
                }
                Body::Rigid(g) => {
                    let rg = &m.rigid[g];
                    let mut cx = 0.0;
                    for j in rg.first..=rg.last {
                        cx += m.node_m[j] * (-m.node_s[j]);
                    }
                    q0[3 * b] = cx / rg.mass;
                    q0[3 * b + 2] = PI;
                }
            }
        }
        m.q0 = q0;
        m.omega_max = m.compute_omega_max();
        if !(m.omega_max.is_finite() && m.omega_max > 0.0) {
            return Err(DesignError::InvalidValue {
                field: "segments".into(),
                value: format!("omega_max = {}", crate::Num(m.omega_max)),
                reason: "the stability analysis failed (no flexible element, or a dry mass that is not positive definite)".into(),
            });
        }
        Ok(m)
    }

    /// [`EndMass::Corrected`]: the first moment of each free end's half element, and the end
    /// rotary inertia raised where the element is too coarse for a positive-definite block.
    fn correct_end_masses(&mut self, n_el: usize, node_rigid: &[Option<usize>], rho_a: [f64; 2]) {
        for (k, (node, e, sign)) in [(0, 0, 1.0), (n_el, n_el - 1, -1.0)]
            .into_iter()
            .enumerate()
        {
            if node_rigid[node].is_some() || !self.el_flex[e] {
                continue;
            }
            let l0 = self.el_l0[e];
            let s = rho_a[k] * l0 * l0 / 12.0;
            self.end_s[k] = sign * s;
            // keeps the Schur complement J - S^2/m of the dry block at least J/2
            let floor = 2.0 * s * s / self.node_m[node];
            if self.node_j[node] < floor {
                self.node_j[node] = floor;
            }
        }
    }

    /// The design this model was built from.
    pub fn design(&self) -> &FishDesign {
        &self.design
    }
    /// Number of actuators.
    pub fn n_actuators(&self) -> usize {
        self.act_nodes.len()
    }
    /// Number of nodes (elements + 1).
    pub fn n_nodes(&self) -> usize {
        self.n_nodes
    }
    /// Number of elements.
    pub fn n_elements(&self) -> usize {
        self.el_l0.len()
    }
    /// Number of generalized coordinates (3 per body, after rigid reduction).
    pub fn n_dof(&self) -> usize {
        3 * self.bodies.len()
    }
    /// Length of the packed state `[q; v]` = 2 * n_dof.
    pub fn state_len(&self) -> usize {
        2 * self.n_dof()
    }
    /// The bodies (free nodes and rigid groups), head to tail; body b owns DOF 3b..3b+3.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    /// Number of rigid groups.
    pub fn n_rigid_groups(&self) -> usize {
        self.rigid.len()
    }
    /// Body owning node `i`.
    pub fn node_body(&self, i: usize) -> usize {
        self.node_body[i]
    }
    /// Arc length of node `i` from the head. Units: m.
    pub fn node_arc_length(&self, i: usize) -> f64 {
        self.node_s[i]
    }
    /// Lumped (dry) mass of node `i`. Units: kg.
    pub fn node_mass(&self, i: usize) -> f64 {
        self.node_m[i]
    }
    /// Lumped rotary inertia of node `i`. Units: kg*m^2.
    pub fn node_rotary_inertia(&self, i: usize) -> f64 {
        self.node_j[i]
    }
    /// Lumped lateral added mass of node `i` (0 when added mass is off). Units: kg.
    pub fn node_added_mass(&self, i: usize) -> f64 {
        self.node_ma[i]
    }
    /// Total dry mass. Units: kg.
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }
    /// Body length. Units: m.
    pub fn length(&self) -> f64 {
        self.length
    }
    /// Head-side and tail-side node of actuator `k` (0-based).
    pub fn actuator_nodes(&self, k: usize) -> (usize, usize) {
        self.act_nodes[k]
    }
    /// Length of actuator `k` (0-based). Units: m.
    pub fn actuator_length(&self, k: usize) -> f64 {
        self.act_len[k]
    }
    /// Highest undamped angular frequency of the dry linearised model at rest (computed at
    /// build time, see [`Model::stable_substep`]). Units: rad/s.
    pub fn omega_max(&self) -> f64 {
        self.omega_max
    }
    /// Explicit stability limit of velocity Verlet, `2/omega_max`. Units: s.
    pub fn critical_substep(&self) -> f64 {
        2.0 / self.omega_max
    }
    /// Stable sub-step: `safety * (2/omega_max) * (sqrt(1 + zeta^2) - zeta)` (safety 0.6 by
    /// default), where `zeta = beta*omega_max/2` is the damping ratio that the structural
    /// damping gives the stiffest mode (the explicit central-difference limit with damping,
    /// Belytschko et al.; zeta = 0 without damping). omega_max is the largest eigenvalue of the
    /// dry lumped M^-1 K at rest (dense symmetric eigen-solve up to [`OMEGA_MAX_DENSE_DOF`],
    /// the Gershgorin upper bound above, so the sub-step is never too large; K exact or by
    /// central differences of the exact internal forces). Added mass
    /// does not relax the limit (the limiting mode is a nodal rotation). Units: s.
    pub fn stable_substep(&self) -> f64 {
        self.stable_substep_at(self.safety)
    }

    /// [`Model::stable_substep`] at another safety factor (the model's own is
    /// [`Model::safety`]). Units: s.
    pub fn stable_substep_at(&self, safety: f64) -> f64 {
        let zeta = 0.5 * self.damping * self.omega_max;
        safety * 2.0 / self.omega_max * ((1.0 + zeta * zeta).sqrt() - zeta)
    }

    /// The safety factor the model was built with ([`ModelOptions::safety`]). Units: 1.
    pub fn safety(&self) -> f64 {
        self.safety
    }

    /// Structural damping coefficient beta (see [`FishDesign::structural_damping`]). Units: s.
    pub fn structural_damping(&self) -> f64 {
        self.damping
    }

    /// Straight, at rest, head at the origin, tail at (-L, 0), facing +x.
    pub fn initial_state(&self) -> State {
        State {
            q: self.q0.clone(),
            v: vec![0.0; self.n_dof()],
        }
    }

    /// A state with the centre line on a circular arc of curvature `kappa` (1/m) through the
    /// head at the origin with the head tangent pointing along -x (at rest). Used for energy
    /// tests; kappa = 0 gives [`Model::initial_state`]. Rigid groups take the arc's chord
    /// positions of their nodes in a least-squares sense (exact only for kappa = 0).
    pub fn arc_state(&self, kappa: f64) -> State {
        let mut st = self.initial_state();
        let pos = |s: f64| -> (f64, f64, f64) {
            if kappa.abs() < 1e-14 {
                (-s, 0.0, PI)
            } else {
                (
                    -(kappa * s).sin() / kappa,
                    ((kappa * s).cos() - 1.0) / kappa,
                    PI + kappa * s,
                )
            }
        };
        for (b, body) in self.bodies.iter().enumerate() {
            match *body {
                Body::Free(i) => {
                    let (x, y, t) = pos(self.node_s[i]);
                    st.q[3 * b] = x;
                    st.q[3 * b + 1] = y;
                    st.q[3 * b + 2] = t;
                }
                Body::Rigid(g) => {
                    let rg = &self.rigid[g];
                    let (mut cx, mut cy) = (0.0, 0.0);
                    for j in rg.first..=rg.last {
                        let (x, y, _) = pos(self.node_s[j]);
                        cx += self.node_m[j] * x;
                        cy += self.node_m[j] * y;
                    }
                    let s_mid = 0.5 * (self.node_s[rg.first] + self.node_s[rg.last]);
                    st.q[3 * b] = cx / rg.mass;
                    st.q[3 * b + 1] = cy / rg.mass;
                    st.q[3 * b + 2] = pos(s_mid).2;
                }
            }
        }
        st
    }

    /// Kinematics of node `i` from a state (no allocation).
    #[inline]
    pub fn node_kinematics(&self, state: &State, i: usize) -> NodeKinematics {
        let b = self.node_body[i];
        let d = 3 * b;
        let (q, v) = (&state.q, &state.v);
        match self.bodies[b] {
            Body::Free(_) => NodeKinematics {
                x: q[d],
                y: q[d + 1],
                theta: q[d + 2],
                vx: v[d],
                vy: v[d + 1],
                omega: v[d + 2],
            },
            Body::Rigid(_) => {
                let (s, c) = q[d + 2].sin_cos();
                let [ox, oy] = self.node_rho[i];
                let wx = c * ox - s * oy;
                let wy = s * ox + c * oy;
                NodeKinematics {
                    x: q[d] + wx,
                    y: q[d + 1] + wy,
                    theta: q[d + 2],
                    vx: v[d] - v[d + 2] * wy,
                    vy: v[d + 1] + v[d + 2] * wx,
                    omega: v[d + 2],
                }
            }
        }
    }

    /// Acceleration (ax, ay, alpha) of node `i` given generalized accelerations `acc`
    /// (from [`crate::Stepper::accelerations`]). Units: m/s^2, m/s^2, rad/s^2.
    #[inline]
    pub fn node_acceleration(&self, state: &State, acc: &[f64], i: usize) -> [f64; 3] {
        let b = self.node_body[i];
        let d = 3 * b;
        match self.bodies[b] {
            Body::Free(_) => [acc[d], acc[d + 1], acc[d + 2]],
            Body::Rigid(_) => {
                let (s, c) = state.q[d + 2].sin_cos();
                let [ox, oy] = self.node_rho[i];
                let wx = c * ox - s * oy;
                let wy = s * ox + c * oy;
                let w = state.v[d + 2];
                let al = acc[d + 2];
                [
                    acc[d] - al * wy - w * w * wx,
                    acc[d + 1] + al * wx - w * w * wy,
                    al,
                ]
            }
        }
    }

    // ------------------------------------------------------------------ diagnostics

    /// Node positions `(x, y, theta)` per node, interleaved, into `out` (length >= 3*n_nodes).
    /// Units: m, m, rad.
    pub fn node_positions(&self, state: &State, out: &mut [f64]) {
        for i in 0..self.n_nodes {
            let k = self.node_kinematics(state, i);
            out[3 * i] = k.x;
            out[3 * i + 1] = k.y;
            out[3 * i + 2] = k.theta;
        }
    }
    /// Node velocities `(vx, vy, omega)` per node, interleaved, into `out` (length >= 3*n_nodes).
    /// Units: m/s, m/s, rad/s.
    pub fn node_velocities(&self, state: &State, out: &mut [f64]) {
        for i in 0..self.n_nodes {
            let k = self.node_kinematics(state, i);
            out[3 * i] = k.vx;
            out[3 * i + 1] = k.vy;
            out[3 * i + 2] = k.omega;
        }
    }
    /// Head (node 0) position. Units: m.
    pub fn head_position(&self, state: &State) -> [f64; 2] {
        let k = self.node_kinematics(state, 0);
        [k.x, k.y]
    }
    /// Tail tip (last node) position. Units: m.
    pub fn tail_position(&self, state: &State) -> [f64; 2] {
        let k = self.node_kinematics(state, self.n_nodes - 1);
        [k.x, k.y]
    }
    /// Heading: direction of the forward tangent (-tangent) at the head, wrapped to (-pi, pi];
    /// 0 at t = 0 (facing +x), positive counter-clockwise. Units: rad.
    pub fn heading(&self, state: &State) -> f64 {
        wrap_angle(self.node_kinematics(state, 0).theta - PI)
    }
    /// Centre of mass (dry lumped masses, with the ends' first moments). Units: m.
    pub fn center_of_mass(&self, state: &State) -> [f64; 2] {
        let (mut x, mut y) = (0.0, 0.0);
        for i in 0..self.n_nodes {
            let k = self.node_kinematics(state, i);
            x += self.node_m[i] * k.x;
            y += self.node_m[i] * k.y;
            let es = self.end_moment(i);
            if es != 0.0 {
                let (s, c) = k.theta.sin_cos();
                x += es * c;
                y += es * s;
            }
        }
        [x / self.total_mass, y / self.total_mass]
    }
    /// Centre-of-mass velocity. Units: m/s.
    pub fn com_velocity(&self, state: &State) -> [f64; 2] {
        let p = self.linear_momentum(state);
        [p[0] / self.total_mass, p[1] / self.total_mass]
    }
    /// Bend of every actuator, `beta_k = wrap(theta_b - theta_a)`, into `out` (n_actuators).
    /// Units: rad.
    pub fn bends(&self, state: &State, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate().take(self.act_nodes.len()) {
            *o = self.bend(state, k);
        }
    }
    /// Bend of actuator `k` (0-based). Units: rad.
    pub fn bend(&self, state: &State, k: usize) -> f64 {
        let (a, b) = self.act_nodes[k];
        wrap_angle(self.node_kinematics(state, b).theta - self.node_kinematics(state, a).theta)
    }
    /// Kinetic energy including the lateral added mass:
    /// `T = 1/2 sum(m_i|v_i|^2 + m_a,i (v_i.n_i)^2 + J_i omega_i^2)`. Units: J.
    pub fn kinetic_energy(&self, state: &State) -> f64 {
        let mut t = 0.0;
        for i in 0..self.n_nodes {
            let k = self.node_kinematics(state, i);
            let (s, c) = k.theta.sin_cos();
            let vn = -s * k.vx + c * k.vy;
            t += self.node_m[i] * (k.vx * k.vx + k.vy * k.vy)
                + self.node_ma[i] * vn * vn
                + self.node_j[i] * k.omega * k.omega
                + 2.0 * self.end_moment(i) * k.omega * vn;
        }
        0.5 * t
    }
    /// Strain energy of the flexible elements. Units: J.
    pub fn strain_energy(&self, state: &State) -> f64 {
        let mut u = 0.0;
        for e in 0..self.el_l0.len() {
            if !self.el_flex[e] {
                continue;
            }
            let a = self.node_kinematics(state, e);
            let b = self.node_kinematics(state, e + 1);
            let p = [a.x, a.y, a.theta, b.x, b.y, b.theta];
            u += element_forces(&p, self.el_l0[e], self.el_ea[e], self.el_ei[e]).energy;
        }
        u
    }
    /// Linear momentum of the dry body `sum m_i v_i` (plus `S_i omega_i n_i` at an end with
    /// [`EndMass::Corrected`]). Units: kg*m/s.
    pub fn linear_momentum(&self, state: &State) -> [f64; 2] {
        let (mut px, mut py) = (0.0, 0.0);
        for i in 0..self.n_nodes {
            let k = self.node_kinematics(state, i);
            let so = self.end_moment(i) * k.omega;
            let (s, c) = if so != 0.0 {
                k.theta.sin_cos()
            } else {
                (0.0, 0.0)
            };
            px += self.node_m[i] * k.vx - so * s;
            py += self.node_m[i] * k.vy + so * c;
        }
        [px, py]
    }
    /// Angular momentum of the dry body about the origin,
    /// `sum m_i (r_i x v_i) + J_i omega_i` (plus `S_i (omega_i r_i x n_i + v_i . n_i)` at an
    /// end with [`EndMass::Corrected`]). Units: kg*m^2/s.
    pub fn angular_momentum(&self, state: &State) -> f64 {
        let mut l = 0.0;
        for i in 0..self.n_nodes {
            let k = self.node_kinematics(state, i);
            l += self.node_m[i] * (k.x * k.vy - k.y * k.vx) + self.node_j[i] * k.omega;
            let es = self.end_moment(i);
            if es != 0.0 {
                let (s, c) = k.theta.sin_cos();
                let (nx, ny) = (-s, c);
                l += es * (k.omega * (k.x * ny - k.y * nx) + k.vx * nx + k.vy * ny);
            }
        }
        l
    }

    /// Signed first moment of mass of node `i`'s end half element ([`EndMass::Corrected`];
    /// zero elsewhere). Units: kg*m.
    pub fn end_moment(&self, i: usize) -> f64 {
        if i == 0 {
            self.end_s[0]
        } else if i + 1 == self.n_nodes {
            self.end_s[1]
        } else {
            0.0
        }
    }

    // ------------------------------------------------------------------ statics / linear

    /// Static generalized force (elastic restoring force plus actuator torques `torques`,
    /// N*m per actuator; no hydrodynamics, velocities ignored) into `out` (n_dof).
    /// Units: N, N, N*m per body.
    pub fn static_force(&self, state: &State, torques: &[f64], out: &mut [f64]) {
        let mut ws = Workspace::new(self);
        for (k, u) in ws.u.iter_mut().enumerate() {
            *u = torques.get(k).copied().unwrap_or(0.0);
        }
        let zero = vec![0.0; self.n_dof()];
        ws.expand(self, &state.q, &zero);
        ws.loads(self, false);
        ws.reduce(self, false);
        out[..self.n_dof()].copy_from_slice(&ws.gf);
    }

    /// Tangent stiffness `K = -d(static force)/dq` at `state` (n_dof x n_dof). Exact assembly of
    /// the element tangents when every node is free; central differences otherwise.
    /// Units: N/m, N, N*m/rad ... per DOF pair.
    pub fn stiffness_matrix(&self, state: &State) -> DMatrix<f64> {
        let n = self.n_dof();
        let mut k = DMatrix::<f64>::zeros(n, n);
        if self.all_free {
            self.assemble_into(state, &mut k);
        } else {
            let mut scratch = StiffnessScratch::new(self);
            self.stiffness_fd_into(state, &mut scratch, &mut k);
        }
        k
    }

    /// The exact assembly of the element tangents into a zeroed `k` (every node free).
    fn assemble_into<K: IndexMut<(usize, usize), Output = f64>>(&self, state: &State, k: &mut K) {
        for e in 0..self.el_l0.len() {
            let a = self.node_kinematics(state, e);
            let b = self.node_kinematics(state, e + 1);
            let p = [a.x, a.y, a.theta, b.x, b.y, b.theta];
            let ke = element_tangent(&p, self.el_l0[e], self.el_ea[e], self.el_ei[e]);
            let base = 3 * e;
            for i in 0..6 {
                for j in 0..6 {
                    k[(base + i, base + j)] += ke[i][j];
                }
            }
        }
    }

    /// Central differences of the static forces into `k`, symmetrised (rigid groups present).
    fn stiffness_fd_into<K: IndexMut<(usize, usize), Output = f64>>(
        &self,
        state: &State,
        s: &mut StiffnessScratch,
        k: &mut K,
    ) {
        let n = self.n_dof();
        s.q.copy_from_slice(&state.q);
        for j in 0..n {
            let eps = 1e-7 * (1.0 + s.q[j].abs().min(1.0));
            let q0 = s.q[j];
            s.q[j] = q0 + eps;
            s.ws.static_gf(self, &s.q, &s.zero, &mut s.fp);
            s.q[j] = q0 - eps;
            s.ws.static_gf(self, &s.q, &s.zero, &mut s.fm);
            s.q[j] = q0;
            for i in 0..n {
                k[(i, j)] = -(s.fp[i] - s.fm[i]) / (2.0 * eps);
            }
        }
        for j in 0..n {
            for i in 0..j {
                let v = 0.5 * (k[(i, j)] + k[(j, i)]);
                k[(i, j)] = v;
                k[(j, i)] = v;
            }
        }
    }

    /// [`Model::stiffness_matrix`] into `k` with caller-owned scratch (faer, for
    /// [`crate::modal::ModalAnalysis`]; does not allocate).
    pub(crate) fn stiffness_into(
        &self,
        state: &State,
        s: &mut StiffnessScratch,
        k: &mut faer::Mat<f64>,
    ) {
        if self.all_free {
            k.fill(0.0);
            self.assemble_into(state, k);
        } else {
            self.stiffness_fd_into(state, s, k);
        }
    }

    /// Generalized mass matrix at `state` (dry, plus the lateral added mass if `added`).
    /// Units: kg and kg*m^2 per DOF pair.
    pub fn mass_matrix(&self, state: &State, added: bool) -> DMatrix<f64> {
        let n = self.n_dof();
        let mut m = DMatrix::<f64>::zeros(n, n);
        self.mass_fill(state, added, &mut m);
        m
    }

    /// [`Model::mass_matrix`] into `m` (faer, for [`crate::modal::ModalAnalysis`]).
    pub(crate) fn mass_into(&self, state: &State, added: bool, m: &mut faer::Mat<f64>) {
        m.fill(0.0);
        self.mass_fill(state, added, m);
    }

    /// The mass matrix into a zeroed `m`.
    fn mass_fill<M: IndexMut<(usize, usize), Output = f64>>(
        &self,
        state: &State,
        added: bool,
        m: &mut M,
    ) {
        for (b, body) in self.bodies.iter().enumerate() {
            let d = 3 * b;
            match *body {
                Body::Free(i) => {
                    m[(d, d)] = self.node_m[i];
                    m[(d + 1, d + 1)] = self.node_m[i];
                    m[(d + 2, d + 2)] = self.node_j[i];
                    let es = self.end_moment(i);
                    if es != 0.0 {
                        let (s, c) = state.q[d + 2].sin_cos();
                        for (r, nr) in [(d, -s), (d + 1, c)] {
                            m[(r, d + 2)] = es * nr;
                            m[(d + 2, r)] = es * nr;
                        }
                    }
                    if added {
                        let (s, c) = state.q[d + 2].sin_cos();
                        let (nx, ny) = (-s, c);
                        let ma = self.node_ma[i];
                        m[(d, d)] += ma * nx * nx;
                        m[(d, d + 1)] += ma * nx * ny;
                        m[(d + 1, d)] += ma * nx * ny;
                        m[(d + 1, d + 1)] += ma * ny * ny;
                    }
                }
                Body::Rigid(g) => {
                    let rg = &self.rigid[g];
                    m[(d, d)] = rg.mass;
                    m[(d + 1, d + 1)] = rg.mass;
                    m[(d + 2, d + 2)] = rg.inertia;
                    if added {
                        let (s, c) = state.q[d + 2].sin_cos();
                        for j in rg.first..=rg.last {
                            let [ox, oy] = self.node_rho[j];
                            let wx = c * ox - s * oy;
                            let wy = s * ox + c * oy;
                            let g3 = [-s, c, wx * c - wy * (-s)];
                            for r in 0..3 {
                                for cc in 0..3 {
                                    m[(d + r, d + cc)] += self.node_ma[j] * g3[r] * g3[cc];
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// Undamped natural frequencies of the model linearised about the straight rest state,
    /// sorted ascending (rigid-body modes give ~0). `added` includes the lateral added mass
    /// (the "wet" frequencies). Units: Hz.
    pub fn natural_frequencies(&self, added: bool) -> Vec<f64> {
        let st = self.initial_state();
        let k = self.stiffness_matrix(&st);
        let m = self.mass_matrix(&st, added);
        generalized_eigen(&k, &m)
            .into_iter()
            .map(|l| l.max(0.0).sqrt() / (2.0 * PI))
            .collect()
    }

    /// Normal modes of the model linearised about `state`: `K x = w^2 M x` with the tangent
    /// stiffness at `state` and the lumped mass (wet, i.e. with the lateral added mass, when
    /// `added`). Returns the frequencies (ascending; a negative eigenvalue, e.g. from a
    /// compressive geometric stiffness, gives 0) and the M-orthonormal mode shapes as the
    /// matching columns (`n_dof` rows, generalized-coordinate layout). Units: Hz; shapes in
    /// the DOF units (m, m, rad per body) per sqrt(kg).
    pub fn modes(&self, state: &State, added: bool) -> (Vec<f64>, DMatrix<f64>) {
        let n = self.n_dof();
        let mut ma = crate::modal::ModalAnalysis::new(self);
        match ma.compute(self, state, added) {
            Ok(()) => {
                let s = ma.shapes();
                (
                    ma.frequencies().to_vec(),
                    DMatrix::from_fn(n, n, |r, c| s[(r, c)]),
                )
            }
            Err(_) => (vec![f64::NAN; n], DMatrix::from_element(n, n, f64::NAN)),
        }
    }

    /// The largest angular frequency of the dry model at rest, `sqrt(lambda_max(M^-1 K))`,
    /// by the method [`OMEGA_MAX_DENSE_DOF`] picks. The dry mass is block-diagonal by body, so the
    /// generalized problem is the standard one of `A = L^-1 K L^-T` (`M = L L^T`). Units: rad/s.
    fn compute_omega_max(&self) -> f64 {
        let a = self.scaled_rest_stiffness();
        if a.nrows() <= OMEGA_MAX_DENSE_DOF {
            omega_max_dense(&a)
        } else {
            omega_max_gershgorin(&a)
        }
    }

    /// The exact `sqrt(lambda_max(M^-1 K))` of the dry model at rest, by a dense eigen-solve
    /// at any size (O(n^3): seconds above a few thousand DOF). Units: rad/s.
    pub fn omega_max_exact(&self) -> f64 {
        omega_max_dense(&self.scaled_rest_stiffness())
    }

    /// A value never above [`Model::omega_max_exact`] and as close as is cheap: the model's
    /// own omega_max where that is exact (the dense eigen-solve, up to
    /// [`OMEGA_MAX_DENSE_DOF`]), else the best Rayleigh quotient of power iterations (each
    /// bounds lambda_max from below). A sub-step beyond `2 / omega_max_at_least()` is past
    /// the explicit limit for certain. Units: rad/s.
    pub fn omega_max_at_least(&self) -> f64 {
        if self.n_dof() <= OMEGA_MAX_DENSE_DOF {
            return self.omega_max;
        }
        omega_max_rayleigh(&self.scaled_rest_stiffness(), 100)
    }

    /// Gershgorin's upper bound on [`Model::omega_max_exact`] (never below it). Units: rad/s.
    pub fn omega_max_gershgorin(&self) -> f64 {
        omega_max_gershgorin(&self.scaled_rest_stiffness())
    }

    /// `L^-1 K L^-T` at rest, `M = L L^T` the dry mass, which is block-diagonal by body (3x3
    /// blocks, diagonal except at a corrected end), so `L^-1` is too and the congruence costs
    /// two passes over `K`. It has the eigenvalues of `M^-1 K`. NaN if a block is not positive
    /// definite, which `Model::new` then refuses.
    fn scaled_rest_stiffness(&self) -> faer::Mat<f64> {
        let n = self.n_dof();
        let st = self.initial_state();
        let mut scratch = StiffnessScratch::new(self);
        let mut k = faer::Mat::<f64>::zeros(n, n);
        self.stiffness_into(&st, &mut scratch, &mut k);
        let mut m = faer::Mat::<f64>::zeros(n, n);
        self.mass_into(&st, false, &mut m);
        // per body: T_b = L_b^-1 (lower triangular)
        let nb = n / 3;
        let mut t = vec![[[0.0f64; 3]; 3]; nb];
        for (b, tb) in t.iter_mut().enumerate() {
            let d = 3 * b;
            let blk = nalgebra::Matrix3::from_fn(|r, c| m[(d + r, d + c)]);
            match blk.cholesky().and_then(|ch| ch.l().try_inverse()) {
                Some(li) => {
                    for r in 0..3 {
                        for c in 0..3 {
                            tb[r][c] = li[(r, c)];
                        }
                    }
                }
                None => *tb = [[f64::NAN; 3]; 3],
            }
        }
        // rows: B = T K, then columns: A = B T^T
        let mut bm = faer::Mat::<f64>::zeros(n, n);
        for bi in 0..nb {
            for r in 0..3 {
                for j in 0..n {
                    bm[(3 * bi + r, j)] = (0..3).map(|c| t[bi][r][c] * k[(3 * bi + c, j)]).sum();
                }
            }
        }
        faer::Mat::from_fn(n, n, |i, j| {
            let (bj, r) = (j / 3, j % 3);
            (0..3).map(|c| bm[(i, 3 * bj + c)] * t[bj][r][c]).sum()
        })
    }
}

/// Up to this many DOF the sub-step comes from the exact largest eigenvalue (a dense
/// symmetric eigen-solve, O(n^3): 0.7 s at 618 DOF and 6.3 s at 1218 on the 2-core
/// development machine under load); above it from the Gershgorin bound,
/// which costs one pass over the matrix and can only over-estimate omega_max, so the
/// sub-step it gives is stable by construction (only smaller than needed).
pub const OMEGA_MAX_DENSE_DOF: usize = 600;

/// `sqrt` of the largest eigenvalue of the symmetric `a`. Units: rad/s.
fn omega_max_dense(a: &faer::Mat<f64>) -> f64 {
    match a.self_adjoint_eigenvalues(faer::Side::Lower) {
        Ok(ev) => ev
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(0.0)
            .sqrt(),
        Err(_) => f64::NAN,
    }
}

/// `sqrt` of the largest Rayleigh quotient `x' a x / x' x` over `iterations` power iterations
/// of the symmetric `a`, from the vector of alternating signs (the stiffest modes of a beam
/// alternate node to node). A Rayleigh quotient never exceeds lambda_max. Units: rad/s.
fn omega_max_rayleigh(a: &faer::Mat<f64>, iterations: usize) -> f64 {
    let n = a.nrows();
    let mut x: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let mut best = 0.0f64;
    for _ in 0..iterations {
        let ax: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| a[(i, j)] * x[j]).sum())
            .collect();
        let xx: f64 = x.iter().map(|v| v * v).sum();
        let q = x.iter().zip(&ax).map(|(u, v)| u * v).sum::<f64>() / xx;
        if q.is_finite() {
            best = best.max(q);
        }
        let norm = ax.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            break;
        }
        x = ax.into_iter().map(|v| v / norm).collect();
    }
    best.sqrt()
}

/// Gershgorin's bound `lambda_max <= max_i sum_j |a_ij|`, safe for any real symmetric `a`.
/// Units: rad/s.
fn omega_max_gershgorin(a: &faer::Mat<f64>) -> f64 {
    let n = a.nrows();
    let mut bound = 0.0f64;
    for i in 0..n {
        let row: f64 = (0..n).map(|j| a[(i, j)].abs()).sum();
        bound = bound.max(row);
    }
    bound.sqrt()
}

/// Eigenvalues of K x = lambda M x (M symmetric positive definite), ascending.
fn generalized_eigen(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Vec<f64> {
    let n = k.nrows();
    let Some(ch) = m.clone().cholesky() else {
        return vec![f64::NAN; n];
    };
    let l = ch.l();
    // A = L^-1 K L^-T
    let linv = l
        .clone()
        .try_inverse()
        .unwrap_or_else(|| DMatrix::from_element(n, n, f64::NAN));
    let a = &linv * k * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(a);
    let mut v: Vec<f64> = DVector::from(eig.eigenvalues).iter().copied().collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

/// Wraps an angle to (-pi, pi]. Units: rad.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let mut x = a.rem_euclid(2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    }
    x
}

/// Scratch of the central-difference tangent stiffness.
pub(crate) struct StiffnessScratch {
    ws: Workspace,
    q: Vec<f64>,
    zero: Vec<f64>,
    fp: Vec<f64>,
    fm: Vec<f64>,
}

impl StiffnessScratch {
    pub(crate) fn new(m: &Model) -> StiffnessScratch {
        let n = m.n_dof();
        StiffnessScratch {
            ws: Workspace::new(m),
            q: vec![0.0; n],
            zero: vec![0.0; n],
            fp: vec![0.0; n],
            fm: vec![0.0; n],
        }
    }
}
