//! Fig. 3: end particles of size (1 + c) d0 in a box of fixed width.

use super::panels::{mean, panel, profile_csv, pts, X_LABEL};
use super::{centre_dip, row, Ctx, Job};
use crate::draw::plot::{Chart, Series};
use crate::error::Result;
use crate::io::ResultSet;
use std::sync::Arc;

/// Fig. 3 scenes (box width fixed at L0 d0, end particles (1 + c) d0), all at g = 1; c = 0 is
/// the fig2b pile at the same g.
const FIG3: &[(&str, &str, &str, &[&str])] = &[
    ("fig3_flat30_L0_22_c_p1_300", "c = 1/300", "p1_300", &[]),
    ("fig3_flat30_L0_22_c_p1_150", "c = 1/150", "p1_150", &[]),
    ("fig2b_flat30_L0_22", "c = 0", "0", &["protocol.g=1.0"]),
    ("fig3_flat30_L0_22_c_m1_15", "c = -1/15", "m1_15", &[]),
    ("fig3_flat30_L0_22_c_m2_15", "c = -2/15", "m2_15", &[]),
];

/// The end particles of the first guess at the paper's c > 0, 1/15, in the fixed box.
fn p1_15_job() -> Job {
    Job::new(
        "fig3_flat30_L0_22_c_p1_150",
        &["pile.boundary_c=0.06666666666666667".to_string()],
    )
}

/// The runs of fig3: the five piles of FIG3, then c = 1/15.
pub fn jobs() -> Vec<Job> {
    let mut jobs: Vec<Job> = FIG3
        .iter()
        .map(|(s, _, _, o)| Job::new(s, &o.iter().map(|x| x.to_string()).collect::<Vec<_>>()))
        .collect();
    jobs.push(p1_15_job());
    jobs
}

pub fn fig3(ctx: &Ctx) -> Result<()> {
    let mut jobs = jobs();
    jobs.truncate(FIG3.len());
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
    let job = p1_15_job();
    let (v, note) = match ctx.run(&job) {
        // Static with the end particles still in row 0 (resting on the floor): the
        // continuation of the quasi-static solver does reach a stable state, with the
        // x-held end particles lifted onto the row (one or both, as the path goes; measured
        // 0.85 d0 up), which is not the pile the claim is about.
        Ok(r) if r.summary.converged => match lifted_ends(&r) {
            0 => (1.0, format!("{}: static", ctx.size_note(&job))),
            n => (
                0.0,
                format!(
                    "{}: static only with {n} end particle(s) lifted out of row 0",
                    ctx.size_note(&job)
                ),
            ),
        },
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

/// End particles of row 0 (its first and last) whose bottom is more than 0.1 d above the
/// floor under them (row 0 rests on the flat floor, bottom at z − d/2 = 0 to the overlap).
fn lifted_ends(r: &crate::io::ResultSet) -> usize {
    let row0: Vec<_> = r.particles.iter().filter(|p| p.row == 0).collect();
    let floor = row0
        .iter()
        .map(|p| p.z - 0.5 * p.d)
        .fold(f64::INFINITY, f64::min);
    [row0.first(), row0.last()]
        .into_iter()
        .flatten()
        .filter(|p| p.z - 0.5 * p.d - floor > 0.1 * p.d)
        .count()
}
