//! Small SVG charts (plotters' SVG backend) returned as strings, so that they can be written
//! as files or inlined into the HTML report.
//!
//! Every chart gets the same typography: ticks chosen here (1-2-5 steps on linear axes,
//! decades 10ⁿ on log axes, 1-2-5 mantissas when a log axis spans less than two decades),
//! labels printed with the precision the tick step needs (no `0.30000000000000004`), a true
//! minus sign, the legend in a strip to the right of the plot (it never covers data), a
//! colour-blind-safe palette with a distinct marker shape per series (readable in grey).
//! A chart whose points all share one x value is drawn as bars ([`BarChart`]): an axis with
//! a single point says nothing. Categorical data (one value per integrator, engine…) is
//! drawn as grouped bars, never as lines between categories.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;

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

/// Okabe–Ito: distinguishable for the common colour-vision deficiencies.
const PALETTE: [(u8, u8, u8); 8] = [
    (0, 114, 178),
    (213, 94, 0),
    (0, 158, 115),
    (204, 121, 167),
    (230, 159, 0),
    (86, 180, 233),
    (0, 0, 0),
    (153, 153, 153),
];

fn palette(k: usize) -> RGBAColor {
    if k < PALETTE.len() {
        let (r, g, b) = PALETTE[k];
        RGBColor(r, g, b).to_rgba()
    } else {
        Palette99::pick(k).to_rgba()
    }
}

/// Ticks of one axis: major (labelled) and minor positions, and the labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    pub major: Vec<f64>,
    pub minor: Vec<f64>,
    pub labels: Vec<String>,
}

impl Ticks {
    /// The label of the major tick nearest to `v` (plotters hands the tick values back).
    fn label(&self, v: f64) -> String {
        self.major
            .iter()
            .zip(&self.labels)
            .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
            .map(|(_, l)| l.clone())
            .unwrap_or_default()
    }
}

/// `n` in superscript digits: 10⁻⁹.
pub fn superscript(n: i32) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// Decimals needed to print multiples of `step` (a 1-2-5 step) exactly.
fn decimals(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 0;
    }
    (-(step.log10() + 1e-9).floor()).max(0.0) as usize
}

/// A typographic minus, and no "−0".
fn tidy(s: String) -> String {
    let t = s.replace('-', "−");
    if t.trim_start_matches('−')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        t.trim_start_matches('−').to_string()
    } else {
        t
    }
}

/// Labels for equally spaced values (spacing `step`): fixed decimals from the step, or a
/// common power of ten (2.5×10⁻⁹) when the values are very large or very small.
pub fn linear_labels(vals: &[f64], step: f64) -> Vec<String> {
    let amax = vals.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if amax >= 1e5 || (amax > 0.0 && amax < 1e-3) {
        let e = amax.log10().floor() as i32;
        let s = 10f64.powi(e);
        let d = decimals(step / s);
        vals.iter()
            .map(|&v| {
                if v.abs() < 0.5 * step {
                    "0".to_string()
                } else {
                    tidy(format!("{:.*}×10{}", d, v / s, superscript(e)))
                }
            })
            .collect()
    } else {
        let d = decimals(step);
        vals.iter().map(|&v| tidy(format!("{v:.d$}"))).collect()
    }
}

/// One value on a log axis: 10ⁿ, or m×10ⁿ, or a plain number between 0.001 and 10⁵.
fn log_label(v: f64) -> String {
    let e = v.log10().floor() as i32;
    let m = v / 10f64.powi(e);
    let (m, e) = if m >= 9.9995 { (1.0, e + 1) } else { (m, e) };
    let mantissa_1 = (m - 1.0).abs() < 1e-6;
    if (-3..5).contains(&e) {
        let d = (-e).max(0) as usize + if (m - m.round()).abs() < 1e-6 { 0 } else { 1 };
        return format!("{v:.d$}");
    }
    if mantissa_1 {
        format!("10{}", superscript(e))
    } else if (m - m.round()).abs() < 1e-6 {
        format!("{:.0}×10{}", m, superscript(e))
    } else {
        format!("{:.1}×10{}", m, superscript(e))
    }
}

fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let b = 10f64.powf(raw.log10().floor());
    let m = raw / b;
    let n = if m <= 1.0 + 1e-9 {
        1.0
    } else if m <= 2.0 + 1e-9 {
        2.0
    } else if m <= 5.0 + 1e-9 {
        5.0
    } else {
        10.0
    };
    n * b
}

/// Ticks of a linear axis over [lo, hi], about `target` labels, at multiples of a 1-2-5 step.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Ticks {
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    let major: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
    let m = step / 10f64.powf(step.log10().floor());
    let sub = step / if (m - 2.0).abs() < 1e-6 { 4.0 } else { 5.0 };
    let (j0, j1) = ((lo / sub).ceil() as i64, (hi / sub).floor() as i64);
    let minor = if j1 - j0 < 400 {
        (j0..=j1).map(|j| j as f64 * sub).collect()
    } else {
        Vec::new()
    };
    let labels = linear_labels(&major, step);
    Ticks {
        major,
        minor,
        labels,
    }
}

/// Ticks of a log axis over [lo, hi] (both > 0): decades (every k-th when there are many),
/// or 1-2-5 (then 1…9) mantissas on a short axis, or linear ticks on a very short one.
pub fn log_ticks(lo: f64, hi: f64) -> Ticks {
    let (a, b) = (lo.log10(), hi.log10());
    let d0 = (a - 1e-9).ceil() as i32;
    let d1 = (b + 1e-9).floor() as i32;
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let ndec = d1 - d0 + 1;
    if ndec >= 2 && b - a < 2.5 {
        // Two or three decades: 1-2-5 in each, so that the axis has more than two labels.
        let mut major = Vec::new();
        for d in (d0 - 1)..=d1 {
            for m in [1.0, 2.0, 5.0] {
                let v = m * 10f64.powi(d);
                if inside(v) {
                    major.push(v);
                }
            }
        }
        let mut minor = Vec::new();
        for d in (d0 - 1)..=d1 {
            for m in [3.0, 4.0, 6.0, 7.0, 8.0, 9.0] {
                let v = m * 10f64.powi(d);
                if inside(v) {
                    minor.push(v);
                }
            }
        }
        let labels = major.iter().map(|&v| log_label(v)).collect();
        return Ticks {
            major,
            minor,
            labels,
        };
    }
    if ndec >= 2 {
        let every = ((ndec as f64) / 7.0).ceil() as i32;
        let major: Vec<f64> = (d0..=d1)
            .filter(|d| d.rem_euclid(every) == 0)
            .map(|d| 10f64.powi(d))
            .collect();
        let mut minor = Vec::new();
        for d in (d0 - 1)..=d1 {
            if every == 1 {
                for m in 2..10 {
                    let v = m as f64 * 10f64.powi(d);
                    if inside(v) {
                        minor.push(v);
                    }
                }
            } else if d >= d0 && d.rem_euclid(every) != 0 {
                minor.push(10f64.powi(d));
            }
        }
        let labels = major
            .iter()
            .map(|&v| {
                let e = v.log10().round() as i32;
                format!("10{}", superscript(e))
            })
            .collect();
        return Ticks {
            major,
            minor,
            labels,
        };
    }
    let grid = |ms: &[f64]| -> Vec<f64> {
        let mut v = Vec::new();
        for d in (a.floor() as i32 - 1)..=(b.ceil() as i32) {
            for &m in ms {
                let x = m * 10f64.powi(d);
                if inside(x) {
                    v.push(x);
                }
            }
        }
        v
    };
    if hi / lo < 10.0 {
        // Less than a decade: equally spaced labels read better than a few mantissas.
        let mut t = linear_ticks(lo, hi, 5);
        t.minor.clear();
        return t;
    }
    let all = grid(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    for ms in [
        &[1.0, 2.0, 5.0][..],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0][..],
    ] {
        let major = grid(ms);
        if major.len() >= 3 {
            let minor = all.iter().cloned().filter(|v| !major.contains(v)).collect();
            let labels = major.iter().map(|&v| log_label(v)).collect();
            return Ticks {
                major,
                minor,
                labels,
            };
        }
    }
    let mut t = linear_ticks(lo, hi, 4);
    t.minor.clear();
    t
}

