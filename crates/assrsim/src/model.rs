//! The built model: nodes, elements, lumped masses, rigid groups and the DOF map, plus the
//! force kernel shared by the [`crate::Stepper`] and the diagnostics.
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

// ---------------------------------------------------------------------------- workspace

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

/// Preallocated buffers of the force kernel.
#[derive(Debug, Clone)]
pub(crate) struct Workspace {
    pub px: Vec<f64>,
    pub py: Vec<f64>,
    pub th: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub om: Vec<f64>,
    pub sn: Vec<f64>,
    pub cs: Vec<f64>,
    pub rx: Vec<f64>,
    pub ry: Vec<f64>,
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    pub fm: Vec<f64>,
    pub gf: Vec<f64>,
    pub u: Vec<f64>,
}

impl Workspace {
    pub fn new(m: &Model) -> Workspace {
        let nn = m.n_nodes;
        let z = vec![0.0; nn];
        Workspace {
            px: z.clone(),
            py: z.clone(),
            th: z.clone(),
            vx: z.clone(),
            vy: z.clone(),
            om: z.clone(),
            sn: z.clone(),
            cs: z.clone(),
            rx: z.clone(),
            ry: z.clone(),
            fx: z.clone(),
            fy: z.clone(),
            fm: z,
            gf: vec![0.0; m.n_dof()],
            u: vec![0.0; m.n_actuators()],
        }
    }

    /// Generalized coordinates/velocities -> node kinematics (and sin/cos of node angles);
    /// zeroes the nodal loads for [`Workspace::loads`].
    #[inline]
    pub fn expand(&mut self, m: &Model, q: &[f64], v: &[f64]) {
        if m.all_free {
            let nn = m.n_nodes;
            let (q, v) = (&q[..3 * nn], &v[..3 * nn]);
            let (px, py, th) = (&mut self.px[..nn], &mut self.py[..nn], &mut self.th[..nn]);
            let (vx, vy, om) = (&mut self.vx[..nn], &mut self.vy[..nn], &mut self.om[..nn]);
            let (fx, fy, fm) = (&mut self.fx[..nn], &mut self.fy[..nn], &mut self.fm[..nn]);
            for i in 0..nn {
                let d = 3 * i;
                px[i] = q[d];
                py[i] = q[d + 1];
                th[i] = q[d + 2];
                vx[i] = v[d];
                vy[i] = v[d + 1];
                om[i] = v[d + 2];
                fx[i] = 0.0;
                fy[i] = 0.0;
                fm[i] = 0.0;
            }
            return;
        }
        for (b, body) in m.bodies.iter().enumerate() {
            let d = 3 * b;
            match *body {
                Body::Free(i) => {
                    self.px[i] = q[d];
                    self.py[i] = q[d + 1];
                    self.th[i] = q[d + 2];
                    self.vx[i] = v[d];
                    self.vy[i] = v[d + 1];
                    self.om[i] = v[d + 2];
                    self.rx[i] = 0.0;
                    self.ry[i] = 0.0;
                    self.fx[i] = 0.0;
                    self.fy[i] = 0.0;
                    self.fm[i] = 0.0;
                }
                Body::Rigid(g) => {
                    let rg = &m.rigid[g];
                    let (s, c) = sincos_fast(q[d + 2]);
                    let w = v[d + 2];
                    for j in rg.first..=rg.last {
                        let [ox, oy] = m.node_rho[j];
                        let wx = c * ox - s * oy;
                        let wy = s * ox + c * oy;
                        self.rx[j] = wx;
                        self.ry[j] = wy;
                        self.px[j] = q[d] + wx;
                        self.py[j] = q[d + 1] + wy;
                        self.th[j] = q[d + 2];
                        self.vx[j] = v[d] - w * wy;
                        self.vy[j] = v[d + 1] + w * wx;
                        self.om[j] = w;
                        self.sn[j] = s;
                        self.cs[j] = c;
                        self.fx[j] = 0.0;
                        self.fy[j] = 0.0;
                        self.fm[j] = 0.0;
                    }
                }
            }
        }
    }

