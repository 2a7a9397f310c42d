//! The speed–accuracy trade: error of the static stresses against wall time over dt and
//! the static tolerance, for each integrator and the quasi-static solver, and its front.

use super::machine::cpu_clocks;
use super::{stress_error, stress_scale, with};
use crate::error::Result;
use crate::integrate;
use crate::io::ResultSet;
use crate::scene::build::contact_law;
use crate::scene::{IntegratorKind, Scene};
use crate::solver::{self, RunOptions};
use serde::Serialize;
use std::time::Instant;

/// One point of the speed–accuracy study: a method (integrator and dt, or the quasi-static
/// solver) run to the static state at one tolerance (`static.residual`, `.ke_over_pe` and
/// `.stress_change` all set to it), its static stresses against a tight reference.
#[derive(Debug, Clone, Serialize)]
pub struct ParetoRow {
    pub scene: String,
    /// "verlet", "leapfrog", "gear5" (MD) or "static" (quasi-static solver).
    pub method: String,
    /// Time step (s); NaN for the static solver.
    pub dt: f64,
    /// dt over the limit `run` enforces for this integrator (NaN for static).
    pub dt_over_limit: f64,
    pub tolerance: f64,
    pub converged: bool,
    /// Largest per-particle |Δσ| (any component) over max |σ| of the reference.
    pub stress_error: f64,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub steps: u64,
    /// No other point is both faster (wall) and at least as accurate.
    pub pareto: bool,
    pub note: String,
}

/// The trade a user makes: error of the static stresses against wall time, over dt (as a
/// fraction of the limit `run` enforces, toward it) and the static tolerance (the three
/// criteria `static.residual`, `.ke_over_pe`, `.stress_change` set together, loose to
/// tight), for each integrator and for the quasi-static solver. The reference is the
/// quasi-static solver at residual 1e-12 (it stops at the rounding floor of the f64
/// positions) and stress change 1e-10. The gravity ramp keeps its duration in
/// seconds; the criteria are checked every 10 ms of simulated time.
pub fn pareto(name: &str, scene: &Scene, quick: bool) -> Vec<ParetoRow> {
    let mat = &scene.material;
    let ramp_time = scene.protocol.ramp_steps as f64 * scene.protocol.dt;
    let tols: &[f64] = if quick {
        &[1e-3, 1e-6, 1e-9]
    } else {
        &[1e-3, 1e-5, 1e-7, 1e-9]
    };
    let fracs: &[f64] = if quick {
        &[0.9, 0.3]
    } else {
        &[0.9, 0.6, 0.3, 0.1]
    };
    // Residual 1e-12 ends at the rounding floor of the positions (accepted, ~5e-9 m g at
    // small g); the last Newton steps still move the stresses by ~1e-10, so the stress
    // change is asked to 1e-10: errors below ~1e-10 are the reference's own.
    let reference = with(scene, |s| {
        s.protocol.method = crate::scene::Method::Static;
        tight(s, 1e-12);
        s.stop.stress_change = 1e-10;
    });
    let Ok(reference) = timed(&reference).0 else {
        return Vec::new();
    };
    let scale = stress_scale(&reference);
    let mut rows = Vec::new();
    let mut push = |method: &str, dt: f64, frac: f64, tol: f64, measured| {
        rows.push(point(
            name,
            method,
            (dt, frac, tol),
            measured,
            (&reference, scale),
        ));
    };
    for kind in IntegratorKind::ALL {
        let (limit, _) = integrate::dt_limit(kind, &contact_law(scene), mat.mass);
        for &frac in fracs {
            for &tol in tols {
                let dt = frac * limit;
                let s = with(scene, |s| {
                    s.protocol.integrator = kind;
                    s.protocol.dt = dt;
                    s.protocol.ramp_steps = ((ramp_time / dt).round() as u64).max(1);
                    s.protocol.max_steps =
                        (s.protocol.max_steps as f64 * (1e-5 / dt).max(1.0)) as u64;
                    s.stop.check_every = ((1e-2 / dt).round() as u64).max(1);
                    tight(s, tol);
                });
                push(kind.name(), dt, frac, tol, timed(&s));
            }
        }
    }
    for &tol in tols {
        let s = with(scene, |s| {
            s.protocol.method = crate::scene::Method::Static;
            tight(s, tol);
        });
        push("static", f64::NAN, f64::NAN, tol, timed(&s));
    }
    mark_pareto(&mut rows);
    rows
}

