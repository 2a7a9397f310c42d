//! Contact networks drawn as physicists do: a line between the centres of every contact,
//! its width proportional to the normal force; optional highlights (contacts present in
//! only one of two results), principal-axis crosses scaled by the eigenvalues, and the
//! overlays a figure asks for: a dashed profile over the pile, a colour legend, a zoom.

pub use super::escape;
use super::{whole_px, Drawing};
use crate::io::ResultSet;
use crate::observe::{contact_key, Contact};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

/// What to draw of a contact network.
#[derive(Debug, Clone, Default)]
pub struct NetworkStyle {
    /// Contacts to draw in red (e.g. only in A) and in blue (only in B).
    pub red: BTreeSet<(i64, i64)>,
    pub blue: BTreeSet<(i64, i64)>,
    /// Draw the principal axes of S at every mobile particle.
    pub axes: bool,
    /// Draw the particle outlines.
    pub discs: bool,
    pub width_px: f64,
    pub title: String,
    /// Colour of individual contacts (overrides the default black; red/blue win).
    pub contact_color: BTreeMap<(i64, i64), String>,
    /// Fill of individual discs (drawn light, under the contacts) when `discs` is set.
    pub disc_fill: BTreeMap<usize, String>,
    /// A dashed profile over the network (e.g. V(X) of a row).
    pub profile: Option<Profile>,
    /// Colour swatches (colour, label) in a row below the title.
    pub legend: Vec<(String, String)>,
    /// Show only this part of the drawing.
    pub crop: Option<Crop>,
}

/// A profile over the pile: points (X, v) with X = 0 at the leftmost and 1 at the rightmost
/// mobile centre, v scaled so that the largest reaches 90 % of the pile's height.
#[derive(Debug, Clone, Default)]
pub struct Profile {
    pub points: Vec<(f64, f64)>,
    pub label: String,
}

/// A zoom: fractions (from, to) of the drawing's width and of its height (from the top),
/// shown 1.5 times larger; the title moves into the view on a white band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crop {
    pub x: (f64, f64),
    pub z: (f64, f64),
}

const FONT: &str = r#"font-family="sans-serif" font-size="12""#;

/// The map from pile coordinates to pixels: the particle extent (± one diameter) across
/// the width, 30 px above the pile for the title.
struct Frame {
    x0: f64,
    z0: f64,
    scale: f64,
    w: f64,
    h: f64,
    /// Widest contact line (the largest force): 0.35 of the first diameter.
    max_w: f64,
    fmax: f64,
}

