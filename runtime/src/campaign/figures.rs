//! The paper's figures, drawn by `ctrlgraph reproduce`: curves against time, stacked panels, 3-D trajectories, box
//! plots and stacked percentage bars.
//!
//! Every function writes both `<stem>.png` (for a quick look) and `<stem>.svg` (for the paper, self-contained: text
//! is text, no external file is referenced) and returns the two paths, PNG first. The look is shared by all figures:
//! one fixed colour palette indexed by series (so the same controller, passed at the same index, has the same colour
//! everywhere), 2 px lines, labels of at least 18 px, titles of at least 24 px, legends on a white semi-opaque box.
//!
//! Text in the PNG is rasterised from an embedded DejaVu Sans (`assets/DejaVuSans.ttf`, licence beside it), so
//! nothing is read from the system's fonts and non-ASCII labels (ℓ, ψ, ν, µ) render on any machine. The same input
//! gives byte-identical files.
//!
//! Bad data does not fail a figure: non-finite points (and magnitudes above 1e300) are skipped, a curve is broken
//! where they were, equal minimum and maximum are padded, and a figure with nothing left to draw shows its labelled,
//! empty axes with the note "no data". Errors are reserved for files that cannot be written, and name the file.

use std::ops::Range;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One labelled curve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend text (an empty label leaves the curve out of the legend).
    pub label: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// One labelled 3-D curve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series3 {
    /// Legend text (an empty label leaves the curve out of the legend).
    pub label: String,
    /// The points (x, y, z), in drawing order; z is drawn upwards.
    pub points: Vec<(f64, f64, f64)>,
}

/// Size of every figure but [`panels`].
const SIZE: (u32, u32) = (1280, 800);
/// Size of [`panels`].
const PANELS_SIZE: (u32, u32) = (1280, 1100);

// Font sizes as plotters counts them: the SVG gets `font-size = size / 1.24` and ab_glyph scales the font so that
// ascent + descent = size, an em of about size / 1.16. So tick labels are ≥ 18.5 px, axis labels and legends ≥ 21 px,
// titles ≥ 27 px in both.
const TICK_PX: f64 = 23.0;
const LABEL_PX: f64 = 26.0;
const TITLE_PX: f64 = 34.0;
const LINE_PX: u32 = 2;

/// The palette (matplotlib's "tab10"), indexed by series: the same index gets the same colour in every figure.
const PALETTE: [RGBColor; 10] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x7f, 0x7f, 0x7f),
    RGBColor(0xbc, 0xbd, 0x22),
    RGBColor(0x17, 0xbe, 0xcf),
];

/// Grey of grid lines.
const GRID: RGBColor = RGBColor(0xdd, 0xdd, 0xdd);
/// Grey of the "no data" note.
const NOTE: RGBColor = RGBColor(0x80, 0x80, 0x80);

/// Values of larger magnitude are skipped like non-finite ones: axis ranges built on them would overflow.
const MAX_MAGNITUDE: f64 = 1e300;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER_FONT: Once = Once::new();

