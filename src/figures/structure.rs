//! Structure of the contact network, measured per particle: coordination number z (contacts
//! with other particles), the orientation of its contacts (the major axis of the fabric
//! tensor Σ n ⊗ n, as a lean from the vertical, positive outwards from the pile's axis) and
//! its class (triangular z = 6, vertical or tilted diamond z = 4). The claims of Sec. IV
//! about the networks (fnet, figt, fig2d), s = S_min/S_max (fphi-b), the g/k scaling and the
//! particle-count formulas are measured here, and the classification figures drawn.

use super::{csv_text, f, row, Ctx, Job};
use crate::draw::network::{self, NetworkStyle};
use crate::draw::{self, Drawing};
use crate::error::Result;
use crate::io::ResultSet;
use crate::observe::contact_key;
use crate::scene::Scene;
use std::collections::{BTreeMap, BTreeSet};

/// Lean (degrees) from which a 4-contact particle counts as a tilted diamond: half of the
/// 60° of a diamond whose long diagonal lies along a 60° lattice line.
pub const TILT_DEG: f64 = 30.0;

/// One mobile particle's local structure.
#[derive(Debug, Clone, Copy)]
pub struct Local {
    pub id: usize,
    /// Six lattice neighbours (particles within 1.1 d0, fixed ones included): not on the
    /// surface, not in a flat base's row 0.
    pub interior: bool,
    /// Contacts with other particles (walls excluded).
    pub z: usize,
    /// Angle of the major axis of the fabric tensor from the vertical, positive where,
    /// followed downwards, it leads away from the pile's axis (the sense in which the
    /// paper's major principal stress axis is "tilted outwards", φ < 90° on the left);
    /// NaN where the fabric is isotropic (e.g. z = 6).
    pub lean: f64,
    pub x_scaled: f64,
    pub s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    Triangular,
    Diamond,
    TiltedOut,
    TiltedIn,
    Other,
}

impl Class {
    pub fn color(self) -> &'static str {
        match self {
            Class::Triangular => "#2ca02c",
            Class::Diamond => "#1f77b4",
            Class::TiltedOut => "#d62728",
            Class::TiltedIn => "#9467bd",
            Class::Other => "#999999",
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Class::Triangular => "triangular",
            Class::Diamond => "diamond",
            Class::TiltedOut => "tilted_out",
            Class::TiltedIn => "tilted_in",
            Class::Other => "other",
        }
    }
}

impl Local {
    pub fn class(&self) -> Class {
        if !self.interior {
            Class::Other
        } else if self.z == 6 {
            Class::Triangular
        } else if self.z == 4 && self.lean.is_finite() {
            if self.lean >= TILT_DEG {
                Class::TiltedOut
            } else if self.lean <= -TILT_DEG {
                Class::TiltedIn
            } else {
                Class::Diamond
            }
        } else {
            Class::Other
        }
    }
}

