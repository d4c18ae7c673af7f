//! `reach tune`: the noise search and its scenario and report outputs.

use std::path::PathBuf;

use anyhow::Context;

use reach_cli::progress::Progress;

use crate::{Failure, bad_input, load_scenario, runtime, to_stdout};

pub(crate) fn tune_cmd(
    config: Option<PathBuf>,
    derive: bool,
    blocks: bool,
    tune_r: bool,
    iterations: usize,
    target: Option<f64>,
    out: Option<PathBuf>,
    report_path: Option<PathBuf>,
) -> Result<(), Failure> {
    use reach_cli::tune::{self, TunePoint, format_percent, format_scale};
    if iterations == 0 && !derive {
        return Err(bad_input(anyhow::anyhow!(
            "--iterations: must be at least 1 (0 only with --derive), got 0"
        )));
    }
    if iterations > tune::MAX_ITERATIONS {
        return Err(bad_input(anyhow::anyhow!(
            "--iterations: at most {max}, got {iterations}: each step halves the search \
             interval (8 decades of scale; a --blocks sweep halves its step), so after about 58 \
             steps the next point equals the last to a double's precision and every further \
             step only repeats a point already run (default 8)",
            max = tune::MAX_ITERATIONS
        )));
    }
    // A fraction of at least 0 is reached by every run, so `--target 0` made the exit status
    // say nothing while reading like a real threshold.
    if let Some(t) = target
        && !(t > 0.0 && t <= 1.0)
    {
        return Err(bad_input(anyhow::anyhow!(
            "--target: must lie in (0, 1] (a consistent fraction; 0 is reached by any run), got {}",
            reach::error::Num(t)
        )));
    }
    let sc = load_scenario(&config)?;
    if let Some(w) = sc.imu_resolution_warning() {
        eprintln!("{w}");
    }
    let bar = Progress::new(
        "tuning",
        "evaluations",
        tune::evaluations(iterations, tune_r, derive, blocks),
        true,
    );
    let r = tune::tune(
        &sc,
        derive,
        tune_r,
        blocks,
        iterations,
        target,
        Some(&|k| bar.set(k)),
    )
    .map_err(|e| {
        // A run too short to hold the derivation's window, or the NIS window, is the
        // scenario's fault (exit 2).
        let derive_window = matches!(
            e,
            tune::TuneError::Derive(
                reach::noise::NoiseError::EmptyWindow { .. } | reach::noise::NoiseError::Config(_)
            )
        );
        let input = derive_window || matches!(e, tune::TuneError::TooShort { .. });
        let e = anyhow::Error::new(e).context(format!(
            "tuning scenario {}{}",
            sc.source,
            if derive_window {
                " (run.duration: the run must reach past the window)"
            } else {
                ""
            }
        ));
        if input { bad_input(e) } else { runtime(e) }
    })?;
    bar.finish();
    let mut table = String::new();
    let row = |name: &str, p: &TunePoint| {
        format!(
            "{name:<7} Q x {:<10.4e} blocks {:?} R x {:<10.4e} mean NIS/row {:>7.3}  consistent {:>5.1} %  RMS {:.4}  rise {}  {:?}",
            p.q_scale,
            p.q_blocks.map(format_scale),
            p.r_scale,
            p.mean_nis_per_row,
            100.0 * p.consistency_fraction,
            p.rms,
            p.rise_time_s
                .map_or("never".into(), |r| format!("{r:.2} s")),
            p.rating
        ) + "\n"
    };
    table += &row("before", &r.before);
    if let Some(d) = &r.derived {
        let rows: Vec<String> = d.r_model.iter().map(|v| format!("{v:.3e}")).collect();
        table += &(format!(
            "derived over [{}, {}] s ({} samples): Q sds position {:.3e} m, angle {:.3e} rad, \
             rate {:.3e} m/s, angular rate {:.3e} rad/s per step; R model error per row [{}]",
            d.window_s[0],
            d.window_s[1],
            d.samples,
            d.q_position_sd,
            d.q_angle_sd,
            d.q_rate_sd,
            d.q_angular_rate_sd,
            rows.join(", ")
        ) + "\n");
        table += &row("derived", &r.tried[0]);
    }
    table += &row("after", &r.after);
    table += &format!(
        "target consistent fraction {} %\n",
        format_percent(r.target_fraction)
    );
    to_stdout("the tune table", &table)?;
    if let Some(path) = &out {
        let text = tune::tuned_toml(&sc, &r)
            .with_context(|| format!("writing the tuned scenario {}", path.display()))
            .map_err(runtime)?;
        reach_cli::output::write_atomic(path, text.as_bytes()).map_err(runtime)?;
    }
    if let Some(path) = &report_path {
        let text = serde_json::to_string_pretty(&r).expect("serialisable");
        reach_cli::output::write_atomic(path, format!("{text}\n").as_bytes()).map_err(runtime)?;
    }
    if !r.target_reached {
        let kept = match (&out, &report_path) {
            (Some(o), _) => format!("written to {} as the best found", o.display()),
            (None, Some(j)) => format!("reported in {} as the best found", j.display()),
            (None, None) => "give --out to keep the best found".into(),
        };
        return Err(runtime(anyhow::anyhow!(
            "tune: the consistency target {} % was not reached: best {} % at Q x {}, R x {} ({kept})",
            format_percent(r.target_fraction),
            format_percent(r.after.consistency_fraction),
            format_scale(r.after.q_scale),
            format_scale(r.after.r_scale),
        )));
    }
    Ok(())
}
