//! The numbers of a comparison, each from the files: per-particle stress errors, row
//! profiles and statistics, the contact networks, forces on shared contacts, and what each
//! side says about itself (invariants, row-1 load, stress consistency).

use super::{
    ComponentError, ContactRef, ContactThreshold, ForceComparison, NetworkComparison, ParticleRef,
    RowComparison, SideInfo,
};
use crate::io::ResultSet;
use crate::model::{WALL_BOTTOM, WALL_LEFT, WALL_RIGHT};
use crate::observe::{self, profile, Contact};
use crate::scene::Scene;
use std::collections::BTreeMap;

/// The contacts of one side that count (above the threshold), by key.
pub(super) type Counted = BTreeMap<(i64, i64), Contact>;

/// The threshold above which a listed contact counts.
///
/// Why these values: LAMMPS lists pairs that are exactly touching in the initial lattice
/// with |F| ~ 1e-17 N, i.e. overlaps of a few 1e-19 m (rounding of positions ~1e-2 m);
/// k·ulp(x) ≈ 67 N/m · 7e-18 m ≈ 5e-16 N is the largest force rounding alone can make.
/// A real contact of a static pile carries a share of a weight: the lightest loaded
/// contacts we measured carry ≳ 1e-2 m0·g, and the stop rule bounds the residual force at
/// 1e-8 m_i·g. f_th = 1e-6 m0·g sits two decades above the residual and, at the smallest g
/// of the reference scenes (0.01 m/s², m0·g = 1e-7 N), eight decades above the touching
/// pairs; a contact carrying less than 1e-6 m0·g changes no stress by more than 1e-6 of a
/// particle weight. δ_th = f_th/k is the overlap of a spring carrying f_th, so that the
/// two rules agree for a static contact (v_n = 0); the overlap rule keeps a contact whose
/// dashpot happens to cancel its spring, the force rule keeps side-wall reactions (zero
/// overlap by construction).
pub fn contact_threshold(m0: f64, g: f64, d0: f64, k: f64) -> ContactThreshold {
    let force = 1e-6 * m0 * g;
    let overlap = force / k;
    ContactThreshold {
        overlap,
        overlap_over_d0: overlap / d0,
        force,
        force_over_m0g: 1e-6,
        rule: "counts if overlap > delta_th or |fn| > f_th; f_th = 1e-6 m0 g, delta_th = f_th / k"
            .into(),
    }
}

/// Per row, max |σ| over the row, both sides, all components (N/m): the scale of the
/// relative stress errors.
pub(super) fn row_scales(a: &ResultSet, b: &ResultSet) -> Vec<f64> {
    let max_row = a.particles.iter().map(|p| p.row).max().unwrap_or(0);
    let mut row_scale = vec![0.0f64; max_row + 1];
    for r in [a, b] {
        for st in &r.stress {
            let m = st.sxx.abs().max(st.szz.abs()).max(st.sxz.abs());
            row_scale[st.row] = row_scale[st.row].max(m);
        }
    }
    row_scale
}

/// Per-particle stress: the largest absolute and row-relative error of each component.
pub(super) fn stress_errors(
    a: &ResultSet,
    b: &ResultSet,
    row_scale: &[f64],
    stress_unit: f64,
) -> Vec<ComponentError> {
    let names = ["sxx", "szz", "sxz"];
    let mut stress = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let mut e = ComponentError {
            component: name.to_string(),
            max_abs: 0.0,
            worst_abs: None,
            max_rel: 0.0,
            worst_rel: None,
        };
        for id in 0..a.particles.len() {
            let (sa, sb) = (&a.stress[id], &b.stress[id]);
            let (xa, xb) = match k {
                0 => (sa.sxx, sb.sxx),
                1 => (sa.szz, sb.szz),
                _ => (sa.sxz, sb.sxz),
            };
            let diff = (xa - xb).abs();
            let abs = diff / stress_unit;
            let scale = row_scale[sa.row];
            let rel = if diff == 0.0 {
                0.0
            } else {
                diff / scale.max(f64::MIN_POSITIVE)
            };
            if abs > e.max_abs {
                e.max_abs = abs;
                e.worst_abs = Some(particle_ref(a, id));
            }
            if rel > e.max_rel {
                e.max_rel = rel;
                e.worst_rel = Some(particle_ref(a, id));
            }
        }
        stress.push(e);
    }
    stress
}

