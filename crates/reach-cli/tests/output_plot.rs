//! `output::plot`: the SVG figures are well-formed, labelled, and survive non-finite input.

use std::fs;
use std::path::{Path, PathBuf};

use reach_cli::output::OutputError;
use reach_cli::output::plot::{
    Line, Marker, MarkerKind, RunAnnotations, bars_svg, health_svg, lines_svg, nis_svg,
    rating_grid_svg,
};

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

fn notes() -> RunAnnotations {
    RunAnnotations {
        title: "default: bend on A1, A2, A3; A1 → 0 at 1 s".into(),
        markers: vec![Marker {
            t: 1.0,
            kind: MarkerKind::HealthChange,
            label: "A1 → 0 at 1 s".into(),
        }],
    }
}

fn line(name: &str, x: Vec<f64>, y: Vec<f64>, dashed: bool) -> Line {
    Line {
        name: name.into(),
        x,
        y,
        dashed,
        colour: None,
    }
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
    health_svg(&path, &notes(), &t, &estimate, &sd, &truth).unwrap();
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
    health_svg(
        &path,
        &RunAnnotations::default(),
        &[0.0, 0.1, 0.2],
        &[vec![1.0, 0.9, 0.8]],
        &[],
        &[],
    )
    .unwrap();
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
        health_svg(&path, &notes(), &t, &e, &sd, &e).unwrap();
        read(&path);
    }
    no_temp_files(&dir);
}

#[test]
fn health_figure_rejects_mismatched_series() {
    let dir = scratch("health_bad");
    let path = dir.join("health.svg");
    let none = RunAnnotations::default();
    let err = health_svg(&path, &none, &[0.0, 1.0], &[vec![1.0]], &[], &[]).unwrap_err();
    assert!(matches!(err, OutputError::Invalid { .. }));
    assert!(err.to_string().contains("health.svg"), "{err}");
    assert!(
        health_svg(
            &path,
            &none,
            &[0.0],
            &[vec![1.0]],
            &[vec![0.1], vec![0.1]],
            &[]
        )
        .is_err()
    );
    assert!(health_svg(&path, &none, &[0.0], &[], &[], &[]).is_err());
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
    nis_svg(&path, &notes(), &t, &mean, &lower, &upper).unwrap();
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
        &RunAnnotations::default(),
        &[0.0, 1.0, 2.0],
        &none,
        &none,
        &none,
    )
    .unwrap();
    read(&dir.join("empty.svg"));
    assert!(nis_svg(&path, &notes(), &[0.0], &none, &none, &none).is_err());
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
    rating_grid_svg(
        &path,
        "ratings by gait",
        "actuator",
        "gait",
        &rows,
        &cols,
        &cells,
    )
    .unwrap();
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
    rating_grid_svg(&dir.join("empty.svg"), "empty", "x", "y", &[], &[], &[]).unwrap();
    read(&dir.join("empty.svg"));
    rating_grid_svg(
        &dir.join("single.svg"),
        "single",
        "x",
        "y",
        &["r".to_string()],
        &["c".to_string()],
        &[vec![Some("good")]],
    )
    .unwrap();
    read(&dir.join("single.svg"));
    assert!(rating_grid_svg(&path, "bad", "x", "y", &rows, &cols, &cells[..1]).is_err());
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
        line("square", x.clone(), y1, false),
        line("negative", x.clone(), y2, true),
        line("empty", vec![], vec![], false),
    ];
    lines_svg(
        &path,
        "two lines",
        "window (samples)",
        "fraction",
        &series,
        &[],
    )
    .unwrap();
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
    lines_svg(&dir.join("nothing.svg"), "nothing", "x", "y", &[], &[]).unwrap();
    read(&dir.join("nothing.svg"));
    assert!(
        lines_svg(
            &path,
            "bad",
            "x",
            "y",
            &[line("a", vec![1.0], vec![], false)],
            &[]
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
        &[],
    )
    .unwrap();
    let svg = read(&dir.join("escape.svg"));
    assert!(svg.contains("a &lt; b &amp; c"));
}

/// A parsed SVG figure: its size, its texts (x, y, content) and its polylines (stroke, points).
struct Figure {
    width: f64,
    height: f64,
    texts: Vec<(f64, f64, String)>,
    lines: Vec<(String, Vec<(f64, f64)>)>,
}

