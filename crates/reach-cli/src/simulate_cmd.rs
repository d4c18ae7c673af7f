//! `reach simulate`: a scenario run, its outputs checked and written as one set.

use std::path::PathBuf;

use anyhow::Context;

use reach_cli::progress::Progress;
use reach_cli::report::{self, Outputs};
use reach_cli::run::{self, RunOptions};
use reach_cli::terminal::Shown;

use crate::{
    Failure, bad_input, check_out_dir, check_run_files, distinct_files, load_scenario, runtime,
};

pub(crate) fn simulate(
    config: Option<PathBuf>,
    out: PathBuf,
    // `svg` from --plot and `timing` from --timing; the rest comes from the scenario.
    asked: Outputs,
    truth_only: bool,
    duration: Option<f64>,
    seed: Option<u64>,
    quiet: bool,
) -> Result<(), Failure> {
    check_out_dir(&out)?;
    let run_files = report::RUN_FILES.map(|name| out.join(name));
    check_run_files(&out, &run_files)?;
    let outputs: Vec<(&str, Option<&std::path::Path>)> = run_files
        .iter()
        .map(|p| ("the output", Some(p.as_path())))
        .collect();
    distinct_files(&[("--config", config.as_deref())], &outputs)?;
    let mut sc = load_scenario(&config)?;
    if let Some(d) = duration {
        if let Some(e) = reach_cli::scenario::duration_override_problem(&sc, d) {
            return Err(bad_input(anyhow::anyhow!(e)));
        }
        sc.duration = d;
    }
    if let Some(s) = seed {
        sc.seed = s;
    }
    if !truth_only && let Some(w) = sc.imu_resolution_warning() {
        eprintln!("{w}");
    }
    // An event after the run's end never happens; say so rather than rate a run that never saw
    // its failure (with or without --quiet: it changes what the run means).
    for w in sc.late_health_warnings() {
        eprintln!("{w}");
    }
    if let Some(w) = sc.duration_steps_warning() {
        eprintln!("{w}");
    }
    let bar = Progress::new(
        if truth_only {
            "simulating"
        } else {
            "filtering"
        },
        "steps",
        sc.n_steps() as u64,
        !quiet,
    );
    let tick = |k: u64| bar.set(k);
    let opts = RunOptions {
        truth_only,
        progress: Some(&tick),
    };
    let rec = run::run(&sc, &opts)
        .with_context(|| format!("running scenario {}", sc.source))
        .map_err(runtime)?;
    bar.finish();
    let outputs = Outputs {
        timing: asked.timing,
        ..Outputs::from_scenario(&sc, asked.svg)
    };
    report::write_all(&out, &sc, &rec, outputs, serde_json::json!({}), None)
        .with_context(|| format!("writing outputs to {}", out.display()))
        .map_err(runtime)?;
    for w in report::filter_warnings(&sc.source, rec.counters.as_ref()) {
        eprintln!("{w}");
    }
    // A sensor that never sampled (`rate = 1e-300`: one sample per 1e300 s) ran silently in
    // the sweep of 2026-12-24; with or without --quiet, as the event warning above.
    if let Some(w) = report::unsampled_warning(&sc, &rec) {
        eprintln!("{w}");
    }
    if !quiet {
        match &rec.metrics {
            Some(m) => {
                let rise = m
                    .rise_time_s
                    .map_or("never".to_string(), |r| format!("{r:.2} s"));
                eprintln!(
                    "{}: rating {}, rise time {}, RMS {:.4}, consistency {:.0} %, {:.0}x real time -> {}",
                    Shown(&sc.name),
                    m.rating,
                    rise,
                    m.rms,
                    100.0 * m.consistency_fraction,
                    m.rtf,
                    Shown(&out.display().to_string())
                );
                let truth: Vec<f64> = m.actuators.iter().map(|a| a.true_health_final).collect();
                for l in reach_cli::report::final_health_lines(
                    rec.estimate.last(),
                    Some(("true", &truth)),
                ) {
                    eprintln!("{l}");
                }
            }
            None => eprintln!(
                "{}: simulated {} s ({} sub-steps per step) in {:.3} s -> {}",
                Shown(&sc.name),
                sc.duration,
                rec.truth_substeps,
                rec.wall_time.as_secs_f64(),
                Shown(&out.display().to_string())
            ),
        }
    }
    Ok(())
}
