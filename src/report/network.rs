//! Contact networks drawn as physicists do: a line between the centres of every contact,
//! its width proportional to the normal force; optional highlights (contacts present in
//! only one of two results) and principal-axis crosses scaled by the eigenvalues.

use crate::io::ResultSet;
use crate::observe::contact_key;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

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
}

/// SVG of the contact network of `r` (and of `extra` contacts, e.g. those only in B, drawn
/// from B's geometry).
pub fn svg(r: &ResultSet, extra: Option<&ResultSet>, style: &NetworkStyle) -> String {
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
        return String::new();
    }
    let w = if style.width_px > 0.0 {
        style.width_px
    } else {
        900.0
    };
    let scale = w / (x1 - x0);
    let h = (z1 - z0) * scale + 30.0;
    let tx = |x: f64| (x - x0) * scale;
    let tz = |z: f64| h - (z - z0) * scale;
    let fmax = r
        .contacts
        .iter()
        .map(|c| c.fn_.abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let d0 = ps.first().map(|p| p.d).unwrap_or(1.0);
    let max_w = 0.35 * d0 * scale;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    if !style.title.is_empty() {
        let _ = write!(s, r#"<text x="6" y="14">{}</text>"#, escape(&style.title));
    }
    if style.discs {
        for (k, p) in ps.iter().enumerate() {
            let fill = match style.disc_fill.get(&k) {
                Some(c) => format!(r#"fill="{c}" fill-opacity="0.25""#),
                None => r#"fill="none""#.to_string(),
            };
            let _ = write!(
                s,
                r##"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" {fill} stroke="{}" stroke-width="0.5"/>"##,
                tx(p.x),
                tz(p.z),
                0.5 * p.d * scale,
                if p.fixed { "#888" } else { "#ccc" }
            );
        }
    }
    let line = |s: &mut String,
                r: &ResultSet,
                c: &crate::observe::Contact,
                color: &str,
                min_w: f64| {
        let pi = &r.particles[c.i];
        let (xa, za) = (pi.x, pi.z);
        let (xb, zb) = if c.j >= 0 {
            let pj = &r.particles[c.j as usize];
            (pj.x, pj.z)
        } else {
            (pi.x + 0.5 * pi.d * c.nx, pi.z + 0.5 * pi.d * c.nz)
        };
        let width = (c.fn_.abs() / fmax * max_w).max(min_w);
        let _ = write!(
            s,
            r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{color}" stroke-width="{width:.2}" stroke-linecap="round"/>"#,
            tx(xa),
            tz(za),
            tx(xb),
            tz(zb)
        );
    };
    for c in &r.contacts {
        let key = contact_key(c);
        let (color, min_w) = if style.red.contains(&key) {
            ("#d62728", 1.5)
        } else if let Some(c) = style.contact_color.get(&key) {
            (c.as_str(), 0.8)
        } else {
            ("#222", 0.3)
        };
        line(&mut s, r, c, color, min_w);
    }
    if let Some(b) = extra {
        for c in b
            .contacts
            .iter()
            .filter(|c| style.blue.contains(&contact_key(c)))
        {
            line(&mut s, b, c, "#1f77b4", 1.5);
        }
    }
    if style.axes {
        let smax = r
            .stress
            .iter()
            .map(|st| st.smax.abs().max(st.smin.abs()))
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let half = 0.45 * d0 * scale;
        for (st, p) in r.stress.iter().zip(ps) {
            if p.fixed || !st.phi.is_finite() {
                continue;
            }
            let phi = st.phi.to_radians();
            for (val, ang) in [(st.smax, phi), (st.smin, phi + std::f64::consts::FRAC_PI_2)] {
                let len = half * val.abs() / smax;
                let (dx, dz) = (len * ang.cos(), len * ang.sin());
                let (cx, cz) = (tx(p.x), tz(p.z));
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
    s.push_str("</svg>");
    s
}

pub fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
