//! Drawing: figures and reports say WHAT to draw, this module draws it.
//!
//! - [`plot`]: line charts ([`plot::Chart`]: axes, ranges, series, legend) and grouped bars
//!   ([`plot::BarChart`]), rendered by plotters' SVG backend;
//! - [`network`]: contact networks ([`network::NetworkStyle`]: discs, contacts, highlights,
//!   principal axes, and the overlays a figure needs: a profile over the network, a colour
//!   legend, a zoom into part of it);
//! - [`fields`]: colour maps of coarse-grained fields and the row profile V(X);
//! - [`Drawing`], [`stack`] and [`grid`]: whole drawings placed into one SVG.
//!
//! No caller edits the text of an SVG: a drawing is built from its description in one pass,
//! and the layouts place drawings by their known sizes, not by parsing what was written.

mod bars;
mod chart;
pub mod fields;
mod frame;
pub mod network;
pub mod plot;
pub mod ticks;

/// A finished SVG drawing: its root element's size and view box, and its content.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawing {
    /// Width and height in whole pixels, as written in the root element.
    pub width: f64,
    pub height: f64,
    /// The `viewBox` attribute's value.
    view_box: String,
    /// Further root attributes (font defaults).
    attrs: &'static str,
    body: String,
}

/// `v` rounded as SVG attributes print it (`{:.0}`: halves to even), so that the layouts
/// compute with the size the document states.
pub(crate) fn whole_px(v: f64) -> f64 {
    format!("{v:.0}").parse().unwrap_or(v)
}

impl Drawing {
    /// A drawing of `width × height` pixels showing the user-space box `view_box`.
    pub fn new(width: f64, height: f64, view_box: String, attrs: &'static str) -> Self {
        Drawing {
            width: whole_px(width),
            height: whole_px(height),
            view_box,
            attrs,
            body: String::new(),
        }
    }

    /// Append SVG elements (written by the renderer that owns this drawing).
    pub(crate) fn push(&mut self, elements: &str) {
        self.body.push_str(elements);
    }

    /// The standalone SVG document.
    pub fn svg(&self) -> String {
        self.placed("")
    }

    /// The document as a nested `<svg>` with `position` attributes (`x=".." y=".." `).
    fn placed(&self, position: &str) -> String {
        let mut s = format!(
            r#"<svg {position}xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="{}""#,
            self.width, self.height, self.view_box
        );
        if !self.attrs.is_empty() {
            s.push(' ');
            s.push_str(self.attrs);
        }
        s.push('>');
        s.push_str(&self.body);
        s.push_str("</svg>");
        s
    }
}

/// The outer document of a layout of `w × h` pixels.
fn frame(w: f64, h: f64, body: &str) -> String {
    format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}">{body}</svg>"#
    )
}

/// Drawings stacked vertically (10 px apart) in one SVG.
pub fn stack(parts: &[Drawing]) -> String {
    let mut y = 0.0;
    let mut body = String::new();
    let mut wmax: f64 = 0.0;
    for p in parts {
        wmax = wmax.max(p.width);
        body.push_str(&p.placed(&format!("y=\"{y:.0}\" ")));
        y += p.height + 10.0;
    }
    frame(wmax, y, &body)
}

/// Drawings in a grid of `cols` columns (cells of the largest drawing's size plus 10 px).
pub fn grid(parts: &[Drawing], cols: usize) -> String {
    let cols = cols.max(1);
    let cw = parts.iter().map(|p| p.width).fold(0.0, f64::max) + 10.0;
    let ch = parts.iter().map(|p| p.height).fold(0.0, f64::max) + 10.0;
    let mut body = String::new();
    for (k, p) in parts.iter().enumerate() {
        let (x, y) = ((k % cols) as f64 * cw, (k / cols) as f64 * ch);
        body.push_str(&p.placed(&format!("x=\"{x:.0}\" y=\"{y:.0}\" ")));
    }
    let (w, h) = (
        cols.min(parts.len()) as f64 * cw,
        parts.len().div_ceil(cols) as f64 * ch,
    );
    frame(w, h, &body)
}

/// Text for SVG content: `&`, `<` and `>` escaped.
pub fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn box_of(w: f64, h: f64) -> Drawing {
        let mut d = Drawing::new(w, h, format!("0 0 {w:.0} {h:.0}"), "");
        d.push(r#"<rect width="1" height="1"/>"#);
        d
    }

    #[test]
    fn stack_places_drawings_below_each_other_by_their_sizes() {
        let s = stack(&[box_of(100.0, 50.4), box_of(80.0, 20.0)]);
        assert!(
            s.starts_with(r#"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="90" "#),
            "{s}"
        );
        assert!(
            s.contains(r#"<svg y="0" xmlns"#) && s.contains(r#"<svg y="60" xmlns"#),
            "{s}"
        );
        assert_eq!(s.matches("</svg>").count(), 3);
    }

    #[test]
    fn grid_fills_rows_of_cols_cells() {
        let parts: Vec<Drawing> = (0..3).map(|_| box_of(100.0, 40.0)).collect();
        let s = grid(&parts, 2);
        assert!(s.contains(r#"<svg x="110" y="0" "#), "{s}");
        assert!(s.contains(r#"<svg x="0" y="50" "#), "{s}");
        assert!(s.contains(r#"width="220" height="100""#), "{s}");
    }

    #[test]
    fn sizes_are_rounded_as_written() {
        assert_eq!(whole_px(2.5), 2.0);
        assert_eq!(whole_px(3.5), 4.0);
        assert_eq!(box_of(10.6, 3.2).svg().matches("width=\"11\"").count(), 1);
    }
}