    /// Nodal loads: minus internal forces, hydrodynamics (if `hydro`), actuator torques `u`.
    /// Call after [`Workspace::expand`] (which zeroes them).
    #[inline]
    pub fn loads(&mut self, m: &Model, hydro: bool) {
        let ne = m.el_l0.len();
        let nn = ne + 1;
        // fixed-length local slices so that the optimiser can drop bounds checks
        let px = &self.px[..nn];
        let py = &self.py[..nn];
        let th = &self.th[..nn];
        let vx = &self.vx[..nn];
        let vy = &self.vy[..nn];
        let sn = &mut self.sn[..nn];
        let cs = &mut self.cs[..nn];
        let fx = &mut self.fx[..nn];
        let fy = &mut self.fy[..nn];
        let fm = &mut self.fm[..nn];
        let el_l0 = &m.el_l0[..ne];
        let el_inv_l0 = &m.el_inv_l0[..ne];
        let el_ea_l0 = &m.el_ea_l0[..ne];
        let el_k2 = &m.el_k2[..ne];
        let el_flex = &m.el_flex[..ne];
        let el_cd = &m.el_cd[..ne];
        let el_cf = &m.el_cf[..ne];
        let el_slice = &m.el_slice[..ne];
        let node_free = &m.node_free[..nn];
        let om = &self.om[..nn];
        let kv = m.damping;
        // fx, fy, fm were zeroed by `expand` (every node once), which saves three memset calls
        let do_el_hydro = hydro && m.el_hydro;
        for e in 0..ne {
            let a = e;
            let b = e + 1;
            let (c, s, inv_l);
            if el_flex[e] {
                let dx = px[b] - px[a];
                let dy = py[b] - py[a];
                let l = (dx * dx + dy * dy).sqrt();
                inv_l = 1.0 / l;
                c = dx * inv_l;
                s = dy * inv_l;
                // local rotations theta_bar = wrap(theta - beta), beta = chord angle: one atan2
                // per element; identical to element::local's two-atan2 form.
                let beta = atan2_fast(dy, dx);
                let ta = wrap_fast(th[a] - beta);
                let tb = wrap_fast(th[b] - beta);
                let l0 = el_l0[e];
                // exact given l (Sterbenz), and no division
                let u = l - l0;
                let k2 = el_k2[e];
                // Kelvin-Voigt damping: the local deformations are taken at u + beta*du/dt,
                // so the damping forces share the elastic forces' B^T map (and balance).
                let (ud, tad, tbd) = if kv > 0.0 {
                    let dvx = vx[b] - vx[a];
                    let dvy = vy[b] - vy[a];
                    let bdot = (c * dvy - s * dvx) * inv_l;
                    (
                        kv * (c * dvx + s * dvy),
                        kv * (om[a] - bdot),
                        kv * (om[b] - bdot),
                    )
                } else {
                    (0.0, 0.0, 0.0)
                };
                let n = el_ea_l0[e] * (u + ud);
                let (ta_e, tb_e) = (ta + tad, tb + tbd);
                let ma = k2 * (2.0 * ta_e + tb_e);
                let mb = k2 * (ta_e + 2.0 * tb_e);
                let sh = (ma + mb) * inv_l;
                let fxb = c * n + s * sh;
                let fyb = s * n - c * sh;
                // subtract f_int
                fx[a] += fxb;
                fy[a] += fyb;
                fm[a] -= ma;
                fx[b] -= fxb;
                fy[b] -= fyb;
                fm[b] -= mb;
                // nodal sin/cos of free nodes from the chord frame: theta = beta + theta_bar
                if node_free[a] {
                    let (st, ct) = sincos_small(ta);
                    sn[a] = s * ct + c * st;
                    cs[a] = c * ct - s * st;
                }
                // node b is set here only when no flexible element follows it
                if node_free[b] && (b == ne || !el_flex[b]) {
                    let (st, ct) = sincos_small(tb);
                    sn[b] = s * ct + c * st;
                    cs[b] = c * ct - s * st;
                }
            } else if do_el_hydro {
                // Both nodes are slaves of one rigid group: the chord is the body axis (the
                // nodes' angle), of length l0, turning at the body's rate; no sqrt or division.
                c = cs[a];
                s = sn[a];
                inv_l = el_inv_l0[e];
            } else {
                continue;
            }
            if do_el_hydro {
                let cd = el_cd[e];
                let cf = el_cf[e];
                let dvx = vx[b] - vx[a];
                let dvy = vy[b] - vy[a];
                let bdot = if el_flex[e] {
                    (c * dvy - s * dvx) * inv_l
                } else {
                    om[a]
                };
                let slb = el_slice[e] * bdot;
                let (mut fax, mut fay, mut fbx, mut fby) = (0.0, 0.0, 0.0, 0.0);
                for xi in GAUSS {
                    let vgx = vx[a] + xi * dvx;
                    let vgy = vy[a] + xi * dvy;
                    let vt = vgx * c + vgy * s;
                    let vn = vgy * c - vgx * s;
                    let ft = -cf * vt.abs() * vt + slb * vn;
                    let fnn = -cd * vn.abs() * vn + slb * vt;
                    let gx = ft * c - fnn * s;
                    let gy = ft * s + fnn * c;
                    fax += (1.0 - xi) * gx;
                    fay += (1.0 - xi) * gy;
                    fbx += xi * gx;
                    fby += xi * gy;
                }
                fx[a] += fax;
                fy[a] += fay;
                fx[b] += fbx;
                fy[b] += fby;
            }
        }
        for (k, &(a, b)) in m.act_nodes.iter().enumerate() {
            fm[b] += self.u[k];
            fm[a] -= self.u[k];
        }
        if hydro && m.tail_ma > 0.0 {
            let nt = ne;
            let (s, c) = (sn[nt], cs[nt]);
            let (tx, ty) = (-c, -s); // forward tangent
            let (nx, ny) = (-s, c);
            let (vxt, vyt) = (vx[nt], vy[nt]);
            let ut = vxt * tx + vyt * ty;
            let wt = vxt * nx + vyt * ny;
            let ma = m.tail_ma;
            fx[nt] += ma * (0.5 * wt * wt * tx - ut * wt * nx);
            fy[nt] += ma * (0.5 * wt * wt * ty - ut * wt * ny);
        }
    }

