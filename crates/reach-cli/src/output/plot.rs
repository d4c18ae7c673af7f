//! SVG figures: health estimates, windowed NIS, and generic bar / rating-grid / line charts for
//! the studies.
//!
//! Figures are rendered into a string with plotters' SVG backend and written with
//! [`write_atomic`]. Text is emitted as SVG `<text>` elements; the SVG backend needs no font
//! files to lay them out when plotters is built without its `ttf` feature (see the crate's
//! build notes). Non-finite values are never drawn: a line is broken where a value is NaN or
//! infinite, and a missing (`None`) or non-finite bar or band is left out. Long series are
//! thinned to at most [`MAX_POINTS`] points per line to keep the files small.

use std::error::Error;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::OutputError;
use super::atomic::write_atomic;

/// The most points drawn per line; longer series are thinned by a constant stride.
pub const MAX_POINTS: usize = 2000;

type DrawResult<T> = Result<T, Box<dyn Error>>;
type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Line colours, in series order.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

const ESTIMATE_COLOUR: RGBColor = RGBColor(31, 119, 180);
const TRUTH_COLOUR: RGBColor = RGBColor(0, 0, 0);
const BOUND_COLOUR: RGBColor = RGBColor(214, 39, 40);
const FONT: &str = "sans-serif";
/// The health axis always shows [0, 1] and never more than this (bands of a diverged estimate
/// are cut off).
const HEALTH_AXIS_LIMITS: (f64, f64) = (-0.5, 1.5);

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn invalid(path: &Path, message: String) -> OutputError {
    OutputError::Invalid {
        path: path.to_path_buf(),
        message,
    }
}

/// Renders a figure of `size` pixels into a string and writes it atomically to `path`.
fn save(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> DrawResult<()>,
) -> Result<(), OutputError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        let drawn = root
            .fill(&WHITE)
            .map_err(Into::into)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present().map_err(Into::into));
        drawn.map_err(|e| OutputError::Plot {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    write_atomic(path, svg.as_bytes())
}

/// The stride that thins `n` points to at most [`MAX_POINTS`].
fn stride(n: usize) -> usize {
    n.div_ceil(MAX_POINTS).max(1)
}

/// The span of the finite values, padded by 5 %, including `include`; `fallback` when there are
/// none; always of positive, finite width.
fn span(
    values: impl IntoIterator<Item = f64>,
    include: &[f64],
    fallback: (f64, f64),
) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values.into_iter().chain(include.iter().copied()) {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = fallback;
    }
    if !(hi - lo).is_finite() {
        (lo, hi) = (-f64::MAX / 4.0, f64::MAX / 4.0);
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        let half = 0.5 * lo.abs().max(1.0);
        return (lo - half, hi + half);
    }
    let pad = 0.05 * (hi - lo);
    if (hi + pad).is_finite() && (lo - pad).is_finite() {
        (lo - pad, hi + pad)
    } else {
        (lo, hi)
    }
}

/// Like [`span`] but without padding at the low end (for axes that start at a bound like 0).
fn span_x(values: &[f64]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !(lo.is_finite() && hi.is_finite() && (hi - lo).is_finite()) || hi <= lo {
        return span(values.iter().copied(), &[], (0.0, 1.0));
    }
    (lo, hi)
}

