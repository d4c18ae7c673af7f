//! `reach observability`: placements ranked by the Cramér–Rao bound on health.

use std::path::PathBuf;

use anyhow::Context;

use reach_cli::progress::Progress;

use crate::args::PlacementSensor;
use crate::{
    Failure, bad_input, check_out_dir, check_run_files, load_scenario, runtime, to_stdout,
};

pub(crate) fn observability_cmd(
    config: Option<PathBuf>,
    sensor: Option<PlacementSensor>,
    placements: &str,
    duration: Option<f64>,
    skip_s: f64,
    delta: f64,
    health: Option<&str>,
    out: Option<PathBuf>,
) -> Result<(), Failure> {
    use reach_cli::observability::{self, ObservabilityOptions};
    if let Some(dir) = &out {
        check_out_dir(dir)?;
        check_run_files(dir, &observability::FILES.map(|f| dir.join(f)))?;
    }
    let sc = load_scenario(&config)?;
    if let Some(d) = duration {
        if let Some(e) = reach_cli::scenario::duration_override_problem(&sc, d) {
            return Err(bad_input(anyhow::anyhow!(e)));
        }
    }
    let kinds = match sensor {
        None => vec![assrsim::SensorKind::Imu, assrsim::SensorKind::Bend],
        Some(PlacementSensor::Imu) => vec![assrsim::SensorKind::Imu],
        Some(PlacementSensor::Bend) => vec![assrsim::SensorKind::Bend],
    };
    let opts = ObservabilityOptions {
        kinds,
        placements: observability::parse_placements(placements, sc.n_actuators())
            .map_err(|e| bad_input(anyhow::anyhow!("--placements: {e}")))?,
        duration,
        skip_s,
        delta,
        health: health
            .map(|h| observability::parse_health(h, sc.n_actuators()))
            .transpose()
            .map_err(|e| bad_input(anyhow::anyhow!("--health: {e}")))?,
    };
    let bar = Progress::new(
        "observability",
        "simulations",
        observability::simulations(&opts, sc.n_actuators()),
        true,
    );
    let rows = observability::analyse(&sc, &opts, Some(&|| bar.inc())).map_err(|e| match e {
        // The library names its settings; here they came from flags, so the flag is named.
        reach::observability::ObservabilityError::Config { field, message } => {
            let flag = match field {
                "skip_s" => "--skip-s",
                "delta" => "--delta",
                "duration" => "--duration (or the scenario's run.duration)",
                "placements" => "--placements",
                "health" => "--health",
                other => other,
            };
            bad_input(anyhow::anyhow!("{flag}: {message}"))
        }
        _ => runtime(e),
    })?;
    bar.finish();
    to_stdout(
        "the ranking",
        &observability::table(&rows, sc.n_actuators()),
    )?;
    if let Some(dir) = out {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(runtime)?;
        observability::write(&dir, &rows, sc.n_actuators())
            .with_context(|| format!("writing into {}", dir.display()))
            .map_err(runtime)?;
    }
    Ok(())
}