/// Local structure of every mobile particle.
pub fn locals(r: &ResultSet) -> Vec<Local> {
    let ps = &r.particles;
    let d0 = r.summary.d0;
    let mut fab: Vec<[f64; 3]> = vec![[0.0; 3]; ps.len()];
    let mut z = vec![0usize; ps.len()];
    for c in r.contacts.iter().filter(|c| c.j >= 0) {
        for k in [c.i, c.j as usize] {
            z[k] += 1;
            fab[k][0] += c.nx * c.nx;
            fab[k][1] += c.nz * c.nz;
            fab[k][2] += c.nx * c.nz;
        }
    }
    // Lattice neighbours by a cell grid of size d0.
    let key = |x: f64, zz: f64| ((x / d0).floor() as i64, (zz / d0).floor() as i64);
    let mut grid: BTreeMap<(i64, i64), Vec<usize>> = BTreeMap::new();
    for (k, p) in ps.iter().enumerate() {
        grid.entry(key(p.x, p.z)).or_default().push(k);
    }
    let axis = {
        let mob: Vec<f64> = ps.iter().filter(|p| !p.fixed).map(|p| p.x).collect();
        let lo = mob.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = mob.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lo + hi)
    };
    let mut out = Vec::new();
    for (k, p) in ps.iter().enumerate() {
        if p.fixed {
            continue;
        }
        let (gx, gz) = key(p.x, p.z);
        let mut nb = 0;
        for dx in -2..=2 {
            for dz in -2..=2 {
                for &q in grid.get(&(gx + dx, gz + dz)).into_iter().flatten() {
                    if q != k && (ps[q].x - p.x).hypot(ps[q].z - p.z) < 1.1 * d0 {
                        nb += 1;
                    }
                }
            }
        }
        let [fxx, fzz, fxz] = fab[k];
        let tr = fxx + fzz;
        let aniso = if tr > 0.0 {
            ((fxx - fzz).powi(2) + 4.0 * fxz * fxz).sqrt() / tr
        } else {
            0.0
        };
        let lean = if aniso > 0.1 {
            let th = (0.5 * (2.0 * fxz).atan2(fxx - fzz))
                .to_degrees()
                .rem_euclid(180.0);
            // Followed downwards, the axis leads away from the pile's axis: on the left
            // an axis pointing up-right (θ < 90°), on the right one pointing up-left.
            let side = if p.x < axis { -1.0 } else { 1.0 };
            side * (th - 90.0)
        } else {
            f64::NAN
        };
        let st = &r.stress[k];
        out.push(Local {
            id: k,
            interior: nb == 6,
            z: z[k],
            lean,
            x_scaled: st.x_scaled,
            s: st.s,
        });
    }
    out
}

/// Fractions of the interior particles with z = 4 and z = 6, their number, and the mean
/// lean of the z = 4 ones, over the particles `pick` selects.
#[derive(Debug, Clone, Copy)]
pub struct Zone {
    pub n: usize,
    pub f4: f64,
    pub f6: f64,
    pub lean4: f64,
}

