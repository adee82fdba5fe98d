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
//!
//! One file per kind of figure ([`lines()`], [`panels()`], [`trajectory3d()`], [`boxplot()`], [`stacked_bars()`]);
//! this file holds what they share: the look (sizes, fonts, palette), the axis, tick and legend helpers, and
//! `render`, which draws a figure on both backends and writes the two files through `crate::record`'s fresh-file
//! writers: a symlink planted where a figure goes is replaced by the figure, its target left alone.

mod boxplot;
mod lines;
mod panels;
mod stacked_bars;
mod trajectory3d;

pub use boxplot::boxplot;
pub use lines::lines;
pub use panels::panels;
pub use stacked_bars::stacked_bars;
pub use trajectory3d::trajectory3d;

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

static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
static REGISTER_FONT: Once = Once::new();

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
    crate::record::write_fresh(&svg, text.as_bytes())?;

    // PNG: drawn into a pixel buffer first, so that a failed drawing never leaves half a picture on disk, then
    // copied onto a file backend, which encodes it. That backend opens its file by name (following any link), so it
    // gets a staged name of `write_fresh_via`'s, then the file is moved onto `png`.
    let (w, h) = size;
    let mut pixels = vec![0u8; w as usize * h as usize * 3];
    guarded(|| {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        figure.draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("cannot draw {}: {e}", png.display()))?;
    crate::record::write_fresh_via(&png, |staged| {
        guarded(|| {
            let root = BitMapBackend::new(staged, size).into_drawing_area();
            let image: BitMapElement<'_, (i32, i32)> =
                BitMapElement::with_ref((0, 0), size, &pixels)
                    .ok_or_else(|| "pixel buffer of the wrong size".to_string())?;
            root.draw(&image).map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())
        })
        .map_err(|e| format!("cannot draw {}: {e}", png.display()))
    })?;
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
}