/// Curves on one set of axes (e.g. ℓ1 tracking error vs time, paper Figs 10/13/16).
///
/// Series `i` gets palette colour `i`; the legend goes in the corner of the plot where it hides the fewest points.
pub fn lines(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<[PathBuf; 2], String> {
    render(
        stem,
        SIZE,
        &LinesFigure {
            title,
            x_label,
            y_label,
            series,
        },
    )
}

/// Stacked panels sharing the x axis, one per (y label, curves) (x, y, z, ψ vs time: Figs 9/12/15). One legend is
/// enough when all panels have the same series labels.
///
/// All panels share one x range and have equal heights; the x tick labels and the x label are written under the
/// last panel only. When every panel has the same series labels, the single legend is a row above the first panel
/// (a quarter of the figure is too short to hold a legend without hiding curves); otherwise every panel gets its own
/// legend, in its emptiest corner. Series `i` of every panel gets palette colour `i`.
pub fn panels(
    stem: &Path,
    title: &str,
    x_label: &str,
    panels: &[(String, Vec<Series>)],
) -> Result<[PathBuf; 2], String> {
    render(
        stem,
        PANELS_SIZE,
        &PanelsFigure {
            title,
            x_label,
            panels,
        },
    )
}

/// 3-D trajectories (Figs 8/11/14): axes x (m), y (m), z (m) labelled, a legend, a fixed readable view angle.
///
/// z is drawn upwards, in a right-handed frame seen from the front-left at about 35° azimuth and 17° elevation (x
/// along the front-left bottom edge, y along the front-right one), so a counter-clockwise circle looks
/// counter-clockwise from above. Each axis spans its own data (with 5 % margin), so a small altitude wobble fills the
/// height of the box. Series `i` gets palette colour `i`; the legend is outside the box, upper right.
pub fn trajectory3d(stem: &Path, title: &str, series: &[Series3]) -> Result<[PathBuf; 2], String> {
    render(stem, SIZE, &Trajectory3dFigure { title, series })
}

/// Box plot, one box per group (per-run MAE per configuration, Fig 18): median, quartiles, whiskers, and every sample
/// as a dot.
///
/// Quartiles are linearly interpolated (numpy's default); whiskers reach the furthest samples within 1.5 × IQR of
/// the box (Tukey), samples beyond are visible as their dots. Group `i` gets palette colour `i`.
pub fn boxplot(
    stem: &Path,
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<[PathBuf; 2], String> {
    render(
        stem,
        SIZE,
        &BoxplotFigure {
            title,
            y_label,
            groups,
        },
    )
}

/// Stacked percentage bars (control composition, Fig 17): one bar per category, parts stacked bottom to top, each
/// part's value written on it (e.g. "63.8 %"), legend of the parts.
///
/// `parts[j].1[i]` is part `j` of category `i`; a missing, negative or non-finite value counts as 0 and is not drawn.
/// A value is written inside its part when the part is tall enough to hold the text. Part `j` gets palette colour
/// `j` (lightened so that the black text on it stays readable); the legend, right of the bars, lists the parts top to
/// bottom as they are stacked.
pub fn stacked_bars(
    stem: &Path,
    title: &str,
    y_label: &str,
    categories: &[String],
    parts: &[(String, Vec<f64>)],
) -> Result<[PathBuf; 2], String> {
    render(
        stem,
        SIZE,
        &StackedBarsFigure {
            title,
            y_label,
            categories,
            parts,
        },
    )
}

// ---------------------------------------------------------------------------------------------------------------
// Rendering: one figure description, drawn once on an SVG string and once on a pixel buffer.

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// `stem` + "." + `ext`, keeping any dot already in the stem (`fig.10` → `fig.10.png`).
fn with_extension(stem: &Path, ext: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(".");
    name.push(ext);
    PathBuf::from(name)
}

fn register_font() {
    REGISTER_FONT.call_once(|| {
        // The font is ours and valid; if it were not, drawing text would fail with a FontUnavailable error, which is
        // reported with the file name like any other drawing error.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Runs `draw` and turns a panic inside plotters into an error: a figure must never take the run down with it.
/// (Known bad inputs, NaN ranges and overflowing spans, are removed before plotters sees them; this is the net.)
fn guarded(draw: impl FnOnce() -> Result<(), String>) -> Result<(), String> {
    match panic::catch_unwind(AssertUnwindSafe(draw)) {
        Ok(result) => result,
        Err(payload) => Err(match payload.downcast_ref::<&str>() {
            Some(message) => format!("plotting library panicked: {message}"),
            None => match payload.downcast_ref::<String>() {
                Some(message) => format!("plotting library panicked: {message}"),
                None => "plotting library panicked".to_string(),
            },
        }),
    }
}

fn render(stem: &Path, size: (u32, u32), figure: &impl Figure) -> Result<[PathBuf; 2], String> {
    register_font();
    let png = with_extension(stem, "png");
    let svg = with_extension(stem, "svg");
    if let Some(dir) = stem.parent().filter(|dir| !dir.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            format!(
                "cannot draw {}: cannot create {}: {e}",
                png.display(),
                dir.display()
            )
        })?;
    }

    // SVG: drawn into memory, then written.
    let mut text = String::new();
    guarded(|| {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        figure.draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("cannot draw {}: {e}", svg.display()))?;
    std::fs::write(&svg, text).map_err(|e| format!("cannot draw {}: {e}", svg.display()))?;

    // PNG: drawn into a pixel buffer first, so that a failed drawing never leaves half a picture on disk, then
    // copied onto a file backend, which encodes it.
    let (w, h) = size;
    let mut pixels = vec![0u8; w as usize * h as usize * 3];
    guarded(|| {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        figure.draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("cannot draw {}: {e}", png.display()))?;
    guarded(|| {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        let image: BitMapElement<'_, (i32, i32)> =
            BitMapElement::with_ref((0, 0), size, &pixels)
                .ok_or_else(|| "pixel buffer of the wrong size".to_string())?;
        root.draw(&image).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("cannot draw {}: {e}", png.display()))?;
    Ok([png, svg])
}

// ---------------------------------------------------------------------------------------------------------------
// Shared pieces: fonts, colours, ranges, legends.

fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", size).into_font()).color(&BLACK)
}

fn colour(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// `c` mixed with white, `amount` of the way (0: `c`, 1: white); opaque, so the SVG needs no opacity.
fn lighten(c: RGBColor, amount: f64) -> RGBColor {
    let mix = |v: u8| {
        (v as f64 + (255.0 - v as f64) * amount)
            .round()
            .clamp(0.0, 255.0) as u8
    };
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_MAGNITUDE
}

/// Smallest and largest usable value, if any.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| usable(*v))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// The axis range for data spanning `extent`: 5 % margin on each side, a degenerate span padded first, `0..1` when
/// there is no data.
fn axis_range(extent: Option<(f64, f64)>) -> Range<f64> {
    let Some((mut lo, mut hi)) = extent else {
        return 0.0..1.0;
    };
    let magnitude = lo.abs().max(hi.abs());
    if hi - lo <= magnitude * 1e-12 {
        let pad = if magnitude == 0.0 {
            1.0
        } else {
            magnitude * 0.1
        };
        lo -= pad;
        hi += pad;
    }
    let margin = hi * 0.05 - lo * 0.05;
    (lo - margin)..(hi + margin)
}

/// Splits a curve into its runs of usable points: a curve is broken where a point was skipped.
fn runs<P: Copy>(points: &[P], ok: impl Fn(&P) -> bool) -> Vec<Vec<P>> {
    let mut out: Vec<Vec<P>> = Vec::new();
    let mut current = Vec::new();
    for p in points {
        if ok(p) {
            current.push(*p);
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

fn usable2(p: &(f64, f64)) -> bool {
    usable(p.0) && usable(p.1)
}

fn usable3(p: &(f64, f64, f64)) -> bool {
    usable(p.0) && usable(p.1) && usable(p.2)
}

/// Draws one curve: its runs as 2 px lines, isolated points as dots; the first (maybe empty) piece carries the
/// legend entry so that a curve with no data is still listed.
fn draw_curve<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, DB>,
    series: &Series,
    index: usize,
) -> DrawResult<DB> {
    let c = colour(index);
    let style = c.stroke_width(LINE_PX);
    let pieces = runs(&series.points, usable2);
    let first = pieces.first().cloned().unwrap_or_default();
    let anno = chart.draw_series(LineSeries::new(first, style))?;
    if !series.label.is_empty() {
        anno.label(series.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 32, y)], c.stroke_width(3)));
    }
    for piece in pieces.iter().skip(1) {
        chart.draw_series(LineSeries::new(piece.iter().copied(), style))?;
    }
    let dots = pieces
        .iter()
        .filter(|p| p.len() == 1)
        .map(|p| Circle::new(p[0], 3, c.filled()));
    chart.draw_series(dots)?;
    Ok(())
}

/// Approximate size in pixels of a legend listing `labels` (the text is measured for real when drawn).
fn legend_size(labels: &[&str]) -> (f64, f64) {
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    (
        chars * LABEL_PX * 0.55 + 40.0 + 2.0 * 12.0 + 10.0,
        labels.len() as f64 * LABEL_PX * 1.15 + 2.0 * 12.0 + 10.0,
    )
}

/// The corner of the plot where a legend of `legend` pixels hides the fewest points (upper right on a tie).
fn legend_corner(
    points: impl Iterator<Item = (f64, f64)>,
    x: &Range<f64>,
    y: &Range<f64>,
    plot_px: (u32, u32),
    legend: (f64, f64),
) -> SeriesLabelPosition {
    let fw = (legend.0 / plot_px.0.max(1) as f64).min(1.0);
    let fh = (legend.1 / plot_px.1.max(1) as f64).min(1.0);
    // [upper right, upper left, lower right, lower left]
    let mut counts = [0usize; 4];
    for (px, py) in points {
        let u = (px - x.start) / (x.end - x.start);
        let v = (py - y.start) / (y.end - y.start);
        let (left, right, low, high) = (u <= fw, u >= 1.0 - fw, v <= fh, v >= 1.0 - fh);
        counts[0] += (right && high) as usize;
        counts[1] += (left && high) as usize;
        counts[2] += (right && low) as usize;
        counts[3] += (left && low) as usize;
    }
    match (0..4).min_by_key(|i| counts[*i]) {
        Some(1) => SeriesLabelPosition::UpperLeft,
        Some(2) => SeriesLabelPosition::LowerRight,
        Some(3) => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(position)
        .margin(12)
        .legend_area_size(44)
        .label_font(font(LABEL_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()
}

/// Writes "no data" in the middle of a chart's plotting area.
fn no_data_note<DB: DrawingBackend, CT: CoordTranslate>(
    chart: &ChartContext<'_, DB, CT>,
) -> DrawResult<DB> {
    let area = chart.plotting_area().strip_coord_spec();
    let (w, h) = area.dim_in_pixel();
    let style = font(TITLE_PX)
        .color(&NOTE)
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text("no data", &style, (w as i32 / 2, h as i32 / 2))
}

/// The title at the top of the figure; returns the area under it.
fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    root.margin(10, 0, 0, 0).titled(title, font(TITLE_PX))
}

/// Grid, ticks and axis labels of a 2-D chart.
fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, DB>,
    x_label: Option<&str>,
    y_label: &str,
    x_ticks: bool,
) -> DrawResult<DB> {
    let mut mesh = chart.configure_mesh();
    mesh.bold_line_style(GRID.stroke_width(1))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(1))
        .label_style(font(TICK_PX))
        .axis_desc_style(font(LABEL_PX))
        .x_labels(10)
        .y_labels(8)
        .x_label_formatter(&|v| tick_text(*v))
        .y_label_formatter(&|v| tick_text(*v))
        .y_desc(y_label);
    if let Some(x_label) = x_label {
        mesh.x_desc(x_label);
    }
    if !x_ticks {
        // Tick marks and grid lines stay, the numbers go (a shared axis: they are under the last panel).
        mesh.x_label_formatter(&|_| String::new());
    }
    mesh.draw()
}

// ---------------------------------------------------------------------------------------------------------------
// The figures.

struct LinesFigure<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [Series],
}

impl Figure for LinesFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let area = titled(root, self.title)?;
        let all = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter().copied())
                .filter(usable2)
        };
        let x = axis_range(extent(all().map(|p| p.0)));
        let y = axis_range(extent(all().map(|p| p.1)));
        let mut chart = ChartBuilder::on(&area)
            .margin_left(16)
            .margin_right(30)
            .margin_bottom(12)
            .x_label_area_size(80)
            .y_label_area_size(120)
            .build_cartesian_2d(x.clone(), y.clone())?;
        draw_mesh(&mut chart, Some(self.x_label), self.y_label, true)?;
        for (i, s) in self.series.iter().enumerate() {
            draw_curve(&mut chart, s, i)?;
        }
        if all().next().is_none() {
            no_data_note(&chart)?;
        }
        let labels: Vec<&str> = self
            .series
            .iter()
            .map(|s| s.label.as_str())
            .filter(|l| !l.is_empty())
            .collect();
        if !labels.is_empty() {
            let px = chart.plotting_area().dim_in_pixel();
            let corner = legend_corner(all(), &x, &y, px, legend_size(&labels));
            draw_legend(&mut chart, corner)?;
        }
        Ok(())
    }
}

