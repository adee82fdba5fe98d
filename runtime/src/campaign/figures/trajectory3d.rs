//! 3-D trajectories in a fixed right-handed view ([`trajectory3d`]), z drawn upwards.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    axis_range, colour, draw_legend, extent, font, no_data_note, render, runs, tick_text, titled,
    usable3, DrawResult, Figure, Series3, LABEL_PX, LINE_PX, SIZE, TICK_PX,
};

/// 3-D trajectories (Figs 8/11/14): axes x (m), y (m), z (m) labelled, a legend, a fixed readable view angle.
///
/// z is drawn upwards, in a right-handed frame seen from the front-left at about 35° azimuth and 17° elevation (x
/// along the front-left bottom edge, y along the front-right one), so a counter-clockwise circle looks
/// counter-clockwise from above. Each axis spans its own data (with 5 % margin), so a small altitude wobble fills the
/// height of the box. Series `i` gets palette colour `i`; the legend is outside the box, upper right.
pub fn trajectory3d(stem: &Path, title: &str, series: &[Series3]) -> Result<[PathBuf; 2], String> {
    render(stem, SIZE, &Trajectory3dFigure { title, series })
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