/// Runs of consecutive indices `0..n` where `ok(i)` holds, thinned by [`stride`] (the last index
/// of each run is always kept so lines reach their end).
fn index_runs(n: usize, ok: impl Fn(usize) -> bool) -> Vec<Vec<usize>> {
    let step = stride(n);
    let mut out = Vec::new();
    let mut current: Vec<usize> = Vec::new();
    for i in 0..n {
        if ok(i) {
            let run_ends = i + 1 == n || !ok(i + 1);
            if i % step == 0 || run_ends {
                current.push(i);
            }
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The finite stretches of the polyline `(x[i], y[i])`, thinned, with y clamped into `ylim`.
fn runs(x: &[f64], y: &[f64], ylim: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let n = x.len().min(y.len());
    index_runs(n, |i| x[i].is_finite() && y[i].is_finite())
        .into_iter()
        .map(|run| {
            run.into_iter()
                .map(|i| (x[i], y[i].clamp(ylim.0, ylim.1)))
                .collect()
        })
        .collect()
}

/// `None` as NaN.
fn or_nan(values: &[Option<f64>]) -> Vec<f64> {
    values.iter().map(|v| v.unwrap_or(f64::NAN)).collect()
}

/// Cuts a polyline into dashes of length `dash` measured along x.
fn dashed(run: &[(f64, f64)], dash: f64) -> Vec<Vec<(f64, f64)>> {
    if run.len() < 2 || !(dash.is_finite() && dash > 0.0) {
        return vec![run.to_vec()];
    }
    let mut out = Vec::new();
    let mut current = vec![run[0]];
    let mut on = true;
    let mut s = 0.0;
    let mut next = dash;
    for w in run.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b.0 - a.0).abs();
        while next - s <= len && len > 0.0 {
            let f = (next - s) / len;
            let p = (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
            if on {
                current.push(p);
                out.push(std::mem::take(&mut current));
            } else {
                current = vec![p];
            }
            on = !on;
            next += dash;
        }
        if on {
            current.push(b);
        }
        s += len;
    }
    if on && current.len() >= 2 {
        out.push(current);
    }
    out
}

/// A legend entry's text, padded with trailing spaces (invisible in SVG) so the legend box is wide
/// enough even where plotters only estimates text widths (its build without the `ttf` feature
/// under-estimates them by about a fifth).
fn legend_text(name: &str) -> String {
    let pad = name.chars().count() / 5 + 1;
    format!("{name}{}", " ".repeat(pad))
}

/// A short horizontal legend sample.
fn legend_line(colour: RGBColor, width: u32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(width))
}

fn check_len(path: &Path, what: &str, len: usize, expected: usize) -> Result<(), OutputError> {
    if len == expected {
        Ok(())
    } else {
        Err(invalid(
            path,
            format!("{what} has {len} values but there are {expected} time stamps"),
        ))
    }
}

/// Estimated vs true actuator health: one panel per actuator (A1 first), the estimate as a line
/// with a shaded ±2 sd band and the truth dashed in another colour; axes "time (s)" and
/// "health".
///
/// `estimate[i]` is actuator i+1's series over the time stamps `t` (s); `sd` and `truth` are
/// indexed the same way and may be empty (no band / no truth, e.g. for a replayed log).
pub fn health_svg(
    path: &Path,
    t: &[f64],
    estimate: &[Vec<f64>],
    sd: &[Vec<f64>],
    truth: &[Vec<f64>],
) -> Result<(), OutputError> {
    let n = estimate.len();
    if n == 0 {
        return Err(invalid(path, "no actuator series to plot".to_string()));
    }
    for (what, series) in [("sd", sd), ("truth", truth)] {
        if !series.is_empty() && series.len() != n {
            return Err(invalid(
                path,
                format!("{} {what} series for {n} actuators", series.len()),
            ));
        }
    }
    for i in 0..n {
        check_len(
            path,
            &format!("estimate of A{}", i + 1),
            estimate[i].len(),
            t.len(),
        )?;
        if let Some(s) = sd.get(i) {
            check_len(path, &format!("sd of A{}", i + 1), s.len(), t.len())?;
        }
        if let Some(h) = truth.get(i) {
            check_len(path, &format!("truth of A{}", i + 1), h.len(), t.len())?;
        }
    }
    let panel_height = 260;
    let size = (960, panel_height * n as u32);
    save(path, size, |root| {
        let panels = root.split_evenly((n, 1));
        let (x0, x1) = span_x(t);
        let dash = (x1 - x0) / 120.0;
        for (i, area) in panels.iter().enumerate() {
            let est = &estimate[i];
            let band: Vec<(f64, f64)> = match sd.get(i) {
                Some(s) => est
                    .iter()
                    .zip(s)
                    .map(|(&e, &s)| (e - 2.0 * s, e + 2.0 * s))
                    .collect(),
                None => Vec::new(),
            };
            let ys = est
                .iter()
                .copied()
                .chain(band.iter().flat_map(|&(lo, hi)| [lo, hi]))
                .chain(truth.get(i).into_iter().flatten().copied())
                .filter(|v| v.is_finite())
                .map(|v| v.clamp(HEALTH_AXIS_LIMITS.0, HEALTH_AXIS_LIMITS.1));
            let (y0, y1) = span(ys, &[0.0, 1.0], (0.0, 1.0));
            let ylim = (y0, y1);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("actuator A{}", i + 1), (FONT, 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc("health")
                .draw()?;

            if !band.is_empty() {
                // One polygon per finite stretch of the band: upper edge forward, lower edge back.
                let clamp = |v: f64| v.clamp(y0, y1);
                let polygons: Vec<Vec<(f64, f64)>> = index_runs(t.len(), |k| {
                    t[k].is_finite() && band[k].0.is_finite() && band[k].1.is_finite()
                })
                .into_iter()
                .map(|run| {
                    let upper = run.iter().map(|&k| (t[k], clamp(band[k].1)));
                    let lower = run.iter().rev().map(|&k| (t[k], clamp(band[k].0)));
                    upper.chain(lower).collect()
                })
                .collect();
                chart
                    .draw_series(
                        polygons
                            .into_iter()
                            .map(|p| Polygon::new(p, ESTIMATE_COLOUR.mix(0.2).filled())),
                    )?
                    .label(legend_text("estimate ± 2 sd"))
                    .legend(|(x, y)| {
                        Rectangle::new(
                            [(x, y - 5), (x + 20, y + 5)],
                            ESTIMATE_COLOUR.mix(0.2).filled(),
                        )
                    });
            }
            chart
                .draw_series(
                    runs(t, est, ylim)
                        .into_iter()
                        .map(|r| PathElement::new(r, ESTIMATE_COLOUR.stroke_width(2))),
                )?
                .label(legend_text("estimate"))
                .legend(legend_line(ESTIMATE_COLOUR, 2));
            if let Some(h) = truth.get(i) {
                let dashes: Vec<Vec<(f64, f64)>> = runs(t, h, ylim)
                    .iter()
                    .flat_map(|r| dashed(r, dash))
                    .collect();
                chart
                    .draw_series(
                        dashes
                            .into_iter()
                            .map(|r| PathElement::new(r, TRUTH_COLOUR.stroke_width(2))),
                    )?
                    .label(legend_text("truth"))
                    .legend(legend_line(TRUTH_COLOUR, 2));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::MiddleRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .draw()?;
        }
        Ok(())
    })
}

/// Windowed NIS consistency: the window mean over time with its lower and upper chi-square
/// bounds (dashed); axes "time (s)" and "windowed mean NIS". `None` or non-finite entries (e.g.
/// before the first window is full) are gaps.
pub fn nis_svg(
    path: &Path,
    t: &[f64],
    window_mean: &[Option<f64>],
    lower: &[Option<f64>],
    upper: &[Option<f64>],
) -> Result<(), OutputError> {
    check_len(path, "window mean", window_mean.len(), t.len())?;
    check_len(path, "lower bound", lower.len(), t.len())?;
    check_len(path, "upper bound", upper.len(), t.len())?;
    save(path, (960, 420), |root| {
        let (x0, x1) = span_x(t);
        let ys = window_mean
            .iter()
            .chain(lower)
            .chain(upper)
            .map(|v| v.unwrap_or(f64::NAN));
        let (y0, y1) = span(ys, &[0.0], (0.0, 1.0));
        let ylim = (y0, y1);
        let mut chart = ChartBuilder::on(root)
            .caption("filter consistency: windowed NIS", (FONT, 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("windowed mean NIS")
            .draw()?;
        chart
            .draw_series(
                runs(t, &or_nan(window_mean), ylim)
                    .into_iter()
                    .map(|r| PathElement::new(r, ESTIMATE_COLOUR.stroke_width(2))),
            )?
            .label(legend_text("window mean"))
            .legend(legend_line(ESTIMATE_COLOUR, 2));
        let dash = (x1 - x0) / 120.0;
        for (name, bound) in [("lower bound", lower), ("upper bound", upper)] {
            let dashes: Vec<Vec<(f64, f64)>> = runs(t, &or_nan(bound), ylim)
                .iter()
                .flat_map(|r| dashed(r, dash))
                .collect();
            chart
                .draw_series(
                    dashes
                        .into_iter()
                        .map(|r| PathElement::new(r, BOUND_COLOUR.stroke_width(1))),
                )?
                .label(legend_text(name))
                .legend(legend_line(BOUND_COLOUR, 1));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;
        Ok(())
    })
}

/// The right edge of segment `i` of `n` on a segmented axis.
fn segment_end(i: usize, n: usize) -> SegmentValue<i32> {
    if i + 1 < n {
        SegmentValue::Exact(i as i32 + 1)
    } else {
        SegmentValue::Last
    }
}

/// Grouped bar chart: one group per category along x (labelled with its name), one bar per
/// series in each group (coloured, with a legend), y axis labelled `y_label`.
///
/// `series[k].1[i]` is series k's value for `categories[i]`; `None` or a non-finite value draws
/// no bar.
pub fn bars_svg(
    path: &Path,
    title: &str,
    categories: &[String],
    series: &[(String, Vec<Option<f64>>)],
    y_label: &str,
) -> Result<(), OutputError> {
    for (name, values) in series {
        if values.len() != categories.len() {
            return Err(invalid(
                path,
                format!(
                    "series {name:?} has {} values for {} categories",
                    values.len(),
                    categories.len()
                ),
            ));
        }
    }
    let n = categories.len().max(1);
    let width = (120 + 90 * n as u32 * (series.len().max(1) as u32).min(4)).clamp(640, 2400);
    save(path, (width, 480), |root| {
        let values = series
            .iter()
            .flat_map(|(_, v)| v.iter().map(|x| x.unwrap_or(f64::NAN)));
        let (y0, y1) = bar_span(values);
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d((0..n as i32 - 1).into_segmented(), y0..y1)?;
        let label = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => categories.get(*i as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&label)
            .y_desc(y_label)
            .draw()?;
        let (plot_width, _) = chart.plotting_area().dim_in_pixel();
        let segment = f64::from(plot_width) / n as f64;
        let groups = series.len().max(1) as f64;
        let pad = segment * 0.1;
        let bar = (segment - 2.0 * pad) / groups;
        for (k, (name, values)) in series.iter().enumerate() {
            let c = colour(k);
            let left = (pad + bar * k as f64).round() as u32;
            let right = (segment - pad - bar * (k as f64 + 1.0)).max(0.0).round() as u32;
            let bars = values.iter().enumerate().filter_map(|(i, v)| {
                let v = (*v)?;
                if !v.is_finite() {
                    return None;
                }
                let mut r = Rectangle::new(
                    [
                        (SegmentValue::Exact(i as i32), 0.0),
                        (segment_end(i, n), v.clamp(y0, y1)),
                    ],
                    c.filled(),
                );
                r.set_margin(0, 0, left, right);
                Some(r)
            });
            chart
                .draw_series(bars)?
                .label(legend_text(name))
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .draw()?;
        }
        Ok(())
    })
}

/// The y span of a bar chart: it always contains 0 (where bars start) and is padded by 10 % only
/// away from 0.
fn bar_span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !(hi - lo).is_finite() {
        return (-f64::MAX / 4.0, f64::MAX / 4.0);
    }
    if hi - lo <= 0.0 {
        return (0.0, 1.0);
    }
    let pad = 0.1 * (hi - lo);
    (
        if lo < 0.0 { lo - pad } else { 0.0 },
        if hi > 0.0 { hi + pad } else { 0.0 },
    )
}

/// The fill colour of a rating cell: excellent dark green, good light green, acceptable yellow,
/// poor red; anything else (or no rating) grey. Returned as 8-bit `(red, green, blue)`.
pub fn rating_colour(rating: Option<&str>) -> (u8, u8, u8) {
    match rating.map(str::to_ascii_lowercase).as_deref() {
        Some("excellent") => (26, 152, 80),
        Some("good") => (166, 217, 106),
        Some("acceptable") => (254, 224, 139),
        Some("poor") => (215, 48, 39),
        _ => (220, 220, 220),
    }
}

/// A grid of ratings: one row per `rows` entry (first at the top), one column per `cols` entry,
/// each cell coloured by its rating ([`rating_colour`]) and labelled with it (`n/a` for `None`).
///
/// `cells[r][c]` is the rating of row r, column c (`"excellent"`, `"good"`, `"acceptable"` or
/// `"poor"`).
pub fn rating_grid_svg(
    path: &Path,
    title: &str,
    rows: &[String],
    cols: &[String],
    cells: &[Vec<Option<&str>>],
) -> Result<(), OutputError> {
    if cells.len() != rows.len() {
        return Err(invalid(
            path,
            format!("{} rows of cells for {} row names", cells.len(), rows.len()),
        ));
    }
    for (r, row) in cells.iter().enumerate() {
        if row.len() != cols.len() {
            return Err(invalid(
                path,
                format!(
                    "row {:?} has {} cells for {} columns",
                    rows[r],
                    row.len(),
                    cols.len()
                ),
            ));
        }
    }
    let nr = rows.len().max(1);
    let nc = cols.len().max(1);
    let longest_row = rows.iter().map(|r| r.chars().count()).max().unwrap_or(0) as u32;
    let y_area = (longest_row * 8 + 24).clamp(48, 240);
    let size = (
        (y_area + 40 + 110 * nc as u32).clamp(400, 3000),
        (110 + 44 * nr as u32).clamp(200, 3000),
    );
    save(path, size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(y_area)
            .build_cartesian_2d(
                (0..nc as i32 - 1).into_segmented(),
                (0..nr as i32 - 1).into_segmented(),
            )?;
        let col_label = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => cols.get(*i as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        // Row 0 is drawn at the top, i.e. at the highest y segment.
        let row_label = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(j) => (nr as i32 - 1 - *j)
                .try_into()
                .ok()
                .and_then(|r: usize| rows.get(r))
                .cloned()
                .unwrap_or_default(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nc)
            .y_labels(nr)
            .x_label_formatter(&col_label)
            .y_label_formatter(&row_label)
            .draw()?;
        let mut rects = Vec::new();
        let mut texts = Vec::new();
        for (r, row) in cells.iter().enumerate() {
            let j = nr - 1 - r;
            for (c, rating) in row.iter().enumerate() {
                let mut rect = Rectangle::new(
                    [
                        (SegmentValue::Exact(c as i32), SegmentValue::Exact(j as i32)),
                        (segment_end(c, nc), segment_end(j, nr)),
                    ],
                    {
                        let (r, g, b) = rating_colour(*rating);
                        RGBColor(r, g, b).filled()
                    },
                );
                rect.set_margin(1, 1, 1, 1);
                rects.push(rect);
                let style = TextStyle::from((FONT, 14).into_font())
                    .pos(Pos::new(HPos::Center, VPos::Center))
                    .color(&BLACK);
                texts.push(Text::new(
                    rating.unwrap_or("n/a").to_string(),
                    (
                        SegmentValue::CenterOf(c as i32),
                        SegmentValue::CenterOf(j as i32),
                    ),
                    style,
                ));
            }
        }
        chart.draw_series(rects)?;
        chart.draw_series(texts)?;
        Ok(())
    })
}

/// A generic line chart: one line per series `(name, x, y)` with a legend, axes `x_label` and
/// `y_label`. Lines break at non-finite points.
pub fn lines_svg(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<f64>, Vec<f64>)],
) -> Result<(), OutputError> {
    for (name, x, y) in series {
        if x.len() != y.len() {
            return Err(invalid(
                path,
                format!(
                    "series {name:?} has {} x values and {} y values",
                    x.len(),
                    y.len()
                ),
            ));
        }
    }
    save(path, (960, 480), |root| {
        let finite_pairs = || {
            series.iter().flat_map(|(_, x, y)| {
                x.iter()
                    .zip(y)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
            })
        };
        let (x0, x1) = span(finite_pairs().map(|(a, _)| *a), &[], (0.0, 1.0));
        let (y0, y1) = span(finite_pairs().map(|(_, b)| *b), &[], (0.0, 1.0));
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()?;
        for (k, (name, x, y)) in series.iter().enumerate() {
            let c = colour(k);
            chart
                .draw_series(
                    runs(x, y, (y0, y1))
                        .into_iter()
                        .map(|r| PathElement::new(r, c.stroke_width(2))),
                )?
                .label(legend_text(name))
                .legend(legend_line(c, 2));
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .draw()?;
        }
        Ok(())
    })
}
