//! [`BatchStepper`]: [`Stepper::step`] for [`LANES`] states of one model at once, for the
//! filter's sigma points (`docs/design/model.md` section 4.5).
//!
//! The sigma points of a filter step all run the same element loop on different states. Here
//! each node quantity holds one value per state (`lanes::V`), so that loop runs across the states
//! in SIMD registers; `pulp` chooses the widest instruction set of the machine at run time.
//! The gait law is evaluated once per sub-step for all lanes, and health scales it per lane,
//! as in the scalar law (`u = h * tau`).
//!
//! Each lane performs the scalar stepper's IEEE operations in the scalar order, so a lane's
//! result is [`Stepper::step`]'s to the bit (tested) when that step starts from a fresh
//! acceleration, as a filter's sigma points do. The batch never reuses the previous step's last
//! acceleration (the scalar stepper's first-same-as-last), which the scalar stepper takes at the
//! half-step velocity. Inputs the scalar kernel hands to libm
//! (an element exactly along an axis, a node turned by more than 3 pi from its chord, a
//! local angle above 0.8 rad) are redone per lane with the scalar functions.
//!
//! Only models whose nodes are all free (no rigid group) are batched:
//! [`BatchStepper::supports`]. The lab fish's rigid groups keep the scalar path.

use crate::error::StepError;
use crate::gait::{Gait, GaitFactors};
use crate::lanes::{self, LANES, Mask, V};
use crate::model::{GAUSS, Model};
use crate::stepper::Stepper;
use crate::trig::{atan2_fast, sincos_small, wrap_fast};

/// Work counters of a [`BatchStepper`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BatchCounters {
    /// Calls of [`BatchStepper::step`].
    pub steps: u64,
    /// Batched force evaluations (each covers [`LANES`] states).
    pub force_evals: u64,
    /// Element-lane pairs redone with the scalar functions (libm inputs, see the module docs).
    pub scalar_fixups: u64,
}

/// Velocity Verlet over [`LANES`] states at once, with the sub-step count of the [`Stepper`]
/// it was made from. `Clone + Send`; one per thread.
#[derive(Debug, Clone)]
pub struct BatchStepper {
    dt: f64,
    n_sub: usize,
    h: f64,
    // node coordinates, velocities, accelerations and loads (all free: node i is body i)
    px: Vec<V>,
    py: Vec<V>,
    th: Vec<V>,
    vx: Vec<V>,
    vy: Vec<V>,
    om: Vec<V>,
    ax: Vec<V>,
    ay: Vec<V>,
    at: Vec<V>,
    sn: Vec<V>,
    cs: Vec<V>,
    fx: Vec<V>,
    fy: Vec<V>,
    fm: Vec<V>,
    health: Vec<V>,
    u: Vec<V>,
    tau: Vec<f64>,
    ones: Vec<f64>,
    law: GaitFactors,
    counters: BatchCounters,
}

impl BatchStepper {
    /// Whether `model` can be batched: every node free (no rigid group).
    pub fn supports(model: &Model) -> bool {
        model.all_free && model.el_flex.iter().all(|&f| f)
    }

    /// A batch stepper with `stepper`'s output step and sub-step count, so that each lane
    /// reproduces it. Errors if the model has rigid groups ([`BatchStepper::supports`]).
    pub fn from_stepper(model: &Model, stepper: &Stepper) -> Result<BatchStepper, StepError> {
        if !BatchStepper::supports(model) {
            return Err(StepError::InvalidValue {
                field: "model".into(),
                value: "rigid groups".into(),
                reason: "the batched stepper needs a model whose nodes are all free".into(),
            });
        }
        let nn = model.n_nodes;
        let na = model.n_actuators();
        let z = vec![V::ZERO; nn];
        Ok(BatchStepper {
            dt: stepper.dt(),
            n_sub: stepper.substeps(),
            h: stepper.substep(),
            px: z.clone(),
            py: z.clone(),
            th: z.clone(),
            vx: z.clone(),
            vy: z.clone(),
            om: z.clone(),
            ax: z.clone(),
            ay: z.clone(),
            at: z.clone(),
            sn: z.clone(),
            cs: z.clone(),
            fx: z.clone(),
            fy: z.clone(),
            fm: z,
            health: vec![V::splat(1.0); na],
            u: vec![V::ZERO; na],
            tau: vec![0.0; na],
            ones: vec![1.0; na],
            law: GaitFactors::new(na),
            counters: BatchCounters::default(),
        })
    }

