//! Stacked percentage bars with their values written on them ([`stacked_bars`]): the control composition figure.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    category_labels, colour, font, legend_size, lighten, no_data_note, render, tick_text, titled,
    usable, DrawResult, Figure, GRID, LABEL_PX, SIZE, TICK_PX,
};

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
