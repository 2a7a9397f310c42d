//! The fnet family: networks, principal axes and V(1) of the four end-particle sizes c, the
//! g sweep of the piles with c < 0, and fphi (the direction of the principal axes).

use super::panels::{axes_csv, mean, network_csv, panel, profile_csv, pts, X_LABEL};
use super::{centre_dip, csv_text, f, horizontal_contacts, row, Ctx, Job};
use crate::draw;
use crate::draw::network::{self, NetworkStyle};
use crate::draw::plot::{Chart, Series};
use crate::error::Result;
use crate::io::ResultSet;
use std::sync::Arc;

/// The four fnet scenes, c = 1/15, 0, −1/750, −1/150.
const FNET: &[(&str, &str, &str)] = &[
    ("fnet_bumpy30_L1_19_c_p1_15", "c = 1/15", "p1_15"),
    ("fnet_bumpy30_L1_19_c_0", "c = 0", "0"),
    ("fnet_bumpy30_L1_19_c_m1_750", "c = -1/750", "m1_750"),
    ("fnet_bumpy30_L1_19_c_m1_150", "c = -1/150", "m1_150"),
];

/// The runs of `fnet_runs` with their legend labels.
fn labelled(rs: &[Arc<ResultSet>]) -> Vec<(&str, &ResultSet)> {
    FNET.iter()
        .zip(rs)
        .map(|((_, l, _), r)| (*l, &**r))
        .collect()
}

fn fnet_runs(ctx: &Ctx) -> Result<Vec<Arc<ResultSet>>> {
    let mut jobs = jobs(ctx);
    jobs.truncate(FNET.len());
    ctx.run_all(&jobs).into_iter().collect()
}

pub fn fnet(ctx: &Ctx) -> Result<()> {
    let rs = fnet_runs(ctx)?;
    let items = labelled(&rs);
    let csv = profile_csv(&items, &[1]);
    for (panel_name, pick, y) in [
        ("fnet-a", 0usize, "V = S_zz (dimensionless)"),
        ("fnet-c", 1, "H = S_xx (dimensionless)"),
    ] {
        let mut ch = Chart::new(
            &format!(
                "{panel_name}: {} (1), 30° bumpy L1 = 19, base spacing d0 (1 + c)",
                if pick == 0 { "V" } else { "H" }
            ),
            X_LABEL,
            y,
        );
        for (l, r) in &items {
            let r1 = row(r, 1);
            ch = ch.with(Series::new(
                *l,
                pts(&r1, |s| if pick == 0 { s.v } else { s.h }),
            ));
        }
        panel(ctx, panel_name, &ch, &csv)?;
    }
    // (b) networks, (d) principal axes: one SVG per c, stacked in one file each.
    let mut nets = Vec::new();
    let mut axes = Vec::new();
    for (l, r) in &items {
        nets.extend(network::draw(
            r,
            None,
            &NetworkStyle {
                width_px: 900.0,
                title: format!("fnet-b: contact network, {l} (line width ∝ normal force)"),
                ..Default::default()
            },
        ));
        axes.extend(network::draw(
            r,
            None,
            &NetworkStyle {
                axes: true,
                width_px: 900.0,
                title: format!("fnet-d: principal axes of S, {l} (length ∝ eigenvalue)"),
                ..Default::default()
            },
        ));
    }
    ctx.write("fnet-b.svg", draw::stack(&nets).as_bytes())?;
    ctx.write("fnet-b.csv", network_csv(&items).as_bytes())?;
    ctx.write("fnet-d.svg", draw::stack(&axes).as_bytes())?;
    ctx.write("fnet-d.csv", axes_csv(&items).as_bytes())?;
    for ((scene, _, tag), r) in FNET.iter().zip(&rs) {
        let r1 = row(r, 1);
        let note = scene.to_string();
        ctx.metric(&format!("fnet_dip_{tag}"), centre_dip(&r1), &note);
        ctx.metric(
            &format!("fnet_h1_mean_{tag}"),
            mean(r1.iter().map(|s| s.h)),
            &note,
        );
        ctx.metric(
            &format!("fnet_horizontal_contacts_{tag}"),
            horizontal_contacts(r) as f64,
            &note,
        );
    }
    let m = super::lock(&ctx.metrics).clone();
    let g = |k: &str| m.get(k).map(|x| x.value).unwrap_or(f64::NAN);
    ctx.metric(
        "fnet_dip_deepening",
        (g("fnet_dip_m1_150") - g("fnet_dip_m1_750")).min(g("fnet_dip_m1_750") - g("fnet_dip_0")),
        "min(dip(-1/150) - dip(-1/750), dip(-1/750) - dip(0))",
    );
    ctx.metric(
        "fnet_h1_ratio_neg_pos",
        g("fnet_h1_mean_m1_150") / g("fnet_h1_mean_p1_15"),
        "mean H(1), c = -1/150 over c = 1/15",
    );
    fnet_g_sweep(ctx)?;
    let refs: Vec<&ResultSet> = rs.iter().map(|r| &**r).collect();
    super::structure::fnet_structure(ctx, FNET, &refs)?;
    let others = g("fnet_horizontal_contacts_0")
        .min(g("fnet_horizontal_contacts_m1_750"))
        .min(g("fnet_horizontal_contacts_m1_150"));
    ctx.metric(
        "fnet_diamond_only_p1_15",
        if g("fnet_horizontal_contacts_p1_15") == 0.0 && others > 0.0 {
            1.0
        } else {
            0.0
        },
        format!(
            "horizontal mobile contacts: c=1/15 {}, c=0 {}, c=-1/750 {}, c=-1/150 {}",
            g("fnet_horizontal_contacts_p1_15"),
            g("fnet_horizontal_contacts_0"),
            g("fnet_horizontal_contacts_m1_750"),
            g("fnet_horizontal_contacts_m1_150")
        ),
    );
    Ok(())
}

