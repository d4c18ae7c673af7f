//! The force kernel shared by the [`crate::Stepper`], the implicit step and the diagnostics:
//! a [`Workspace`] of preallocated node buffers that expands the body DOF to node kinematics,
//! loads every element (elastic, gait torques, hydrodynamics), reduces the nodal loads to
//! generalized forces and solves the lumped mass for the accelerations, allocating nothing.

use crate::model::{Body, GAUSS, Model};
use crate::trig::{atan2_fast, sincos_fast, sincos_small, wrap_fast};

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
