//! Ours, beyond the paper: the 30° piles of Figs. 1b and 2b with Coulomb friction (MD only,
//! the static solver refuses friction). V of the lowest mobile row (row 1 on the bumpy base,
//! row 0 on the flat one, as in fig2b) for several mu, and the centre dip against mu: does
//! the flat base's dip survive friction, and what does friction do on the bumpy base?

use super::panels::{panel, profile_csv, pts, X_LABEL};
use super::{centre_dip, csv_text, f, row, Ctx, Job};
use crate::draw::plot::{Chart, Series};
use crate::error::Result;
use crate::io::ResultSet;
use std::sync::Arc;

/// Friction coefficients swept; 0 is the paper's frictionless model.
const MUS: &[f64] = &[0.0, 0.1, 0.2, 0.5, 1.0];

/// One base: label, lowest mobile row, the job without friction.
struct Base {
    name: &'static str,
    label: String,
    row: usize,
    job: Job,
}

fn bases(quick: bool) -> [Base; 2] {
    // Quick: the small reference piles (each frictional run well under a second); full: the
    // paper's L1 = 97 and L0 = 100.
    let (b, fl) = if quick {
        ("fig1b_bumpy30_L1_20", "fig2b_flat30_L0_22")
    } else {
        ("fig1b_bumpy30_L1_97", "fig2b_flat30_L0_100")
    };
    let (lb, lf) = if quick {
        ("bumpy 30°, L1 = 20", "flat 30°, L0 = 22")
    } else {
        ("bumpy 30°, L1 = 97", "flat 30°, L0 = 100")
    };
    [
        Base {
            name: "bumpy",
            label: lb.into(),
            row: 1,
            job: Job::new(b, &[]),
        },
        Base {
            name: "flat",
            label: lf.into(),
            row: 0,
            job: Job::new(fl, &[]),
        },
    ]
}

fn with_mu(job: &Job, mu: f64) -> Job {
    if mu == 0.0 {
        return job.clone();
    }
    let mut o = job.overrides.clone();
    o.push(format!("friction.mu={mu:?}"));
    Job::new(&job.scene, &o)
}

/// Largest |V_mu − V_0| over the row, relative to max V_0 (same particles: same ids).
fn max_change(r0: &ResultSet, r: &ResultSet, m: usize) -> f64 {
    let (p0, p) = (row(r0, m), row(r, m));
    let vmax = p0.iter().map(|s| s.v).fold(f64::NEG_INFINITY, f64::max);
    p0.iter()
        .filter_map(|a| p.iter().find(|b| b.id == a.id).map(|b| (b.v - a.v).abs()))
        .fold(f64::NAN, f64::max)
        / vmax
}

/// The runs of ffric: each base at each mu (MD where mu > 0).
pub fn jobs(ctx: &Ctx) -> Vec<Job> {
    bases(ctx.opts.quick)
        .iter()
        .flat_map(|b| MUS.iter().map(|&mu| with_mu(&b.job, mu)))
        .collect()
}

pub fn ffric(ctx: &Ctx) -> Result<()> {
    let bases = bases(ctx.opts.quick);
    let jobs = jobs(ctx);
    let rs: Vec<Arc<ResultSet>> = ctx.run_all(&jobs).into_iter().collect::<Result<_>>()?;
    let reduced = ctx.opts.quick;
    let mut dip_chart = Chart::new(
        "ffric-c: centre dip of V against friction (ours)",
        "Coulomb friction coefficient mu (dimensionless)",
        "dip = 1 − V(centre)/max V (dimensionless)",
    );
    let mut dip_rows = Vec::new();
    for (k, b) in bases.iter().enumerate() {
        let runs = &rs[k * MUS.len()..(k + 1) * MUS.len()];
        let vrow = if b.row == 1 { "V(1)" } else { "V(0)" };
        let mut chart = Chart::new(
            &format!(
                "ffric-{}: {vrow}, {} with friction (ours)",
                ["a", "b"][k],
                b.label
            ),
            X_LABEL,
            &format!("{vrow} = S_zz (dimensionless)"),
        );
        let mut items = Vec::new();
        let labels: Vec<String> = MUS.iter().map(|mu| format!("mu = {mu}")).collect();
        let mut dips = Vec::new();
        let mut desc = Vec::new();
        for ((mu, r), l) in MUS.iter().zip(runs).zip(&labels) {
            let p = row(r, b.row);
            chart = chart.with(Series::new(l.clone(), pts(&p, |s| s.v)));
            items.push((l.as_str(), r.as_ref()));
            let conv = r.summary.converged;
            let d = centre_dip(&p);
            let d = if conv { d } else { f64::NAN };
            dips.push((*mu, d));
            dip_rows.push(vec![b.name.into(), f(*mu), f(d), conv.to_string()]);
            desc.push(format!(
                "mu={mu}: {}",
                if conv {
                    format!("{d:.4}")
                } else {
                    format!("not static after {} steps", r.summary.steps)
                }
            ));
            ctx.metric_sized(
                &format!("ffric_dip_{}_mu{mu}", b.name),
                d,
                ctx.size_note(&with_mu(&b.job, *mu)),
                reduced,
            );
        }
        let name = format!("ffric-{}", ["a", "b"][k]);
        panel(ctx, &name, &chart, &profile_csv(&items, &[b.row]))?;
        dip_chart = dip_chart.with(Series::new(
            b.label.clone(),
            dips.iter().copied().filter(|p| p.1.is_finite()).collect(),
        ));
        let dv = MUS
            .iter()
            .zip(runs)
            .skip(1)
            .map(|(_, r)| max_change(&runs[0], r, b.row))
            .fold(f64::NAN, f64::max);
        ctx.metric_sized(
            &format!("ffric_dv_{}", b.name),
            dv,
            format!(
                "max over mu > 0 and the row of |V_mu − V_0| / max V_0, {}",
                b.label
            ),
            reduced,
        );
        let desc = format!(
            "{}: dip {}; |V_mu − V_0| up to {dv:.3} of max V_0",
            b.label,
            desc.join(", ")
        );
        // The claim's number: the dip at mu = 0.5 (the larger mu), all mu in the note.
        let half = MUS.iter().position(|m| *m == 0.5).unwrap_or(0);
        ctx.metric_sized(
            &format!("ffric_dip_{}", b.name),
            dips[half].1,
            desc,
            reduced,
        );
    }
    ctx.write("ffric-c.svg", dip_chart.svg().as_bytes())?;
    ctx.write(
        "ffric-c.csv",
        csv_text(&["base", "mu", "dip", "converged"], &dip_rows).as_bytes(),
    )
}