/// Row profiles (largest |ΔV|, |ΔH|, |ΔQ| of a row) and row statistics of both sides.
pub(super) fn row_comparisons(
    a: &ResultSet,
    b: &ResultSet,
    row_scale: &[f64],
    stress_unit: f64,
) -> Vec<RowComparison> {
    let stats_a = profile::row_stats(&a.stress);
    let stats_b = profile::row_stats(&b.stress);
    let mut rows = Vec::new();
    for (ra, rb) in stats_a.iter().zip(&stats_b) {
        let (mut dv, mut dh, mut dq) = (0.0f64, 0.0f64, 0.0f64);
        for (sa, sb) in a
            .stress
            .iter()
            .zip(&b.stress)
            .filter(|(x, _)| x.row == ra.row)
        {
            dv = dv.max((sa.v - sb.v).abs());
            dh = dh.max((sa.h - sb.h).abs());
            dq = dq.max((sa.q - sb.q).abs());
        }
        rows.push(RowComparison {
            row: ra.row,
            count: ra.count,
            scale: row_scale[ra.row] / stress_unit,
            max_dv: dv,
            max_dh: dh,
            max_dq: dq,
            mean_v_a: ra.mean_v,
            mean_v_b: rb.mean_v,
            std_v_a: ra.std_v,
            std_v_b: rb.std_v,
        });
    }
    rows
}

/// The contacts of `r` that count, and how many listed ones do not.
pub(super) fn counted_contacts(r: &ResultSet, threshold: &ContactThreshold) -> (Counted, usize) {
    let mut m = BTreeMap::new();
    let mut ignored = 0;
    for c in &r.contacts {
        if c.overlap > threshold.overlap || c.fn_.abs() > threshold.force {
            m.insert(observe::contact_key(c), *c);
        } else {
            ignored += 1;
        }
    }
    (m, ignored)
}

/// The two contact networks: counts, contacts of one side only, Jaccard index.
pub(super) fn network_comparison(
    a: &ResultSet,
    (ca, ignored_a): (&Counted, usize),
    (cb, ignored_b): (&Counted, usize),
    threshold: ContactThreshold,
) -> NetworkComparison {
    let only_in_a: Vec<ContactRef> = ca
        .keys()
        .filter(|k| !cb.contains_key(k))
        .map(|k| contact_ref(a, *k))
        .collect();
    let only_in_b: Vec<ContactRef> = cb
        .keys()
        .filter(|k| !ca.contains_key(k))
        .map(|k| contact_ref(a, *k))
        .collect();
    let in_both = ca.keys().filter(|k| cb.contains_key(k)).count();
    let union = ca.len() + cb.len() - in_both;
    let jaccard = if union == 0 {
        1.0
    } else {
        in_both as f64 / union as f64
    };
    NetworkComparison {
        threshold,
        counted_a: ca.len(),
        counted_b: cb.len(),
        ignored_a,
        ignored_b,
        in_both,
        only_in_a,
        only_in_b,
        jaccard,
    }
}

/// Forces on the contacts both sides count: largest absolute error, and largest relative
/// error over contacts carrying at least `rel_floor` m0·g.
pub(super) fn force_comparison(
    a: &ResultSet,
    ca: &Counted,
    cb: &Counted,
    shared: usize,
    rel_floor: f64,
    force_unit: f64,
) -> ForceComparison {
    let mut forces = ForceComparison {
        shared,
        max_abs: 0.0,
        worst_abs: None,
        max_rel: 0.0,
        worst_rel: None,
        rel_floor,
    };
    for (key, x) in ca {
        let Some(y) = cb.get(key) else { continue };
        let diff = (x.fn_ - y.fn_).abs();
        let abs = diff / force_unit;
        if abs > forces.max_abs {
            forces.max_abs = abs;
            forces.worst_abs = Some(contact_ref(a, *key));
        }
        let big = x.fn_.abs().max(y.fn_.abs());
        if big >= rel_floor * force_unit && diff > 0.0 {
            let rel = diff / big;
            if rel > forces.max_rel {
                forces.max_rel = rel;
                forces.worst_rel = Some(contact_ref(a, *key));
            }
        }
    }
    forces
}

/// Spring constant k of the scene (N/m), from the scene.toml beside the result; when it is
/// missing or unreadable, estimated from the static contacts as median(fn/overlap).
pub(super) fn spring_constant(r: &ResultSet) -> f64 {
    if let Ok(sc) = Scene::from_toml_str(&r.scene_toml, "scene.toml", &[]) {
        return sc.material.k();
    }
    let mut ks: Vec<f64> = r
        .contacts
        .iter()
        .filter(|c| c.overlap > 0.0 && c.fn_ > 0.0)
        .map(|c| c.fn_ / c.overlap)
        .collect();
    ks.sort_by(f64::total_cmp);
    ks.get(ks.len() / 2).copied().unwrap_or(f64::INFINITY)
}

