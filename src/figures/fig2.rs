//! Fig. 2: the flat base against the bumpy one: V(1) dip, networks with V over them.

use super::panels::{big_bumpy30, l1_of, mean, network_csv, panel, profile_csv, pts, X_LABEL};
use super::{centre_dip, row, Ctx, Job};
use crate::draw::network::{self, Crop, NetworkStyle, Profile};
use crate::draw::plot::{Chart, Series};
use crate::error::Result;
use crate::io::ResultSet;
use crate::observe::StressRecord;
use std::sync::Arc;

/// The runs of fig2 itself: 60° flat L0 = 20 and 40, 30° flat L0 = 100 and 22, the large
/// bumpy 30° pile, and the two flat piles at g = 9.81 (last: `static_at_981` pops them).
fn main_jobs(ctx: &Ctx) -> Vec<Job> {
    let quick = ctx.opts.quick;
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
    vec![
        Job::new("fig2a_flat60_L0_20", &[]),
        a40,
        b100,
        Job::new("fig2b_flat30_L0_22", &[]),
        big_bumpy30(ctx),
        // The paper's g = 9.81 on a flat base: does the pile stay static?
        Job::new("fig2a_flat60_L0_20", &["protocol.g=9.81".into()]),
        Job::new("fig2b_flat30_L0_22", &["protocol.g=9.81".into()]),
    ]
}

/// Every run of fig2: its own, then the g sweep's.
pub fn jobs(ctx: &Ctx) -> Vec<Job> {
    let mut jobs = main_jobs(ctx);
    jobs.extend(sweep_jobs(&jobs[0], &jobs[1]));
    jobs
}

pub fn fig2(ctx: &Ctx) -> Result<()> {
    let quick = ctx.opts.quick;
    let jobs = main_jobs(ctx);
    let (a20, a40, b100, b22, bump) = (&jobs[0], &jobs[1], &jobs[2], &jobs[3], &jobs[4]);
    let mut rs = ctx.run_all(&jobs);
    static_at_981(ctx, &mut rs);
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
    ctx.metric("fig2a_dip_20", centre_dip(&p20), ctx.size_note(a20));
    g_sweep(ctx, a20, a40);
    ctx.metric_sized("fig2a_dip_40", centre_dip(&p40), ctx.size_note(a40), quick);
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
    ctx.metric("fig2a_h_end_over_centre_20", hend(&p20), ctx.size_note(a20));
    let (p100, p22, pb) = (row(&rs[2], 0), row(&rs[3], 0), row(&rs[4], 1));
    let lb = l1_of(bump);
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
        ctx.size_note(b100),
        quick,
    );
    ctx.metric("fig2b_dip_22", centre_dip(&p22), ctx.size_note(b22));
    super::structure::flat_zones(ctx, b100, &rs[2], l100)?;
    // (c) left half of the bumpy pile, (d) right half of the flat pile, with V over them.
    let vc: Vec<(f64, f64)> = pts(&pb, |s| s.v);
    half_network(
        ctx,
        "fig2c",
        (lb, &rs[4]),
        &format!("bumpy 30° {lb}, left half"),
        ("V(1)", &vc),
        (0.0, 0.55),
    )?;
    let vd: Vec<(f64, f64)> = pts(&p100, |s| s.v);
    half_network(
        ctx,
        "fig2d",
        (l100, &rs[2]),
        &format!("flat 30° {l100}"),
        ("V(0)", &vd),
        (0.45, 1.0),
    )?;
    Ok(())
}

/// The flat scenes' g = 0.1 is ours (g = 9.81 collapses them): the dip of V(0) against g.
const SWEEP_G: [f64; 5] = [0.03, 0.1, 0.3, 1.0, 3.0];

/// The runs of the g sweep: L0 = 20 at each g, then L0 = 40.
fn sweep_jobs(a20: &Job, a40: &Job) -> Vec<Job> {
    [a20, a40]
        .iter()
        .flat_map(|j| {
            SWEEP_G.iter().map(move |g| {
                let mut o = j.overrides.clone();
                o.push(format!("protocol.g={g:?}"));
                Job::new(&j.scene, &o)
            })
        })
        .collect()
}

fn g_sweep(ctx: &Ctx, a20: &Job, a40: &Job) {
    let quick = ctx.opts.quick;
    let sweep_g = SWEEP_G;
    let jobs = sweep_jobs(a20, a40);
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
}

/// Part `xs` (fractions of the width) of the network of the `series` result, with the
/// profile `v` = (label, points) dashed over it: SVG and CSV.
fn half_network(
    ctx: &Ctx,
    name: &str,
    (series, r): (&str, &ResultSet),
    label: &str,
    (v, prof): (&str, &[(f64, f64)]),
    xs: (f64, f64),
) -> Result<()> {
    let svg = network::svg(
        r,
        None,
        &NetworkStyle {
            width_px: 900.0,
            title: format!("{name}: contact network, {label}; dashed: {v}"),
            profile: Some(Profile {
                points: prof.to_vec(),
                label: v.to_string(),
            }),
            crop: Some(Crop {
                x: xs,
                z: (0.0, 1.0),
            }),
            ..Default::default()
        },
    );
    ctx.write(&format!("{name}.svg"), svg.as_bytes())?;
    ctx.write(
        &format!("{name}.csv"),
        network_csv(&[(series, r)]).as_bytes(),
    )
}

/// The paper's g = 9.81 on a flat base: does the pile stay static? (The last two runs.)
fn static_at_981(ctx: &Ctx, rs: &mut Vec<Result<Arc<ResultSet>>>) {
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
}