/// The three static criteria (`static.residual`, `.ke_over_pe`, `.stress_change`) set
/// together to `tol`.
fn tight(s: &mut Scene, tol: f64) {
    s.stop.residual = tol;
    s.stop.ke_over_pe = tol;
    s.stop.stress_change = tol;
}

/// A run timed as the best of up to three while they take under 0.3 s together: the cheap
/// points are the ones other jobs on a shared machine distort most. Returns the result, the
/// best wall and the best CPU seconds.
fn timed(s: &Scene) -> (Result<ResultSet>, f64, f64) {
    let (mut best, mut best_cpu, mut spent) = (f64::INFINITY, f64::INFINITY, 0.0);
    let mut out = None;
    for _ in 0..3 {
        let (t0, c0) = (Instant::now(), cpu_clocks().0);
        let r = solver::run(s, &RunOptions::default());
        let (w, c) = (t0.elapsed().as_secs_f64(), cpu_clocks().0 - c0);
        best = best.min(w);
        best_cpu = best_cpu.min(c);
        spent += w;
        let failed = r.is_err();
        out = Some(r);
        if failed || spent > 0.3 {
            break;
        }
    }
    let r = out.unwrap_or_else(|| solver::run(s, &RunOptions::default()));
    (r, best, best_cpu)
}

/// One point of the study: a measured run (result, wall, CPU) of `method` at (dt, dt over
/// its limit, tolerance), its error against the reference over `scale`.
fn point(
    name: &str,
    method: &str,
    (dt, frac, tol): (f64, f64, f64),
    (r, wall, cpu): (Result<ResultSet>, f64, f64),
    (reference, scale): (&ResultSet, f64),
) -> ParetoRow {
    let (converged, err, steps, note) = match r {
        Ok(r) => (
            r.summary.converged,
            stress_error(&r, reference, scale),
            r.summary.steps,
            if r.summary.converged {
                String::new()
            } else {
                r.summary.converged_by.clone()
            },
        ),
        Err(e) => (
            false,
            f64::NAN,
            0,
            e.to_string().lines().next().unwrap_or_default().to_string(),
        ),
    };
    ParetoRow {
        scene: name.into(),
        method: method.into(),
        dt,
        dt_over_limit: frac,
        tolerance: tol,
        converged,
        stress_error: err,
        wall_seconds: wall,
        cpu_seconds: cpu,
        steps,
        pareto: false,
        note,
    }
}

/// Mark the converged points that no other converged point beats on both wall time and
/// error (the Pareto front).
fn mark_pareto(rows: &mut [ParetoRow]) {
    let pts: Vec<Option<(f64, f64)>> = rows
        .iter()
        .map(|r| {
            (r.converged && r.stress_error.is_finite()).then_some((r.wall_seconds, r.stress_error))
        })
        .collect();
    for (k, r) in rows.iter_mut().enumerate() {
        r.pareto = match pts[k] {
            None => false,
            Some((w, e)) => !pts.iter().enumerate().any(|(j, p)| {
                j != k && p.is_some_and(|(wj, ej)| wj <= w && ej <= e && (wj < w || ej < e))
            }),
        };
    }
}

/// The cheapest converged point with error ≤ `target`, in words.
pub fn cheapest_for(rows: &[ParetoRow], target: f64) -> Option<String> {
    rows.iter()
        .filter(|r| r.converged && r.stress_error <= target)
        .min_by(|a, b| a.wall_seconds.total_cmp(&b.wall_seconds))
        .map(|r| {
            let how = if r.method == "static" {
                "quasi-static solver".to_string()
            } else {
                format!("{} at dt = {:.2} × its limit", r.method, r.dt_over_limit)
            };
            format!(
                "{how}, tolerance {:.0e}: error {:.1e} in {:.3} s wall",
                r.tolerance, r.stress_error, r.wall_seconds
            )
        })
}
