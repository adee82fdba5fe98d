//! Box plots, one box per group with every sample as a dot ([`boxplot`]): per-run errors per configuration.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    axis_range, category_labels, colour, extent, font, lighten, no_data_note, render, tick_text,
    titled, usable, DrawResult, Figure, GRID, LABEL_PX, LINE_PX, SIZE, TICK_PX,
};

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

#[cfg(test)]
mod tests {
    use super::*;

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
