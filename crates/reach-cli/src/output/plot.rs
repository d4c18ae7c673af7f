//! SVG figures: health estimates, windowed NIS, and generic bar / rating-grid / line charts for
//! the studies.
//!
//! Figures are rendered into a string with plotters' SVG backend and written with
//! [`write_atomic`]. Text is emitted as SVG `<text>` elements; the SVG backend needs no font
//! files to lay them out when plotters is built without its `ttf` feature (see the crate's
//! build notes). Non-finite values are never drawn: a line is broken where a value is NaN or
//! infinite, and a missing (`None`) or non-finite bar or band is left out. Long series are
//! thinned to at most [`MAX_POINTS`] points per line to keep the files small.
//!
//! So that a reader can trust them: legends sit in a column right of the data, never over it,
//! and draw each entry as its series is drawn (a dashed line shows dashed); run figures carry
//! a title (scenario, sensors, failure) and dashed vertical markers at the failure time and the
//! end of the gait's ramp ([`RunAnnotations`]); the NIS axis is logarithmic when the values span
//! decades. `docs/design/formats.md` lists the figures.

use std::error::Error;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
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
    // A control character from a name (`run.name = "a\u0007"`, a log's file name) passes
    // plotters' escaping but is not allowed in XML 1.0, and the figure would not open; the
    // markup itself has none but tabs and line ends. Nor does XML allow the noncharacters
    // U+FFFE and U+FFFF (`run.name = "a\uFFFF"` made a figure no XML parser opens).
    let svg: String = svg
        .chars()
        .map(|c| match c {
            '\t' | '\n' | '\r' => c,
            '\u{FFFE}' | '\u{FFFF}' => '\u{FFFD}',
            c if c.is_control() => '\u{FFFD}',
            c => c,
        })
        .collect();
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

/// What a vertical event marker shows. Each kind has its own colour, in the figure and in its
/// legend entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerKind {
    /// An actuator's true health changes (a failure).
    HealthChange,
    /// The gait's amplitude ramp ends (a lab trial's pump ramp-up); the metrics count from
    /// here at the earliest (`docs/design/experiment.md`).
    RampEnd,
}

impl MarkerKind {
    fn colour(self) -> RGBColor {
        match self {
            MarkerKind::HealthChange => RGBColor(90, 90, 90),
            MarkerKind::RampEnd => RGBColor(255, 127, 14),
        }
    }
}

/// A dashed vertical line across every panel at time `t` (s), named `label` in the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Time of the event, on the figure's time axis. Units: s.
    pub t: f64,
    /// What happens then.
    pub kind: MarkerKind,
    /// Legend text, e.g. `A1 → 0 at 1 s`.
    pub label: String,
}

/// What a run figure says beyond its data: a title (scenario, sensors, failure) above the
/// panels and the event markers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunAnnotations {
    /// Figure title; empty for none.
    pub title: String,
    /// Vertical event markers.
    pub markers: Vec<Marker>,
}

/// How a legend entry is drawn: the same way as its series.
#[derive(Debug, Clone, Copy)]
enum Glyph {
    /// A line, solid or dashed.
    Line {
        colour: RGBColor,
        width: u32,
        dashed: bool,
    },
    /// A translucent band (the ±2 sd band).
    Band(RGBColor),
    /// A filled square (a bar, a grid cell).
    Swatch(RGBColor),
    /// A vertical event marker.
    Marker(MarkerKind),
}

struct LegendEntry {
    name: String,
    glyph: Glyph,
}

fn entry(name: impl Into<String>, glyph: Glyph) -> LegendEntry {
    LegendEntry {
        name: name.into(),
        glyph,
    }
}

fn marker_entries(markers: &[Marker]) -> impl Iterator<Item = LegendEntry> + '_ {
    markers
        .iter()
        .filter(|m| m.t.is_finite())
        .map(|m| entry(m.label.clone(), Glyph::Marker(m.kind)))
}

const LEGEND_ROW: i32 = 22;
const LEGEND_FONT: u32 = 13;
/// Dash and gap of dashed lines and markers, in pixels of the legend sample.
const LEGEND_SAMPLE: (i32, i32) = (8, 36);

