//! Grouped bar charts: categorical data (one value per integrator, engine…) is drawn as
//! bars, never as lines between categories.

use super::frame::{
    linear_axis, log_axis, palette, svg_with_legend, title_size, y_area, Keyed, Swatch,
};
use super::ticks::{ticks, value_label, value_range};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Grouped bars: one cluster per category, one bar per group (series) in each, the value
/// printed above the bar when `value_labels`. NaN values are marked "n/a".
#[derive(Debug, Clone)]
pub struct BarChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_y: bool,
    pub categories: Vec<String>,
    /// (group name, one value per category).
    pub groups: Vec<(String, Vec<f64>)>,
    pub size: (u32, u32),
    pub value_labels: bool,
}

impl BarChart {
    pub fn svg(&self) -> String {
        let entries: Vec<(String, RGBAColor, Swatch)> = if self.groups.len() > 1 {
            self.groups
                .iter()
                .enumerate()
                .map(|(k, g)| (g.0.clone(), palette(k), Swatch::Box))
                .collect()
        } else {
            Vec::new()
        };
        svg_with_legend(self.size, &entries, |area| {
            let _ = self.draw(area);
        })
    }

    fn draw(
        &self,
        root: &DrawingArea<SVGBackend, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + '_>> {
        let n = self.categories.len().max(1);
        let vals: Vec<f64> = self
            .groups
            .iter()
            .flat_map(|g| g.1.iter().cloned())
            .filter(|v| v.is_finite() && (!self.log_y || *v > 0.0))
            .collect();
        let (y0, y1) = if self.log_y {
            value_range(&vals, true, 0.12)
        } else {
            let hi = vals.iter().cloned().fold(0.0, f64::max);
            let lo = vals.iter().cloned().fold(0.0, f64::min);
            let span = (hi - lo).max(1e-300);
            (
                if lo < 0.0 { lo - 0.12 * span } else { 0.0 },
                if hi > 0.0 || lo == 0.0 {
                    hi + 0.12 * span
                } else {
                    0.0
                },
            )
        };
        let y1 = if y1 > y0 { y1 } else { y0 + 1.0 };
        let yt = ticks(y0, y1, self.log_y, (self.size.1 / 60).max(3) as usize);
        let yf = |v: &f64| yt.label(*v);
        let centres: Vec<f64> = (0..n).map(|c| c as f64 + 0.5).collect();
        let cats = self.categories.clone();
        let xf = move |v: &f64| {
            let i = v.floor().max(0.0) as usize;
            cats.get(i).cloned().unwrap_or_default()
        };
        let mut b = ChartBuilder::on(root);
        b.caption(
            &self.title,
            ("sans-serif", title_size(&self.title, self.size.0)),
        )
        .margin(10)
        .margin_right(18)
        .x_label_area_size(if self.x_label.is_empty() { 30 } else { 48 })
        .y_label_area_size(y_area(&yt.labels));
        let ng = self.groups.len().max(1) as f64;
        let w = 0.8 / ng;
        let base = y0;
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_desc(&self.x_label)
                    .y_desc(&self.y_label)
                    .x_label_formatter(&xf)
                    .y_label_formatter(&yf)
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 14))
                    .bold_line_style(BLACK.mix(0.14))
                    .light_line_style(BLACK.mix(0.05))
                    .draw()?;
                let font = ("sans-serif", 11).into_font().color(&BLACK);
                for (g, (_, values)) in self.groups.iter().enumerate() {
                    let color = palette(g);
                    for (c, &v) in values.iter().enumerate().take(n) {
                        let xl = c as f64 + 0.1 + g as f64 * w;
                        let xc = xl + 0.5 * w;
                        let ok = v.is_finite() && (!self.log_y || v > 0.0);
                        if ok {
                            chart.draw_series(std::iter::once(Rectangle::new(
                                [(xl + 0.05 * w, base), (xl + 0.95 * w, v)],
                                color.filled(),
                            )))?;
                        }
                        if self.value_labels || !ok {
                            let (text, at) = if ok {
                                (value_label(v), v)
                            } else {
                                ("n/a".to_string(), base)
                            };
                            chart.draw_series(std::iter::once(Text::new(
                                text,
                                (xc, at),
                                font.pos(Pos::new(HPos::Center, VPos::Bottom)),
                            )))?;
                        }
                    }
                }
            }};
        }
        let xr = Keyed {
            inner: RangedCoordf64::from(0.0..n as f64),
            major: centres,
            minor: Vec::new(),
        };
        if self.log_y {
            body!(b.build_cartesian_2d(xr, log_axis(y0..y1, &yt))?)
        } else {
            body!(b.build_cartesian_2d(xr, linear_axis(y0..y1, &yt))?)
        }
        Ok(())
    }
}
