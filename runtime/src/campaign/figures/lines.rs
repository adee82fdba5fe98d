//! Curves against time on one set of axes ([`lines`]): the tracking-error figures.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    axis_range, draw_curve, draw_legend, draw_mesh, extent, legend_corner, legend_size,
    no_data_note, render, titled, usable2, DrawResult, Figure, Series, SIZE,
};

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