fn attr(n: roxmltree::Node<'_, '_>, name: &str) -> f64 {
    n.attribute(name)
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

/// Parses `path` as XML (roxmltree) and checks the root is an `<svg>` element.
fn parse(path: &Path) -> Figure {
    let text = fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg", "{}", path.display());
    let mut fig = Figure {
        width: attr(root, "width"),
        height: attr(root, "height"),
        texts: Vec::new(),
        lines: Vec::new(),
    };
    for n in root.descendants().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "text" => fig.texts.push((
                attr(n, "x"),
                attr(n, "y"),
                n.text().unwrap_or_default().trim().to_string(),
            )),
            "polyline" => {
                let points = n
                    .attribute("points")
                    .unwrap_or_default()
                    .split_whitespace()
                    .map(|p| {
                        let (x, y) = p.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect();
                fig.lines.push((
                    n.attribute("stroke").unwrap_or_default().to_string(),
                    points,
                ));
            }
            _ => {}
        }
    }
    fig
}

impl Figure {
    /// The text element whose content is exactly `label`.
    fn text(&self, label: &str) -> (f64, f64) {
        let found: Vec<_> = self.texts.iter().filter(|t| t.2 == label).collect();
        assert!(!found.is_empty(), "no text {label:?} in {:?}", self.texts);
        (found[0].0, found[0].1)
    }

    /// Polylines of `stroke` lying on the legend row of `label`, left of its text: its sample.
    fn legend_sample(&self, label: &str, stroke: &str) -> usize {
        let (x, y) = self.text(label);
        self.lines
            .iter()
            .filter(|(s, p)| {
                s == stroke
                    && p.iter()
                        .all(|&(px, py)| px < x && px > x - 50.0 && (py - y).abs() <= 10.0)
            })
            .count()
    }

    /// The largest x of the long polylines (the data lines, not 2-point samples or dashes).
    fn data_right_edge(&self) -> f64 {
        self.lines
            .iter()
            .filter(|(_, p)| p.len() > 4)
            .flat_map(|(_, p)| p.iter().map(|q| q.0))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

const ESTIMATE: &str = "#1F77B4";
const TRUTH: &str = "#000000";
const FAILURE: &str = "#5A5A5A";
const RAMP: &str = "#FF7F0E";

/// Every figure kind renders, parses as SVG, and carries its labels: the run title, the legend
/// entries in a column right of the data, legend samples drawn as their lines are (a dashed
/// line's sample in three dashes, a solid one in one stroke), the failure and ramp markers, a
/// log NIS axis when the NIS spans decades, and a placement grid readable at page width with
/// axis titles.
#[test]
fn every_figure_kind_parses_as_svg_with_its_labels() {
    let dir = scratch("kinds");
    let t: Vec<f64> = (0..1000).map(|k| 0.01 * k as f64).collect();
    let truth: Vec<Vec<f64>> = (0..3)
        .map(|a| {
            t.iter()
                .map(|&t| if a == 0 && t >= 1.0 { 0.0 } else { 1.0 })
                .collect()
        })
        .collect();
    let est: Vec<Vec<f64>> = truth
        .iter()
        .map(|h| h.iter().map(|h| 0.95 * h + 0.02).collect())
        .collect();
    let sd = vec![vec![0.05; t.len()]; 3];
    let mut ann = notes();
    ann.markers.push(Marker {
        t: 0.5,
        kind: MarkerKind::RampEnd,
        label: "torque ramp ends, 0.5 s".into(),
    });

    // health.svg
    let path = dir.join("health.svg");
    health_svg(&path, &ann, &t, &est, &sd, &truth).unwrap();
    let fig = parse(&path);
    fig.text("default: bend on A1, A2, A3; A1 → 0 at 1 s");
    for label in [
        "actuator A1",
        "actuator A3",
        "time (s)",
        "health",
        "estimate ± 2 sd",
    ] {
        fig.text(label);
    }
    let right = fig.data_right_edge();
    for label in [
        "estimate",
        "truth",
        "A1 → 0 at 1 s",
        "torque ramp ends, 0.5 s",
    ] {
        let (x, _) = fig.text(label);
        assert!(
            x > right,
            "legend entry {label:?} at x = {x} overlaps the data (right edge {right})"
        );
    }
    assert_eq!(
        fig.legend_sample("estimate", ESTIMATE),
        1,
        "solid estimate sample"
    );
    assert_eq!(fig.legend_sample("truth", TRUTH), 3, "dashed truth sample");
    // The failure marker: vertical dashes at one x in every panel.
    let vertical = |stroke: &str| -> Vec<f64> {
        fig.lines
            .iter()
            .filter(|(s, p)| s == stroke && p.len() == 2 && p[0].0 == p[1].0 && p[0].0 < right)
            .map(|(_, p)| p[0].0)
            .collect()
    };
    let fail = vertical(FAILURE);
    assert!(
        fail.len() >= 3 * 20,
        "failure marker dashes: {}",
        fail.len()
    );
    let ramp = vertical(RAMP);
    assert!(!ramp.is_empty(), "no ramp marker");
    assert!(
        ramp[0] < fail[0],
        "the ramp end (0.5 s) lies left of the failure (1 s)"
    );

    // nis.svg, linear and log
    let mean: Vec<Option<f64>> = t
        .iter()
        .map(|&t| Some(if t < 1.0 { 1.0 } else { 200.0 }))
        .collect();
    let lower = vec![Some(0.7); t.len()];
    let upper = vec![Some(1.4); t.len()];
    let path = dir.join("nis_log.svg");
    nis_svg(&path, &ann, &t, &mean, &lower, &upper).unwrap();
    let fig = parse(&path);
    fig.text("windowed mean NIS (log scale)");
    let right = fig.data_right_edge();
    for label in ["window mean", "lower bound", "upper bound", "A1 → 0 at 1 s"] {
        assert!(fig.text(label).0 > right, "{label:?} overlaps the data");
    }
    assert_eq!(
        fig.legend_sample("upper bound", "#D62728"),
        3,
        "dashed bound sample"
    );
    let narrow: Vec<Option<f64>> = t.iter().map(|&t| Some(1.0 + 0.2 * t.sin())).collect();
    let path = dir.join("nis_linear.svg");
    nis_svg(&path, &ann, &t, &narrow, &lower, &upper).unwrap();
    let fig = parse(&path);
    fig.text("windowed mean NIS");
    assert!(!fig.texts.iter().any(|x| x.2.contains("log scale")));

    // bars
    let path = dir.join("bars.svg");
    let cats: Vec<String> = ["A1", "A2"].iter().map(|s| s.to_string()).collect();
    bars_svg(
        &path,
        "RMS by sensor",
        &cats,
        &[("bend".into(), vec![Some(0.1), Some(0.2)])],
        "RMS",
    )
    .unwrap();
    let fig = parse(&path);
    for label in ["RMS by sensor", "RMS", "A1", "A2", "bend"] {
        fig.text(label);
    }

    // the placement grid: 30 placements down the page, 5 failing actuators across
    let placements: Vec<String> = (0..30).map(|i| format!("S{}", 100 + i)).collect();
    let failures: Vec<String> = (1..=5).map(|i| format!("A{i}")).collect();
    let cells = vec![vec![Some("excellent"); 5]; 30];
    let path = dir.join("placement.svg");
    rating_grid_svg(
        &path,
        "Placement study (bend)",
        "failing actuator",
        "bend sensors on",
        &placements,
        &failures,
        &cells,
    )
    .unwrap();
    let fig = parse(&path);
    for label in [
        "Placement study (bend)",
        "failing actuator",
        "bend sensors on",
        "S100",
        "S129",
        "A5",
        "poor",
    ] {
        fig.text(label);
    }
    assert!(
        fig.width <= 1200.0 && fig.height <= 1400.0,
        "{} x {} px",
        fig.width,
        fig.height
    );
    assert!(
        fig.width / fig.height > 0.5,
        "not page-shaped: {} x {}",
        fig.width,
        fig.height
    );

    // lines: the sensor study's health plot
    let path = dir.join("lines.svg");
    let series = vec![
        line(
            "run with A1 failing: estimate of A1",
            t.clone(),
            est[0].clone(),
            false,
        ),
        Line {
            colour: Some((0, 0, 0)),
            ..line(
                "true health of the failing actuator",
                t.clone(),
                truth[0].clone(),
                true,
            )
        },
    ];
    lines_svg(
        &path,
        "Sensor study",
        "time (s)",
        "health",
        &series,
        &ann.markers,
    )
    .unwrap();
    let fig = parse(&path);
    let right = fig.data_right_edge();
    for label in [
        "run with A1 failing: estimate of A1",
        "true health of the failing actuator",
        "A1 → 0 at 1 s",
    ] {
        assert!(fig.text(label).0 > right, "{label:?} overlaps the data");
    }
    assert_eq!(
        fig.legend_sample("true health of the failing actuator", TRUTH),
        3
    );
    assert_eq!(
        fig.legend_sample("run with A1 failing: estimate of A1", ESTIMATE),
        1
    );
    no_temp_files(&dir);
}
