//! What every chart shares: the palette, axes whose ticks are ours, the title and label
//! areas, and the legend in a strip to the right of the plot (it never covers data).

use super::ticks::Ticks;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;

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

pub(super) fn palette(k: usize) -> RGBAColor {
    if k < PALETTE.len() {
        let (r, g, b) = PALETTE[k];
        RGBColor(r, g, b).to_rgba()
    } else {
        Palette99::pick(k).to_rgba()
    }
}

/// An f64 axis (linear or log) whose major and minor ticks are ours.
pub(super) struct Keyed<R: Ranged<ValueType = f64>> {
    pub(super) inner: R,
    pub(super) major: Vec<f64>,
    pub(super) minor: Vec<f64>,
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

pub(super) fn linear_axis(r: Range<f64>, t: &Ticks) -> Keyed<RangedCoordf64> {
    Keyed {
        inner: r.into(),
        major: t.major.clone(),
        minor: t.minor.clone(),
    }
}

pub(super) fn log_axis(r: Range<f64>, t: &Ticks) -> Keyed<LogCoord<f64>> {
    Keyed {
        inner: r.log_scale().into(),
        major: t.major.clone(),
        minor: t.minor.clone(),
    }
}

#[derive(Clone, Copy)]
pub(super) enum Swatch {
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
pub(super) fn draw_marker_px<DB: DrawingBackend>(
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
pub(super) fn svg_with_legend(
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
pub(super) fn title_size(title: &str, width: u32) -> f64 {
    let n = title.chars().count().max(1) as f64;
    (f64::from(width.saturating_sub(24)) / (0.5 * n)).clamp(10.0, 17.0)
}

/// Width of the y label area for these labels (13 px font), plus room for the axis title.
pub(super) fn y_area(labels: &[String]) -> u32 {
    let n = labels.iter().map(|s| s.chars().count()).max().unwrap_or(1);
    n as u32 * 7 + 34
}
