//! The run's scoring read back by an independent implementation: `tests/python/reference_metrics.py`
//! recomputes the windowed NIS test (scipy's chi-square quantiles) and the metrics (rise and
//! settling time, RMS, rating, consistency fraction) from `estimate.csv` and `truth.csv`, from the
//! definitions in `docs/design/estimator.md` and `docs/design/experiment.md`, and compares them
//! with what `reach simulate` wrote. The scenarios differ from the fixtures in seed, sensors,
//! window and alpha, gait ramp and failure shape, so no setting here was tuned on them.

use std::path::Path;
use std::process::Command;

use crate::cli::{reach, run_ok, scratch};

/// Simulate `toml` and check its outputs with the reference (`ramp_s`, `window`, `alpha` as the
/// scenario sets them).
fn check(name: &str, toml: &str, ramp_s: f64, window: usize, alpha: f64) -> String {
    let dir = scratch(&format!("refmetrics-{name}"));
    let cfg = dir.join("s.toml");
    std::fs::write(&cfg, toml).unwrap();
    let out = dir.join("out");
    run_ok(
        reach()
            .args(["simulate", "--quiet", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(&out),
    );
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/reference_metrics.py");
    let o = Command::new("python3")
        .arg(&script)
        .arg(&out)
        .args([ramp_s.to_string(), window.to_string(), alpha.to_string()])
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 (CI installs numpy and scipy): {e}"));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{name}: the reference disagrees:\n{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    text
}

/// The default's bend sensors on a new seed, shortened: A1's failure found, as the reference
/// finds it.
#[test]
fn the_default_scores_as_the_reference_scores_it() {
    let text = check(
        "default",
        "[run]\nduration = 4.0\nseed = 21\n",
        0.5,
        50,
        0.05,
    );
    assert!(text.contains("rating excellent"), "{text}");
}

/// Two IMUs, a window of 30 at alpha 0.1, and a partial failure ramped over half a second.
#[test]
fn an_imu_run_with_another_window_and_a_ramped_failure_scores_as_the_reference() {
    let toml = "[run]\nduration = 4.0\nseed = 22\n\
                [consistency]\nwindow = 30\nalpha = 0.1\n\
                [[sensors]]\nkind = \"imu\"\nactuators = [1, 4]\n\
                [[health]]\nactuator = 3\ntime = 1.5\nvalue = 0.4\nramp_s = 0.5\n";
    check("imu", toml, 0.5, 30, 0.1);
}

/// A GPS on the head with no failure (rated on its RMS alone), and bend sensors on A2 and A4
/// with a gait ramp longer than the time of the failure (the metrics count from the ramp's end).
#[test]
fn a_constant_gps_robot_and_a_failure_during_the_ramp_score_as_the_reference() {
    check(
        "gps",
        "health = []\n[run]\nduration = 3.0\nseed = 23\n[[sensors]]\nkind = \"gps\"\n",
        0.5,
        50,
        0.05,
    );
    check(
        "ramp",
        "[run]\nduration = 4.0\nseed = 24\n[gait]\nramp_s = 1.0\n\
         [[sensors]]\nkind = \"bend\"\nactuators = [2, 4]\n\
         [[health]]\nactuator = 2\ntime = 0.5\nvalue = 0.0\n",
        1.0,
        50,
        0.05,
    );
}