impl Frame {
    fn of(r: &ResultSet, width_px: f64) -> Option<Frame> {
        let ps = &r.particles;
        let (mut x0, mut x1, mut z0, mut z1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in ps {
            x0 = x0.min(p.x - p.d);
            x1 = x1.max(p.x + p.d);
            z0 = z0.min(p.z - p.d);
            z1 = z1.max(p.z + p.d);
        }
        if !x0.is_finite() {
            return None;
        }
        let w = if width_px > 0.0 { width_px } else { 900.0 };
        let scale = w / (x1 - x0);
        let fmax = r
            .contacts
            .iter()
            .map(|c| c.fn_.abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let d0 = ps.first().map(|p| p.d).unwrap_or(1.0);
        Some(Frame {
            x0,
            z0,
            scale,
            w,
            h: (z1 - z0) * scale + 30.0,
            max_w: 0.35 * d0 * scale,
            fmax,
        })
    }
    fn tx(&self, x: f64) -> f64 {
        (x - self.x0) * self.scale
    }
    fn tz(&self, z: f64) -> f64 {
        self.h - (z - self.z0) * self.scale
    }

    /// The line of contact `c` of `r` (to the wall point for a wall contact).
    fn contact(&self, s: &mut String, r: &ResultSet, c: &Contact, color: &str, min_w: f64) {
        let pi = &r.particles[c.i];
        let (xa, za) = (pi.x, pi.z);
        let other = usize::try_from(c.j).ok().and_then(|j| r.particles.get(j));
        let (xb, zb) = match other {
            Some(pj) => (pj.x, pj.z),
            None => (pi.x + 0.5 * pi.d * c.nx, pi.z + 0.5 * pi.d * c.nz),
        };
        let width = (c.fn_.abs() / self.fmax * self.max_w).max(min_w);
        let _ = write!(
            s,
            r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{color}" stroke-width="{width:.2}" stroke-linecap="round"/>"#,
            self.tx(xa),
            self.tz(za),
            self.tx(xb),
            self.tz(zb)
        );
    }
}

/// SVG of the contact network of `r` (and of `extra` contacts, e.g. those only in B, drawn
/// from B's geometry); empty without particles.
pub fn svg(r: &ResultSet, extra: Option<&ResultSet>, style: &NetworkStyle) -> String {
    draw(r, extra, style).map_or_else(String::new, |d| d.svg())
}

/// The drawing of [`svg`], for layouts ([`super::stack`], [`super::grid`]); `None` without
/// particles.
pub fn draw(r: &ResultSet, extra: Option<&ResultSet>, style: &NetworkStyle) -> Option<Drawing> {
    let f = Frame::of(r, style.width_px)?;
    let (w, h) = (f.w, f.h);
    // A zoom shows part of the full drawing, as sized in whole pixels.
    let view = style.crop.map(|c| {
        let (w, h) = (whole_px(w), whole_px(h));
        (c.x.0 * w, c.x.1 * w, c.z.0 * h, c.z.1 * h)
    });
    let mut d = match view {
        None => Drawing::new(w, h, format!("0 0 {w:.0} {h:.0}"), FONT),
        Some((x0, x1, z0, z1)) => Drawing::new(
            (x1 - x0) * 1.5,
            (z1 - z0) * 1.5,
            format!("{x0:.1} {z0:.1} {:.1} {:.1}", x1 - x0, z1 - z0),
            FONT,
        ),
    };
    let mut s = String::from(r#"<rect width="100%" height="100%" fill="white"/>"#);
    if !style.title.is_empty() && view.is_none() {
        let _ = write!(s, r#"<text x="6" y="14">{}</text>"#, escape(&style.title));
    }
    if style.discs {
        discs(&mut s, &f, r, style);
    }
    contacts(&mut s, &f, r, extra, style);
    if style.axes {
        axes(&mut s, &f, r);
    }
    if let Some(p) = &style.profile {
        profile(&mut s, &f, r, p);
    }
    legend(&mut s, &style.legend);
    if let (Some((x0, x1, z0, _)), false) = (view, style.title.is_empty()) {
        // On a white band, so that the network does not run through it; drawn last, on top.
        let _ = write!(
            s,
            r#"<rect x="{x0:.1}" y="{z0:.1}" width="{:.1}" height="20" fill="white" fill-opacity="0.85"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            x1 - x0,
            x0 + 6.0,
            z0 + 14.0,
            escape(&style.title)
        );
    }
    d.push(&s);
    Some(d)
}

fn discs(s: &mut String, f: &Frame, r: &ResultSet, style: &NetworkStyle) {
    for (k, p) in r.particles.iter().enumerate() {
        let fill = match style.disc_fill.get(&k) {
            Some(c) => format!(r#"fill="{c}" fill-opacity="0.25""#),
            None => r#"fill="none""#.to_string(),
        };
        let _ = write!(
            s,
            r##"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" {fill} stroke="{}" stroke-width="0.5"/>"##,
            f.tx(p.x),
            f.tz(p.z),
            0.5 * p.d * f.scale,
            if p.fixed { "#888" } else { "#ccc" }
        );
    }
}

/// Every contact of `r` (red, its own colour, or black), then the blue ones of `extra`.
fn contacts(
    s: &mut String,
    f: &Frame,
    r: &ResultSet,
    extra: Option<&ResultSet>,
    style: &NetworkStyle,
) {
    for c in &r.contacts {
        let key = contact_key(c);
        let (color, min_w) = if style.red.contains(&key) {
            ("#d62728", 1.5)
        } else if let Some(c) = style.contact_color.get(&key) {
            (c.as_str(), 0.8)
        } else {
            ("#222", 0.3)
        };
        f.contact(s, r, c, color, min_w);
    }
    if let Some(b) = extra {
        for c in b
            .contacts
            .iter()
            .filter(|c| style.blue.contains(&contact_key(c)))
        {
            f.contact(s, b, c, "#1f77b4", 1.5);
        }
    }
}

/// A cross of the principal axes at every mobile particle, its arms ∝ |eigenvalue| (green
/// for tension-positive, orange for negative).
fn axes(s: &mut String, f: &Frame, r: &ResultSet) {
    let smax = r
        .stress
        .iter()
        .map(|st| st.smax.abs().max(st.smin.abs()))
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let d0 = r.particles.first().map(|p| p.d).unwrap_or(1.0);
    let half = 0.45 * d0 * f.scale;
    for (st, p) in r.stress.iter().zip(&r.particles) {
        if p.fixed || !st.phi.is_finite() {
            continue;
        }
        let phi = st.phi.to_radians();
        for (val, ang) in [(st.smax, phi), (st.smin, phi + std::f64::consts::FRAC_PI_2)] {
            let len = half * val.abs() / smax;
            let (dx, dz) = (len * ang.cos(), len * ang.sin());
            let (cx, cz) = (f.tx(p.x), f.tz(p.z));
            let _ = write!(
                s,
                r##"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{}" stroke-width="1.2"/>"##,
                cx - dx,
                cz + dz,
                cx + dx,
                cz - dz,
                if val >= 0.0 { "#2ca02c" } else { "#ff7f0e" }
            );
        }
    }
}

/// The dashed profile in red, its label at the top right.
fn profile(s: &mut String, f: &Frame, r: &ResultSet, p: &Profile) {
    if p.points.is_empty() {
        return;
    }
    let vmax = p
        .points
        .iter()
        .map(|q| q.1)
        .fold(f64::MIN_POSITIVE, f64::max);
    let mobile = r.particles.iter().filter(|q| !q.fixed);
    let (xl, xr) = mobile.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
        (a.min(q.x), b.max(q.x))
    });
    let l = (xr - xl).max(f64::MIN_POSITIVE);
    let mut path = String::new();
    for (k, (xs, v)) in p.points.iter().enumerate() {
        let px = f.tx(xl + xs * l);
        let pz = f.h - 0.9 * (f.h - 30.0) * v / vmax;
        let _ = write!(path, "{}{px:.1},{pz:.1} ", if k == 0 { "M" } else { "L" });
    }
    let _ = write!(
        s,
        r##"<path d="{path}" fill="none" stroke="#d62728" stroke-width="1.5" stroke-dasharray="6,4"/><text x="{:.0}" y="28" fill="#d62728">{}</text>"##,
        f.w - 260.0,
        escape(&p.label)
    );
}

/// Swatches and labels in a row below the title (~6 px per character of 11 px text).
fn legend(s: &mut String, entries: &[(String, String)]) {
    let mut x = 6.0;
    for (color, label) in entries {
        let _ = write!(
            s,
            r#"<rect x="{x:.0}" y="20" width="10" height="10" fill="{color}"/><text x="{:.0}" y="29" font-size="11">{}</text>"#,
            x + 13.0,
            escape(label)
        );
        x += 13.0 + 6.0 * label.chars().count() as f64 + 12.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture() -> ResultSet {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/result");
        ResultSet::read(&dir).expect("the fixture result reads")
    }

    fn attr(svg: &str, key: &str) -> f64 {
        let i = svg.find(&format!(" {key}=\"")).expect(key) + key.len() + 3;
        let j = svg[i..].find('"').expect("closing quote") + i;
        svg[i..j].parse().expect("a number")
    }

    #[test]
    fn a_network_has_one_line_per_contact_and_its_title() {
        let r = fixture();
        let style = NetworkStyle {
            title: "a < b".into(),
            ..Default::default()
        };
        let svg = svg(&r, None, &style);
        assert_eq!(svg.matches("<line ").count(), r.contacts.len());
        assert!(
            svg.contains(r#"<text x="6" y="14">a &lt; b</text>"#),
            "{svg}"
        );
        assert_eq!(attr(&svg, "width"), 900.0);
    }

    #[test]
    fn a_zoom_shows_part_of_the_drawing_with_the_title_on_top() {
        let r = fixture();
        let full = draw(&r, None, &NetworkStyle::default()).expect("particles");
        let style = NetworkStyle {
            title: "zoom".into(),
            crop: Some(Crop {
                x: (0.0, 0.5),
                z: (0.0, 1.0),
            }),
            ..Default::default()
        };
        let svg = svg(&r, None, &style);
        assert_eq!(attr(&svg, "width"), whole_px(0.5 * full.width * 1.5));
        assert!(svg.contains(&format!("viewBox=\"0.0 0.0 {:.1} ", 0.5 * full.width)));
        // The title is drawn last, inside the view.
        let tail = &svg[svg.rfind("<rect").expect("band")..];
        assert!(tail.contains(">zoom</text></svg>"), "{tail}");
        assert_eq!(svg.matches(">zoom<").count(), 1);
    }

    #[test]
    fn overlays_follow_the_network() {
        let r = fixture();
        let style = NetworkStyle {
            profile: Some(Profile {
                points: vec![(0.0, 1.0), (1.0, 2.0)],
                label: "V".into(),
            }),
            legend: vec![("#123456".into(), "z=6".into())],
            ..Default::default()
        };
        let svg = svg(&r, None, &style);
        assert!(
            svg.contains(
                r##"stroke-dasharray="6,4"/><text x="640" y="28" fill="#d62728">V</text>"##
            ),
            "{svg}"
        );
        assert!(
            svg.contains(
                r##"fill="#123456"/><text x="19" y="29" font-size="11">z=6</text></svg>"##
            ),
            "{svg}"
        );
        // The highest point of the profile is at 90 % of the pile's height.
        let h = attr(&svg, "height");
        let path = &svg[svg.find("<path d=\"M").expect("profile")..];
        let z: f64 = path
            .split(' ')
            .nth(2)
            .and_then(|p| p.split(',').nth(1))
            .and_then(|v| v.parse().ok())
            .expect("second point");
        assert!((z - (h - 0.9 * (h - 30.0))).abs() < 1.0, "{z} {h}");
    }

    #[test]
    fn no_particles_draw_nothing() {
        let mut r = fixture();
        r.particles.clear();
        r.contacts.clear();
        assert!(draw(&r, None, &NetworkStyle::default()).is_none());
        assert_eq!(svg(&r, None, &NetworkStyle::default()), "");
    }
}
