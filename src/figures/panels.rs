//! Monodisperse figures: fig1, fnet, fphi, figt, fig2, fig3. Each panel is an SVG plus the
//! CSV of the plotted numbers; the metrics the claims table needs are recorded on the way.

use super::{centre_dip, csv_text, f, horizontal_contacts, row, Ctx, Job};
use crate::error::Result;
use crate::io::ResultSet;
use crate::observe::StressRecord;
use crate::report::network::{self, NetworkStyle};
use crate::report::plot::{Chart, Series};
use std::sync::Arc;

const X_LABEL: &str = "X = x/l (dimensionless)";

/// Quick runs replace the large piles (L1 = 97, L0 = 100) by small ones.
pub fn big_bumpy30(ctx: &Ctx) -> Job {
    if ctx.opts.quick {
        Job::new("fig1b_bumpy30_L1_97", &["pile.l0=22".into()])
    } else {
        Job::new("fig1b_bumpy30_L1_97", &[])
    }
}

fn l1_of(job: &Job) -> &'static str {
    if job.overrides.iter().any(|o| o == "pile.l0=22") {
        "L1 = 19 (quick)"
    } else {
        "L1 = 97"
    }
}

/// CSV of the stress records of `rows` of several labelled results.
fn profile_csv(items: &[(&str, &ResultSet)], rows: &[usize]) -> String {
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

fn pts(rs: &[&StressRecord], pick: impl Fn(&StressRecord) -> f64) -> Vec<(f64, f64)> {
    rs.iter().map(|s| (s.x_scaled, pick(s))).collect()
}

fn panel(ctx: &Ctx, name: &str, chart: &Chart, csv: &str) -> Result<()> {
    ctx.write(&format!("{name}.svg"), chart.svg().as_bytes())?;
    ctx.write(&format!("{name}.csv"), csv.as_bytes())
}

fn net(ctx: &Ctx, name: &str, r: &ResultSet, title: &str, axes: bool) -> Result<String> {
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

/// CSV of a contact network (positions and forces) for a network panel.
fn network_csv(items: &[(&str, &ResultSet)]) -> String {
    let mut out = Vec::new();
    for (label, r) in items {
        for c in r.contacts.iter().filter(|c| c.j >= 0) {
            let (a, b) = (&r.particles[c.i], &r.particles[c.j as usize]);
            out.push(vec![
                label.to_string(),
                c.i.to_string(),
                c.j.to_string(),
                f(a.x),
                f(a.z),
                f(b.x),
                f(b.z),
                f(c.fn_),
            ]);
        }
    }
    csv_text(&["series", "i", "j", "xi", "zi", "xj", "zj", "fn_N"], &out)
}

fn axes_csv(items: &[(&str, &ResultSet)]) -> String {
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
fn spread(rs: &[&StressRecord]) -> f64 {
    let n = rs.len().max(1) as f64;
    let mean = rs.iter().map(|s| s.v).sum::<f64>() / n;
    let lo = rs.iter().map(|s| s.v).fold(f64::INFINITY, f64::min);
    let hi = rs.iter().map(|s| s.v).fold(f64::NEG_INFINITY, f64::max);
    (hi - lo) / mean
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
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
fn plateau(rs: &[&StressRecord]) -> (f64, f64, f64) {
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

pub fn fig1(ctx: &Ctx) -> Result<()> {
    let a = Job::new("bumpy60_L1_20_smallg", &[]);
    let buck = Job::new("fig1a_bumpy60_L1_20", &[]);
    let b20 = Job::new("fig1b_bumpy30_L1_20", &[]);
    let b97 = big_bumpy30(ctx);
    let rs = ctx.run_all(&[a.clone(), buck.clone(), b20.clone(), b97.clone()]);
    let mut it = rs.into_iter();
    let (ra, rbuck, r20, r97) = (
        it.next().unwrap_or_else(unreachable_err)?,
        it.next().unwrap_or_else(unreachable_err),
        it.next().unwrap_or_else(unreachable_err)?,
        it.next().unwrap_or_else(unreachable_err)?,
    );
    // (a) 60°, small g/k: V, H, Q of row 1.
    let r1 = row(&ra, 1);
    let ch = Chart::new(
        "fig1a: S(1), 60° bumpy, L1 = 20, g = 0.01 m/s² (unbuckled)",
        X_LABEL,
        "S = σ l/(m g) (dimensionless)",
    )
    .with(Series::new("V = S_zz", pts(&r1, |s| s.v)))
    .with(Series::new("H = S_xx", pts(&r1, |s| s.h)))
    .with(Series::new("Q = S_xz", pts(&r1, |s| s.q)));
    let mut items: Vec<(&str, &ResultSet)> = vec![("g=0.01", &ra)];
    if let Ok(b) = &rbuck {
        items.push(("g=9.81", b));
    }
    panel(ctx, "fig1a", &ch, &profile_csv(&items, &[1]))?;
    let l1 = r1.len() as f64;
    let note = ctx.size_note(&a);
    ctx.metric("fig1a_v1_mean", mean(r1.iter().map(|s| s.v)), &note);
    ctx.metric("fig1a_v1_spread", spread(&r1), &note);
    ctx.metric("fig1a_l1", l1, &note);
    ctx.metric(
        "fig1a_v1_minus_l1_ratio",
        mean(r1.iter().map(|s| s.v)) - l1 / (l1 + 1.0),
        &note,
    );
    ctx.metric(
        "fig1a_h1_spread_abs",
        r1.iter().map(|s| s.h).fold(f64::NEG_INFINITY, f64::max)
            - r1.iter().map(|s| s.h).fold(f64::INFINITY, f64::min),
        &note,
    );
    // Force from below on each row-1 particle, against (L1 + 1) m0 g / 2.
    let g = ra.summary.g;
    let m0 = ra.summary.m0;
    let mut below = vec![0.0; ra.particles.len()];
    // Contacts are listed once per pair (force on i): take either orientation.
    for c in ra.contacts.iter().filter(|c| c.j >= 0) {
        let (pi, pj) = (&ra.particles[c.i], &ra.particles[c.j as usize]);
        if pj.fixed && pi.row == 1 {
            below[c.i] += c.fz;
        } else if pi.fixed && pj.row == 1 {
            below[pj.id] -= c.fz;
        }
    }
    let want = (l1 + 1.0) * m0 * g / 2.0;
    let ratios: Vec<f64> = r1.iter().map(|s| below[s.id] / want).collect();
    ctx.metric("fig1a_fz_ratio_mean", mean(ratios.iter().cloned()), &note);
    ctx.metric(
        "fig1a_fz_ratio_maxdev",
        ratios.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max),
        &note,
    );
    // The paper's V: force from below only, f_z = d0 σ_zz, scaled by l/(m g).
    let v_below =
        mean(r1.iter().map(|s| below[s.id])) * ra.summary.l / ra.summary.d0 / (ra.summary.mass * g);
    ctx.metric("fig1a_v1_from_below", v_below, &note);
    ctx.metric("max_overlap_smallg", ra.summary.max_overlap_over_d0, &note);
    // Buckling at g = 9.81.
    match &rbuck {
        Ok(b) => {
            let rb = row(b, 1);
            let nb = ctx.size_note(&buck);
            ctx.metric("buckle_v1_spread", spread(&rb), &nb);
            ctx.metric(
                "buckle_horizontal_contacts",
                horizontal_contacts(b) as f64,
                &nb,
            );
            ctx.metric("max_overlap_g981", b.summary.max_overlap_over_d0, &nb);
            let ch = Chart::new(
                "fig1a (g = 9.81 m/s²): the 60° pile L1 = 20 buckles",
                X_LABEL,
                "V = S_zz (dimensionless)",
            )
            .with(Series::new("g = 0.01", pts(&r1, |s| s.v)))
            .with(Series::new("g = 9.81", pts(&rb, |s| s.v)));
            ctx.write("fig1a-g981.svg", ch.svg().as_bytes())?;
        }
        Err(e) => ctx.metric("buckle_v1_spread", f64::NAN, e.to_string()),
    }
    ctx.metric(
        "horizontal_contacts_smallg",
        horizontal_contacts(&ra) as f64,
        &note,
    );
    // (b) 30°: plateau and fall-off.
    let (p20, p97) = (row(&r20, 1), row(&r97, 1));
    let lab97 = l1_of(&b97);
    let ch = Chart::new(
        "fig1b: S(1), 30° bumpy",
        X_LABEL,
        "S = σ l/(m g) (dimensionless)",
    )
    .with(Series::new("V, L1 = 20", pts(&p20, |s| s.v)))
    .with(Series::new("H, L1 = 20", pts(&p20, |s| s.h)))
    .with(Series::new("Q, L1 = 20", pts(&p20, |s| s.q)))
    .with(Series::new(format!("V, {lab97}"), pts(&p97, |s| s.v)))
    .with(Series::new(format!("H, {lab97}"), pts(&p97, |s| s.h)))
    .with(Series::new(format!("Q, {lab97}"), pts(&p97, |s| s.q)));
    panel(
        ctx,
        "fig1b",
        &ch,
        &profile_csv(&[("L1=20", &r20), (lab97, &r97)], &[1]),
    )?;
    for (tag, rs, job) in [("20", &p20, &b20), ("97", &p97, &b97)] {
        let (_, cv, end) = plateau(rs);
        let small = ctx.opts.quick && tag == "97";
        ctx.metric_sized(
            &format!("fig1b_plateau_cv_{tag}"),
            cv,
            ctx.size_note(job),
            small,
        );
        ctx.metric_sized(
            &format!("fig1b_end_ratio_{tag}"),
            end,
            ctx.size_note(job),
            small,
        );
    }
    Ok(())
}

fn unreachable_err<T>() -> Result<T> {
    Err(crate::error::Error::Other(
        "figures: missing run result".into(),
    ))
}

/// The four fnet scenes, c = 1/15, 0, −1/750, −1/150.
const FNET: &[(&str, &str, &str)] = &[
    ("fnet_bumpy30_L1_19_c_p1_15", "c = 1/15", "p1_15"),
    ("fnet_bumpy30_L1_19_c_0", "c = 0", "0"),
    ("fnet_bumpy30_L1_19_c_m1_750", "c = -1/750", "m1_750"),
    ("fnet_bumpy30_L1_19_c_m1_150", "c = -1/150", "m1_150"),
];

fn fnet_runs(ctx: &Ctx) -> Result<Vec<Arc<ResultSet>>> {
    let jobs: Vec<Job> = FNET.iter().map(|(s, _, _)| Job::new(s, &[])).collect();
    ctx.run_all(&jobs).into_iter().collect()
}

pub fn fnet(ctx: &Ctx) -> Result<()> {
    let rs = fnet_runs(ctx)?;
    let items: Vec<(&str, &ResultSet)> = FNET
        .iter()
        .zip(&rs)
        .map(|((_, l, _), r)| (*l, &**r))
        .collect();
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
    let mut nets = String::new();
    let mut axes = String::new();
    for (l, r) in &items {
        nets.push_str(&network::svg(
            r,
            None,
            &NetworkStyle {
                width_px: 900.0,
                title: format!("fnet-b: contact network, {l} (line width ∝ normal force)"),
                ..Default::default()
            },
        ));
        axes.push_str(&network::svg(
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
    ctx.write("fnet-b.svg", stack(&nets).as_bytes())?;
    ctx.write("fnet-b.csv", network_csv(&items).as_bytes())?;
    ctx.write("fnet-d.svg", stack(&axes).as_bytes())?;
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

/// The paper gives no g, and a static pile depends on g only through g/k: the fnet piles
/// with c < 0 rerun over g, dip of V(1) against ξ = |c| d0 k/(m g) (fnet-g.svg / .csv).
fn fnet_g_sweep(ctx: &Ctx) -> Result<()> {
    let gs = if ctx.opts.quick { FNET_G_QUICK } else { FNET_G };
    let cs: &[(&str, &str, f64)] = &[
        ("fnet_bumpy30_L1_19_c_0", "c = 0", 0.0),
        ("fnet_bumpy30_L1_19_c_m1_750", "c = -1/750", 1.0 / 750.0),
        ("fnet_bumpy30_L1_19_c_m1_150", "c = -1/150", 1.0 / 150.0),
    ];
    let jobs: Vec<Job> = cs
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
        .collect();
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
    // Fixed principal axes across g: std of φ(1) over the outer parts (as fphi).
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

/// Several `<svg>` documents stacked vertically in one SVG.
fn stack(svgs: &str) -> String {
    let parts: Vec<&str> = svgs
        .split("</svg>")
        .filter(|p| p.contains("<svg"))
        .collect();
    let mut y = 0.0;
    let mut body = String::new();
    let mut wmax: f64 = 0.0;
    for p in parts {
        let h = attr(p, "height").unwrap_or(300.0);
        let w = attr(p, "width").unwrap_or(900.0);
        wmax = wmax.max(w);
        let inner = p.replacen("<svg ", &format!("<svg y=\"{y:.0}\" "), 1);
        body.push_str(&inner);
        body.push_str("</svg>");
        y += h + 10.0;
    }
    format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{wmax:.0}" height="{y:.0}" viewBox="0 0 {wmax:.0} {y:.0}">{body}</svg>"#
    )
}

fn attr(s: &str, key: &str) -> Option<f64> {
    let i = s.find(&format!(" {key}=\""))? + key.len() + 3;
    let j = s[i..].find('"')? + i;
    s[i..j].parse().ok()
}

pub fn fphi(ctx: &Ctx) -> Result<()> {
    let rs = fnet_runs(ctx)?;
    let items: Vec<(&str, &ResultSet)> = FNET
        .iter()
        .zip(&rs)
        .map(|((_, l, _), r)| (*l, &**r))
        .collect();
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

const FIGT: &[(&str, usize)] = &[
    ("figt_bumpy60_L1_20_vacancy_R7", 7),
    ("figt_bumpy60_L1_20_vacancy_R5", 5),
    ("figt_bumpy60_L1_20_vacancy_R3", 3),
];

pub fn figt(ctx: &Ctx) -> Result<()> {
    let mut jobs = vec![Job::new("bumpy60_L1_20_smallg", &[])];
    jobs.extend(FIGT.iter().map(|(s, _)| Job::new(s, &[])));
    let rs: Vec<Arc<ResultSet>> = ctx.run_all(&jobs).into_iter().collect::<Result<_>>()?;
    let pristine = &rs[0];
    let p1 = row(pristine, 1);
    let mut a = Chart::new(
        "figt-a: V(1), 60° bumpy L1 = 20, particle R removed from row 7 (g = 0.01 m/s²)",
        X_LABEL,
        "V = S_zz (dimensionless)",
    )
    .with(Series::new("complete pile", pts(&p1, |s| s.v)));
    let mut items: Vec<(&str, &ResultSet)> = vec![("complete", pristine)];
    let labels = ["R = 7", "R = 5", "R = 3"];
    for (k, r) in rs[1..].iter().enumerate() {
        a = a.with(Series::new(labels[k], pts(&row(r, 1), |s| s.v)));
        items.push((labels[k], r));
    }
    panel(ctx, "figt-a", &a, &profile_csv(&items, &[1]))?;
    // (b) V(M) for the R = 3 pile.
    let r3 = &rs[3];
    let mut b = Chart::new(
        "figt-b: V(M), M = 1, 4, 7, 10, 13, vacancy R = 3 in row 7",
        X_LABEL,
        "V = S_zz (dimensionless)",
    );
    for m in [1, 4, 7, 10, 13] {
        b = b.with(Series::new(format!("M = {m}"), pts(&row(r3, m), |s| s.v)));
    }
    panel(
        ctx,
        "figt-b",
        &b,
        &profile_csv(&[("R = 3", r3)], &[1, 4, 7, 10, 13]),
    )?;
    for ((scene, rr), r) in FIGT.iter().zip(&rs[1..]) {
        super::structure::vacancy_contacts(ctx, scene, &format!("R{rr}"), pristine, r);
    }
    let r7 = &rs[1];
    net(
        ctx,
        "figt-c",
        r7,
        "figt-c: contact network, vacancy R = 7 in row 7 (width ∝ force)",
        false,
    )?;
    ctx.write("figt-c.csv", network_csv(&[("R = 7", r7)]).as_bytes())?;
    net(
        ctx,
        "figt-d",
        r7,
        "figt-d: principal axes of S, vacancy R = 7 in row 7",
        true,
    )?;
    ctx.write("figt-d.csv", axes_csv(&[("R = 7", r7)]).as_bytes())?;
    // Minima along the 60° lines: from the vacancy (row 7) down 6 rows, ±3 d0 in x.
    let v0 = mean(p1.iter().map(|s| s.v));
    let mut lines_min = 0usize;
    let mut all_jump = true;
    let mut notes = Vec::new();
    for ((scene, rr), r) in FIGT.iter().zip(&rs[1..]) {
        let d0 = r.summary.d0;
        let row0: Vec<_> = r.particles.iter().filter(|p| p.row == 0).collect();
        let axis = mean(row0.iter().map(|p| p.x));
        let l7 = 21 - 7;
        let k = l7 - rr + 1;
        let xv = axis + (k as f64 - (l7 as f64 + 1.0) / 2.0) * d0;
        let r1 = row(r, 1);
        let px = |s: &StressRecord| r.particles[s.id].x;
        let mut line_ok = 0usize;
        let mut jump_ok = true;
        let mut vals = Vec::new();
        for side in [-1.0, 1.0] {
            let target = xv + side * 3.0 * d0;
            let Some(pos) = r1.iter().position(|s| (px(s) - target).abs() < 0.3 * d0) else {
                jump_ok = false;
                continue;
            };
            let v = r1[pos].v;
            let neigh: Vec<f64> = [pos.wrapping_sub(1), pos + 1]
                .iter()
                .filter_map(|&q| r1.get(q).map(|s| s.v))
                .collect();
            if neigh.iter().all(|&n| n > v) {
                line_ok += 1;
            }
            let out = if side < 0.0 {
                pos.wrapping_sub(1)
            } else {
                pos + 1
            };
            match r1.get(out) {
                Some(o) => {
                    jump_ok &= o.v > v0 && o.v - v > 0.5 * (v0 - v).abs();
                    vals.push(format!("V_line {v:.3}, V_out {:.3}", o.v));
                }
                None => jump_ok = false,
            }
        }
        // Asymmetry about the vacancy: the particles of row 1 mirrored through x_v, from the
        // outer neighbours of the two line particles inwards (|x − x_v| ≤ 4 d0).
        let mut asym: f64 = 0.0;
        for s in r1
            .iter()
            .filter(|s| (px(s) - xv).abs() <= 4.0 * d0 + 0.3 * d0)
        {
            let mirror = 2.0 * xv - px(s);
            if let Some(m) = r1.iter().find(|q| (px(q) - mirror).abs() < 0.3 * d0) {
                asym = asym.max((s.v - m.v).abs());
            }
        }
        ctx.metric(
            &format!("figt_asym_R{rr}"),
            asym / v0,
            format!("{scene}: max |V(x_v + u) − V(x_v − u)|/V_complete over |u| ≤ 4 d0"),
        );
        // X of the vacancy in the stress records' convention (X of row-1 particle 1 + offset).
        let xs = r1
            .first()
            .map(|s| s.x_scaled + (xv - px(s)) / r.summary.l)
            .unwrap_or(f64::NAN);
        ctx.metric(
            &format!("figt_xv_R{rr}"),
            xs,
            format!("{scene}: X of the vacancy"),
        );
        notes.push(format!(
            "R={rr}: {line_ok}/2 line particles are local minima; {} (complete pile V {v0:.3})",
            vals.join("; ")
        ));
        lines_min += line_ok;
        all_jump &= jump_ok;
    }
    let m = super::lock(&ctx.metrics).clone();
    let g = |k: &str| m.get(k).map(|x| x.value).unwrap_or(f64::NAN);
    ctx.metric(
        "figt_asym_growing",
        (g("figt_asym_R5") - g("figt_asym_R7")).min(g("figt_asym_R3") - g("figt_asym_R5")),
        format!(
            "asymmetry about the vacancy: R = 7 {:.3}, R = 5 {:.3}, R = 3 {:.3}",
            g("figt_asym_R7"),
            g("figt_asym_R5"),
            g("figt_asym_R3")
        ),
    );
    ctx.metric(
        "figt_line_minima",
        lines_min as f64 / (2 * FIGT.len()) as f64,
        notes.join(" | "),
    );
    ctx.metric(
        "figt_outward_jump",
        if all_jump { 1.0 } else { 0.0 },
        notes.join(" | "),
    );
    Ok(())
}

pub fn fig2(ctx: &Ctx) -> Result<()> {
    let quick = ctx.opts.quick;
    let a20 = Job::new("fig2a_flat60_L0_20", &[]);
    let a40 = if quick {
        Job::new("fig2a_flat60_L0_40", &["pile.l0=23".into()])
    } else {
        Job::new("fig2a_flat60_L0_40", &[])
    };
    let b100 = if quick {
        Job::new("fig2b_flat30_L0_100", &["pile.l0=28".into()])
    } else {
        Job::new("fig2b_flat30_L0_100", &[])
    };
    let b22 = Job::new("fig2b_flat30_L0_22", &[]);
    let bump = big_bumpy30(ctx);
    // The paper's g = 9.81 on a flat base: does the pile stay static?
    let c60 = Job::new("fig2a_flat60_L0_20", &["protocol.g=9.81".into()]);
    let c30 = Job::new("fig2b_flat30_L0_22", &["protocol.g=9.81".into()]);
    let jobs = [
        a20.clone(),
        a40.clone(),
        b100.clone(),
        b22.clone(),
        bump.clone(),
        c60,
        c30,
    ];
    let mut rs = ctx.run_all(&jobs);
    for name in ["flat30_g981_static", "flat60_g981_static"] {
        match rs.pop() {
            Some(Err(e)) => ctx.metric(name, 0.0, format!("g = 9.81: {e}")),
            Some(Ok(r)) => ctx.metric(
                name,
                if r.summary.converged { 1.0 } else { 0.0 },
                format!(
                    "g = 9.81: converged = {}, max overlap/d0 = {:.3e}",
                    r.summary.converged, r.summary.max_overlap_over_d0
                ),
            ),
            None => {}
        }
    }
    let rs: Vec<Arc<ResultSet>> = rs.into_iter().collect::<Result<_>>()?;
    let (l40, l100) = if quick {
        ("L0 = 23 (quick)", "L0 = 28 (quick)")
    } else {
        ("L0 = 40", "L0 = 100")
    };
    let (p20, p40) = (row(&rs[0], 0), row(&rs[1], 0));
    let a = Chart::new(
        "fig2a: S(0), 60° flat base (g = 0.1 m/s²)",
        X_LABEL,
        "S = σ l/(m g) (dimensionless)",
    )
    .with(Series::new("V, L0 = 20", pts(&p20, |s| s.v)))
    .with(Series::new("H, L0 = 20", pts(&p20, |s| s.h)))
    .with(Series::new(format!("V, {l40}"), pts(&p40, |s| s.v)))
    .with(Series::new(format!("H, {l40}"), pts(&p40, |s| s.h)));
    panel(
        ctx,
        "fig2a",
        &a,
        &profile_csv(&[("L0=20", &rs[0]), (l40, &rs[1])], &[0]),
    )?;
    ctx.metric("fig2a_dip_20", centre_dip(&p20), ctx.size_note(&a20));
    // The flat scenes' g = 0.1 is ours (g = 9.81 collapses them): the dip of V(0) against g.
    let sweep_g = [0.03, 0.1, 0.3, 1.0, 3.0];
    let jobs: Vec<Job> = [&a20, &a40]
        .iter()
        .flat_map(|j| {
            sweep_g.iter().map(move |g| {
                let mut o = j.overrides.clone();
                o.push(format!("protocol.g={g:?}"));
                Job::new(&j.scene, &o)
            })
        })
        .collect();
    let srs = ctx.run_all(&jobs);
    let mut desc = Vec::new();
    let mut dips = std::collections::BTreeMap::new();
    for (k, r) in srs.iter().enumerate() {
        let (l, g) = (
            if k < sweep_g.len() { 20 } else { 40 },
            sweep_g[k % sweep_g.len()],
        );
        let d = match r {
            Ok(r) if r.summary.converged => centre_dip(&row(r, 0)),
            _ => f64::NAN,
        };
        dips.insert((l, k % sweep_g.len()), d);
        desc.push(format!(
            "L0={l} g={g}: {}",
            if d.is_finite() {
                format!("{d:.4}")
            } else {
                "no static state".into()
            }
        ));
    }
    let desc = desc.join(", ");
    // Largest swept g at which L0 = 20 still has a dip (> 0.005).
    let gmax20 = (0..sweep_g.len())
        .filter(|k| dips[&(20, *k)] > 0.005)
        .map(|k| sweep_g[k])
        .fold(f64::NAN, f64::max);
    let none20 = (0..sweep_g.len())
        .filter(|k| dips[&(20, *k)] <= 0.005)
        .map(|k| sweep_g[k])
        .fold(f64::NAN, f64::min);
    ctx.metric_sized("fig2a_dip_20_gmax", gmax20, desc.clone(), quick);
    // Is there a g at which L0 = 20 has no dip and L0 = 40 has one?
    let both = (0..sweep_g.len())
        .filter(|k| dips[&(20, *k)] <= 0.005 && dips[&(40, *k)] > 0.005)
        .count();
    ctx.metric_sized(
        "fig2a_dip_40_only",
        both as f64,
        format!(
            "swept g with dip(20) <= 0.005 < dip(40); L0 = 20 has no dip from g = {none20}; {desc}"
        ),
        quick,
    );
    ctx.metric_sized("fig2a_dip_40", centre_dip(&p40), ctx.size_note(&a40), quick);
    let hend = |p: &[&StressRecord]| {
        let c = p
            .iter()
            .filter(|s| (s.x_scaled - 0.5).abs() < 0.1)
            .map(|s| s.h);
        match (p.first(), p.last()) {
            (Some(a), Some(b)) => 0.5 * (a.h + b.h) / mean(c),
            _ => f64::NAN,
        }
    };
    ctx.metric(
        "fig2a_h_end_over_centre_20",
        hend(&p20),
        ctx.size_note(&a20),
    );
    let (p100, p22, pb) = (row(&rs[2], 0), row(&rs[3], 0), row(&rs[4], 1));
    let lb = l1_of(&bump);
    let b = Chart::new(
        "fig2b: V, 30° flat base V(0) against bumpy V(1)",
        X_LABEL,
        "V = S_zz (dimensionless)",
    )
    .with(Series::new(format!("flat {l100}"), pts(&p100, |s| s.v)))
    .with(Series::new("flat L0 = 22", pts(&p22, |s| s.v)))
    .with(Series::new(format!("bumpy {lb}"), pts(&pb, |s| s.v)));
    let mut csv = profile_csv(&[(l100, &rs[2]), ("L0=22", &rs[3])], &[0]);
    csv.push_str(
        profile_csv(&[(lb, &rs[4])], &[1])
            .split_once('\n')
            .map(|x| x.1)
            .unwrap_or(""),
    );
    panel(ctx, "fig2b", &b, &csv)?;
    ctx.metric_sized(
        "fig2b_dip_100",
        centre_dip(&p100),
        ctx.size_note(&b100),
        quick,
    );
    ctx.metric("fig2b_dip_22", centre_dip(&p22), ctx.size_note(&b22));
    super::structure::flat_zones(ctx, &b100, &rs[2], l100)?;
    // (c) left half of the bumpy pile, (d) right half of the flat pile, with V over them.
    let half_network = |name: &str, r: &ResultSet, series: &str, label: &str, v: &str, prof, xs| {
        let svg = network::svg(
            r,
            None,
            &NetworkStyle {
                width_px: 900.0,
                title: format!("{name}: contact network, {label}; dashed: {v}"),
                ..Default::default()
            },
        );
        let svg = super::crop_svg(&super::overlay_profile(&svg, r, prof, v), xs, (0.0, 1.0));
        ctx.write(&format!("{name}.svg"), svg.as_bytes())?;
        ctx.write(
            &format!("{name}.csv"),
            network_csv(&[(series, r)]).as_bytes(),
        )
    };
    let vc: Vec<(f64, f64)> = pts(&pb, |s| s.v);
    half_network(
        "fig2c",
        &rs[4],
        lb,
        &format!("bumpy 30° {lb}, left half"),
        "V(1)",
        &vc,
        (0.0, 0.55),
    )?;
    let vd: Vec<(f64, f64)> = pts(&p100, |s| s.v);
    half_network(
        "fig2d",
        &rs[2],
        l100,
        &format!("flat 30° {l100}"),
        "V(0)",
        &vd,
        (0.45, 1.0),
    )?;
    Ok(())
}

/// Fig. 3 scenes (box width fixed at L0 d0, end particles (1 + c) d0), all at g = 1; c = 0 is
/// the fig2b pile at the same g.
const FIG3: &[(&str, &str, &str, &[&str])] = &[
    ("fig3_flat30_L0_22_c_p1_300", "c = 1/300", "p1_300", &[]),
    ("fig3_flat30_L0_22_c_p1_150", "c = 1/150", "p1_150", &[]),
    ("fig2b_flat30_L0_22", "c = 0", "0", &["protocol.g=1.0"]),
    ("fig3_flat30_L0_22_c_m1_15", "c = -1/15", "m1_15", &[]),
    ("fig3_flat30_L0_22_c_m2_15", "c = -2/15", "m2_15", &[]),
];

pub fn fig3(ctx: &Ctx) -> Result<()> {
    let jobs: Vec<Job> = FIG3
        .iter()
        .map(|(s, _, _, o)| Job::new(s, &o.iter().map(|x| x.to_string()).collect::<Vec<_>>()))
        .collect();
    let rs: Vec<Arc<ResultSet>> = ctx.run_all(&jobs).into_iter().collect::<Result<_>>()?;
    let items: Vec<(&str, &ResultSet)> = FIG3
        .iter()
        .zip(&rs)
        .map(|((_, l, _, _), r)| (*l, &**r))
        .collect();
    for (name, sel, title) in [
        (
            "fig3-a",
            [0usize, 1, 2],
            "fig3-a: V(0), V(2), V(4), flat 30° L0 = 22 (box L0 d0), end d = (1 + c) d0, c ≥ 0, g = 1",
        ),
        (
            "fig3-b",
            [3, 4, 2],
            "fig3-b: V(0), V(2), V(4), flat 30° L0 = 22 (box L0 d0), c ≤ 0, g = 1",
        ),
    ] {
        let mut ch = Chart::new(title, X_LABEL, "V = S_zz (dimensionless)");
        let mut its = Vec::new();
        for &k in &sel {
            let (l, r) = items[k];
            for m in [0, 2, 4] {
                ch = ch.with(Series::new(
                    format!("{l}, M = {m}"),
                    pts(&row(r, m), |s| s.v),
                ));
            }
            its.push((l, r));
        }
        panel(ctx, name, &ch, &profile_csv(&its, &[0, 2, 4]))?;
    }
    for (job, ((_, _, tag, _), r)) in jobs.iter().zip(FIG3.iter().zip(&rs)) {
        let r0 = row(r, 0);
        let note = format!(
            "{}; horizontal row-0 contacts at the centre: {}",
            ctx.size_note(job),
            central_row0_contacts(r)
        );
        ctx.metric(&format!("fig3_dip_{tag}"), centre_dip(&r0), note);
        let scene = ctx.size_note(job);
        // Asymmetry: largest |V(X) − V(1 − X)| over the row, relative to the row mean.
        let n = r0.len();
        let m = mean(r0.iter().map(|s| s.v));
        let asym = (0..n)
            .map(|i| (r0[i].v - r0[n - 1 - i].v).abs())
            .fold(0.0, f64::max)
            / m;
        ctx.metric(&format!("fig3_asym_{tag}"), asym, scene);
    }
    // The end particles of the first guess at the paper's c > 0, 1/15, in the fixed box: the
    // preload k·2c d0/(L0 − 1) per row-0 contact lifts them out of the row.
    let job = Job::new(
        "fig3_flat30_L0_22_c_p1_150",
        &["pile.boundary_c=0.06666666666666667".to_string()],
    );
    let (v, note) = match ctx.run(&job) {
        Ok(r) if r.summary.converged => (1.0, format!("{}: static", ctx.size_note(&job))),
        Ok(_) => (0.0, format!("{}: not static", ctx.size_note(&job))),
        Err(e) => (0.0, format!("{}: {e}", ctx.size_note(&job))),
    };
    ctx.metric("fig3_static_p1_15", v, note);
    Ok(())
}

/// Closed horizontal row-0 contacts between mobile particles within |X − 0.5| ≤ 0.15 (the
/// paper relates the flat-base dip to open horizontal bonds at the centre).
fn central_row0_contacts(r: &ResultSet) -> String {
    let row0: std::collections::BTreeMap<usize, f64> = r
        .stress
        .iter()
        .filter(|s| s.row == 0)
        .map(|s| (s.id, s.x_scaled))
        .collect();
    let (mut closed, mut all) = (0, 0);
    for c in &r.contacts {
        if c.j < 0 {
            continue;
        }
        let (Some(xi), Some(xj)) = (row0.get(&c.i), row0.get(&(c.j as usize))) else {
            continue;
        };
        if (0.5 * (xi + xj) - 0.5).abs() <= 0.15 {
            all += 1;
            if c.fn_ > 0.0 {
                closed += 1;
            }
        }
    }
    format!("{closed} with force of {all} listed")
}
