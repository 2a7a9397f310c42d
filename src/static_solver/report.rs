//! What the quasi-static solver reports: the static criteria of the final state, its
//! particle records, and the notes on the path (stages, eigenvalues, buckling).

use super::system::System;
use super::{Solve, Stats, NEAR_BUCKLING, NEGATIVE};
use crate::io::StaticReport;
use crate::io::{Criterion, ResultSet};
use crate::model::Particles;
use crate::observe;
use crate::observe::{Contact, ParticleRecord};

/// Notes on the smallest eigenvalue along the path and on buckling; `lam` is λ_min/k in
/// the final state, at the first stage, its least along the path and the g of that least.
pub(super) fn eigen_notes(notes: &mut Vec<String>, stats: &Stats, lam: [f64; 4]) {
    let [lambda_over_k, first_lambda, path_min, path_min_g] = lam;
    let near = path_min < NEAR_BUCKLING * first_lambda;
    if stats.skip_path_spectrum {
        notes.push(format!("smallest eigenvalue of the stiffness: {lambda_over_k:.6e} k in the final state (the path's stages were not looked at: RunOptions::skip_path_spectrum, as in `figures`)"));
    } else {
        notes.push(format!(
        "smallest eigenvalue of the stiffness: {:.6e} k in the final state, {:.6e} k at the first stage, {:.6e} k at least along the path (at g = {:.4e} m/s²){}",
        lambda_over_k,
        first_lambda,
        path_min,
        path_min_g,
        if near {
            format!("; below {NEAR_BUCKLING} of the first stage's: the path comes near a buckling point (near-zero eigenvalue), the static state is sensitive to the path")
        } else {
            String::new()
        }
    ));
    }
    if let Some(gi) = stats.first_indefinite_g {
        notes.push(format!(
            "buckling: the stiffness lost positive definiteness at g = {gi:.4e} m/s² on the path; {} negative-curvature steps left the unstable branch, so this state is one of several the ramp can reach (MD's depends on its ramp)",
            stats.negative_curvature_steps
        ));
    }
}

/// What the continuation did, when it did anything.
pub(super) fn continuation_note(notes: &mut Vec<String>, stats: &Stats, stable: bool) {
    if stats.fire_runs > 0 {
        notes.push(format!(
            "continuation: Newton could make no progress {} times (an unstable equilibrium, or Gauss–Newton steps on an indefinite stiffness not halving the residual){}; FIRE relaxed the pile at that load ({} force evaluations in all) and Newton went on. The state reached past an unstable point depends on the path (MD's on its ramp and damping): it is one of several stable states; the final state is {}",
            stats.fire_runs,
            stats
                .buckled_at_g
                .map(|g| format!(", first at an unstable equilibrium at g = {g:.4e} m/s²"))
                .unwrap_or_default(),
            stats.fire_iterations,
            if stable { "stable (λ_min ≥ −1e-8 k)" } else { "NOT stable" }
        ));
    }
}

/// The three static criteria of the final state: KE/PE (zero, no velocities), the residual
/// (accepted at the rounding floor), the stress change of the last Newton iterates.
pub(super) fn criteria(
    st: &crate::scene::StaticCriteria,
    residual: f64,
    floor_ok: bool,
    solve: &Solve,
) -> Vec<Criterion> {
    vec![
        Criterion {
            name: "ke_over_pe".into(),
            threshold: st.ke_over_pe,
            value: 0.0,
            held: true,
            held_since: Some(0),
        },
        Criterion {
            name: "residual".into(),
            threshold: st.residual,
            value: residual,
            held: residual < st.residual || floor_ok,
            held_since: if residual < st.residual || floor_ok {
                solve.held_since[0]
            } else {
                None
            },
        },
        Criterion {
            name: "stress_change".into(),
            threshold: st.stress_change,
            value: solve.stress_change,
            held: solve.stress_change < st.stress_change,
            held_since: solve.held_since[1],
        },
    ]
}