    /// Node loads -> generalized forces `gf`. With `centripetal`, adds the added-mass
    /// centripetal term of rigid groups, `m_a,j phi_dot^2 (rho_j . n_j) n_j`.
    #[inline]
    pub fn reduce(&mut self, m: &Model, centripetal: bool) {
        if m.all_free {
            for i in 0..m.n_nodes {
                self.gf[3 * i] = self.fx[i];
                self.gf[3 * i + 1] = self.fy[i];
                self.gf[3 * i + 2] = self.fm[i];
            }
            return;
        }
        for (b, body) in m.bodies.iter().enumerate() {
            let d = 3 * b;
            match *body {
                Body::Free(i) => {
                    self.gf[d] = self.fx[i];
                    self.gf[d + 1] = self.fy[i];
                    self.gf[d + 2] = self.fm[i];
                }
                Body::Rigid(g) => {
                    let rg = &m.rigid[g];
                    let (mut fx, mut fy, mut mz) = (0.0, 0.0, 0.0);
                    for j in rg.first..=rg.last {
                        let (gx, gy) = (self.fx[j], self.fy[j]);
                        fx += gx;
                        fy += gy;
                        mz += self.rx[j] * gy - self.ry[j] * gx + self.fm[j];
                    }
                    // sum_j m_a,j w^2 (rho_j . n) n: every slave shares the body's normal n
                    // and rho_j . n = rho_y,j, so the sum is precomputed (zero when straight).
                    let [cf, cm] = rg.centripetal;
                    if centripetal && (cf != 0.0 || cm != 0.0) {
                        let w2 = self.om[rg.first] * self.om[rg.first];
                        let (nx, ny) = (-self.sn[rg.first], self.cs[rg.first]);
                        fx += w2 * cf * nx;
                        fy += w2 * cf * ny;
                        mz += w2 * cm;
                    }
                    self.gf[d] = fx;
                    self.gf[d + 1] = fy;
                    self.gf[d + 2] = mz;
                }
            }
        }
    }

    /// Solves M(q) a = gf (dry mass, plus added mass if `added`), with the free ends' mass
    /// coupling of [`EndMass::Corrected`] when the model has it.
    #[inline]
    pub fn solve(&self, m: &Model, added: bool, acc: &mut [f64]) {
        self.solve_lumped(m, added, acc);
        if m.end_s != [0.0; 2] {
            self.correct_ends(m, added, acc);
        }
    }

