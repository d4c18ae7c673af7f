//! Shared test models and a reference Kalman filter.
#![allow(dead_code)]

use faer::Mat;
use reach_filter::{Covariance, FnMeasurement, FnProcess, MeasurementModel, ProcessModel};

/// Dense row-major helpers for the reference filter (independent of the crate's algebra).
pub type M = Vec<Vec<f64>>;

pub fn zeros(r: usize, c: usize) -> M {
    vec![vec![0.0; c]; r]
}
pub fn mul(a: &M, b: &M) -> M {
    let (r, k, c) = (a.len(), b.len(), b[0].len());
    let mut o = zeros(r, c);
    for i in 0..r {
        for j in 0..c {
            let mut s = 0.0;
            for l in 0..k {
                s += a[i][l] * b[l][j];
            }
            o[i][j] = s;
        }
    }
    o
}
pub fn tr(a: &M) -> M {
    let mut o = zeros(a[0].len(), a.len());
    for i in 0..a.len() {
        for j in 0..a[0].len() {
            o[j][i] = a[i][j];
        }
    }
    o
}
pub fn add(a: &M, b: &M, s: f64) -> M {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p + s * q).collect())
        .collect()
}
/// Gauss-Jordan inverse with partial pivoting (small matrices only).
pub fn inv(a: &M) -> M {
    let n = a.len();
    let mut m: M = a
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut row = r.clone();
            row.extend((0..n).map(|j| if i == j { 1.0 } else { 0.0 }));
            row
        })
        .collect();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&x, &y| m[x][c].abs().partial_cmp(&m[y][c].abs()).unwrap())
            .unwrap();
        m.swap(c, p);
        let d = m[c][c];
        for v in m[c].iter_mut() {
            *v /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[r][c];
                let rowc = m[c].clone();
                for (v, w) in m[r].iter_mut().zip(rowc) {
                    *v -= f * w;
                }
            }
        }
    }
    m.into_iter().map(|r| r[n..].to_vec()).collect()
}
pub fn to_m(c: &Covariance) -> M {
    let n = c.dim();
    (0..n)
        .map(|i| (0..n).map(|j| c.get(i, j)).collect())
        .collect()
}
pub fn mat_to_m(p: faer::MatRef<'_, f64>) -> M {
    (0..p.nrows())
        .map(|i| (0..p.ncols()).map(|j| p[(i, j)]).collect())
        .collect()
}

/// Linear model x' = F x, z = H x.
pub struct Linear {
    pub f: M,
    pub h: M,
}
impl ProcessModel for Linear {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        self.f.len()
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, _dt: f64, out: &mut [f64]) {
        for (i, row) in self.f.iter().enumerate() {
            out[i] = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
    }
}
impl MeasurementModel for Linear {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        self.h.len()
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        for (i, row) in self.h.iter().enumerate() {
            out[i] = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
    }
}

/// Reference Kalman filter with missing rows.
pub struct Kf {
    pub x: Vec<f64>,
    pub p: M,
}
impl Kf {
    pub fn predict(&mut self, f: &M, q: &M) {
        let x: Vec<f64> = f
            .iter()
            .map(|r| r.iter().zip(&self.x).map(|(a, b)| a * b).sum())
            .collect();
        self.x = x;
        self.p = add(&mul(&mul(f, &self.p), &tr(f)), q, 1.0);
    }
    pub fn update(&mut self, h: &M, r: &M, z: &[f64], present: &[bool]) -> f64 {
        let rows: Vec<usize> = (0..h.len()).filter(|&i| present[i]).collect();
        if rows.is_empty() {
            return 0.0;
        }
        let hs: M = rows.iter().map(|&i| h[i].clone()).collect();
        let rs: M = rows
            .iter()
            .map(|&i| rows.iter().map(|&j| r[i][j]).collect())
            .collect();
        let zhat: Vec<f64> = hs
            .iter()
            .map(|r| r.iter().zip(&self.x).map(|(a, b)| a * b).sum())
            .collect();
        let v: Vec<f64> = rows.iter().zip(&zhat).map(|(&i, zh)| z[i] - zh).collect();
        let s = add(&mul(&mul(&hs, &self.p), &tr(&hs)), &rs, 1.0);
        let si = inv(&s);
        let k = mul(&mul(&self.p, &tr(&hs)), &si);
        for i in 0..self.x.len() {
            self.x[i] += k[i].iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        }
        self.p = add(&self.p, &mul(&mul(&k, &s), &tr(&k)), -1.0);
        let mut nis = 0.0;
        for a in 0..v.len() {
            for b in 0..v.len() {
                nis += v[a] * si[a][b] * v[b];
            }
        }
        nis
    }
}