/// g of the fnet sweep (m/s²). 9.81/5 = 1.962 puts c = −1/750 at the same
/// ξ = |c| d0 k/(m g) as c = −1/150 at 9.81.
const FNET_G: &[f64] = &[9.81, 5.0, 3.0, 2.5, 1.962, 1.5, 1.0, 0.5, 0.2];
const FNET_G_QUICK: &[f64] = &[9.81, 1.962, 1.0];

/// The piles of the g sweep: scene, label, |c|.
const SWEEP_C: &[(&str, &str, f64)] = &[
    ("fnet_bumpy30_L1_19_c_0", "c = 0", 0.0),
    ("fnet_bumpy30_L1_19_c_m1_750", "c = -1/750", 1.0 / 750.0),
    ("fnet_bumpy30_L1_19_c_m1_150", "c = -1/150", 1.0 / 150.0),
];

/// The runs of fnet and fphi: the four piles, then the g sweep.
pub fn jobs(ctx: &Ctx) -> Vec<Job> {
    let mut jobs: Vec<Job> = FNET.iter().map(|(s, _, _)| Job::new(s, &[])).collect();
    jobs.extend(sweep_jobs(ctx));
    jobs
}

fn sweep_jobs(ctx: &Ctx) -> Vec<Job> {
    let gs = if ctx.opts.quick { FNET_G_QUICK } else { FNET_G };
    SWEEP_C
        .iter()
        .flat_map(|(sc, _, _)| {
            gs.iter().map(move |g| {
                if (*g - 9.81).abs() < 1e-12 {
                    Job::new(sc, &[])
                } else {
                    Job::new(sc, &[format!("protocol.g={g:?}")])
                }
            })
        })
        .collect()
}