    /// The end nodes' 3x3 blocks `[A, S n; S n^T, J]` (A the 2x2 translational mass, n the
    /// node's normal) with the velocity term of the offset mass, `+S omega^2 tau` on the
    /// force: the Euler-Lagrange equations of `T = 1/2 v^T A v + S omega v.n + 1/2 J omega^2`.
    /// `A n = (m + m_a) n` and `A tau = m tau`, so the block is solved in closed form from the
    /// lumped answer `A^-1 F` already in `acc`.
    #[inline]
    fn correct_ends(&self, m: &Model, added: bool, acc: &mut [f64]) {
        for (k, node) in [0, m.n_nodes - 1].into_iter().enumerate() {
            let s = m.end_s[k];
            if s == 0.0 {
                continue;
            }
            let d = 3 * m.node_body[node];
            let (sn, cs) = (self.sn[node], self.cs[node]);
            let (nx, ny) = (-sn, cs);
            let mn = m.node_m[node] + if added { m.node_ma[node] } else { 0.0 };
            let f_n = self.gf[d] * nx + self.gf[d + 1] * ny;
            let alpha = (self.gf[d + 2] - s * f_n / mn) / (m.node_j[node] - s * s / mn);
            let w = self.om[node];
            let kt = s * w * w * m.node_inv_m[node];
            let kn = s * alpha / mn;
            acc[d] += kt * cs - kn * nx;
            acc[d + 1] += kt * sn - kn * ny;
            acc[d + 2] = alpha;
        }
    }

    /// [`Workspace::solve`] with every node's mass lumped.
    #[inline]
    fn solve_lumped(&self, m: &Model, added: bool, acc: &mut [f64]) {
        if m.all_free {
            let nn = m.n_nodes;
            let gf = &self.gf[..3 * nn];
            let acc = &mut acc[..3 * nn];
            let sn = &self.sn[..nn];
            let cs = &self.cs[..nn];
            let inv_m = &m.node_inv_m[..nn];
            let inv_j = &m.node_inv_j[..nn];
            let ratio = &m.node_ma_ratio[..nn];
            for i in 0..nn {
                let d = 3 * i;
                let (fx, fy) = (gf[d], gf[d + 1]);
                let k = if added {
                    ratio[i] * (cs[i] * fy - sn[i] * fx)
                } else {
                    0.0
                };
                // n = (-sin, cos)
                acc[d] = (fx + k * sn[i]) * inv_m[i];
                acc[d + 1] = (fy - k * cs[i]) * inv_m[i];
                acc[d + 2] = gf[d + 2] * inv_j[i];
            }
            return;
        }
        for (b, body) in m.bodies.iter().enumerate() {
            let d = 3 * b;
            match *body {
                Body::Free(i) => {
                    let (fx, fy) = (self.gf[d], self.gf[d + 1]);
                    let inv_m = m.node_inv_m[i];
                    if added && m.node_ma[i] > 0.0 {
                        let nx = -self.sn[i];
                        let ny = self.cs[i];
                        let k = m.node_ma_ratio[i] * (fx * nx + fy * ny);
                        acc[d] = (fx - k * nx) * inv_m;
                        acc[d + 1] = (fy - k * ny) * inv_m;
                    } else {
                        acc[d] = fx * inv_m;
                        acc[d + 1] = fy * inv_m;
                    }
                    acc[d + 2] = self.gf[d + 2] * m.node_inv_j[i];
                }
                Body::Rigid(g) => {
                    // The mass matrix is constant in the body frame (see RigidGroup): rotate
                    // the force in, apply the precomputed inverse, rotate back.
                    let rg = &m.rigid[g];
                    let (s, c) = (self.sn[rg.first], self.cs[rg.first]);
                    let (fx, fy, mz) = (self.gf[d], self.gf[d + 1], self.gf[d + 2]);
                    let ft = c * fx + s * fy;
                    let fnn = c * fy - s * fx;
                    let [inn, ina, iaa] = if added { rg.inv_wet } else { rg.inv_dry };
                    let at = ft * rg.inv_mass;
                    let an = inn * fnn + ina * mz;
                    acc[d] = c * at - s * an;
                    acc[d + 1] = s * at + c * an;
                    acc[d + 2] = ina * fnn + iaa * mz;
                }
            }
        }
    }

    /// Full generalized acceleration at (q, v) with the torques in `self.u`.
    #[inline]
    pub fn accel(&mut self, m: &Model, q: &[f64], v: &[f64], acc: &mut [f64]) {
        self.expand(m, q, v);
        self.loads(m, true);
        let h = &m.design.hydro;
        self.reduce(m, h.added_mass);
        self.solve(m, true, acc);
    }