struct PanelsFigure<'a> {
    title: &'a str,
    x_label: &'a str,
    panels: &'a [(String, Vec<Series>)],
}

impl Figure for PanelsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let mut area = titled(root, self.title)?;
        if self.panels.is_empty() {
            let mut chart = ChartBuilder::on(&area)
                .margin_left(16)
                .margin_right(30)
                .x_label_area_size(80)
                .y_label_area_size(120)
                .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
            draw_mesh(&mut chart, Some(self.x_label), "", true)?;
            return no_data_note(&chart);
        }
        let all_x = self
            .panels
            .iter()
            .flat_map(|(_, series)| series.iter())
            .flat_map(|s| s.points.iter().copied())
            .filter(usable2)
            .map(|p| p.0);
        let x = axis_range(extent(all_x));
        let label_sets: Vec<Vec<&str>> = self
            .panels
            .iter()
            .map(|(_, series)| {
                series
                    .iter()
                    .map(|s| s.label.as_str())
                    .filter(|l| !l.is_empty())
                    .collect()
            })
            .collect();
        // The same series everywhere: one legend, in a row under the title, where it hides nothing (a panel is too
        // short to hold a legend of four or five entries without covering its curves).
        let one_legend = label_sets.windows(2).all(|w| w[0] == w[1]);
        if one_legend && !label_sets[0].is_empty() {
            let entries: Vec<(&str, RGBColor)> = self.panels[0]
                .1
                .iter()
                .enumerate()
                .filter(|(_, s)| !s.label.is_empty())
                .map(|(i, s)| (s.label.as_str(), colour(i)))
                .collect();
            area = legend_row(&area, &entries)?;
        }

        // Equal plot heights: the panels share the x axis, so only the last one has tick labels and the x label.
        const GAP_H: i32 = 14;
        const TICKS_H: i32 = 44;
        const X_DESC_H: i32 = 46;
        let n = self.panels.len() as i32;
        let (_, total_h) = area.dim_in_pixel();
        let plot_h = ((total_h as i32 - (n - 1) * GAP_H - TICKS_H - X_DESC_H - 8) / n).max(1);
        let mut rest = area.clone();
        for (k, (y_label, series)) in self.panels.iter().enumerate() {
            let last = k as i32 == n - 1;
            let (panel, below) = if last {
                (rest.clone(), rest.clone())
            } else {
                rest.split_vertically(plot_h + GAP_H)
            };
            rest = below;
            let points = || {
                series
                    .iter()
                    .flat_map(|s| s.points.iter().copied())
                    .filter(usable2)
            };
            let y = axis_range(extent(points().map(|p| p.1)));
            let mut chart = ChartBuilder::on(&panel)
                .margin_left(16)
                .margin_right(30)
                .margin_bottom(if last { 8 } else { 0 })
                .x_label_area_size(if last { TICKS_H + X_DESC_H } else { GAP_H })
                .y_label_area_size(120)
                .build_cartesian_2d(x.clone(), y.clone())?;
            draw_mesh(&mut chart, last.then_some(self.x_label), y_label, last)?;
            for (i, s) in series.iter().enumerate() {
                draw_curve(&mut chart, s, i)?;
            }
            if points().next().is_none() {
                no_data_note(&chart)?;
            }
            let labels = &label_sets[k];
            if !labels.is_empty() && !one_legend {
                let px = chart.plotting_area().dim_in_pixel();
                let corner = legend_corner(points(), &x, &y, px, legend_size(labels));
                draw_legend(&mut chart, corner)?;
            }
        }
        Ok(())
    }
}