/// The paper gives no g, and a static pile depends on g only through g/k: the fnet piles
/// with c < 0 rerun over g, dip of V(1) against ξ = |c| d0 k/(m g) (fnet-g.svg / .csv).
fn fnet_g_sweep(ctx: &Ctx) -> Result<()> {
    let gs = if ctx.opts.quick { FNET_G_QUICK } else { FNET_G };
    let cs = SWEEP_C;
    let jobs = sweep_jobs(ctx);
    let rs: Vec<Arc<ResultSet>> = ctx.run_all(&jobs).into_iter().collect::<Result<_>>()?;
    let (sc0, _) = ctx.build_scene(cs[0].0, &[])?;
    let mat = &sc0.material;
    let mut ch = Chart::new(
        "fnet-g: centre dip of V(1) against ξ = |c| d0 k/(m g), 30° bumpy L1 = 19 (g swept)",
        "ξ = |c| d0 k/(m g) (dimensionless)",
        "dip = 1 - V(centre)/max V(|X-0.5| ≤ 0.25)",
    );
    let mut rows = Vec::new();
    let mut dip = std::collections::BTreeMap::new();
    for (ci, (_, label, c)) in cs.iter().enumerate() {
        let mut p = Vec::new();
        for (gi, g) in gs.iter().enumerate() {
            let r = &rs[ci * gs.len() + gi];
            let d = centre_dip(&row(r, 1));
            let xi = c * mat.d0 * mat.k_over_m / g;
            if *c > 0.0 {
                p.push((xi, d));
            }
            dip.insert((ci, gi), d);
            rows.push(vec![
                label.to_string(),
                f(*g),
                f(xi),
                f(d),
                horizontal_contacts(r).to_string(),
            ]);
        }
        if !p.is_empty() {
            ch = ch.with(Series::new(*label, p));
        }
    }
    panel(
        ctx,
        "fnet-g",
        &ch.log(true, false),
        &csv_text(&["series", "g", "xi", "dip", "horizontal_contacts"], &rows),
    )?;
    sweep_axes(ctx, cs, gs, &rs);
    let gi = |g: f64| gs.iter().position(|x| (x - g).abs() < 1e-9);
    let at = |ci: usize, g: f64| gi(g).map_or(f64::NAN, |k| dip[&(ci, k)]);
    let sweep = |ci: usize| {
        gs.iter()
            .enumerate()
            .map(|(k, g)| format!("g={g}: {:.3}", dip[&(ci, k)]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let quick = quick_sweep(ctx);
    ctx.metric_sized(
        "fnet_dip_m1_750_g1",
        at(1, 1.0),
        format!(
            "g = 1 (ξ = {:.2}); sweep c = -1/750: {}",
            mat.d0 * mat.k_over_m / 750.0,
            sweep(1)
        ),
        false,
    );
    ctx.metric_sized(
        "fnet_dip_deepening_g1",
        (at(2, 1.0) - at(1, 1.0)).min(at(1, 1.0) - at(0, 1.0)),
        format!(
            "g = 1: dip(0) {:.3}, dip(-1/750) {:.3}, dip(-1/150) {:.3}",
            at(0, 1.0),
            at(1, 1.0),
            at(2, 1.0)
        ),
        false,
    );
    ctx.metric_sized(
        "fnet_xi_collapse",
        (at(1, 1.962) - at(2, 9.81)).abs(),
        format!(
            "dip(-1/750, g = 1.962) {:.4} vs dip(-1/150, g = 9.81) {:.4} (same ξ = {:.2})",
            at(1, 1.962),
            at(2, 9.81),
            mat.d0 * mat.k_over_m / 150.0 / 9.81
        ),
        false,
    );
    // Largest swept g at which c = −1/750 shows a dip (> 0.01).
    let gmax = gs
        .iter()
        .enumerate()
        .filter(|(k, _)| dip[&(1, *k)] > 0.01)
        .map(|(_, g)| *g)
        .fold(f64::NAN, f64::max);
    ctx.metric_sized(
        "fnet_dip_m1_750_gmax",
        gmax,
        format!(
            "largest swept g with dip(-1/750) > 0.01; sweep: {}",
            sweep(1)
        ),
        quick,
    );
    Ok(())
}

pub fn fphi(ctx: &Ctx) -> Result<()> {
    let rs = fnet_runs(ctx)?;
    let items = labelled(&rs);
    let csv = profile_csv(&items, &[1]);
    let mut a = Chart::new(
        "fphi-a: angle φ(1) of the major principal axis, 30° bumpy L1 = 19",
        X_LABEL,
        "φ (degrees from the horizontal, counter-clockwise)",
    );
    let mut b = Chart::new(
        "fphi-b: s = S_min/S_max in row 1",
        X_LABEL,
        "s (dimensionless)",
    );
    for (l, r) in &items {
        let r1 = row(r, 1);
        a = a.with(Series::new(*l, pts(&r1, |s| s.phi)));
        b = b.with(Series::new(*l, pts(&r1, |s| s.s)));
    }
    panel(ctx, "fphi-a", &a, &csv)?;
    panel(ctx, "fphi-b", &b, &csv)?;
    let refs: Vec<&ResultSet> = rs.iter().map(|r| &**r).collect();
    super::structure::s_regions(ctx, FNET, &refs);
    for ((scene, _, tag), r) in FNET.iter().zip(&rs) {
        let (sd, m) = outer_phi_std(r);
        ctx.metric(
            &format!("fphi_outer_std_{tag}"),
            sd,
            format!("{scene}: std of φ over 0.05 ≤ X ≤ 0.3 and mirrored; mean {m:.2}°"),
        );
    }
    Ok(())
}

fn quick_sweep(ctx: &Ctx) -> bool {
    ctx.opts.quick
}

/// φ in the outer parts (0.05 ≤ X ≤ 0.3 on the left, mirrored on the right as 180 − φ): its
/// standard deviation and mean (degrees). Fixed principal axes: a small std.
fn outer_phi_std(r: &ResultSet) -> (f64, f64) {
    let outer: Vec<f64> = row(r, 1)
        .iter()
        .filter_map(|s| {
            if (0.05..=0.3).contains(&s.x_scaled) {
                Some(s.phi)
            } else if (0.7..=0.95).contains(&s.x_scaled) {
                Some(180.0 - s.phi)
            } else {
                None
            }
        })
        .collect();
    let m = mean(outer.iter().cloned());
    let sd =
        (outer.iter().map(|p| (p - m).powi(2)).sum::<f64>() / outer.len().max(1) as f64).sqrt();
    (sd, m)
}

/// Fixed principal axes across g: std of φ(1) over the outer parts (as fphi), for the swept
/// scenes `cs` (scene, label, |c|) at every g of `gs` (`rs` in that order).
fn sweep_axes(ctx: &Ctx, cs: &[(&str, &str, f64)], gs: &[f64], rs: &[Arc<ResultSet>]) {
    let mut fpa = Vec::new();
    for (ci, (_, _, c)) in cs.iter().enumerate() {
        if *c == 0.0 {
            continue;
        }
        for (gi, g) in gs.iter().enumerate() {
            fpa.push((ci, *g, outer_phi_std(&rs[ci * gs.len() + gi]).0));
        }
    }
    let fsweep = |ci: usize| {
        fpa.iter()
            .filter(|x| x.0 == ci)
            .map(|(_, g, s)| format!("g={g}: {s:.2}°"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let fat = |ci: usize, g: f64| {
        fpa.iter()
            .find(|x| x.0 == ci && (x.1 - g).abs() < 1e-9)
            .map_or(f64::NAN, |x| x.2)
    };
    // Largest g up to which every smaller swept g has FPA (std φ < 2°) for c = −1/750.
    let mut up: Vec<(f64, f64)> = fpa
        .iter()
        .filter(|x| x.0 == 1)
        .map(|x| (x.1, x.2))
        .collect();
    up.sort_by(|a, b| a.0.total_cmp(&b.0));
    let fgmax = up
        .iter()
        .take_while(|x| x.1 < 2.0)
        .map(|x| x.0)
        .fold(f64::NAN, f64::max);
    ctx.metric_sized(
        "fphi_outer_std_m1_750_g1",
        fat(1, 1.0),
        format!(
            "g = 1; c = -1/750: {}; c = -1/150: {}",
            fsweep(1),
            fsweep(2)
        ),
        false,
    );
    ctx.metric_sized(
        "fphi_fpa_m1_750_gmax",
        fgmax,
        format!(
            "largest swept g up to which every smaller g has std φ < 2° for c = -1/750: {}",
            fsweep(1)
        ),
        quick_sweep(ctx),
    );
}