pub fn zone(ls: &[Local], pick: impl Fn(&Local) -> bool) -> Zone {
    let sel: Vec<&Local> = ls.iter().filter(|l| l.interior && pick(l)).collect();
    let n = sel.len();
    let frac = |zz: usize| {
        if n == 0 {
            f64::NAN
        } else {
            sel.iter().filter(|l| l.z == zz).count() as f64 / n as f64
        }
    };
    let leans: Vec<f64> = sel
        .iter()
        .filter(|l| l.z == 4 && l.lean.is_finite())
        .map(|l| l.lean)
        .collect();
    Zone {
        n,
        f4: frac(4),
        f6: frac(6),
        lean4: mean(&leans),
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn describe(z: &Zone) -> String {
    format!(
        "n {}, z=4 {:.2}, z=6 {:.2}, lean(z=4) {:.1}°",
        z.n, z.f4, z.f6, z.lean4
    )
}

/// Probability that the s of a z = 6 interior particle exceeds that of a z = 4 one (ties
/// count half): 0.5 no relation, 1 a clean threshold.
fn auc(ls: &[Local]) -> (f64, f64, f64) {
    let tri: Vec<f64> = ls
        .iter()
        .filter(|l| l.interior && l.z == 6 && l.s.is_finite())
        .map(|l| l.s)
        .collect();
    let dia: Vec<f64> = ls
        .iter()
        .filter(|l| l.interior && l.z == 4 && l.s.is_finite())
        .map(|l| l.s)
        .collect();
    if tri.is_empty() || dia.is_empty() {
        return (f64::NAN, mean(&tri), mean(&dia));
    }
    let mut w = 0.0;
    for a in &tri {
        for b in &dia {
            w += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    (w / (tri.len() * dia.len()) as f64, mean(&tri), mean(&dia))
}

/// Network drawing with contacts and discs coloured by the class of their particles.
fn class_svg(r: &ResultSet, ls: &[Local], title: &str, width: f64) -> Option<Drawing> {
    let mut class: BTreeMap<usize, Class> = BTreeMap::new();
    for l in ls {
        class.insert(l.id, l.class());
    }
    let mut style = NetworkStyle {
        discs: true,
        width_px: width,
        title: title.into(),
        ..Default::default()
    };
    for (id, c) in &class {
        style.disc_fill.insert(*id, c.color().to_string());
    }
    for c in r.contacts.iter().filter(|c| c.j >= 0) {
        let (a, b) = (class.get(&c.i), class.get(&(c.j as usize)));
        let col = match (a, b) {
            (Some(x), Some(y)) if x == y => x.color(),
            (Some(x), None) | (None, Some(x)) => x.color(),
            _ => Class::Other.color(),
        };
        style.contact_color.insert(contact_key(c), col.to_string());
    }
    style.legend = [
        (Class::Triangular, "z=6 triangular"),
        (Class::Diamond, "z=4 diamond"),
        (Class::TiltedOut, "z=4 tilted out"),
        (Class::TiltedIn, "z=4 tilted in"),
        (Class::Other, "surface/other"),
    ]
    .iter()
    .map(|(c, label)| (c.color().to_string(), label.to_string()))
    .collect();
    network::draw(r, None, &style)
}

fn class_csv(items: &[(&str, &ResultSet, &[Local])]) -> String {
    let mut out = Vec::new();
    for (label, r, ls) in items {
        for l in ls.iter() {
            let p = &r.particles[l.id];
            out.push(vec![
                label.to_string(),
                l.id.to_string(),
                p.row.to_string(),
                f(p.x),
                f(p.z),
                f(l.x_scaled),
                (l.interior as u8).to_string(),
                l.z.to_string(),
                f(l.lean),
                f(l.s),
                l.class().name().to_string(),
            ]);
        }
    }
    csv_text(
        &[
            "series", "id", "row", "x_m", "z_m", "X", "interior", "z", "lean_deg", "s", "class",
        ],
        &out,
    )
}

/// fnet (Fig. 4b) structure claims and `fnet-class.svg`: `rs` in the order c = 1/15, 0,
/// −1/750, −1/150.
pub fn fnet_structure(ctx: &Ctx, scenes: &[(&str, &str, &str)], rs: &[&ResultSet]) -> Result<()> {
    let ls: Vec<Vec<Local>> = rs.iter().map(|r| locals(r)).collect();
    let outer = |l: &Local| (l.x_scaled - 0.5).abs() >= 0.15;
    let mut panels = Vec::new();
    let mut items = Vec::new();
    for (((scene, label, tag), r), l) in scenes.iter().zip(rs).zip(&ls) {
        let all = zone(l, |_| true);
        let out = zone(l, outer);
        let note = format!(
            "{scene}: interior particles {}; outer |X − 0.5| ≥ 0.15: {}",
            describe(&all),
            describe(&out)
        );
        ctx.metric(&format!("fnet_coord_mix_{tag}"), all.f4.min(all.f6), &note);
        ctx.metric(&format!("fnet_outer_lean_{tag}"), out.lean4, &note);
        ctx.metric(&format!("fnet_outer_f4_{tag}"), out.f4, &note);
        let (a, s6, s4) = auc(l);
        ctx.metric(
            &format!("fnet_s_auc_{tag}"),
            a,
            format!("{scene}: mean s of interior z = 6 {s6:.3}, of z = 4 {s4:.3}"),
        );
        if *tag != "p1_15" {
            panels.extend(class_svg(
                r,
                l,
                &format!("fnet-class: {label}, 30° bumpy L1 = 19"),
                700.0,
            ));
        }
        items.push((*label, *r, l.as_slice()));
    }
    // c = −1/750 at g = 1 (ξ = 13.3, where it has the dip and fixed axes; run by the g sweep).
    if let Ok(r) = ctx.run(&Job::new(
        "fnet_bumpy30_L1_19_c_m1_750",
        &["protocol.g=1.0".into()],
    )) {
        let l = locals(&r);
        let all = zone(&l, |_| true);
        let (a, s6, s4) = auc(&l);
        let note = format!(
            "fnet_bumpy30_L1_19_c_m1_750 at g = 1: interior particles {}; mean s of z = 6 {s6:.3}, of z = 4 {s4:.3}",
            describe(&all)
        );
        ctx.metric("fnet_coord_mix_m1_750_g1", all.f4.min(all.f6), &note);
        ctx.metric("fnet_s_auc_m1_750_g1", a, &note);
        panels.extend(class_svg(
            &r,
            &l,
            "fnet-class: c = -1/750 at g = 1, 30° bumpy L1 = 19",
            700.0,
        ));
    }
    ctx.write("fnet-class.svg", draw::grid(&panels, 2).as_bytes())?;
    ctx.write("fnet-class.csv", class_csv(&items).as_bytes())
}

/// fphi-b: s = S_min/S_max in row 1 of the fnet piles in row 1 (fphi-b): spread within the outer and the inner region.
pub fn s_regions(ctx: &Ctx, scenes: &[(&str, &str, &str)], rs: &[&ResultSet]) {
    let mut outer_std: Vec<f64> = Vec::new();
    let mut inner_mean = Vec::new();
    let mut outer_mean = Vec::new();
    let mut notes = Vec::new();
    for ((_, label, _), r) in scenes.iter().zip(rs) {
        let r1 = row(r, 1);
        let o: Vec<f64> = r1
            .iter()
            .filter(|s| (0.05..=0.3).contains(&s.x_scaled) || (0.7..=0.95).contains(&s.x_scaled))
            .map(|s| s.s)
            .filter(|s| s.is_finite())
            .collect();
        let i: Vec<f64> = r1
            .iter()
            .filter(|s| (s.x_scaled - 0.5).abs() < 0.15)
            .map(|s| s.s)
            .filter(|s| s.is_finite())
            .collect();
        notes.push(format!(
            "{label}: outer mean {:.3} std {:.3}, inner mean {:.3} std {:.3}",
            mean(&o),
            std(&o),
            mean(&i),
            std(&i)
        ));
        outer_std.push(std(&o));
        outer_mean.push(mean(&o));
        inner_mean.push(mean(&i));
    }
    let range = |v: &[f64]| {
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    let note = notes.join("; ");
    ctx.metric(
        "fphi_s_outer_std_max",
        outer_std.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        &note,
    );
    ctx.metric(
        "fphi_s_inner_over_outer_c",
        range(&inner_mean) / range(&outer_mean),
        format!(
            "range over c of mean inner s {:.3} / of mean outer s {:.3}; {note}",
            range(&inner_mean),
            range(&outer_mean)
        ),
    );
}

/// fig2d: the three zones of the flat 30° pile (diamond centre, triangular shoulders,
/// tilted diamond at the ends), and `fig2-class.svg`.
pub fn flat_zones(ctx: &Ctx, job: &Job, r: &ResultSet, label: &str) -> Result<()> {
    let ls = locals(r);
    let dx = |l: &Local| (l.x_scaled - 0.5).abs();
    let centre = zone(&ls, |l| dx(l) <= 0.1);
    let mid = zone(&ls, |l| dx(l) > 0.15 && dx(l) <= 0.35);
    let ends = zone(&ls, |l| dx(l) > 0.35);
    let note = format!(
        "{}: centre |X − 0.5| ≤ 0.1: {}; shoulders 0.15–0.35: {}; ends > 0.35: {}",
        ctx.size_note(job),
        describe(&centre),
        describe(&mid),
        describe(&ends)
    );
    let q = ctx.opts.quick;
    ctx.metric_sized("fig2d_centre_f4", centre.f4, &note, q);
    ctx.metric_sized("fig2d_shoulder_f6", mid.f6, &note, q);
    ctx.metric_sized("fig2d_end_lean", ends.lean4, &note, q);
    let svg = class_svg(
        r,
        &ls,
        &format!("fig2-class: flat 30° {label}, contacts and discs by local class"),
        1200.0,
    );
    let svg = svg.map_or_else(String::new, |d| d.svg());
    ctx.write("fig2-class.svg", svg.as_bytes())?;
    ctx.write(
        "fig2-class.csv",
        class_csv(&[(label, r, ls.as_slice())]).as_bytes(),
    )
}

/// figt-c: contacts closed and opened by the vacancy against the complete pile, matched by
/// position (row and x within 0.3 d0); distance of each changed contact's midpoint from the
/// vacancy in d0.
pub fn vacancy_contacts(ctx: &Ctx, scene: &str, tag: &str, complete: &ResultSet, vac: &ResultSet) {
    let d0 = complete.summary.d0;
    let find = |row: usize, x: f64| {
        complete
            .particles
            .iter()
            .position(|p| p.row == row && (p.x - x).abs() < 0.3 * d0)
    };
    let map: Vec<Option<usize>> = vac.particles.iter().map(|p| find(p.row, p.x)).collect();
    let matched: BTreeSet<usize> = map.iter().flatten().cloned().collect();
    let missing: Vec<usize> = (0..complete.particles.len())
        .filter(|k| !matched.contains(k))
        .collect();
    if missing.len() != 1 || map.iter().any(|m| m.is_none()) {
        ctx.metric(
            &format!("figt_changed_far_{tag}"),
            f64::NAN,
            format!("{scene}: particles not matched to the complete pile"),
        );
        return;
    }
    let hole = missing[0];
    let pairs = |r: &ResultSet, m: &dyn Fn(usize) -> usize| -> BTreeSet<(usize, usize)> {
        r.contacts
            .iter()
            .filter(|c| c.j >= 0)
            .map(|c| {
                let (a, b) = (m(c.i), m(c.j as usize));
                (a.min(b), a.max(b))
            })
            .collect()
    };
    let a = pairs(complete, &|k| k);
    let b = pairs(vac, &|k| map[k].unwrap_or(usize::MAX));
    let closed: Vec<_> = b.difference(&a).cloned().collect();
    let opened: Vec<_> = a
        .difference(&b)
        .filter(|(i, j)| *i != hole && *j != hole)
        .cloned()
        .collect();
    let ps = &complete.particles;
    let (hx, hz) = (ps[hole].x, ps[hole].z);
    let dist = |&(i, j): &(usize, usize)| {
        (0.5 * (ps[i].x + ps[j].x) - hx).hypot(0.5 * (ps[i].z + ps[j].z) - hz) / d0
    };
    let far = closed.iter().chain(&opened).map(dist).fold(0.0, f64::max);
    let near = closed
        .iter()
        .chain(&opened)
        .filter(|c| dist(c) <= 1.55)
        .count();
    // Forces of the closed contacts against the mean contact force: real contacts, or
    // touching at rounding level?
    let fmean =
        vac.contacts.iter().map(|c| c.fn_.abs()).sum::<f64>() / vac.contacts.len().max(1) as f64;
    let fclosed: Vec<f64> = vac
        .contacts
        .iter()
        .filter(|c| c.j >= 0)
        .filter(|c| {
            let (x, y) = (map[c.i].unwrap_or(0), map[c.j as usize].unwrap_or(0));
            closed.contains(&(x.min(y), x.max(y)))
        })
        .map(|c| c.fn_ / fmean)
        .collect();
    let note = format!(
        "{scene} against bumpy60_L1_20_smallg: {} contacts closed (normal force {:.2e}..{:.2e} of the mean contact force), {} opened (besides the removed particle's), {near} of them within 1.55 d0 (touching a neighbour of the vacancy), farthest midpoint {far:.2} d0 from the vacancy",
        closed.len(),
        fclosed.iter().cloned().fold(f64::INFINITY, f64::min),
        fclosed.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        opened.len()
    );
    ctx.metric(&format!("figt_closed_{tag}"), closed.len() as f64, &note);
    ctx.metric(&format!("figt_changed_far_{tag}"), far, &note);
}

/// Sec. II formulas N^(60) = H (L + 1)/2 with H = L, N^(30) = H (L − 3 (H − 1)/2) with
/// H = int[(L − 1)/3] + 1, against the particles the builder places.
pub fn particle_counts(ctx: &Ctx) -> Result<()> {
    let mut worst: f64 = 0.0;
    let mut notes = Vec::new();
    let mut n100 = f64::NAN;
    for slope in [60usize, 30] {
        for base in ["bumpy", "flat"] {
            for l in [20usize, 21, 22, 40, 97, 100] {
                let s = Scene::from_toml_str(
                    &format!("[pile]\nslope = {slope}\nl0 = {l}\nbase = \"{base}\"\n"),
                    "particle counts",
                    &[],
                )?;
                let built = crate::scene::build::build(&s)?.len() as f64;
                let lf = l as f64;
                let formula = if slope == 60 {
                    lf * (lf + 1.0) / 2.0
                } else {
                    let h = ((l - 1) / 3 + 1) as f64;
                    h * (lf - 3.0 * (h - 1.0) / 2.0)
                };
                worst = worst.max((built - formula).abs());
                if slope == 30 && base == "flat" && l == 100 {
                    n100 = built;
                }
                notes.push(format!("{slope}° {base} L={l}: {built}/{formula}"));
            }
        }
    }
    let note = format!("built/formula: {}", notes.join(", "));
    ctx.metric("n_formula_max_diff", worst, &note);
    ctx.metric("n30_flat_100", n100, &note);
    Ok(())
}

const GK_SCENE: &str = "fnet_bumpy30_L1_19_c_0";

/// The runs of `g_over_k`: the reference, λ = 2, 1/2, 3 (g, k/m, γ and dt scaled), and g × 2.
pub fn g_over_k_jobs(ctx: &Ctx) -> Result<Vec<Job>> {
    let scene = GK_SCENE;
    let (base, _) = ctx.build_scene(scene, &[])?;
    let (g, k, gam, dt) = (
        base.protocol.g,
        base.material.k_over_m,
        base.material.gamma,
        base.protocol.dt,
    );
    let scaled = |lam: f64, with_k: bool| {
        let mut o = vec![format!("protocol.g={:?}", g * lam)];
        if with_k {
            o.push(format!("material.k_over_m={:?}", k * lam));
            o.push(format!("material.gamma={:?}", gam * lam.sqrt()));
            o.push(format!("protocol.dt={:?}", dt / lam.sqrt()));
        }
        Job::new(scene, &o)
    };
    Ok(vec![
        Job::new(scene, &[]),
        scaled(2.0, true),
        scaled(0.5, true),
        scaled(3.0, true),
        scaled(2.0, false),
    ])
}

/// Results depend on g/k only: the fnet c = 0 pile with g and k/m both scaled by λ = 2 and
/// 1/2 (and, for MD, γ by √λ and dt by 1/√λ: the same trajectory in time t √λ), against
/// the reference; a control doubles g alone.
pub fn g_over_k(ctx: &Ctx) -> Result<()> {
    let scene = GK_SCENE;
    let jobs = g_over_k_jobs(ctx)?;
    let (base, _) = ctx.build_scene(scene, &[])?;
    let (g, k) = (base.protocol.g, base.material.k_over_m);
    let rs = ctx.run_all(&jobs);
    let ok: Vec<&ResultSet> = rs
        .iter()
        .filter_map(|r| r.as_ref().ok().map(|x| &**x))
        .collect();
    if ok.len() != jobs.len() {
        let e = rs
            .iter()
            .find_map(|r| r.as_ref().err().map(|e| e.to_string()))
            .unwrap_or_default();
        ctx.metric("gk_scaled_s_diff", f64::NAN, e.clone());
        ctx.metric("gk_control_s_diff", f64::NAN, e);
        return Ok(());
    }
    // S = σ l/(m g) per particle and component, relative to the largest |S| of the reference.
    let comps =
        |r: &ResultSet| -> Vec<f64> { r.stress.iter().flat_map(|s| [s.v, s.h, s.q]).collect() };
    let s0 = comps(ok[0]);
    let smax = s0.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let diff = |r: &ResultSet| {
        let s = comps(r);
        if s.len() != s0.len() {
            return f64::INFINITY;
        }
        s.iter()
            .zip(&s0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / smax
    };
    let (d2, dh, d3, dc) = (diff(ok[1]), diff(ok[2]), diff(ok[3]), diff(ok[4]));
    let methods: Vec<String> = ok
        .iter()
        .map(|r| {
            if r.summary.static_solver.is_some() {
                "static".into()
            } else {
                "md".into()
            }
        })
        .collect();
    let note = format!(
        "{scene} (g = {g}, k/m = {k:.3e}): max |ΔS|/max|S| for λ = 2: {d2:.2e}, λ = 1/2: {dh:.2e}, λ = 3: {d3:.2e}; g × 2 at fixed k: {dc:.2e}; methods {}",
        methods.join("/")
    );
    ctx.metric("gk_scaled_s_diff", d2.max(dh).max(d3), &note);
    ctx.metric("gk_control_s_diff", dc, &note);
    Ok(())
}
