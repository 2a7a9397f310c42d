//! Accuracy over the time step: a head-on collision against its closed forms (with the
//! observed order), and the static stresses of a pile against a converged reference.

use super::{stress_error, stress_scale, with};
use crate::analytic::{closed_form, simulate, Collision};
use crate::model::ContactLaw;
use crate::scene::{IntegratorKind, Scene};
use crate::solver::{self, RunOptions};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct CollisionRow {
    pub integrator: String,
    pub partner: String,
    pub dt_over_tc: f64,
    pub dt: f64,
    pub eps_rel_error: f64,
    pub tc_rel_error: f64,
    pub ymax_rel_error: f64,
    pub force_evaluations: f64,
    pub wall_seconds: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct OrderRow {
    pub integrator: String,
    pub measure: String,
    /// Slope of log(error) against log(dt) over the sweep: the observed order.
    pub observed_order: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PileAccuracyRow {
    pub integrator: String,
    pub dt: f64,
    pub dt_over_tc: f64,
    pub converged: bool,
    /// Largest |Δσ| of a particle over the largest |σ| of the reference state.
    pub stress_error: f64,
    pub steps: u64,
    pub force_evaluations: u64,
    pub wall_seconds: f64,
    pub note: String,
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

fn log_sweep(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1).max(1) as f64))
        .collect()
}

/// Least-squares slope of log y against log x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    num / den
}

/// Collision accuracy against the closed forms over dt = t_c/10 … t_c/2000.
pub fn collisions(quick: bool) -> (Vec<CollisionRow>, Vec<OrderRow>) {
    let mat = crate::scene::Material::default();
    let law = ContactLaw::linear(mat.k(), mat.mu(), false);
    let v0 = 0.1;
    let divs = log_sweep(10.0, 2000.0, if quick { 5 } else { 12 });
    let mut rows = Vec::new();
    let mut orders = Vec::new();
    for kind in IntegratorKind::ALL {
        for fixed in [false, true] {
            let m_ij = if fixed { mat.mass } else { 0.5 * mat.mass };
            let cf: Collision = closed_form(mat.k(), mat.mu(), m_ij, v0);
            let mut e_pts = Vec::new();
            for &div in &divs {
                let dt = cf.t_c / div;
                let reps = (20_000.0 / div).ceil() as usize;
                let t0 = Instant::now();
                let mut c = simulate(kind, dt, law, mat.mass, mat.d0, v0, fixed);
                for _ in 1..reps {
                    c = simulate(kind, dt, law, mat.mass, mat.d0, v0, fixed);
                }
                let wall = t0.elapsed().as_secs_f64() / reps as f64;
                let row = CollisionRow {
                    integrator: kind.name().into(),
                    partner: if fixed {
                        "immobile".into()
                    } else {
                        "mobile".into()
                    },
                    dt_over_tc: 1.0 / div,
                    dt,
                    eps_rel_error: rel(c.eps, cf.eps),
                    tc_rel_error: rel(c.t_c, cf.t_c),
                    ymax_rel_error: rel(c.max_overlap, cf.max_overlap),
                    force_evaluations: (c.t_c / dt).round(),
                    wall_seconds: wall,
                };
                e_pts.push((dt, row.eps_rel_error));
                rows.push(row);
            }
            if !fixed {
                orders.push(OrderRow {
                    integrator: kind.name().into(),
                    measure: "eps".into(),
                    observed_order: slope(&e_pts),
                });
                let y_pts: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.integrator == kind.name() && r.partner == "mobile")
                    .map(|r| (r.dt, r.ymax_rel_error))
                    .collect();
                orders.push(OrderRow {
                    integrator: kind.name().into(),
                    measure: "y_max".into(),
                    observed_order: slope(&y_pts),
                });
            }
        }
    }
    (rows, orders)
}

/// Static stresses of a pile over the dt sweep against a converged reference (gear5 at
/// the smallest dt). The gravity ramp keeps its duration in seconds.
pub fn pile_accuracy(scene: &Scene, quick: bool) -> Vec<PileAccuracyRow> {
    let t_c = closed_form(
        scene.material.k(),
        scene.material.mu(),
        0.5 * scene.material.mass,
        1.0,
    )
    .t_c;
    let ramp_time = scene.protocol.ramp_steps as f64 * scene.protocol.dt;
    let divs = if quick {
        vec![20.0, 100.0, 300.0]
    } else {
        log_sweep(10.0, 2000.0, 8)
    };
    let run = |kind: IntegratorKind, div: f64| {
        let dt = t_c / div;
        let s = with(scene, |s| {
            s.protocol.integrator = kind;
            s.protocol.dt = dt;
            s.protocol.ramp_steps = (ramp_time / dt).round() as u64;
            s.protocol.max_steps = (s.protocol.max_steps as f64 * (1e-5 / dt).max(1.0)) as u64;
            s.stop.check_every = ((1e-2 / dt).round() as u64).max(1);
        });
        let t0 = Instant::now();
        let r = solver::run(&s, &RunOptions::default());
        (dt, r, t0.elapsed().as_secs_f64())
    };
    let ref_div = *divs.last().unwrap_or(&300.0) * 2.0;
    let (_, reference, _) = run(IntegratorKind::Gear5, ref_div);
    let Ok(reference) = reference else {
        return Vec::new();
    };
    let scale = stress_scale(&reference);
    let mut rows = Vec::new();
    for kind in IntegratorKind::ALL {
        for &div in &divs {
            let (dt, r, wall) = run(kind, div);
            let row = match r {
                Ok(r) => {
                    let err = stress_error(&r, &reference, scale);
                    PileAccuracyRow {
                        integrator: kind.name().into(),
                        dt,
                        dt_over_tc: 1.0 / div,
                        converged: r.summary.converged,
                        stress_error: err,
                        steps: r.summary.steps,
                        force_evaluations: r.summary.force_evaluations,
                        wall_seconds: wall,
                        note: String::new(),
                    }
                }
                Err(e) => PileAccuracyRow {
                    integrator: kind.name().into(),
                    dt,
                    dt_over_tc: 1.0 / div,
                    converged: false,
                    stress_error: f64::NAN,
                    steps: 0,
                    force_evaluations: 0,
                    wall_seconds: wall,
                    note: e.to_string().lines().next().unwrap_or_default().to_string(),
                },
            };
            rows.push(row);
        }
    }
    rows
}