/// Width of a legend column: sample, gap and the longest text at about 7.5 px per character
/// (plotters without its `ttf` feature cannot measure text, so this errs wide).
fn legend_width(entries: &[LegendEntry]) -> u32 {
    let chars = entries
        .iter()
        .map(|e| e.name.chars().count())
        .max()
        .unwrap_or(0) as u32;
    (chars * 15 / 2 + 56).clamp(110, 460)
}

/// Splits `area` into the plotting part and, on its right, a legend column outside the data
/// (the whole area when there are no entries).
fn with_legend<'a>(area: &Area<'a>, entries: &[LegendEntry]) -> DrawResult<Area<'a>> {
    if entries.is_empty() {
        return Ok(area.clone());
    }
    let (w, _) = area.dim_in_pixel();
    let lw = legend_width(entries).min(w / 2);
    let (main, legend) = area.split_horizontally(w - lw);
    draw_legend(&legend, entries)?;
    Ok(main)
}

fn draw_legend(area: &Area<'_>, entries: &[LegendEntry]) -> DrawResult<()> {
    let style = TextStyle::from((FONT, LEGEND_FONT).into_font())
        .pos(Pos::new(HPos::Left, VPos::Center))
        .color(&BLACK);
    let (x0, x1) = LEGEND_SAMPLE;
    for (k, e) in entries.iter().enumerate() {
        let y = 36 + LEGEND_ROW * k as i32;
        match e.glyph {
            Glyph::Line {
                colour,
                width,
                dashed,
            } => {
                let pieces: &[(i32, i32)] = if dashed {
                    &[(0, 7), (11, 18), (22, 28)]
                } else {
                    &[(0, 28)]
                };
                for &(a, b) in pieces {
                    area.draw(&PathElement::new(
                        vec![(x0 + a, y), (x0 + b, y)],
                        colour.stroke_width(width),
                    ))?;
                }
            }
            Glyph::Band(c) => area.draw(&Rectangle::new(
                [(x0, y - 6), (x1, y + 6)],
                c.mix(0.2).filled(),
            ))?,
            Glyph::Swatch(c) => area.draw(&Rectangle::new(
                [(x0 + 7, y - 7), (x0 + 21, y + 7)],
                c.filled(),
            ))?,
            Glyph::Marker(kind) => {
                let x = (x0 + x1) / 2;
                for (a, b) in [(-9, -5), (-2, 2), (5, 9)] {
                    area.draw(&PathElement::new(
                        vec![(x, y + a), (x, y + b)],
                        kind.colour().stroke_width(2),
                    ))?;
                }
            }
        }
        area.draw(&Text::new(e.name.clone(), (x1 + 8, y), style.clone()))?;
    }
    Ok(())
}

/// A dashed vertical line at x = `t` from `y.0` to `y.1` in data coordinates, as dash segments
/// (equal on screen: in log space for a log axis).
fn vertical_dashes(t: f64, y: (f64, f64), log: bool) -> Vec<Vec<(f64, f64)>> {
    const DASHES: usize = 30;
    let (a, b) = if log {
        (y.0.ln(), y.1.ln())
    } else {
        (y.0, y.1)
    };
    let step = (b - a) / (2 * DASHES) as f64;
    let back = |v: f64| if log { v.exp() } else { v };
    (0..DASHES)
        .map(|k| {
            let lo = a + 2.0 * k as f64 * step;
            vec![(t, back(lo)), (t, back(lo + step))]
        })
        .collect()
}

/// Draws the markers that fall inside the time axis `x` as dashed vertical lines.
fn draw_markers<Y>(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<RangedCoordf64, Y>>,
    markers: &[Marker],
    x: (f64, f64),
    y: (f64, f64),
    log: bool,
) -> DrawResult<()>
where
    Y: Ranged<ValueType = f64>,
{
    for m in markers
        .iter()
        .filter(|m| m.t.is_finite() && m.t >= x.0 && m.t <= x.1)
    {
        let c = m.kind.colour();
        chart.draw_series(
            vertical_dashes(m.t, y, log)
                .into_iter()
                .map(|d| PathElement::new(d, c.stroke_width(2))),
        )?;
    }
    Ok(())
}