/// Ticks for an axis, log or linear, with about `target` labels on a linear one.
pub fn ticks(lo: f64, hi: f64, log: bool, target: usize) -> Ticks {
    if log {
        log_ticks(lo, hi)
    } else {
        linear_ticks(lo, hi, target)
    }
}

/// An f64 axis (linear or log) whose major and minor ticks are ours.
struct Keyed<R: Ranged<ValueType = f64>> {
    inner: R,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl<R: Ranged<ValueType = f64>> Ranged for Keyed<R> {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;
    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }
    fn range(&self) -> Range<f64> {
        self.inner.range()
    }
    fn axis_pixel_range(&self, limit: (i32, i32)) -> Range<i32> {
        self.inner.axis_pixel_range(limit)
    }
}

fn linear_axis(r: Range<f64>, t: &Ticks) -> Keyed<RangedCoordf64> {
    Keyed {
        inner: r.into(),
        major: t.major.clone(),
        minor: t.minor.clone(),
    }
}

fn log_axis(r: Range<f64>, t: &Ticks) -> Keyed<LogCoord<f64>> {
    Keyed {
        inner: r.log_scale().into(),
        major: t.major.clone(),
        minor: t.minor.clone(),
    }
}

#[derive(Clone, Copy)]
enum Swatch {
    /// Line and/or marker of shape k.
    Series { line: bool, marker: Option<usize> },
    /// A filled box (bars).
    Box,
}

/// Legend strip width for these names (13 px sans-serif: ~5.5 px per character, and some
/// room for a wider fallback font).
fn legend_width(names: &[&str]) -> u32 {
    let n = names.iter().map(|s| s.chars().count()).max().unwrap_or(0);
    (n as u32 * 6 + 46).clamp(90, 300)
}

/// A marker of shape `k % 4` (circle, triangle, square, diamond) at pixel `c`.
fn draw_marker_px<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: (i32, i32),
    k: usize,
    color: RGBAColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let st = color.filled();
    match k % 4 {
        0 => area.draw(&Circle::new(c, 3, st)),
        1 => area.draw(&TriangleMarker::new(c, 4, st)),
        2 => area.draw(&Rectangle::new(
            [(c.0 - 3, c.1 - 3), (c.0 + 3, c.1 + 3)],
            st,
        )),
        _ => area.draw(&Polygon::new(
            vec![
                (c.0, c.1 - 4),
                (c.0 + 4, c.1),
                (c.0, c.1 + 4),
                (c.0 - 4, c.1),
            ],
            st,
        )),
    }
}

