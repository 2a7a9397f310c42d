//! What two results must be before their numbers mean anything: the same pile (scene,
//! physical parameters, particles) and each one sane (finite, consistent, no duplicates).

use crate::error::{Error, Result};
use crate::io::ResultSet;
use crate::model::WALL_RIGHT;
use crate::observe;
use crate::scene::Scene;
use std::path::Path;

pub(super) fn mismatch(la: &str, lb: &str, message: String) -> Error {
    Error::Mismatch {
        a: la.to_string(),
        b: lb.to_string(),
        message,
    }
}

fn rel_close(x: f64, y: f64, eps: f64) -> bool {
    (x - y).abs() <= eps * x.abs().max(y.abs())
}

/// The physical parameters of a scene, (key, value) in the scene file's words: two
/// results differing in any of them are of different piles. Time step, integrator,
/// gravity ramp, method, stopping rule, neighbour list, jitter and the growth ramp of a
/// polydisperse pile are how a pile is computed, not which pile: comparing across them is
/// the point of `compare`.
pub fn physical_parameters(s: &Scene) -> Vec<(&'static str, String)> {
    let (p, m) = (&s.pile, &s.material);
    let f = |v: f64| format!("{v:?}");
    let poly = p.polydispersity.as_ref();
    vec![
        ("pile.slope", p.slope.to_string()),
        ("pile.l0", p.l0.to_string()),
        ("pile.base", format!("{:?}", p.base).to_lowercase()),
        ("pile.spacing_c", f(p.spacing_c)),
        ("pile.boundary_c", f(p.boundary_c)),
        (
            "pile.vacancies",
            format!(
                "[{}]",
                p.vacancies
                    .iter()
                    .map(|v| format!("row {} from_right {}", v.row, v.from_right))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
        (
            "pile.polydispersity.r",
            poly.map(|q| f(q.r)).unwrap_or_else(|| "none".into()),
        ),
        (
            "pile.polydispersity.seed",
            poly.map(|q| q.seed.to_string())
                .unwrap_or_else(|| "none".into()),
        ),
        ("material.d0", f(m.d0)),
        ("material.k_over_m", f(m.k_over_m)),
        ("material.gamma", f(m.gamma)),
        ("material.mass", f(m.mass)),
        ("material.clip_attractive", m.clip_attractive.to_string()),
        ("protocol.g", f(s.protocol.g)),
    ]
}

/// The physical parameters (`physical_parameters`) in which the scene.toml files of two
/// results differ, each with both values; empty when either file does not parse (the
/// summary's fields are checked anyway). The files are read as the schema says, without
/// the validation a scene gets before a run: a result is compared as it was computed.
fn physical_differences(a: &ResultSet, la: &str, b: &ResultSet, lb: &str) -> Vec<String> {
    let (Ok(sa), Ok(sb)) = (
        toml::from_str::<Scene>(&a.scene_toml),
        toml::from_str::<Scene>(&b.scene_toml),
    ) else {
        return Vec::new();
    };
    physical_parameters(&sa)
        .into_iter()
        .zip(physical_parameters(&sb))
        .filter(|(x, y)| x.1 != y.1)
        .map(|((key, x), (_, y))| format!("{key} = {x} in {la}, {y} in {lb}"))
        .collect()
}

/// The two results must describe the same pile: same scene, same physical parameters,
/// particles, rows, masses.
pub(super) fn check_same_pile(a: &ResultSet, la: &str, b: &ResultSet, lb: &str) -> Result<()> {
    let (sa, sb) = (&a.summary, &b.summary);
    let diffs = physical_differences(a, la, b, lb);
    if !diffs.is_empty() {
        return Err(mismatch(
            la,
            lb,
            format!(
                "the results are of different piles (physical parameters differ in scene.toml): {}",
                diffs.join("; ")
            ),
        ));
    }
    if sa.scene != sb.scene {
        return Err(mismatch(
            la,
            lb,
            format!("different scenes: {:?} and {:?}", sa.scene, sb.scene),
        ));
    }
    if a.particles.len() != b.particles.len() {
        return Err(mismatch(
            la,
            lb,
            format!(
                "different particle counts: {} and {}",
                a.particles.len(),
                b.particles.len()
            ),
        ));
    }
    for (pa, pb) in a.particles.iter().zip(&b.particles) {
        if pa.id != pb.id || pa.row != pb.row || pa.index != pb.index || pa.fixed != pb.fixed {
            return Err(mismatch(
                la,
                lb,
                format!(
                    "particle ids do not match: id {} is row {} index {}{} in one and id {} row {} index {}{} in the other",
                    pa.id, pa.row, pa.index, if pa.fixed { " (fixed)" } else { "" },
                    pb.id, pb.row, pb.index, if pb.fixed { " (fixed)" } else { "" }
                ),
            ));
        }
    }
    for (name, x, y) in [
        ("g", sa.g, sb.g),
        ("d0", sa.d0, sb.d0),
        ("m0", sa.m0, sb.m0),
        ("l", sa.l, sb.l),
        ("mobile mass", sa.mass, sb.mass),
    ] {
        if !rel_close(x, y, 1e-9) {
            return Err(mismatch(
                la,
                lb,
                format!("different {name}: {x:e} and {y:e}"),
            ));
        }
    }
    Ok(())
}

/// Reject what would make the numbers meaningless: stress rows that do not follow the
/// particles, non-finite values, duplicate contacts.
pub(super) fn check_sane(r: &ResultSet, label: &str) -> Result<()> {
    let bad = |file: &str, message: String| Error::Data {
        path: Path::new(label).join(file),
        message,
    };
    if r.stress.len() != r.particles.len() {
        return Err(bad(
            "stress.csv",
            format!(
                "{} rows for {} particles",
                r.stress.len(),
                r.particles.len()
            ),
        ));
    }
    for (s, p) in r.stress.iter().zip(&r.particles) {
        if s.id != p.id || s.row != p.row {
            return Err(bad(
                "stress.csv",
                format!(
                    "row of id {} (pile row {}) where id {} (pile row {}) was expected",
                    s.id, s.row, p.id, p.row
                ),
            ));
        }
        if !(s.sxx.is_finite() && s.szz.is_finite() && s.sxz.is_finite()) {
            return Err(bad(
                "stress.csv",
                format!("particle {} has a non-finite stress", s.id),
            ));
        }
    }
    for p in &r.particles {
        if !(p.x.is_finite() && p.z.is_finite() && p.d.is_finite() && p.d > 0.0) {
            return Err(bad(
                "particles.csv",
                format!("particle {} has a non-finite position or diameter", p.id),
            ));
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for c in &r.contacts {
        if !(c.overlap.is_finite() && c.fn_.is_finite() && c.fx.is_finite() && c.fz.is_finite()) {
            return Err(bad(
                "contacts.csv",
                format!("contact ({}, {}) has a non-finite value", c.i, c.j),
            ));
        }
        if c.i >= r.particles.len() || c.j >= r.particles.len() as i64 || c.j < WALL_RIGHT {
            return Err(bad(
                "contacts.csv",
                format!(
                    "contact ({}, {}) names a particle or wall that does not exist",
                    c.i, c.j
                ),
            ));
        }
        if c.j >= 0 && c.j as usize == c.i {
            return Err(bad(
                "contacts.csv",
                format!("contact of particle {} with itself", c.i),
            ));
        }
        if !seen.insert(observe::contact_key(c)) {
            return Err(bad(
                "contacts.csv",
                format!("contact ({}, {}) is listed twice", c.i, c.j),
            ));
        }
    }
    let s = &r.summary;
    for (name, v) in [
        ("g", s.g),
        ("d0", s.d0),
        ("m0", s.m0),
        ("l", s.l),
        ("mass", s.mass),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(
                "summary.json",
                format!("{name} must be a finite number > 0, got {v}"),
            ));
        }
    }
    Ok(())
}