/// Constant-velocity target in 2-D (`[px, py, vx, vy]`) seen from the origin by range and
/// bearing.
pub struct RangeBearing {
    pub dt: f64,
}
impl ProcessModel for RangeBearing {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        4
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        out[0] = x[0] + dt * x[2];
        out[1] = x[1] + dt * x[3];
        out[2] = x[2];
        out[3] = x[3];
    }
}
impl MeasurementModel for RangeBearing {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        out[0] = (x[0] * x[0] + x[1] * x[1]).sqrt();
        out[1] = x[1].atan2(x[0]);
    }
}
/// Discrete white-noise-acceleration Q for the CV model with spectral density `s`.
pub fn cv_q(dt: f64, s: f64) -> Mat<f64> {
    let a = s * dt.powi(3) / 3.0;
    let b = s * dt.powi(2) / 2.0;
    let c = s * dt;
    let mut q = Mat::zeros(4, 4);
    for k in 0..2 {
        q[(k, k)] = a;
        q[(k, k + 2)] = b;
        q[(k + 2, k)] = b;
        q[(k + 2, k + 2)] = c;
    }
    q
}

/// A chain of `n` coupled nonlinear states (cheap, non-trivial `f` and `h`), used for the
/// parallel, allocation and benchmark tests.
pub struct Chain {
    pub n: usize,
    pub m: usize,
}
impl ProcessModel for Chain {
    type Workspace = Vec<f64>;
    fn state_dim(&self) -> usize {
        self.n
    }
    fn workspace(&self) -> Vec<f64> {
        vec![0.0; self.n]
    }
    fn f(&self, ws: &mut Vec<f64>, x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            ws[i] = x[(i + 1) % n];
        }
        for i in 0..n {
            out[i] = x[i] + dt * (0.3 * ws[i].sin() - 0.1 * x[i]);
        }
    }
}
impl MeasurementModel for Chain {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        self.m
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        let n = self.n;
        for j in 0..self.m {
            let i = (j * 7) % n;
            out[j] = x[i] + 0.1 * x[(i + 1) % n] * x[(i + 1) % n];
        }
    }
}

/// Range and bearing from the origin, with the bearing treated as an angle when `hooks` is
/// set (residual wrapped into `[-pi, pi)`, circular mean) and by plain arithmetic otherwise.
pub struct Radar {
    pub hooks: bool,
}
impl MeasurementModel for Radar {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        out[0] = x[0].hypot(x[1]);
        out[1] = x[1].atan2(x[0]);
    }
    fn measurement_residual(&self, rows: &[usize], a: &[f64], b: &[f64], out: &mut [f64]) {
        for (k, &row) in rows.iter().enumerate() {
            out[k] = a[k] - b[k];
            if self.hooks && row == 1 {
                out[k] = reach_filter::wrap_angle(out[k]);
            }
        }
    }
    fn measurement_mean(
        &self,
        rows: &[usize],
        points: &[f64],
        w: &reach_filter::Weights,
        out: &mut [f64],
    ) {
        let d = rows.len();
        reach_filter::weighted_mean(points, d, w, out);
        for (k, &row) in rows.iter().enumerate() {
            if self.hooks && row == 1 {
                out[k] = reach_filter::circular_mean(points, d, k, w);
            }
        }
    }
}

/// [`RangeBearing`]'s constant-velocity process as a closure model.
#[allow(clippy::type_complexity)] // a closure's type cannot be named
pub fn fn_cv() -> FnProcess<impl Fn(&[f64], f64, f64, &mut [f64]) + Sync> {
    FnProcess::new(4, |x, _t, dt, out| {
        out[0] = x[0] + dt * x[2];
        out[1] = x[1] + dt * x[3];
        out[2] = x[2];
        out[3] = x[3];
    })
}

/// [`Radar`]'s range and bearing as a closure model, with no angle row declared (give
/// `.angles(&[1])` for the equivalent of `Radar { hooks: true }`).
#[allow(clippy::type_complexity)] // a closure's type cannot be named
pub fn fn_radar() -> FnMeasurement<impl Fn(&[f64], f64, &mut [f64]) + Sync> {
    FnMeasurement::new(2, |x, _t, out| {
        out[0] = x[0].hypot(x[1]);
        out[1] = x[1].atan2(x[0]);
    })
}
