//! `output::plot`: the SVG figures are well-formed, labelled, and survive non-finite input.

use std::fs;
use std::path::{Path, PathBuf};

use reach_cli::output::OutputError;
use reach_cli::output::plot::{bars_svg, health_svg, lines_svg, nis_svg, rating_grid_svg};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("output_plot_{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Checks that `svg` is one `<svg>` element with properly nested tags, and returns it.
fn assert_well_formed(svg: &str) {
    assert!(
        svg.starts_with("<svg"),
        "does not start with <svg: {}",
        &svg[..svg.len().min(80)]
    );
    assert!(
        svg.trim_end().ends_with("</svg>"),
        "does not end with </svg>"
    );
    assert!(!svg.contains("NaN"), "a NaN reached the SVG");
    assert!(!svg.contains("inf"), "an infinity reached the SVG");
    let mut stack: Vec<String> = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find('<') {
        let end = rest[start..].find('>').expect("unterminated tag") + start;
        let tag = &rest[start + 1..end];
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack
                .pop()
                .unwrap_or_else(|| panic!("</{name}> closes nothing"));
            assert_eq!(open, name.trim(), "mis-nested tags");
        } else if !tag.ends_with('/') && !tag.starts_with('?') && !tag.starts_with('!') {
            let name = tag.split_whitespace().next().unwrap_or_default();
            stack.push(name.to_string());
        }
        if stack.is_empty() {
            assert!(
                rest[end + 1..].trim().is_empty(),
                "content after the root element"
            );
        }
        rest = &rest[end + 1..];
    }
    assert!(stack.is_empty(), "unclosed tags: {stack:?}");
}

fn read(path: &Path) -> String {
    let svg = fs::read_to_string(path).unwrap();
    assert_well_formed(&svg);
    svg
}

fn no_temp_files(dir: &Path) {
    for e in fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "temporary file left: {name}");
    }
}

