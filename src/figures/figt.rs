//! figt: the pile with vacancies (R removed particles) against the complete pile.

use super::panels::{axes_csv, mean, net, network_csv, panel, profile_csv, pts, X_LABEL};
use super::{row, Ctx, Job};
use crate::draw::plot::{Chart, Series};
use crate::error::Result;
use crate::io::ResultSet;
use crate::observe::StressRecord;
use std::sync::Arc;

const FIGT: &[(&str, usize)] = &[
    ("figt_bumpy60_L1_20_vacancy_R7", 7),
    ("figt_bumpy60_L1_20_vacancy_R5", 5),
    ("figt_bumpy60_L1_20_vacancy_R3", 3),
];

/// The runs of figt: the complete pile, then the piles with vacancies.
pub fn jobs() -> Vec<Job> {
    let mut jobs = vec![Job::new("bumpy60_L1_20_smallg", &[])];
    jobs.extend(FIGT.iter().map(|(s, _)| Job::new(s, &[])));
    jobs
}

pub fn figt(ctx: &Ctx) -> Result<()> {
    let jobs = jobs();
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
    line_minima(ctx, &rs[1..], mean(p1.iter().map(|s| s.v)));
    Ok(())
}

/// Minima along the 60° lines: from the vacancy (row 7) down 6 rows, ±3 d0 in x; the jump
/// outside them and the asymmetry about the vacancy, against the complete pile's mean V(1)
/// `v0`.
fn line_minima(ctx: &Ctx, vacant: &[Arc<ResultSet>], v0: f64) {
    let mut lines_min = 0usize;
    let mut all_jump = true;
    let mut notes = Vec::new();
    for ((scene, rr), r) in FIGT.iter().zip(vacant) {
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
}