/// One legend row: its width so far and its entries (label, colour, text width).
type LegendRow<'a> = (i32, Vec<(&'a str, RGBColor, i32)>);
/// A legend laid out in rows across `area`, centred at its top, on a white semi-opaque box; returns the area under
/// it.
fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, RGBColor)],
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    const SWATCH: i32 = 32;
    const GAP: i32 = 10;
    const SPACING: i32 = 36;
    const PAD: i32 = 10;
    let style = font(LABEL_PX).pos(Pos::new(HPos::Left, VPos::Center));
    let row_h = (LABEL_PX * 1.4) as i32;
    let (area_w, _) = area.dim_in_pixel();
    let max_w = area_w as i32 - 80;
    // Greedy rows of (label, colour, text width).
    let mut rows: Vec<LegendRow> = vec![(0, Vec::new())];
    for (label, c) in entries {
        let text_w = area.estimate_text_size(label, &style)?.0 as i32;
        let w = SWATCH + GAP + text_w;
        let row = rows.last_mut().expect("one row at least");
        let needed = if row.1.is_empty() {
            w
        } else {
            row.0 + SPACING + w
        };
        if needed > max_w && !row.1.is_empty() {
            rows.push((w, vec![(*label, *c, text_w)]));
        } else {
            row.0 = needed;
            row.1.push((*label, *c, text_w));
        }
    }
    let box_w = rows.iter().map(|r| r.0).max().unwrap_or(0) + 2 * PAD;
    let box_h = rows.len() as i32 * row_h + 2 * PAD;
    let (x0, y0) = ((area_w as i32 - box_w) / 2, 4);
    let corners = [(x0, y0), (x0 + box_w, y0 + box_h)];
    area.draw(&Rectangle::new(corners, WHITE.mix(0.85).filled()))?;
    area.draw(&Rectangle::new(corners, BLACK.mix(0.5).stroke_width(1)))?;
    for (r, (row_w, items)) in rows.iter().enumerate() {
        let mut x = (area_w as i32 - row_w) / 2;
        let cy = y0 + PAD + r as i32 * row_h + row_h / 2;
        for (label, c, text_w) in items {
            area.draw(&PathElement::new(
                vec![(x, cy), (x + SWATCH, cy)],
                c.stroke_width(3),
            ))?;
            area.draw_text(label, &style, (x + SWATCH + GAP, cy))?;
            x += SWATCH + GAP + text_w + SPACING;
        }
    }
    Ok(area.split_vertically(y0 + box_h + 6).1)
}