/// "name = value < threshold since iteration n; ..." of converged criteria.
pub(super) fn converged_text(criteria: &[Criterion], floor_ok: bool) -> String {
    let floor = if floor_ok {
        " (residual at the rounding floor, see notes)"
    } else {
        ""
    };
    criteria
        .iter()
        .map(|c| {
            format!(
                "{} = {:.3e} {} {:.1e} since iteration {}",
                c.name,
                c.value,
                if c.value < c.threshold {
                    "<"
                } else {
                    "(rounding floor) >="
                },
                c.threshold,
                c.held_since.unwrap_or(0)
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
        + floor
}

/// The per-stage log, shortened to its first and last 12 entries on long paths (the notes
/// must stay readable at protocol.static_stages = 1000).
pub(super) fn stage_list(stages: &[String]) -> String {
    if stages.len() <= 24 {
        return stages.join(", ");
    }
    format!(
        "{}, … {} stages …, {}",
        stages[..12].join(", "),
        stages.len() - 24,
        stages[stages.len() - 12..].join(", ")
    )
}

/// The residual as MD's detector measures it, from the observed contacts (side-wall
/// reactions included).
pub(super) fn observed_residual(p: &Particles, contacts: &[Contact], g: f64) -> f64 {
    let (fx, fz) = observe::contact_force_sums(p.len(), contacts);
    let mut residual: f64 = 0.0;
    for i in p.first_mobile..p.len() {
        let w = p.mass[i] * g;
        let rz = fz[i] - w;
        residual = residual.max((fx[i] * fx[i] + rz * rz).sqrt() / w);
    }
    residual
}

pub(super) fn records(
    p: &Particles,
    info: &[crate::model::ParticleInfo],
    contacts: &[Contact],
) -> Vec<ParticleRecord> {
    let (fx, fz) = observe::contact_force_sums(p.len(), contacts);
    info.iter()
        .enumerate()
        .map(|(i, inf)| ParticleRecord {
            id: inf.id,
            row: inf.row,
            index: inf.index,
            x: p.x[i],
            z: p.z[i],
            d: 2.0 * p.radius[i],
            mass: p.mass[i],
            fixed: inf.fixed,
            x_fixed: inf.x_fixed,
            fx: fx[i],
            fz: fz[i],
        })
        .collect()
}

/// The summary's account of the static path; `lam` is λ_min/k final, least on the path,
/// its g, and at the first stage.
pub(super) fn static_report(
    stats: &Stats,
    lam: [f64; 4],
    near: bool,
    path_indefinite: bool,
) -> StaticReport {
    let [lambda_over_k, path_min, path_min_g, first_lambda] = lam;
    StaticReport {
        stages: stats.stages,
        newton_iterations: stats.newton,
        contacts_opened: stats.opened,
        contacts_closed: stats.closed,
        min_eigenvalue_over_k: lambda_over_k,
        min_eigenvalue_path_over_k: path_min,
        min_eigenvalue_path_g: path_min_g,
        min_eigenvalue_first_stage_over_k: first_lambda,
        near_buckling: near,
        path_indefinite,
        first_indefinite_g: stats.first_indefinite_g,
        negative_curvature_steps: stats.negative_curvature_steps,
        continuation: if stats.fire_runs > 0 { "fire" } else { "none" }.into(),
        fire_runs: stats.fire_runs,
        fire_iterations: stats.fire_iterations,
        buckled_at_g: stats.buckled_at_g,
        stable: lambda_over_k >= NEGATIVE,
    }
}

/// The cost of the sparse linear algebra, for the notes.
pub(super) fn linalg_note(sys: &System) -> String {
    let split = match sys.l.split_sizes() {
        Some([a, b, s]) => format!(
            " (two halves of {a} and {b}, factored side by side, and their separator of {s})"
        ),
        None => String::new(),
    };
    format!(
        "linear algebra: {} sparse Cholesky factorisations ({} not positive definite), {} fill-reducing orderings; the factor holds {} entries for {} degrees of freedom{split}",
        sys.l.numeric,
        sys.l.failed,
        sys.l.symbolic_count,
        sys.l.stored(),
        sys.ndof
    )
}

/// Counts the contacts opened and closed since `prev` (both sorted) into `stats`, and the
/// stage's line of the notes.
pub(super) fn record_changes(
    sys: &System,
    prev: &mut Vec<(i64, i64)>,
    stats: &mut Stats,
    label: &str,
) {
    let now = sys.contact_set();
    let (mut opened, mut closed) = (0, 0);
    let (mut a, mut b) = (0, 0);
    while a < prev.len() || b < now.len() {
        if b == now.len() || (a < prev.len() && prev[a] < now[b]) {
            opened += 1;
            a += 1;
        } else if a == prev.len() || now[b] < prev[a] {
            closed += 1;
            b += 1;
        } else {
            a += 1;
            b += 1;
        }
    }
    stats.opened += opened;
    stats.closed += closed;
    stats
        .per_stage
        .push(format!("{label}: {} (+{closed} −{opened})", now.len()));
    *prev = now;
}

/// `PILESTRESS_STATIC_TRACE` set: one line per Newton iterate and FIRE run on stderr, with
/// the seconds since the first line (how the large-pile diagnosis was made; the results
/// do not depend on it).
pub(super) fn tracing() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("PILESTRESS_STATIC_TRACE").is_some())
}

pub(super) fn trace(line: std::fmt::Arguments) {
    static T0: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    let t = T0
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64();
    eprintln!("{t:9.3} s  {line}");
}

/// Largest change of a stress component between two iterates over the largest component.
pub(super) fn change(prev: &[[f64; 3]], sig: &[[f64; 3]]) -> f64 {
    let scale = sig
        .iter()
        .flat_map(|s| s.iter())
        .map(|v| v.abs())
        .fold(0.0, f64::max);
    if scale == 0.0 || prev.len() != sig.len() {
        return f64::INFINITY;
    }
    sig.iter()
        .zip(prev)
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
        .fold(0.0, f64::max)
        / scale
}

/// A result `run` can stop at: converged, and its state stable (not a saddle).
pub(super) fn stable_and_converged(r: &ResultSet) -> bool {
    r.summary.converged && r.summary.static_solver.as_ref().is_some_and(|s| s.stable)
}
