//! `reach observability`: placements ranked by the Cramér–Rao bound on health.

use std::path::PathBuf;

use anyhow::Context;

use reach_cli::progress::Progress;

use crate::args::PlacementSensor;
use crate::{
    Failure, bad_input, check_out_dir, check_run_files, load_scenario, runtime, to_stdout,
};

/// `S14,S245` -> [[1, 4], [2, 4, 5]]; `all` -> [] (every placement). Each actuator must be
/// one of the fish's `n_actuators`.
pub(crate) fn parse_placements(s: &str, n_actuators: usize) -> Result<Vec<Vec<usize>>, Failure> {
    if s.trim() == "all" {
        return Ok(Vec::new());
    }
    let placements: Vec<Vec<usize>> = s
        .split(',')
        .map(|p| {
            let p = p.trim();
            let digits = p.strip_prefix('S').unwrap_or(p);
            // `S1.2.13`, as a fish of 10 or more actuators labels them (`study::placement_label`).
            // On such a fish a label without dots is one actuator (the table's `S12` is A12
            // alone): read digit by digit, `S12` ran A1 and A2, the placement labelled `S1.2`.
            let dotted = digits.contains('.');
            let large = n_actuators >= 10;
            let numbers: Vec<&str> = if dotted || large {
                digits.split('.').collect()
            } else {
                digits.matches(|_| true).collect()
            };
            if numbers.is_empty()
                || numbers
                    .iter()
                    .any(|d| d.is_empty() || !d.chars().all(|c| c.is_ascii_digit()))
            {
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} is not a placement like S245 (actuator digits) or S1.2.13"
                )));
            }
            let Ok(acts) = numbers
                .iter()
                .map(|d| d.parse::<usize>())
                .collect::<Result<Vec<usize>, _>>()
            else {
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} names an actuator beyond any fish"
                )));
            };
            if let Some(a) = acts.iter().find(|&&a| a == 0 || a > n_actuators) {
                let hint = if large && !dotted && digits.len() > 1 {
                    " (on a fish of 10 or more actuators the numbers are separated, as the \
                     table labels them: S1.2.13; run together they are one actuator)"
                } else {
                    ""
                };
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} names A{a}, not one of this fish's actuators A1..A{n_actuators}{hint}"
                )));
            }
            // One sensor per actuator, as a scenario's `actuators` list is checked: S11 would
            // count one sensor's information twice.
            if let Some(a) = acts
                .iter()
                .enumerate()
                .find_map(|(i, a)| acts[..i].contains(a).then_some(a))
            {
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} lists A{a} twice (one sensor per actuator)"
                )));
            }
            Ok(acts)
        })
        .collect::<Result<_, _>>()?;
    let sorted: Vec<Vec<usize>> = placements
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q.sort_unstable();
            q
        })
        .collect();
    for (j, q) in sorted.iter().enumerate() {
        if sorted[..j].contains(q) {
            return Err(bad_input(anyhow::anyhow!(
                "--placements: {} is given twice",
                reach_cli::study::placement_label(q, n_actuators)
            )));
        }
    }
    Ok(placements)
}

/// `--health 1,0,1,1,1`: one number per actuator (its range is checked by the library, which
/// names the actuator).
pub(crate) fn parse_health(s: &str, n_actuators: usize) -> Result<Vec<f64>, Failure> {
    let values: Vec<f64> = s
        .split(',')
        .enumerate()
        .map(|(i, v)| {
            v.trim().parse::<f64>().map_err(|_| {
                bad_input(anyhow::anyhow!(
                    "--health: value {} ({:?}) is not a number",
                    i + 1,
                    v.trim()
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    if values.len() != n_actuators {
        return Err(bad_input(anyhow::anyhow!(
            "--health: {} values for a fish of {n_actuators} actuators",
            values.len()
        )));
    }
    Ok(values)
}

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
        placements: parse_placements(placements, sc.n_actuators())?,
        duration,
        skip_s,
        delta,
        health: health
            .map(|h| parse_health(h, sc.n_actuators()))
            .transpose()?,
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
