//! Stacked panels sharing one x axis ([`panels`]): x, y, z, ψ against time, with one legend row above them when
//! every panel shows the same series.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    axis_range, colour, draw_curve, draw_legend, draw_mesh, extent, font, legend_corner,
    legend_size, no_data_note, render, titled, usable2, DrawResult, Figure, Series, LABEL_PX,
    PANELS_SIZE,
};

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
