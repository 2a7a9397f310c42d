//! Fig. 1: S(1) of the 60° pile at small g (and its buckling at g = 9.81), the 30° plateau.

use super::panels::{
    big_bumpy30, l1_of, mean, panel, plateau, profile_csv, pts, spread, unreachable_err, X_LABEL,
};
use super::{horizontal_contacts, row, Ctx, Job};
use crate::draw::plot::{Chart, Series};
use crate::error::Result;
use crate::io::ResultSet;
use crate::observe::StressRecord;
use std::sync::Arc;

/// The runs of fig1: 60° small g, 60° at 9.81, 30° L1 = 20 and the large 30° pile.
pub fn jobs(ctx: &Ctx) -> Vec<Job> {
    vec![
        Job::new("bumpy60_L1_20_smallg", &[]),
        Job::new("fig1a_bumpy60_L1_20", &[]),
        Job::new("fig1b_bumpy30_L1_20", &[]),
        big_bumpy30(ctx),
    ]
}

pub fn fig1(ctx: &Ctx) -> Result<()> {
    let jobs = jobs(ctx);
    let (a, buck, b20, b97) = (&jobs[0], &jobs[1], &jobs[2], &jobs[3]);
    let rs = ctx.run_all(&jobs);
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
    let note = ctx.size_note(a);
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
    from_below(ctx, &ra, &r1, &note);
    ctx.metric("max_overlap_smallg", ra.summary.max_overlap_over_d0, &note);
    buckling(ctx, buck, &rbuck, &r1)?;
    ctx.metric(
        "horizontal_contacts_smallg",
        horizontal_contacts(&ra) as f64,
        &note,
    );
    // (b) 30°: plateau and fall-off.
    let (p20, p97) = (row(&r20, 1), row(&r97, 1));
    let lab97 = l1_of(b97);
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
    for (tag, rs, job) in [("20", &p20, b20), ("97", &p97, b97)] {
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

/// Force from below on each row-1 particle, against (L1 + 1) m0 g / 2, and the paper's V
/// from it.
fn from_below(ctx: &Ctx, ra: &ResultSet, r1: &[&StressRecord], note: &str) {
    let l1 = r1.len() as f64;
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
    ctx.metric("fig1a_fz_ratio_mean", mean(ratios.iter().cloned()), note);
    ctx.metric(
        "fig1a_fz_ratio_maxdev",
        ratios.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max),
        note,
    );
    // The paper's V: force from below only, f_z = d0 σ_zz, scaled by l/(m g).
    let v_below =
        mean(r1.iter().map(|s| below[s.id])) * ra.summary.l / ra.summary.d0 / (ra.summary.mass * g);
    ctx.metric("fig1a_v1_from_below", v_below, note);
}

/// Buckling at g = 9.81: V(1) against the unbuckled pile's.
fn buckling(
    ctx: &Ctx,
    buck: &Job,
    rbuck: &Result<Arc<ResultSet>>,
    r1: &[&StressRecord],
) -> Result<()> {
    match &rbuck {
        Ok(b) => {
            let rb = row(b, 1);
            let nb = ctx.size_note(buck);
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
            .with(Series::new("g = 0.01", pts(r1, |s| s.v)))
            .with(Series::new("g = 9.81", pts(&rb, |s| s.v)));
            ctx.write("fig1a-g981.svg", ch.svg().as_bytes())?;
        }
        Err(e) => ctx.metric("buckle_v1_spread", f64::NAN, e.to_string()),
    }
    Ok(())
}