struct Trajectory3dFigure<'a> {
    title: &'a str,
    series: &'a [Series3],
}

impl Figure for Trajectory3dFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let area = titled(root, self.title)?;
        let all = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter().copied())
                .filter(usable3)
        };
        let x = axis_range(extent(all().map(|p| p.0)));
        let y = axis_range(extent(all().map(|p| p.1)));
        let z = axis_range(extent(all().map(|p| p.2)));
        // plotters' second 3-D axis is the vertical one, and its frame is right-handed: world (x, y, z) is drawn as
        // (x, z, -y), a rotation (not a mirror image: a counter-clockwise circle stays counter-clockwise), and the
        // third axis' tick labels are negated back.
        let to_chart = |(px, py, pz): (f64, f64, f64)| (px, pz, -py);
        let minus_y = (-y.end)..(-y.start);
        let mut chart = ChartBuilder::on(&area).margin(20).build_cartesian_3d(
            x.clone(),
            z.clone(),
            minus_y.clone(),
        )?;
        chart.with_projection(|mut p| {
            p.yaw = 0.6;
            p.pitch = 0.3;
            p.scale = 0.85;
            p.into_matrix()
        });
        let plain = |v: &f64| tick_text(*v);
        let negated = |v: &f64| tick_text(-*v);
        chart
            .configure_axes()
            .label_style(font(TICK_PX))
            .x_labels(6)
            .y_labels(5)
            .z_labels(6)
            .x_formatter(&plain)
            .y_formatter(&plain)
            .z_formatter(&negated)
            .max_light_lines(1)
            .bold_grid_style(BLACK.mix(0.15))
            .light_grid_style(TRANSPARENT)
            .axis_panel_style(BLACK.mix(0.04))
            .tick_size(8)
            .draw()?;
        // plotters' 3-D axes have no titles: write them beyond the tick labels of the edges the axes are drawn on
        // (for this view: x along the front-left bottom edge, y along the front-right one, z up the left one).
        let label = font(LABEL_PX).pos(Pos::new(HPos::Center, VPos::Center));
        let (xm, ym) = ((x.start + x.end) / 2.0, (y.start + y.end) / 2.0);
        let (dx, dy, dz) = (x.end - x.start, y.end - y.start, z.end - z.start);
        let titles = [
            ("x (m)", to_chart((xm, y.start - 0.32 * dy, z.start))),
            ("y (m)", to_chart((x.end + 0.3 * dx, ym, z.start))),
            ("z (m)", to_chart((x.start, y.start, z.end + 0.12 * dz))),
        ];
        chart.draw_series(titles.iter().map(|(t, p)| Text::new(*t, *p, label.clone())))?;
        for (i, s) in self.series.iter().enumerate() {
            let c = colour(i);
            let pieces = runs(&s.points, usable3);
            let first = pieces.first().cloned().unwrap_or_default();
            let anno = chart.draw_series(LineSeries::new(
                first.into_iter().map(to_chart),
                c.stroke_width(LINE_PX),
            ))?;
            if !s.label.is_empty() {
                anno.label(s.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 32, y)], c.stroke_width(3))
                });
            }
            for piece in pieces.iter().skip(1) {
                chart.draw_series(LineSeries::new(
                    piece.iter().copied().map(to_chart),
                    c.stroke_width(LINE_PX),
                ))?;
            }
            let dots = pieces
                .iter()
                .filter(|p| p.len() == 1)
                .map(|p| Circle::new(to_chart(p[0]), 3, c.filled()));
            chart.draw_series(dots)?;
        }
        if all().next().is_none() {
            no_data_note(&chart)?;
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// A tick value: the shortest decimal (up to 10 places) with at least one place ("1.0", "0.05", as plotters writes
/// its own), or scientific notation ("1e300", "2.5e-5") for very large or very small magnitudes, which would
/// otherwise not fit beside the axis.
fn tick_text(v: f64) -> String {
    let a = v.abs();
    if a < 1e-10 * (1.0 + a) {
        return "0.0".to_string();
    }
    if !(1e-4..1e6).contains(&a) {
        let text = format!("{v:.6e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        return format!("{mantissa}e{exponent}");
    }
    let text = format!("{v:.10}");
    let text = text.trim_end_matches('0');
    if text.ends_with('.') {
        format!("{text}0")
    } else {
        text.to_string()
    }
}

/// Quantile `q` of sorted `v` (linear interpolation between closest ranks, numpy's default).
fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < v.len() {
        v[i] + (v[i + 1] - v[i]) * frac
    } else {
        v[i]
    }
}

/// Writes `names` under the x axis of `chart`, centred on x = 0, 1, 2, …
fn category_labels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart2d<'_, DB>,
    names: impl Iterator<Item = String>,
    y_bottom: f64,
) -> DrawResult<DB> {
    // Labels may have several lines (`"RLQR\nA1+2"`); with many categories the font shrinks until the widest line
    // fits its slot, so neighbouring labels never overlap.
    let names: Vec<String> = names.collect();
    let slot = if names.len() > 1 {
        let (a, _) = chart.backend_coord(&(0.0, y_bottom));
        let (b, _) = chart.backend_coord(&(1.0, y_bottom));
        (b - a).abs() - 6
    } else {
        i32::MAX
    };
    let mut px_size = LABEL_PX;
    while px_size > 11.0 {
        let probe = font(px_size);
        let widest = names
            .iter()
            .flat_map(|n| n.lines())
            .map(|l| root.estimate_text_size(l, &probe).map(|(w, _)| w as i32))
            .try_fold(0, |m, w| w.map(|w| m.max(w)))?;
        if widest <= slot {
            break;
        }
        px_size -= 1.0;
    }
    let style = font(px_size).pos(Pos::new(HPos::Center, VPos::Top));
    let line_h = (px_size * 1.25) as i32;
    for (i, name) in names.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64, y_bottom));
        for (k, line) in name.lines().enumerate() {
            root.draw_text(line, &style, (px, py + 12 + k as i32 * line_h))?;
        }
    }
    Ok(())
}

