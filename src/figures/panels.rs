//! What the monodisperse figures (fig1, fnet, fphi, figt, fig2, fig3: one file each) share:
//! the large-pile job, profile and network CSVs, row statistics. Each panel is an SVG plus
//! the CSV of the plotted numbers; the metrics the claims table needs are recorded on the way.

use super::{csv_text, f, row, Ctx, Job};
use crate::draw::network::{self, NetworkStyle};
use crate::draw::plot::Chart;
use crate::error::Result;
use crate::io::ResultSet;
use crate::observe::StressRecord;

pub(super) const X_LABEL: &str = "X = x/l (dimensionless)";

/// Quick runs replace the large piles (L1 = 97, L0 = 100) by small ones.
pub fn big_bumpy30(ctx: &Ctx) -> Job {
    if ctx.opts.quick {
        Job::new("fig1b_bumpy30_L1_97", &["pile.l0=22".into()])
    } else {
        Job::new("fig1b_bumpy30_L1_97", &[])
    }
}

pub(super) fn l1_of(job: &Job) -> &'static str {
    if job.overrides.iter().any(|o| o == "pile.l0=22") {
        "L1 = 19 (quick)"
    } else {
        "L1 = 97"
    }
}

/// CSV of the stress records of `rows` of several labelled results.
pub(super) fn profile_csv(items: &[(&str, &ResultSet)], rows: &[usize]) -> String {
    let mut out = Vec::new();
    for (label, r) in items {
        for &m in rows {
            for s in row(r, m) {
                out.push(vec![
                    label.to_string(),
                    m.to_string(),
                    s.id.to_string(),
                    f(s.x_scaled),
                    f(s.v),
                    f(s.h),
                    f(s.q),
                    f(s.smax),
                    f(s.smin),
                    f(s.phi),
                    f(s.s),
                ]);
            }
        }
    }
    csv_text(
        &[
            "series", "row", "id", "X", "V", "H", "Q", "smax", "smin", "phi_deg", "s",
        ],
        &out,
    )
}

pub(super) fn pts(rs: &[&StressRecord], pick: impl Fn(&StressRecord) -> f64) -> Vec<(f64, f64)> {
    rs.iter().map(|s| (s.x_scaled, pick(s))).collect()
}

pub(super) fn panel(ctx: &Ctx, name: &str, chart: &Chart, csv: &str) -> Result<()> {
    ctx.write(&format!("{name}.svg"), chart.svg().as_bytes())?;
    ctx.write(&format!("{name}.csv"), csv.as_bytes())
}

pub(super) fn net(ctx: &Ctx, name: &str, r: &ResultSet, title: &str, axes: bool) -> Result<String> {
    let style = NetworkStyle {
        axes,
        width_px: 900.0,
        title: title.into(),
        ..Default::default()
    };
    let svg = network::svg(r, None, &style);
    ctx.write(&format!("{name}.svg"), svg.as_bytes())?;
    Ok(svg)
}

/// Rows `i, j, xi, zi, xj, zj, fn_N` of the particle-particle contacts of `r`.
pub(super) fn contact_rows(r: &ResultSet) -> Vec<Vec<String>> {
    let row = |c: &crate::observe::Contact| {
        let (a, b) = (&r.particles[c.i], &r.particles[c.j as usize]);
        vec![
            c.i.to_string(),
            c.j.to_string(),
            f(a.x),
            f(a.z),
            f(b.x),
            f(b.z),
            f(c.fn_),
        ]
    };
    r.contacts.iter().filter(|c| c.j >= 0).map(row).collect()
}

/// CSV of a contact network (positions and forces) for a network panel.
pub(super) fn network_csv(items: &[(&str, &ResultSet)]) -> String {
    let mut out = Vec::new();
    for (label, r) in items {
        for row in contact_rows(r) {
            out.push(std::iter::once(label.to_string()).chain(row).collect());
        }
    }
    csv_text(&["series", "i", "j", "xi", "zi", "xj", "zj", "fn_N"], &out)
}

pub(super) fn axes_csv(items: &[(&str, &ResultSet)]) -> String {
    let mut out = Vec::new();
    for (label, r) in items {
        for (s, p) in r.stress.iter().zip(&r.particles) {
            if p.fixed {
                continue;
            }
            out.push(vec![
                label.to_string(),
                s.id.to_string(),
                f(p.x),
                f(p.z),
                f(s.smax),
                f(s.smin),
                f(s.phi),
            ]);
        }
    }
    csv_text(
        &["series", "id", "x_m", "z_m", "smax", "smin", "phi_deg"],
        &out,
    )
}

/// Relative spread (max − min)/mean of V over a row.
pub(super) fn spread(rs: &[&StressRecord]) -> f64 {
    let n = rs.len().max(1) as f64;
    let mean = rs.iter().map(|s| s.v).sum::<f64>() / n;
    let lo = rs.iter().map(|s| s.v).fold(f64::INFINITY, f64::min);
    let hi = rs.iter().map(|s| s.v).fold(f64::NEG_INFINITY, f64::max);
    (hi - lo) / mean
}

pub(super) fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Plateau (mean V over |X − 0.5| ≤ 0.12, and its relative std) and the end value ratio.
/// The window stays inside the central triangle: at ±0.2 it reaches the fall-off of the
/// L1 = 97 pile.
pub(super) fn plateau(rs: &[&StressRecord]) -> (f64, f64, f64) {
    let c: Vec<f64> = rs
        .iter()
        .filter(|s| (s.x_scaled - 0.5).abs() <= 0.12)
        .map(|s| s.v)
        .collect();
    let m = mean(c.iter().cloned());
    let sd = (c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / c.len().max(1) as f64).sqrt();
    let ends = match (rs.first(), rs.last()) {
        (Some(a), Some(b)) => 0.5 * (a.v + b.v),
        _ => f64::NAN,
    };
    (m, sd / m, ends / m)
}

pub(super) fn unreachable_err<T>() -> Result<T> {
    Err(crate::error::Error::Other(
        "figures: missing run result".into(),
    ))
}