    /// Static generalized force (no hydro) at (q, v) into `out`.
    pub fn static_gf(&mut self, m: &Model, q: &[f64], v: &[f64], out: &mut [f64]) {
        self.expand(m, q, v);
        self.loads(m, false);
        self.reduce(m, false);
        out.copy_from_slice(&self.gf);
    }
}

/// wrap to [-pi, pi] without a division-free fmod (cheap rounding form).
#[inline(always)]
pub(crate) fn wrap_fast(d: f64) -> f64 {
    if d.abs() <= PI {
        d
    } else if d > PI && d <= 3.0 * PI {
        d - 2.0 * PI
    } else if (-3.0 * PI..-PI).contains(&d) {
        d + 2.0 * PI
    } else {
        d - 2.0 * PI * (d * (0.5 / PI)).round()
    }
}

/// fdlibm's atan constants, as their bit patterns (shared with the lane kernel).
pub(crate) mod atan2_consts {
    pub(crate) const ATANHI: [f64; 4] = [
        f64::from_bits(0x3FDDAC670561BB4F),
        std::f64::consts::FRAC_PI_4,
        f64::from_bits(0x3FEF730BD281F69B),
        std::f64::consts::FRAC_PI_2,
    ];
    pub(crate) const ATANLO: [f64; 4] = [
        f64::from_bits(0x3C7A2B7F222F65E2),
        f64::from_bits(0x3C81A62633145C07),
        f64::from_bits(0x3C7007887AF0CBBD),
        f64::from_bits(0x3C91A62633145C07),
    ];
    pub(crate) const AT: [f64; 11] = [
        f64::from_bits(0x3FD555555555550D),
        f64::from_bits(0xBFC999999998EBC4),
        f64::from_bits(0x3FC24924920083FF),
        f64::from_bits(0xBFBC71C6FE231671),
        f64::from_bits(0x3FB745CDC54C206E),
        f64::from_bits(0xBFB3B0F2AF749A6D),
        f64::from_bits(0x3FB10D66A0D03D51),
        f64::from_bits(0xBFADDE2D52DEFD9A),
        f64::from_bits(0x3FA97B4B24760DEB),
        f64::from_bits(0xBFA2B4442C6A6C2F),
        f64::from_bits(0x3F90AD3AE322DA11),
    ];
    pub(crate) const PI_LO: f64 = f64::from_bits(0x3CA1A62633145C07);
}

/// atan2 for finite arguments: the fdlibm (Sun, freely distributable) argument reduction and
/// polynomial of atan, with the reduced argument formed from y and x by one division (libm's
/// atan2 takes about three times longer); within 1 ulp of libm. Zero, huge, tiny or
/// non-finite arguments go to libm.
#[inline]
pub(crate) fn atan2_fast(y: f64, x: f64) -> f64 {
    use atan2_consts::{AT, ATANHI, ATANLO, PI_LO};
    let (ax, ay) = (x.abs(), y.abs());
    let big = ax.max(ay);
    if !(big < 1e300 && ax.min(ay) > 1e-300) {
        return y.atan2(x);
    }
    // fdlibm's coefficients, as their bit patterns
    // atan(ay/ax) = atanhi[id] + atan(t) with t from the reduction of fdlibm's atan
    let (num, den, id) = if ay < 0.4375 * ax {
        (ay, ax, usize::MAX)
    } else if ay < 0.6875 * ax {
        (2.0 * ay - ax, 2.0 * ax + ay, 0)
    } else if ay < 1.1875 * ax {
        (ay - ax, ay + ax, 1)
    } else if ay < 2.4375 * ax {
        (ay - 1.5 * ax, ax + 1.5 * ay, 2)
    } else {
        (-ax, ay, 3)
    };
    let t = num / den;
    let z = t * t;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    let a = if id == usize::MAX {
        t - t * (s1 + s2)
    } else {
        ATANHI[id] - ((t * (s1 + s2) - ATANLO[id]) - t)
    };
    match (x < 0.0, y.is_sign_negative()) {
        (false, false) => a,
        (false, true) => -a,
        (true, false) => PI - (a - PI_LO),
        (true, true) => (a - PI_LO) - PI,
    }
}