struct BoxplotFigure<'a> {
    title: &'a str,
    y_label: &'a str,
    groups: &'a [(String, Vec<f64>)],
}

impl Figure for BoxplotFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let area = titled(root, self.title)?;
        let samples: Vec<Vec<f64>> = self
            .groups
            .iter()
            .map(|(_, v)| {
                let mut v: Vec<f64> = v.iter().copied().filter(|v| usable(*v)).collect();
                v.sort_by(f64::total_cmp);
                v
            })
            .collect();
        let n = self.groups.len().max(1) as f64;
        let x = -0.5..(n - 0.5);
        let y = axis_range(extent(samples.iter().flatten().copied()));
        let mut chart = ChartBuilder::on(&area)
            .margin_left(16)
            .margin_right(30)
            .margin_bottom(12)
            .x_label_area_size(70)
            .y_label_area_size(120)
            .build_cartesian_2d(x, y.clone())?;
        {
            let mut mesh = chart.configure_mesh();
            mesh.disable_x_mesh()
                .bold_line_style(GRID.stroke_width(1))
                .light_line_style(TRANSPARENT)
                .axis_style(BLACK.stroke_width(1))
                .label_style(font(TICK_PX))
                .axis_desc_style(font(LABEL_PX))
                .x_labels(0)
                .y_labels(8)
                .y_label_formatter(&|v| tick_text(*v))
                .y_desc(self.y_label)
                .draw()?;
        }
        const HALF: f64 = 0.3;
        for (i, v) in samples.iter().enumerate() {
            if v.is_empty() {
                continue;
            }
            let (c, xi) = (colour(i), i as f64);
            let (q1, median, q3) = (quantile(v, 0.25), quantile(v, 0.5), quantile(v, 0.75));
            let iqr = q3 - q1;
            let low = v
                .iter()
                .copied()
                .find(|s| *s >= q1 - 1.5 * iqr)
                .unwrap_or(q1);
            let high = v
                .iter()
                .rev()
                .copied()
                .find(|s| *s <= q3 + 1.5 * iqr)
                .unwrap_or(q3);
            let edge = c.stroke_width(LINE_PX);
            chart.draw_series([
                Rectangle::new(
                    [(xi - HALF, q1), (xi + HALF, q3)],
                    lighten(c, 0.75).filled(),
                ),
                Rectangle::new([(xi - HALF, q1), (xi + HALF, q3)], edge),
            ])?;
            chart.draw_series([
                PathElement::new(vec![(xi, q3), (xi, high)], edge),
                PathElement::new(vec![(xi, q1), (xi, low)], edge),
                PathElement::new(vec![(xi - HALF / 2.0, high), (xi + HALF / 2.0, high)], edge),
                PathElement::new(vec![(xi - HALF / 2.0, low), (xi + HALF / 2.0, low)], edge),
                PathElement::new(
                    vec![(xi - HALF, median), (xi + HALF, median)],
                    BLACK.stroke_width(3),
                ),
            ])?;
            // Every sample, spread a little sideways (deterministically) so equal values stay visible.
            let count = v.len();
            let dots = v.iter().enumerate().map(|(k, s)| {
                let spread = if count > 1 {
                    (k as f64 / (count - 1) as f64 - 0.5) * HALF
                } else {
                    0.0
                };
                Circle::new((xi + spread, *s), 5, ShapeStyle::from(&c.mix(0.9)).filled())
            });
            chart.draw_series(dots)?;
            let rims = v.iter().enumerate().map(|(k, s)| {
                let spread = if count > 1 {
                    (k as f64 / (count - 1) as f64 - 0.5) * HALF
                } else {
                    0.0
                };
                Circle::new((xi + spread, *s), 5, BLACK.stroke_width(1))
            });
            chart.draw_series(rims)?;
        }
        category_labels(
            root,
            &chart,
            self.groups.iter().map(|(name, _)| name.clone()),
            y.start,
        )?;
        if samples.iter().all(|v| v.is_empty()) {
            no_data_note(&chart)?;
        }
        Ok(())
    }
}