/// An SVG of a plot of `size` with its legend in a strip to the right (none without
/// entries). Drawing into a string cannot fail for lack of a device, so plotting errors are
/// ignored rather than abort a report over one chart.
fn svg_with_legend(
    size: (u32, u32),
    entries: &[(String, RGBAColor, Swatch)],
    draw: impl Fn(&DrawingArea<SVGBackend, Shift>),
) -> String {
    let names: Vec<&str> = entries.iter().map(|e| e.0.as_str()).collect();
    let lw = if entries.is_empty() {
        0
    } else {
        legend_width(&names)
    };
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (size.0 + lw, size.1)).into_drawing_area();
        let _ = root.fill(&WHITE);
        if lw > 0 {
            let (plot, legend) = root.split_horizontally(size.0);
            draw(&plot);
            let _ = draw_legend(&legend, entries);
        } else {
            draw(&root);
        }
        let _ = root.present();
    }
    out
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBAColor, Swatch)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    for (k, (name, color, swatch)) in entries.iter().enumerate() {
        let y = 44 + 18 * k as i32;
        match *swatch {
            Swatch::Series { line, marker } => {
                if line {
                    area.draw(&PathElement::new(
                        vec![(6, y), (30, y)],
                        color.stroke_width(2),
                    ))?;
                }
                if line && k % 2 == 1 {
                    // The dashed series: a gap in the sample line.
                    area.draw(&PathElement::new(
                        vec![(14, y), (18, y)],
                        WHITE.stroke_width(3),
                    ))?;
                }
                if let Some(m) = marker {
                    draw_marker_px(area, (18, y), m, *color)?;
                }
            }
            Swatch::Box => {
                area.draw(&Rectangle::new([(10, y - 5), (26, y + 5)], color.filled()))?;
            }
        }
        area.draw(&Text::new(
            name.clone(),
            (36, y),
            font.pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    Ok(())
}

/// Font size of a title that fits the plot's width (17 px, smaller for a long one; ~0.5 em
/// per character in sans-serif).
fn title_size(title: &str, width: u32) -> f64 {
    let n = title.chars().count().max(1) as f64;
    (f64::from(width.saturating_sub(24)) / (0.5 * n)).clamp(10.0, 17.0)
}

/// Width of the y label area for these labels (13 px font), plus room for the axis title.
fn y_area(labels: &[String]) -> u32 {
    let n = labels.iter().map(|s| s.chars().count()).max().unwrap_or(1);
    n as u32 * 7 + 34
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

/// Axis range of these values with a margin (`pad` of the span; on log axes at least 0.1
/// decade), (0.1, 10) or (0, 1) when there is nothing to draw.
fn value_range(vals: &[f64], log: bool, pad: f64) -> (f64, f64) {
    let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() || !hi.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        let p = ((b - a) * pad).max(0.1);
        (10f64.powf(a - p), 10f64.powf(b + p))
    } else {
        let p = ((hi - lo) * pad)
            .max(hi.abs().max(lo.abs()) * 1e-3)
            .max(1e-300);
        (lo - p, hi + p)
    }
}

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

/// A value above a bar: four significant digits, no float noise.
pub fn value_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        let d = (3 - e).max(0) as usize;
        tidy(format!("{v:.d$}"))
    } else {
        let m = v / 10f64.powi(e);
        tidy(format!("{m:.2}×10{}", superscript(e)))
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_labels_carry_the_precision_of_the_step() {
        let t = linear_ticks(0.0, 1.0, 10);
        assert_eq!(t.labels[3], "0.3");
        assert!(t.labels.iter().all(|l| l.len() <= 3), "{:?}", t.labels);
        let t = linear_ticks(-0.02, 0.03, 5);
        assert!(t.labels.contains(&"−0.01".to_string()), "{:?}", t.labels);
        assert!(t.labels.contains(&"0".to_string()) || t.labels.contains(&"0.00".to_string()));
        let t = linear_ticks(1e-9, 5e-9, 4);
        assert!(
            t.labels.iter().any(|l| l.contains("×10⁻⁹")),
            "{:?}",
            t.labels
        );
    }

    #[test]
    fn log_labels_are_powers_of_ten() {
        let t = log_ticks(1e-12, 1e-6);
        assert!(t.labels.contains(&"10⁻⁹".to_string()), "{:?}", t.labels);
        // Many decades: every other one labelled, at most eight labels.
        let t = log_ticks(1e-17, 1e-1);
        assert!(t.major.len() <= 8, "{:?}", t.labels);
        assert!(t.labels.contains(&"10⁻⁹".to_string()), "{:?}", t.labels);
        // Two to three decades: 1-2-5 labels.
        let t = log_ticks(0.3, 40.0);
        assert!(t.labels.contains(&"2".to_string()), "{:?}", t.labels);
        assert!(t.labels.contains(&"0.5".to_string()), "{:?}", t.labels);
        // Short axis: 1-2-5 mantissas or equal steps, distinct labels.
        let t = log_ticks(90.0, 700.0);
        assert!(t.major.len() >= 3, "{:?}", t.labels);
        let mut l = t.labels.clone();
        l.dedup();
        assert_eq!(l.len(), t.labels.len(), "{:?}", t.labels);
    }

    #[test]
    fn one_x_value_is_drawn_as_bars() {
        let svg = Chart::new("t", "particles", "ns")
            .log(true, false)
            .with(Series::new("native", vec![(231.0, 9.4)]))
            .svg();
        assert!(svg.contains("particles = 231"), "{svg}");
    }
}