fn particle_ref(r: &ResultSet, id: usize) -> ParticleRef {
    let p = &r.particles[id];
    ParticleRef {
        id,
        row: p.row,
        index: p.index,
    }
}

fn contact_ref(r: &ResultSet, key: (i64, i64)) -> ContactRef {
    let i = particle_ref(r, key.0 as usize);
    if key.1 >= 0 {
        ContactRef {
            i,
            j: Some(particle_ref(r, key.1 as usize)),
            partner: "particle".into(),
        }
    } else {
        ContactRef {
            i,
            j: None,
            partner: match key.1 {
                WALL_BOTTOM => "bottom wall",
                WALL_LEFT => "left wall",
                WALL_RIGHT => "right wall",
                _ => "wall",
            }
            .into(),
        }
    }
}

/// Mean load of the lowest mobile row (m0·g), and the exact value: the weight of every
/// mobile particle at or above it, shared by its particles.
fn row1_load(r: &ResultSet) -> (usize, f64, f64) {
    let s = &r.summary;
    let unit = s.m0 * s.g;
    let Some(row1) = r.particles.iter().filter(|p| !p.fixed).map(|p| p.row).min() else {
        return (0, 0.0, 0.0);
    };
    let mut load = 0.0;
    for c in &r.contacts {
        let ri = r.particles[c.i].row;
        if c.j == WALL_BOTTOM {
            if ri == row1 {
                load += c.fz;
            }
        } else if c.j >= 0 {
            let rj = r.particles[c.j as usize].row;
            if ri == row1 && rj < row1 {
                load += c.fz;
            } else if rj == row1 && ri < row1 {
                load -= c.fz;
            }
        }
    }
    let n = r.particles.iter().filter(|p| p.row == row1).count().max(1) as f64;
    let carried: f64 = r
        .particles
        .iter()
        .filter(|p| !p.fixed && p.row >= row1)
        .map(|p| p.mass * s.g)
        .sum();
    (row1, load / n / unit, carried / n / unit)
}

pub(super) fn side_info(r: &ResultSet, label: &str, source: &str) -> SideInfo {
    let s = &r.summary;
    let inv = observe::invariants(&r.particles, &r.contacts, s.g);
    let (row1, mean, expected) = row1_load(r);
    let d: Vec<f64> = r.particles.iter().map(|p| p.d).collect();
    let sig = observe::sigma(&d, &r.contacts);
    let unit = s.m0 * s.g / s.d0;
    let consistency = r
        .stress
        .iter()
        .zip(&sig)
        .map(|(f, c)| {
            (f.sxx - c[0])
                .abs()
                .max((f.szz - c[1]).abs())
                .max((f.sxz - c[2]).abs())
        })
        .fold(0.0, f64::max)
        / unit;
    SideInfo {
        label: label.to_string(),
        source: source.to_string(),
        engine: s.engine.clone(),
        engine_version: s.engine_version.clone(),
        integrator: s.integrator.clone(),
        dt: s.dt,
        steps: s.steps,
        converged: s.converged,
        converged_by: s.converged_by.clone(),
        invariants: inv,
        invariants_reported: s.invariants,
        row1,
        row1_mean_load: mean,
        row1_expected_load: expected,
        row1_load_error: if expected != 0.0 {
            (mean - expected).abs() / expected
        } else {
            mean.abs()
        },
        stress_consistency: consistency,
    }
}

/// Largest per-particle differences of position (d0) and net contact force (m0·g), judged
/// at a fixed step (`ToleranceSet::fixed_step`).
pub(crate) struct ParticleStateDiff {
    pub position: f64,
    pub worst_position: Option<ParticleRef>,
    pub force: f64,
    pub worst_force: Option<ParticleRef>,
}

pub(super) fn particle_state_diff(
    a: &ResultSet,
    b: &ResultSet,
    d0: f64,
    force_unit: f64,
) -> ParticleStateDiff {
    let mut out = ParticleStateDiff {
        position: 0.0,
        worst_position: None,
        force: 0.0,
        worst_force: None,
    };
    for (pa, pb) in a.particles.iter().zip(&b.particles) {
        let at = Some(ParticleRef {
            id: pa.id,
            row: pa.row,
            index: pa.index,
        });
        let dp = (pa.x - pb.x).abs().max((pa.z - pb.z).abs()) / d0;
        if dp > out.position {
            (out.position, out.worst_position) = (dp, at);
        }
        let df = (pa.fx - pb.fx).abs().max((pa.fz - pb.fz).abs()) / force_unit;
        if df > out.force {
            (out.force, out.worst_force) = (df, at);
        }
    }
    out
}