struct StackedBarsFigure<'a> {
    title: &'a str,
    y_label: &'a str,
    categories: &'a [String],
    parts: &'a [(String, Vec<f64>)],
}

impl StackedBarsFigure<'_> {
    /// Part `j` of category `i`, 0 when missing or unusable.
    fn value(&self, j: usize, i: usize) -> f64 {
        match self.parts[j].1.get(i) {
            Some(v) if usable(*v) && *v > 0.0 => *v,
            _ => 0.0,
        }
    }
}

impl Figure for StackedBarsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let area = titled(root, self.title)?;
        // The legend gets its own column right of the bars: a full bar (100 %) leaves no free corner inside.
        let labels: Vec<&str> = self.parts.iter().map(|(l, _)| l.as_str()).collect();
        let legend_w = if labels.is_empty() {
            0.0
        } else {
            legend_size(&labels).0.max(120.0) + 30.0
        };
        let (area_w, _) = area.dim_in_pixel();
        let (bars_area, legend_area) = area.split_horizontally(area_w as i32 - legend_w as i32);

        let n = self.categories.len();
        let totals: Vec<f64> = (0..n)
            .map(|i| (0..self.parts.len()).map(|j| self.value(j, i)).sum())
            .collect();
        let top = totals.iter().copied().fold(0.0, f64::max);
        let y = if top > 0.0 { 0.0..top * 1.05 } else { 0.0..1.0 };
        let x = -0.5..(n.max(1) as f64 - 0.5);
        let mut chart = ChartBuilder::on(&bars_area)
            .margin_left(16)
            .margin_right(10)
            .margin_bottom(12)
            .x_label_area_size(70)
            .y_label_area_size(120)
            .build_cartesian_2d(x, y.clone())?;
        {
            let mut mesh = chart.configure_mesh();
            mesh.disable_x_mesh()
                .bold_line_style(GRID.stroke_width(1))
                .light_line_style(TRANSPARENT)
                .axis_style(BLACK.stroke_width(1))
                .label_style(font(TICK_PX))
                .axis_desc_style(font(LABEL_PX))
                .x_labels(0)
                .y_labels(8)
                .y_label_formatter(&|v| tick_text(*v))
                .y_desc(self.y_label)
                .draw()?;
        }
        const HALF: f64 = 0.3;
        let value_style = font(TICK_PX).pos(Pos::new(HPos::Center, VPos::Center));
        let text_h = root.estimate_text_size("63.8 %", &value_style)?.1 as i32;
        for i in 0..n {
            let xi = i as f64;
            let mut base = 0.0;
            for j in 0..self.parts.len() {
                let v = self.value(j, i);
                if v <= 0.0 {
                    continue;
                }
                let fill = lighten(colour(j), 0.45);
                let corners = [(xi - HALF, base), (xi + HALF, base + v)];
                chart.draw_series([
                    Rectangle::new(corners, fill.filled()),
                    Rectangle::new(corners, WHITE.stroke_width(1)),
                ])?;
                let (cx, y0) = chart.backend_coord(&(xi, base));
                let (_, y1) = chart.backend_coord(&(xi, base + v));
                if (y0 - y1).abs() >= text_h + 4 {
                    root.draw_text(&format!("{v:.1} %"), &value_style, (cx, (y0 + y1) / 2))?;
                }
                base += v;
            }
        }
        category_labels(root, &chart, self.categories.iter().cloned(), y.start)?;
        if top <= 0.0 {
            no_data_note(&chart)?;
        }

        // Legend: parts top to bottom as stacked, in a white box beside the bars.
        if !labels.is_empty() {
            let style = font(LABEL_PX).pos(Pos::new(HPos::Left, VPos::Center));
            let row = (LABEL_PX * 1.4) as i32;
            let (pad, swatch) = (12, 30);
            let text_w = labels
                .iter()
                .map(|l| root.estimate_text_size(l, &style).map(|s| s.0 as i32))
                .collect::<Result<Vec<_>, _>>()?
                .into_iter()
                .max()
                .unwrap_or(0);
            let (bx, by) = (10, 60);
            let (bw, bh) = (
                pad * 3 + swatch + text_w,
                pad * 2 + row * labels.len() as i32,
            );
            legend_area.draw(&Rectangle::new(
                [(bx, by), (bx + bw, by + bh)],
                WHITE.mix(0.85).filled(),
            ))?;
            legend_area.draw(&Rectangle::new(
                [(bx, by), (bx + bw, by + bh)],
                BLACK.mix(0.5).stroke_width(1),
            ))?;
            for (r, j) in (0..self.parts.len()).rev().enumerate() {
                let cy = by + pad + row * r as i32 + row / 2;
                let fill = lighten(colour(j), 0.45);
                legend_area.draw(&Rectangle::new(
                    [(bx + pad, cy - row / 3), (bx + pad + swatch, cy + row / 3)],
                    fill.filled(),
                ))?;
                legend_area.draw_text(labels[j], &style, (bx + pad * 2 + swatch, cy))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_texts_are_short() {
        assert_eq!(tick_text(1.0), "1.0");
        assert_eq!(tick_text(0.05), "0.05");
        assert_eq!(tick_text(0.1 + 0.2), "0.3");
        assert_eq!(tick_text(-0.0), "0.0");
        assert_eq!(tick_text(1e-17), "0.0");
        assert_eq!(tick_text(-2.5e-5), "-2.5e-5");
        assert_eq!(tick_text(1e300), "1e300");
        assert_eq!(tick_text(250000.0), "250000.0");
    }

    #[test]
    fn axis_ranges_have_a_margin_and_are_never_empty() {
        assert_eq!(axis_range(None), 0.0..1.0);
        let r = axis_range(Some((0.0, 10.0)));
        assert!((r.start + 0.5).abs() < 1e-12 && (r.end - 10.5).abs() < 1e-12);
        let r = axis_range(Some((2.0, 2.0)));
        assert!(r.start < 2.0 && r.end > 2.0);
        let r = axis_range(Some((0.0, 0.0)));
        assert!(r.start < 0.0 && r.end > 0.0);
        let r = axis_range(Some((-1e300, 1e300)));
        assert!(r.start.is_finite() && r.end.is_finite() && r.start < r.end);
    }

    #[test]
    fn quartiles_interpolate_like_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(
            (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75)),
            (2.0, 3.0, 4.0)
        );
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!((quantile(&v, 0.25), quantile(&v, 0.5)), (1.75, 2.5));
        assert_eq!(quantile(&[7.0], 0.75), 7.0);
    }
}
