//! Shared helpers for the physics tests: swim runs and their statistics.
#![allow(dead_code)]

use assrsim::{Gait, Model, State, Stepper};

/// One recorded sample per output step.
#[derive(Debug, Clone)]
pub struct Sample {
    pub t: f64,
    pub com: [f64; 2],
    pub tail: [f64; 2],
    pub head: [f64; 2],
    pub heading: f64,
    pub bends: Vec<f64>,
}

/// The sample of `state` at time `t` (s).
pub fn sample(model: &Model, state: &State, t: f64) -> Sample {
    let mut bends = vec![0.0; model.n_actuators()];
    model.bends(state, &mut bends);
    Sample {
        t,
        com: model.center_of_mass(state),
        tail: model.tail_position(state),
        head: model.head_position(state),
        heading: model.heading(state),
        bends,
    }
}

/// The RMS of `x - reference` over the RMS of `reference`. Units: 1.
pub fn relative_rms(x: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(x.len(), reference.len());
    let (mut d2, mut r2) = (0.0, 0.0);
    for (a, r) in x.iter().zip(reference) {
        d2 += (a - r) * (a - r);
        r2 += r * r;
    }
    assert!(r2 > 0.0, "the reference is all zero");
    (d2 / r2).sqrt()
}

/// Runs `duration` seconds from `state` at time `t0`, with the gait chosen per step.
pub fn run_with(
    model: &Model,
    stepper: &mut Stepper,
    state: &mut State,
    t0: f64,
    duration: f64,
    mut gait_at: impl FnMut(f64) -> Gait,
    health: &[f64],
) -> Vec<Sample> {
    let dt = stepper.dt();
    let n = (duration / dt).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    let mut bends = vec![0.0; model.n_actuators()];
    let rec = |st: &State, t: f64, bends: &mut Vec<f64>| {
        model.bends(st, bends);
        Sample {
            t,
            com: model.center_of_mass(st),
            tail: model.tail_position(st),
            head: model.head_position(st),
            heading: model.heading(st),
            bends: bends.clone(),
        }
    };
    out.push(rec(state, t0, &mut bends));
    let mut gait = gait_at(t0);
    for k in 0..n {
        let t = t0 + k as f64 * dt;
        if k > 0 {
            gait = gait_at(t);
        }
        stepper.step(model, &gait, health, state, t);
        assert!(
            state.q.iter().chain(state.v.iter()).all(|x| x.is_finite()),
            "state became non-finite at t = {t}"
        );
        out.push(rec(state, t + dt, &mut bends));
    }
    out
}

/// Runs a fixed gait from rest.
pub fn swim(
    model: &Model,
    gait: &Gait,
    health: &[f64],
    duration: f64,
    substeps: Option<usize>,
) -> Vec<Sample> {
    let mut stepper = match substeps {
        Some(n) => Stepper::with_substeps(model, 0.01, n),
        None => Stepper::new(model, 0.01),
    };
    let mut state = model.initial_state();
    run_with(
        model,
        &mut stepper,
        &mut state,
        0.0,
        duration,
        |_| gait.clone(),
        health,
    )
}

/// Statistics over the samples with t >= t_from.
#[derive(Debug, Clone)]
pub struct Stats {
    /// Mean COM speed (displacement / time). m/s.
    pub speed: f64,
    /// Direction of the COM displacement (rad, 0 = +x).
    pub direction: f64,
    /// Signed COM velocity along +x. m/s.
    pub ux: f64,
    /// Tail peak-to-peak lateral excursion relative to the COM, perpendicular to the motion. m.
    pub tail_app: f64,
    /// Half peak-to-peak bend per actuator. rad.
    pub bend_amp: Vec<f64>,
}

pub fn stats(samples: &[Sample], t_from: f64) -> Stats {
    let w: Vec<&Sample> = samples.iter().filter(|s| s.t >= t_from - 1e-9).collect();
    let (a, b) = (w[0], w[w.len() - 1]);
    let dx = b.com[0] - a.com[0];
    let dy = b.com[1] - a.com[1];
    let dt = b.t - a.t;
    let dist = dx.hypot(dy);
    let (ex, ey) = if dist > 0.0 {
        (dx / dist, dy / dist)
    } else {
        (1.0, 0.0)
    };
    let lat: Vec<f64> = w
        .iter()
        .map(|s| ex * (s.tail[1] - s.com[1]) - ey * (s.tail[0] - s.com[0]))
        .collect();
    let tail_app =
        lat.iter().cloned().fold(f64::MIN, f64::max) - lat.iter().cloned().fold(f64::MAX, f64::min);
    let n = w[0].bends.len();
    let bend_amp = (0..n)
        .map(|k| {
            let mx = w.iter().map(|s| s.bends[k]).fold(f64::MIN, f64::max);
            let mn = w.iter().map(|s| s.bends[k]).fold(f64::MAX, f64::min);
            0.5 * (mx - mn)
        })
        .collect();
    Stats {
        speed: dist / dt,
        direction: dy.atan2(dx),
        ux: dx / dt,
        tail_app,
        bend_amp,
    }
}

/// Unwrapped turning angle of the per-period COM displacement from period `from` to the end,
/// and the COM path length over that time.
pub fn turn(samples: &[Sample], from: f64, period: f64) -> (f64, f64) {
    let mut dirs = Vec::new();
    let mut path = 0.0;
    let t_end = samples.last().unwrap().t;
    let at = |t: f64| {
        samples
            .iter()
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
            .unwrap()
    };
    let mut t = from;
    while t + period <= t_end + 1e-9 {
        let a = at(t);
        let b = at(t + period);
        let d = [b.com[0] - a.com[0], b.com[1] - a.com[1]];
        path += d[0].hypot(d[1]);
        dirs.push(d[1].atan2(d[0]));
        t += period;
    }
    let mut total = 0.0;
    for k in 1..dirs.len() {
        total += assrsim::wrap_angle(dirs[k] - dirs[k - 1]);
    }
    (total, path)
}