    /// Output step. Units: s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Sub-steps per step.
    pub fn substeps(&self) -> usize {
        self.n_sub
    }
    /// Work counters.
    pub fn counters(&self) -> &BatchCounters {
        &self.counters
    }

    /// Puts a state (`q`, `v`, `n_dof` each; units as [`crate::State`]) and its health (missing
    /// entries are 1, as in [`Stepper::step`]) into `lane`. Does not allocate.
    pub fn load(&mut self, lane: usize, q: &[f64], v: &[f64], health: &[f64]) {
        for i in 0..self.px.len() {
            self.px[i].0[lane] = q[3 * i];
            self.py[i].0[lane] = q[3 * i + 1];
            self.th[i].0[lane] = q[3 * i + 2];
            self.vx[i].0[lane] = v[3 * i];
            self.vy[i].0[lane] = v[3 * i + 1];
            self.om[i].0[lane] = v[3 * i + 2];
        }
        for (k, h) in self.health.iter_mut().enumerate() {
            h.0[lane] = health.get(k).copied().unwrap_or(1.0);
        }
    }

    /// Copies `lane`'s state out into `q` and `v`. Does not allocate.
    pub fn store(&self, lane: usize, q: &mut [f64], v: &mut [f64]) {
        for i in 0..self.px.len() {
            q[3 * i] = self.px[i].0[lane];
            q[3 * i + 1] = self.py[i].0[lane];
            q[3 * i + 2] = self.th[i].0[lane];
            v[3 * i] = self.vx[i].0[lane];
            v[3 * i + 1] = self.vy[i].0[lane];
            v[3 * i + 2] = self.om[i].0[lane];
        }
    }

    /// Advances every lane from `t` to `t + dt`, as [`Stepper::step`] does one state. Does not
    /// allocate.
    pub fn step(&mut self, model: &Model, gait: &Gait, t: f64) {
        self.counters.steps += 1;
        self.law.prepare(gait);
        pulp::Arch::new().dispatch(StepOp {
            stepper: self,
            model,
            gait,
            t,
        });
    }

    /// Accelerations of every lane's state at time `t`, as [`Stepper::accelerations`] gives
    /// them one state at a time (to the bit); read them with [`BatchStepper::acceleration`].
    /// Does not allocate.
    pub fn accelerations(&mut self, model: &Model, gait: &Gait, t: f64) {
        self.law.prepare(gait);
        pulp::Arch::new().dispatch(AccelOp {
            stepper: self,
            model,
            gait,
            t,
        });
    }

    /// `lane`'s generalized accelerations from the last [`BatchStepper::accelerations`] or
    /// [`BatchStepper::step`] into `out` (`n_dof`). Units: m/s², m/s², rad/s² per node.
    pub fn acceleration(&self, lane: usize, out: &mut [f64]) {
        for i in 0..self.ax.len() {
            out[3 * i] = self.ax[i].0[lane];
            out[3 * i + 1] = self.ay[i].0[lane];
            out[3 * i + 2] = self.at[i].0[lane];
        }
    }

    #[inline(always)]
    fn step_lanes(&mut self, model: &Model, gait: &Gait, t: f64) {
        self.accel(model, gait, t);
        let h = V::splat(self.h);
        let hh = V::splat(0.5 * self.h);
        let nn = self.px.len();
        for j in 0..self.n_sub {
            let t1 = t + (j + 1) as f64 * self.h;
            for i in 0..nn {
                self.vx[i] += hh * self.ax[i];
                self.px[i] += h * self.vx[i];
                self.vy[i] += hh * self.ay[i];
                self.py[i] += h * self.vy[i];
                self.om[i] += hh * self.at[i];
                self.th[i] += h * self.om[i];
            }
            self.accel(model, gait, t1);
            for i in 0..nn {
                self.vx[i] += hh * self.ax[i];
                self.vy[i] += hh * self.ay[i];
                self.om[i] += hh * self.at[i];
            }
        }
    }

