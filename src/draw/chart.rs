//! Line charts: named series of (x, y) points on linear or log axes, a distinct marker shape
//! and dash per series. A chart whose points all share one x value is drawn as bars
//! ([`BarChart`]): an axis with a single point says nothing.

use super::bars::BarChart;
use super::frame::{linear_axis, log_axis, palette, svg_with_legend, title_size, y_area, Swatch};
use super::ticks::{ticks, value_label, value_range};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One named series of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Draw markers as well as the line.
    pub markers: bool,
    /// Join the points by a line (in the order given).
    pub line: bool,
    /// A fixed colour (RGB) instead of the palette's.
    pub color: Option<(u8, u8, u8)>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
            markers: true,
            line: true,
            color: None,
        }
    }
    /// Markers only (a scatter: points whose order means nothing, e.g. timings).
    pub fn scatter(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            line: false,
            ..Series::new(name, points)
        }
    }
}

#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
    /// Size of the plot (the legend strip, when there is one, is added to the width).
    pub size: (u32, u32),
}

impl Chart {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_x: false,
            log_y: false,
            series: Vec::new(),
            size: (640, 420),
        }
    }
    pub fn log(mut self, x: bool, y: bool) -> Self {
        self.log_x = x;
        self.log_y = y;
        self
    }
    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    fn legend_entries(&self) -> Vec<(String, RGBAColor, Swatch)> {
        if self.series.len() < 2 {
            return Vec::new();
        }
        self.series
            .iter()
            .enumerate()
            .map(|(k, s)| {
                (
                    s.name.clone(),
                    self.color(k),
                    Swatch::Series {
                        line: s.line,
                        marker: s.markers.then_some(k),
                    },
                )
            })
            .collect()
    }

    fn color(&self, k: usize) -> RGBAColor {
        match self.series[k].color {
            Some((r, g, b)) => RGBColor(r, g, b).to_rgba(),
            None => palette(k),
        }
    }

    /// Render to an SVG document. Points that cannot be drawn (non-finite, or ≤ 0 on a log
    /// axis) are left out. When every drawable point has the same x, the chart is drawn as
    /// bars (one group per series) at that x.
    pub fn svg(&self) -> String {
        let mut xs: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| self.usable(**p))
            .map(|p| p.0)
            .collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        if xs.len() == 1 {
            return self.as_bars(xs[0]).svg();
        }
        let entries = self.legend_entries();
        svg_with_legend(self.size, &entries, |area| {
            let _ = self.draw(area);
        })
    }

    /// The same data as bars at the one x value every point has.
    fn as_bars(&self, x: f64) -> BarChart {
        let xl = if x.fract() == 0.0 && x.abs() < 1e15 {
            format!("{x:.0}")
        } else {
            value_label(x)
        };
        let ys: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| self.usable(**p))
            .map(|p| p.1)
            .collect();
        let (lo, hi) = (
            ys.iter().cloned().fold(f64::INFINITY, f64::min),
            ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        BarChart {
            title: self.title.clone(),
            x_label: String::new(),
            y_label: self.y_label.clone(),
            // Bars start at zero on a linear axis unless the values span decades.
            log_y: self.log_y && lo > 0.0 && hi / lo >= 10.0,
            categories: vec![format!("{} = {xl}", self.x_label)],
            groups: self
                .series
                .iter()
                .map(|s| {
                    let v = s
                        .points
                        .iter()
                        .find(|p| self.usable(**p))
                        .map_or(f64::NAN, |p| p.1);
                    (s.name.clone(), vec![v])
                })
                .collect(),
            size: self.size,
            value_labels: true,
        }
    }

    fn usable(&self, (x, y): (f64, f64)) -> bool {
        x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0) && (!self.log_y || y > 0.0)
    }

    fn range(&self, pick: impl Fn(&(f64, f64)) -> f64, log: bool) -> (f64, f64) {
        let vals: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| self.usable(**p))
            .map(pick)
            .collect();
        value_range(&vals, log, 0.05)
    }

    fn draw(
        &self,
        root: &DrawingArea<SVGBackend, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + '_>> {
        let (x0, x1) = self.range(|p| p.0, self.log_x);
        let (y0, y1) = self.range(|p| p.1, self.log_y);
        let xt = ticks(x0, x1, self.log_x, (self.size.0 / 100).max(3) as usize);
        let yt = ticks(y0, y1, self.log_y, (self.size.1 / 60).max(3) as usize);
        let xf = |v: &f64| xt.label(*v);
        let yf = |v: &f64| yt.label(*v);
        let mut b = ChartBuilder::on(root);
        b.caption(
            &self.title,
            ("sans-serif", title_size(&self.title, self.size.0)),
        )
        .margin(10)
        .margin_right(18)
        .x_label_area_size(44)
        .y_label_area_size(y_area(&yt.labels));
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(&self.x_label)
                    .y_desc(&self.y_label)
                    .x_label_formatter(&xf)
                    .y_label_formatter(&yf)
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 14))
                    .bold_line_style(BLACK.mix(0.14))
                    .light_line_style(BLACK.mix(0.05))
                    .draw()?;
                // Solid lines first, then the dashed ones (every other series) over them:
                // a dashed curve over an identical solid one shows both.
                let order = (0..self.series.len())
                    .filter(|k| k % 2 == 0)
                    .chain((0..self.series.len()).filter(|k| k % 2 == 1));
                for k in order {
                    let s = &self.series[k];
                    let color = self.color(k);
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .cloned()
                        .filter(|p| self.usable(*p))
                        .collect();
                    if s.line && pts.len() > 1 {
                        if k % 2 == 1 {
                            chart.draw_series(DashedLineSeries::new(
                                pts.clone(),
                                9,
                                5,
                                color.stroke_width(2),
                            ))?;
                        } else {
                            chart
                                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
                        }
                    }
                    if s.markers {
                        let st = color.filled();
                        match k % 4 {
                            0 => {
                                chart.draw_series(pts.iter().map(|p| Circle::new(*p, 3, st)))?;
                            }
                            1 => {
                                chart.draw_series(
                                    pts.iter().map(|p| TriangleMarker::new(*p, 4, st)),
                                )?;
                            }
                            2 => {
                                chart.draw_series(pts.iter().map(|p| {
                                    EmptyElement::at(*p) + Rectangle::new([(-3, -3), (3, 3)], st)
                                }))?;
                            }
                            _ => {
                                chart.draw_series(pts.iter().map(|p| {
                                    EmptyElement::at(*p)
                                        + Polygon::new(vec![(0, -4), (4, 0), (0, 4), (-4, 0)], st)
                                }))?;
                            }
                        }
                    }
                }
            }};
        }
        let (xr, yr) = (x0..x1, y0..y1);
        match (self.log_x, self.log_y) {
            (false, false) => {
                body!(b.build_cartesian_2d(linear_axis(xr, &xt), linear_axis(yr, &yt))?)
            }
            (true, false) => body!(b.build_cartesian_2d(log_axis(xr, &xt), linear_axis(yr, &yt))?),
            (false, true) => body!(b.build_cartesian_2d(linear_axis(xr, &xt), log_axis(yr, &yt))?),
            (true, true) => body!(b.build_cartesian_2d(log_axis(xr, &xt), log_axis(yr, &yt))?),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_x_value_is_drawn_as_bars() {
        let svg = Chart::new("t", "particles", "ns")
            .log(true, false)
            .with(Series::new("native", vec![(231.0, 9.4)]))
            .svg();
        assert!(svg.contains("particles = 231"), "{svg}");
    }
}