/// sin and cos by their series to x^15 and x^16: truncation error < 5e-17 for |x| < 0.8.
#[inline(always)]
fn sincos_series(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let s = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0
                    + x2 * (-1.0 / 5040.0
                        + x2 * (1.0 / 362_880.0
                            + x2 * (-1.0 / 39_916_800.0
                                + x2 * (1.0 / 6_227_020_800.0 - x2 / 1_307_674_368_000.0)))))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40_320.0
                        + x2 * (-1.0 / 3_628_800.0
                            + x2 * (1.0 / 479_001_600.0
                                + x2 * (-1.0 / 87_178_291_200.0 + x2 / 20_922_789_888_000.0)))))));
    (s, c)
}

/// sin and cos; series (error < 1e-16) for |x| < 0.8, libm otherwise.
#[inline(always)]
pub(crate) fn sincos_small(x: f64) -> (f64, f64) {
    if x.abs() < 0.25 {
        // truncation < 3e-18 (sin to x^11, cos to x^12)
        let x2 = x * x;
        let s = x
            * (1.0
                + x2 * (-1.0 / 6.0
                    + x2 * (1.0 / 120.0
                        + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0 - x2 / 39_916_800.0)))));
        let c = 1.0
            + x2 * (-0.5
                + x2 * (1.0 / 24.0
                    + x2 * (-1.0 / 720.0
                        + x2 * (1.0 / 40_320.0 + x2 * (-1.0 / 3_628_800.0 + x2 / 479_001_600.0)))));
        (s, c)
    } else if x.abs() < 0.8 {
        sincos_series(x)
    } else {
        x.sin_cos()
    }
}

/// sin and cos of any angle: Cody-Waite reduction by pi/2 to |r| <= pi/4, the series of
/// [`sincos_small`] on r, then the quadrant's signs (within 1 ulp of libm, several times
/// cheaper); libm beyond |x| = 1e5, where the two-term reduction loses bits.
#[inline(always)]
pub(crate) fn sincos_fast(x: f64) -> (f64, f64) {
    // pi/2 = PIO2_HI + PIO2_LO, PIO2_HI with 33 significant bits so k * PIO2_HI is exact
    const PIO2_HI: f64 = f64::from_bits(0x3FF921FB54400000);
    const PIO2_LO: f64 = f64::from_bits(0x3DD0B4611A626331);
    if x.abs() >= 1e5 || x.is_nan() {
        return x.sin_cos();
    }
    // round to nearest by the 1.5 * 2^52 shift: f64::round is a libm call on baseline x86-64
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let (s, c) = sincos_series(r);
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::{atan2_fast, sincos_fast, sincos_small, wrap_fast};

    #[test]
    fn atan2_fast_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in 0..400_000 {
            let a = -3.2 + k as f64 * 1.6e-5;
            for r in [1e-3, 0.07, 2.5] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let d = atan2_fast(y, x) - y.atan2(x);
                worst = worst.max(d.abs());
            }
        }
        assert!(worst < 5e-16, "{worst}");
        for (y, x) in [
            (0.0, 1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (0.0, 0.0),
            (1e-320, 1.0),
            (f64::NAN, 1.0),
            (1.0, f64::INFINITY),
        ] {
            let (a, b) = (atan2_fast(y, x), y.atan2(x));
            assert!(a.to_bits() == b.to_bits(), "{y} {x}: {a} {b}");
        }
    }

    #[test]
    fn sincos_fast_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in -200_000..=200_000 {
            let x = k as f64 * 2.5e-4 + 1e-9;
            let (s, c) = sincos_fast(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 4e-16, "{worst}");
        for x in [1e5, -3e7, f64::INFINITY, f64::NAN] {
            let (s, c) = sincos_fast(x);
            let (s0, c0) = x.sin_cos();
            assert!(s.to_bits() == s0.to_bits() && c.to_bits() == c0.to_bits());
        }
    }

    #[test]
    fn small_angle_sincos_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in -2000..=2000 {
            let x = k as f64 * 1e-3;
            let (s, c) = sincos_small(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-16, "{worst}");
    }

    #[test]
    fn wrap_fast_wraps() {
        for k in -100..=100 {
            let x = k as f64 * 0.37;
            let w = wrap_fast(x);
            assert!(w.abs() <= std::f64::consts::PI + 1e-15);
            assert!(
                ((x - w) / (2.0 * std::f64::consts::PI)).round() * 2.0 * std::f64::consts::PI
                    - (x - w)
                    < 1e-12
            );
        }
    }
}