    /// Accelerations at the lanes' state and time `t`: `Workspace::accel` per lane.
    #[inline(always)]
    fn accel(&mut self, m: &Model, gait: &Gait, t: f64) {
        self.counters.force_evals += 1;
        self.law.torques_into(gait, t, &self.ones, &mut self.tau);
        for (k, u) in self.u.iter_mut().enumerate() {
            *u = self.health[k] * V::splat(self.tau[k]);
        }
        self.loads(m);
        self.solve(m);
    }

    /// `Workspace::loads` with `hydro`, all nodes free.
    #[inline(always)]
    fn loads(&mut self, m: &Model) {
        let s = V::splat;
        let ne = m.el_l0.len();
        let nn = ne + 1;
        let (px, py, th) = (&self.px[..nn], &self.py[..nn], &self.th[..nn]);
        let (vx, vy, om) = (&self.vx[..nn], &self.vy[..nn], &self.om[..nn]);
        let (sn, cs) = (&mut self.sn[..nn], &mut self.cs[..nn]);
        let (fx, fy, fm) = (&mut self.fx[..nn], &mut self.fy[..nn], &mut self.fm[..nn]);
        fx.fill(V::ZERO);
        fy.fill(V::ZERO);
        fm.fill(V::ZERO);
        let kv = m.damping;
        let do_el_hydro = m.el_hydro;
        for e in 0..ne {
            let (a, b) = (e, e + 1);
            let dx = px[b] - px[a];
            let dy = py[b] - py[a];
            let l = (dx * dx + dy * dy).sqrt();
            let inv_l = s(1.0) / l;
            let c = dx * inv_l;
            let sv = dy * inv_l;
            let (mut beta, libm) = lanes::atan2(dy, dx);
            let (mut ta, wa) = lanes::wrap(th[a] - beta);
            let (mut tb, wb) = lanes::wrap(th[b] - beta);
            let slow = libm.or(wa).or(wb);
            if slow.any() {
                for lane in 0..LANES {
                    if slow.0[lane] {
                        beta.0[lane] = atan2_fast(dy.0[lane], dx.0[lane]);
                        ta.0[lane] = wrap_fast(th[a].0[lane] - beta.0[lane]);
                        tb.0[lane] = wrap_fast(th[b].0[lane] - beta.0[lane]);
                        self.counters.scalar_fixups += 1;
                    }
                }
            }
            let u = l - s(m.el_l0[e]);
            let k2 = s(m.el_k2[e]);
            let dvx = vx[b] - vx[a];
            let dvy = vy[b] - vy[a];
            let (ud, tad, tbd) = if kv > 0.0 {
                let kv = s(kv);
                let bdot = (c * dvy - sv * dvx) * inv_l;
                (
                    kv * (c * dvx + sv * dvy),
                    kv * (om[a] - bdot),
                    kv * (om[b] - bdot),
                )
            } else {
                (V::ZERO, V::ZERO, V::ZERO)
            };
            let n = s(m.el_ea_l0[e]) * (u + ud);
            let (ta_e, tb_e) = (ta + tad, tb + tbd);
            let ma = k2 * (s(2.0) * ta_e + tb_e);
            let mb = k2 * (ta_e + s(2.0) * tb_e);
            let sh = (ma + mb) * inv_l;
            let fxb = c * n + sv * sh;
            let fyb = sv * n - c * sh;
            fx[a] += fxb;
            fy[a] += fyb;
            fm[a] -= ma;
            fx[b] -= fxb;
            fy[b] -= fyb;
            fm[b] -= mb;
            set_normal(&mut sn[a], &mut cs[a], c, sv, ta, &mut self.counters);
            if b == ne {
                set_normal(&mut sn[b], &mut cs[b], c, sv, tb, &mut self.counters);
            }
            if do_el_hydro {
                let cd = s(-m.el_cd[e]);
                let cf = s(-m.el_cf[e]);
                let bdot = (c * dvy - sv * dvx) * inv_l;
                let slb = s(m.el_slice[e]) * bdot;
                let (mut fax, mut fay, mut fbx, mut fby) = (V::ZERO, V::ZERO, V::ZERO, V::ZERO);
                for xi in GAUSS {
                    let vgx = vx[a] + s(xi) * dvx;
                    let vgy = vy[a] + s(xi) * dvy;
                    let vt = vgx * c + vgy * sv;
                    let vn = vgy * c - vgx * sv;
                    let ft = cf * vt.abs() * vt + slb * vn;
                    let fnn = cd * vn.abs() * vn + slb * vt;
                    let gx = ft * c - fnn * sv;
                    let gy = ft * sv + fnn * c;
                    fax += s(1.0 - xi) * gx;
                    fay += s(1.0 - xi) * gy;
                    fbx += s(xi) * gx;
                    fby += s(xi) * gy;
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
        if m.tail_ma > 0.0 {
            let nt = ne;
            let (sv, c) = (sn[nt], cs[nt]);
            let (tx, ty) = (-c, -sv);
            let (nx, ny) = (-sv, c);
            let (vxt, vyt) = (vx[nt], vy[nt]);
            let ut = vxt * tx + vyt * ty;
            let wt = vxt * nx + vyt * ny;
            let ma = s(m.tail_ma);
            fx[nt] += ma * (s(0.5) * wt * wt * tx - ut * wt * nx);
            fy[nt] += ma * (s(0.5) * wt * wt * ty - ut * wt * ny);
        }
    }

    /// `Workspace::solve` with the added mass, all nodes free.
    #[inline(always)]
    fn solve(&mut self, m: &Model) {
        let s = V::splat;
        let nn = self.px.len();
        for i in 0..nn {
            let (fx, fy) = (self.fx[i], self.fy[i]);
            let (sn, cs) = (self.sn[i], self.cs[i]);
            let k = s(m.node_ma_ratio[i]) * (cs * fy - sn * fx);
            let inv_m = s(m.node_inv_m[i]);
            self.ax[i] = (fx + k * sn) * inv_m;
            self.ay[i] = (fy - k * cs) * inv_m;
            self.at[i] = self.fm[i] * s(m.node_inv_j[i]);
        }
        for (k, node) in [0, nn - 1].into_iter().enumerate() {
            let se = m.end_s[k];
            if se == 0.0 {
                continue;
            }
            let sv = s(se);
            let (sn, cs) = (self.sn[node], self.cs[node]);
            let (nx, ny) = (-sn, cs);
            let mn = s(m.node_m[node] + m.node_ma[node]);
            let f_n = self.fx[node] * nx + self.fy[node] * ny;
            let alpha = (self.fm[node] - sv * f_n / mn) / (s(m.node_j[node]) - sv * sv / mn);
            let w = self.om[node];
            let kt = sv * w * w * s(m.node_inv_m[node]);
            let kn = sv * alpha / mn;
            self.ax[node] += kt * cs - kn * nx;
            self.ay[node] += kt * sn - kn * ny;
            self.at[node] = alpha;
        }
    }
}

/// [`BatchStepper::step`] as a `pulp` operation: `with_simd` is inlined into a function compiled
/// for the instruction set `pulp` found, and everything it calls is `#[inline(always)]`, so the
/// lane loops are compiled for it too.
struct StepOp<'a> {
    stepper: &'a mut BatchStepper,
    model: &'a Model,
    gait: &'a Gait,
    t: f64,
}

impl pulp::WithSimd for StepOp<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.stepper.step_lanes(self.model, self.gait, self.t);
    }
}

/// [`BatchStepper::accelerations`] as a `pulp` operation (see [`StepOp`]).
struct AccelOp<'a> {
    stepper: &'a mut BatchStepper,
    model: &'a Model,
    gait: &'a Gait,
    t: f64,
}

impl pulp::WithSimd for AccelOp<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.stepper.accel(self.model, self.gait, self.t);
    }
}

/// A free node's sin and cos from its element's chord frame, `theta = beta + theta_bar`.
#[inline(always)]
fn set_normal(sn: &mut V, cs: &mut V, c: V, s: V, tbar: V, counters: &mut BatchCounters) {
    let (mut st, mut ct, out) = lanes::sincos_small(tbar);
    if out.any() {
        fix_sincos(&mut st, &mut ct, tbar, out, counters);
    }
    *sn = s * ct + c * st;
    *cs = c * ct - s * st;
}

#[cold]
fn fix_sincos(st: &mut V, ct: &mut V, tbar: V, out: Mask, counters: &mut BatchCounters) {
    for lane in 0..LANES {
        if out.0[lane] {
            let (s1, c1) = sincos_small(tbar.0[lane]);
            st.0[lane] = s1;
            ct.0[lane] = c1;
            counters.scalar_fixups += 1;
        }
    }
}