/// The area below a title (the whole area for an empty title).
fn titled<'a>(area: &Area<'a>, title: &str) -> DrawResult<Area<'a>> {
    if title.is_empty() {
        Ok(area.clone())
    } else {
        Ok(area.titled(title, (FONT, 20))?)
    }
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

/// Estimated vs true actuator health: under the run title, one panel per actuator (A1 first),
/// the estimate as a solid line with a shaded ±2 sd band, the truth dashed in black, and the
/// event markers; axes "time (s)" and "health"; the legend in a column right of the panels.
///
/// `estimate[i]` is actuator i+1's series over the time stamps `t` (s); `sd` and `truth` are
/// indexed the same way and may be empty (no band / no truth, e.g. for a replayed log).
pub fn health_svg(
    path: &Path,
    notes: &RunAnnotations,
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
    let mut entries = vec![entry(
        "estimate",
        Glyph::Line {
            colour: ESTIMATE_COLOUR,
            width: 2,
            dashed: false,
        },
    )];
    if !sd.is_empty() {
        entries.push(entry("estimate ± 2 sd", Glyph::Band(ESTIMATE_COLOUR)));
    }
    if !truth.is_empty() {
        entries.push(entry(
            "truth",
            Glyph::Line {
                colour: TRUTH_COLOUR,
                width: 2,
                dashed: true,
            },
        ));
    }
    entries.extend(marker_entries(&notes.markers));
    let panel_height = 240;
    let title_height = if notes.title.is_empty() { 0 } else { 40 };
    let size = (1100, title_height + panel_height * n as u32);
    save(path, size, |root| {
        let body = titled(root, &notes.title)?;
        let plots = with_legend(&body, &entries)?;
        let panels = plots.split_evenly((n, 1));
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
                .caption(format!("actuator A{}", i + 1), (FONT, 16))
                .margin(8)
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
                chart.draw_series(
                    polygons
                        .into_iter()
                        .map(|p| Polygon::new(p, ESTIMATE_COLOUR.mix(0.2).filled())),
                )?;
            }
            draw_markers(&mut chart, &notes.markers, (x0, x1), ylim, false)?;
            chart.draw_series(
                runs(t, est, ylim)
                    .into_iter()
                    .map(|r| PathElement::new(r, ESTIMATE_COLOUR.stroke_width(2))),
            )?;
            if let Some(h) = truth.get(i) {
                let dashes: Vec<Vec<(f64, f64)>> = runs(t, h, ylim)
                    .iter()
                    .flat_map(|r| dashed(r, dash))
                    .collect();
                chart.draw_series(
                    dashes
                        .into_iter()
                        .map(|r| PathElement::new(r, TRUTH_COLOUR.stroke_width(2))),
                )?;
            }
        }
        Ok(())
    })
}