#[test]
fn health_figure_has_a_labelled_panel_per_actuator() {
    let dir = scratch("health");
    let path = dir.join("health.svg");
    let n = 5000;
    let t: Vec<f64> = (0..n).map(|k| 0.002 * k as f64).collect();
    let mut estimate = Vec::new();
    let mut sd = Vec::new();
    let mut truth = Vec::new();
    for a in 0..3 {
        let h: Vec<f64> = t
            .iter()
            .map(|&t| if a == 0 && t > 1.0 { 0.0 } else { 1.0 })
            .collect();
        let mut e: Vec<f64> = h.iter().map(|h| 0.9 * h + 0.05).collect();
        let mut s = vec![0.05; n];
        e[10] = f64::NAN;
        s[20] = f64::INFINITY;
        s[30] = f64::NAN;
        estimate.push(e);
        sd.push(s);
        truth.push(h);
    }
    truth[1][40] = f64::NAN;
    health_svg(&path, &t, &estimate, &sd, &truth).unwrap();
    let svg = read(&path);
    for label in [
        "time (s)",
        "health",
        "actuator A1",
        "actuator A3",
        "truth",
        "estimate",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
    assert!(!svg.contains("actuator A4"));
    assert!(
        svg.len() < 3_000_000,
        "figure too large: {} bytes",
        svg.len()
    );
    no_temp_files(&dir);
}

#[test]
fn health_figure_without_truth_or_sd_and_with_degenerate_data() {
    let dir = scratch("health_degenerate");
    // No truth, no sd (a replayed log).
    let path = dir.join("replay.svg");
    health_svg(&path, &[0.0, 0.1, 0.2], &[vec![1.0, 0.9, 0.8]], &[], &[]).unwrap();
    let svg = read(&path);
    assert!(svg.contains("time (s)") && svg.contains("health"));
    assert!(!svg.contains("truth"));
    // Every value non-finite, a single sample, no samples, a constant time axis.
    let nan = f64::NAN;
    let cases: Vec<(Vec<f64>, Vec<f64>)> = vec![
        (vec![0.0, 0.1], vec![nan, f64::INFINITY]),
        (vec![0.0], vec![0.5]),
        (vec![], vec![]),
        (vec![nan, nan], vec![0.5, 0.5]),
        (vec![1.0, 1.0], vec![1e300, -1e300]),
    ];
    for (i, (t, e)) in cases.into_iter().enumerate() {
        let path = dir.join(format!("case{i}.svg"));
        let sd = vec![vec![nan; t.len()]];
        let e = vec![e];
        health_svg(&path, &t, &e, &sd, &e).unwrap();
        read(&path);
    }
    no_temp_files(&dir);
}

#[test]
fn health_figure_rejects_mismatched_series() {
    let dir = scratch("health_bad");
    let path = dir.join("health.svg");
    let err = health_svg(&path, &[0.0, 1.0], &[vec![1.0]], &[], &[]).unwrap_err();
    assert!(matches!(err, OutputError::Invalid { .. }));
    assert!(err.to_string().contains("health.svg"), "{err}");
    assert!(health_svg(&path, &[0.0], &[vec![1.0]], &[vec![0.1], vec![0.1]], &[]).is_err());
    assert!(health_svg(&path, &[0.0], &[], &[], &[]).is_err());
    assert!(!path.exists());
}

#[test]
fn nis_figure_shows_the_window_mean_and_bounds() {
    let dir = scratch("nis");
    let path = dir.join("nis.svg");
    let t: Vec<f64> = (0..200).map(|k| 0.01 * k as f64).collect();
    let mean: Vec<Option<f64>> = (0..200)
        .map(|k| match k {
            0..20 => None,
            50 => Some(f64::NAN),
            _ => Some(2.0 + (k as f64 * 0.1).sin()),
        })
        .collect();
    let lower: Vec<Option<f64>> = mean.iter().map(|m| m.map(|_| 1.2)).collect();
    let upper: Vec<Option<f64>> = mean.iter().map(|m| m.map(|_| f64::INFINITY)).collect();
    nis_svg(&path, &t, &mean, &lower, &upper).unwrap();
    let svg = read(&path);
    for label in [
        "time (s)",
        "windowed mean NIS",
        "lower bound",
        "upper bound",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
    // All missing.
    let none = vec![None; 3];
    nis_svg(
        &dir.join("empty.svg"),
        &[0.0, 1.0, 2.0],
        &none,
        &none,
        &none,
    )
    .unwrap();
    read(&dir.join("empty.svg"));
    assert!(nis_svg(&path, &[0.0], &none, &none, &none).is_err());
}

#[test]
fn bars_figure_groups_series_by_category() {
    let dir = scratch("bars");
    let path = dir.join("rise_time.svg");
    let categories: Vec<String> = ["gps", "imu", "bend"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let series = vec![
        ("A1".to_string(), vec![Some(0.4), None, Some(0.2)]),
        (
            "A3".to_string(),
            vec![Some(f64::NAN), Some(1.5), Some(f64::INFINITY)],
        ),
    ];
    bars_svg(
        &path,
        "rise time by sensor",
        &categories,
        &series,
        "rise time (s)",
    )
    .unwrap();
    let svg = read(&path);
    for label in [
        "rise time by sensor",
        "rise time (s)",
        "gps",
        "imu",
        "bend",
        "A1",
        "A3",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
    // One category, negative values, nothing at all.
    bars_svg(
        &dir.join("one.svg"),
        "one",
        &["S245".to_string()],
        &[("rms".to_string(), vec![Some(-0.3)])],
        "rms",
    )
    .unwrap();
    read(&dir.join("one.svg"));
    bars_svg(&dir.join("none.svg"), "none", &[], &[], "y").unwrap();
    read(&dir.join("none.svg"));
    assert!(bars_svg(&path, "bad", &categories, &[("x".to_string(), vec![])], "y").is_err());
}

#[test]
fn rating_grid_colours_cells_by_rating() {
    let dir = scratch("grid");
    let path = dir.join("placement.svg");
    let rows: Vec<String> = ["linear", "turn-low"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let cols: Vec<String> = ["A1", "A2", "A3"].iter().map(|s| s.to_string()).collect();
    let cells = vec![
        vec![Some("excellent"), Some("good"), None],
        vec![Some("acceptable"), Some("poor"), Some("unknown")],
    ];
    rating_grid_svg(&path, "ratings by gait", &rows, &cols, &cells).unwrap();
    let svg = read(&path);
    for label in [
        "ratings by gait",
        "linear",
        "turn-low",
        "A1",
        "A3",
        "excellent",
        "good",
        "acceptable",
        "poor",
        "n/a",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
    // The four rating colours all appear.
    for colour in [
        (26, 152, 80),
        (166, 217, 106),
        (254, 224, 139),
        (215, 48, 39),
    ] {
        let hex = format!("#{:02X}{:02X}{:02X}", colour.0, colour.1, colour.2);
        assert!(svg.to_uppercase().contains(&hex), "missing colour {hex}");
    }
    rating_grid_svg(&dir.join("empty.svg"), "empty", &[], &[], &[]).unwrap();
    read(&dir.join("empty.svg"));
    rating_grid_svg(
        &dir.join("single.svg"),
        "single",
        &["r".to_string()],
        &["c".to_string()],
        &[vec![Some("good")]],
    )
    .unwrap();
    read(&dir.join("single.svg"));
    assert!(rating_grid_svg(&path, "bad", &rows, &cols, &cells[..1]).is_err());
}

#[test]
fn lines_figure_draws_every_series() {
    let dir = scratch("lines");
    let path = dir.join("consistency.svg");
    let x: Vec<f64> = (0..100).map(|k| k as f64).collect();
    let y1: Vec<f64> = x.iter().map(|x| x * x).collect();
    let mut y2: Vec<f64> = x.iter().map(|x| -x).collect();
    y2[5] = f64::NAN;
    let series = vec![
        ("square".to_string(), x.clone(), y1),
        ("negative".to_string(), x.clone(), y2),
        ("empty".to_string(), vec![], vec![]),
    ];
    lines_svg(&path, "two lines", "window (samples)", "fraction", &series).unwrap();
    let svg = read(&path);
    for label in [
        "two lines",
        "window (samples)",
        "fraction",
        "square",
        "negative",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
    lines_svg(&dir.join("nothing.svg"), "nothing", "x", "y", &[]).unwrap();
    read(&dir.join("nothing.svg"));
    assert!(
        lines_svg(
            &path,
            "bad",
            "x",
            "y",
            &[("a".to_string(), vec![1.0], vec![])]
        )
        .is_err()
    );
    // Escaping: markup characters in labels stay well-formed.
    lines_svg(
        &dir.join("escape.svg"),
        "a < b & c",
        "x <m>",
        "y",
        &series[..1],
    )
    .unwrap();
    let svg = read(&dir.join("escape.svg"));
    assert!(svg.contains("a &lt; b &amp; c"));
}