/// Whether a positive series spanning `values` needs a logarithmic axis: its finite positive
/// values span more than a decade.
fn spans_decades(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for v in values {
        if v.is_finite() && v > 0.0 {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (lo.is_finite() && hi / lo > 10.0).then_some((lo / 1.3, hi * 1.3))
}

/// Draws the NIS window mean (solid) and its bounds (dashed) on a chart of either y scale.
fn draw_nis_series<Y>(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<RangedCoordf64, Y>>,
    t: &[f64],
    series: [&[f64]; 3],
    ylim: (f64, f64),
    dash: f64,
) -> DrawResult<()>
where
    Y: Ranged<ValueType = f64>,
{
    let [mean, lower, upper] = series;
    for bound in [lower, upper] {
        let dashes: Vec<Vec<(f64, f64)>> = runs(t, bound, ylim)
            .iter()
            .flat_map(|r| dashed(r, dash))
            .collect();
        chart.draw_series(
            dashes
                .into_iter()
                .map(|r| PathElement::new(r, BOUND_COLOUR.stroke_width(1))),
        )?;
    }
    chart.draw_series(
        runs(t, mean, ylim)
            .into_iter()
            .map(|r| PathElement::new(r, ESTIMATE_COLOUR.stroke_width(2))),
    )?;
    Ok(())
}

/// Windowed NIS consistency under the run title: the window mean over time (solid) with its
/// lower and upper chi-square bounds (dashed) and the event markers; axes "time (s)" and
/// "windowed mean NIS", the y axis logarithmic when the values span more than a decade. `None`
/// or non-finite entries (e.g. before the first update) are gaps.
pub fn nis_svg(
    path: &Path,
    notes: &RunAnnotations,
    t: &[f64],
    window_mean: &[Option<f64>],
    lower: &[Option<f64>],
    upper: &[Option<f64>],
) -> Result<(), OutputError> {
    check_len(path, "window mean", window_mean.len(), t.len())?;
    check_len(path, "lower bound", lower.len(), t.len())?;
    check_len(path, "upper bound", upper.len(), t.len())?;
    let bound_glyph = Glyph::Line {
        colour: BOUND_COLOUR,
        width: 1,
        dashed: true,
    };
    let mut entries = vec![
        entry(
            "window mean",
            Glyph::Line {
                colour: ESTIMATE_COLOUR,
                width: 2,
                dashed: false,
            },
        ),
        entry("lower bound", bound_glyph),
        entry("upper bound", bound_glyph),
    ];
    entries.extend(marker_entries(&notes.markers));
    let (mean, lo, hi) = (or_nan(window_mean), or_nan(lower), or_nan(upper));
    let all = || mean.iter().chain(&lo).chain(&hi).copied();
    let log = spans_decades(all());
    let title_height = if notes.title.is_empty() { 0 } else { 40 };
    save(path, (1100, 420 + title_height), |root| {
        let body = titled(root, &notes.title)?;
        let area = with_legend(&body, &entries)?;
        let (x0, x1) = span_x(t);
        let dash = (x1 - x0) / 120.0;
        let mut builder = ChartBuilder::on(&area);
        builder
            .caption("filter consistency: windowed NIS", (FONT, 16))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(64);
        match log {
            Some((y0, y1)) => {
                // Non-positive values have no place on a log axis: gaps.
                let pos = |v: &[f64]| -> Vec<f64> {
                    v.iter()
                        .map(|&x| if x > 0.0 { x } else { f64::NAN })
                        .collect()
                };
                let mut chart = builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale())?;
                chart
                    .configure_mesh()
                    .x_desc("time (s)")
                    .y_desc("windowed mean NIS (log scale)")
                    .draw()?;
                draw_markers(&mut chart, &notes.markers, (x0, x1), (y0, y1), true)?;
                draw_nis_series(
                    &mut chart,
                    t,
                    [&pos(&mean), &pos(&lo), &pos(&hi)],
                    (y0, y1),
                    dash,
                )?;
            }
            None => {
                let (y0, y1) = span(all(), &[0.0], (0.0, 1.0));
                let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
                chart
                    .configure_mesh()
                    .x_desc("time (s)")
                    .y_desc("windowed mean NIS")
                    .draw()?;
                draw_markers(&mut chart, &notes.markers, (x0, x1), (y0, y1), false)?;
                draw_nis_series(&mut chart, t, [&mean, &lo, &hi], (y0, y1), dash)?;
            }
        }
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
/// series in each group (coloured, with a legend right of the plot), y axis labelled `y_label`.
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
    let entries: Vec<LegendEntry> = series
        .iter()
        .enumerate()
        .map(|(k, (name, _))| entry(name.clone(), Glyph::Swatch(colour(k))))
        .collect();
    let n = categories.len().max(1);
    let width =
        (120 + 90 * n as u32 * (series.len().max(1) as u32).min(4) + legend_width(&entries))
            .clamp(640, 2400);
    save(path, (width, 480), |root| {
        let area = with_legend(root, &entries)?;
        let values = series
            .iter()
            .flat_map(|(_, v)| v.iter().map(|x| x.unwrap_or(f64::NAN)));
        let (y0, y1) = bar_span(values);
        let mut chart = ChartBuilder::on(&area)
            .caption(title, (FONT, 18))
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
        for (k, (_, values)) in series.iter().enumerate() {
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
            chart.draw_series(bars)?;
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
/// each cell coloured by its rating ([`rating_colour`]) and labelled with it (`n/a` for `None`);
/// axis titles `x_title` (under the columns) and `y_title` (beside the rows), and a colour key
/// right of the grid. Cells are 30 px high and about 100 px wide, so a study's 30 placements
/// go down the page as rows.
///
/// `cells[r][c]` is the rating of row r, column c (`"excellent"`, `"good"`, `"acceptable"` or
/// `"poor"`).
pub fn rating_grid_svg(
    path: &Path,
    title: &str,
    x_title: &str,
    y_title: &str,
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
    let swatch = |r: &str| {
        let (red, g, b) = rating_colour(Some(r));
        Glyph::Swatch(RGBColor(red, g, b))
    };
    let mut entries: Vec<LegendEntry> = ["excellent", "good", "acceptable", "poor"]
        .into_iter()
        .map(|r| entry(r, swatch(r)))
        .collect();
    entries.push(entry("n/a", swatch("")));
    let nr = rows.len().max(1);
    let nc = cols.len().max(1);
    let longest_row = rows.iter().map(|r| r.chars().count()).max().unwrap_or(0) as u32;
    let y_area = (longest_row * 9 + 48).clamp(72, 260);
    let size = (
        (y_area + 40 + 100 * nc as u32 + legend_width(&entries)).clamp(420, 2400),
        (130 + 30 * nr as u32).clamp(220, 4000),
    );
    save(path, size, |root| {
        let area = with_legend(root, &entries)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(52)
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
            .x_desc(x_title)
            .y_desc(y_title)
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
                let style = TextStyle::from((FONT, 13).into_font())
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

/// One line of [`lines_svg`].
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend text.
    pub name: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values (same length as `x`).
    pub y: Vec<f64>,
    /// Drawn dashed (and so shown in the legend).
    pub dashed: bool,
    /// 8-bit `(red, green, blue)`; `None` takes the next palette colour.
    pub colour: Option<(u8, u8, u8)>,
}

/// A generic line chart: one line per [`Line`], solid or dashed, with a legend right of the plot
/// that draws each line as it is drawn, and the event `markers` as dashed vertical lines; axes
/// `x_label` and `y_label`. Lines break at non-finite points.
pub fn lines_svg(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Line],
    markers: &[Marker],
) -> Result<(), OutputError> {
    for l in series {
        if l.x.len() != l.y.len() {
            return Err(invalid(
                path,
                format!(
                    "series {:?} has {} x values and {} y values",
                    l.name,
                    l.x.len(),
                    l.y.len()
                ),
            ));
        }
    }
    let colours: Vec<RGBColor> = series
        .iter()
        .enumerate()
        .map(|(k, l)| l.colour.map_or(colour(k), |(r, g, b)| RGBColor(r, g, b)))
        .collect();
    let mut entries: Vec<LegendEntry> = series
        .iter()
        .zip(&colours)
        .map(|(l, &c)| {
            entry(
                l.name.clone(),
                Glyph::Line {
                    colour: c,
                    width: 2,
                    dashed: l.dashed,
                },
            )
        })
        .collect();
    entries.extend(marker_entries(markers));
    save(path, (1100, 480), |root| {
        let area = with_legend(root, &entries)?;
        let finite_pairs = || {
            series.iter().flat_map(|l| {
                l.x.iter()
                    .zip(&l.y)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
            })
        };
        let (x0, x1) = span(finite_pairs().map(|(a, _)| *a), &[], (0.0, 1.0));
        let (y0, y1) = span(finite_pairs().map(|(_, b)| *b), &[], (0.0, 1.0));
        let mut chart = ChartBuilder::on(&area)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()?;
        draw_markers(&mut chart, markers, (x0, x1), (y0, y1), false)?;
        let dash = (x1 - x0) / 120.0;
        for (l, &c) in series.iter().zip(&colours) {
            let pieces: Vec<Vec<(f64, f64)>> = runs(&l.x, &l.y, (y0, y1))
                .into_iter()
                .flat_map(|r| if l.dashed { dashed(&r, dash) } else { vec![r] })
                .collect();
            chart.draw_series(
                pieces
                    .into_iter()
                    .map(|r| PathElement::new(r, c.stroke_width(2))),
            )?;
        }
        Ok(())
    })
}
