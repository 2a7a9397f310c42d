//! Quasi-static solver (`protocol.method = "static"`): the static state without the
//! dynamics.
//!
//! Gravity is raised in stages g_s = g·s/K (continuation in g) and at every stage the force
//! balance ∇E = 0 is solved by Newton's method on the energy of `system` (springs plus
//! gravity), with the stiffness of the contacts that currently overlap. The contact set is
//! updated at every Newton iterate (a primal active-set method: a contact is active when
//! its overlap is positive), and a backtracking line search on E keeps every step downhill,
//! so the iteration can only end in a stable state (a local minimum), like MD's damping.
//! When the stiffness is not positive definite (the path passes a buckling point) the step
//! follows the direction of negative curvature; the notes say so, because the state reached
//! past such a point depends on the path, in MD as here.
//!
//! Polydisperse scenes: after the monodisperse pile is static, the diameters grow to their
//! targets in stages, each solved the same way (MD grows them over `ramp_steps` steps).
//!
//! The result goes through the same observables code as MD (`observe`), with zero
//! velocities, and the same three static criteria: residual force below `static.residual`
//! m_i g, KE/PE = 0, and the stress change between the last two Newton iterates below
//! `static.stress_change`.

mod continuation;
mod direction;
pub mod eigen;
pub mod fire;
mod forces;
mod report;
pub mod sparse;
mod spectrum;
pub mod system;

use crate::error::Result;
use crate::io::{ResultSet, RunEnd};
use crate::observe::{self, Contact};
use crate::run::RunOptions;
use crate::scene::build::{self, InitialState};
use crate::scene::Scene;
use continuation::{collapsed, leave_saddle, relax, Dir, STALL};
use direction::direction;
use spectrum::{saddle, smallest_eigenvalue, smallest_eigenvalue_aside, NEGATIVE};
use std::time::Instant;
use system::{Eval, System};

/// Diameter-growth stages of a polydisperse scene.
pub const GROW_STAGES: usize = 8;
/// Residual (in m_i g) at which an intermediate stage is considered solved: it only has to
/// put the path on the right branch with the right contacts.
const STAGE_RESIDUAL: f64 = 1e-6;
/// Newton iterations allowed per stage before the stage is halved.
const MAX_NEWTON: usize = 60;
/// Smallest stage, as a fraction of the full ramp, before giving up ("not converged").
const MIN_STAGE: f64 = 1.0 / 4096.0;
/// The path is reported as near buckling when λ_min of an equilibrium on it falls below
/// this fraction of λ_min at the first stage (nearly the unloaded stiffness). Measured:
/// 0.04 on the 60° L1 = 20 pile at g = 9.81 (λ_min 3.8e-3 k → 1.5e-4 k at g = 6.13); 0.47
/// to 1 on the others (contacts closing under load and the vacancy halve it at most).
pub const NEAR_BUCKLING: f64 = 0.1;
/// Lanczos steps for the smallest eigenvalue.
const LANCZOS_STEPS: usize = 40;
/// Lanczos steps for λ_min at the intermediate stages of a large pile (`LARGE_PILE`): each
/// step is a solve with the factor (9 ms on the 30° L0 = 400 pile, 4.8e6 entries), and the
/// 40-step runs took ~3.5 s of its 23. Only the report reads these values (the path does
/// not depend on them); Lanczos approaches λ_min from above, so fewer steps could only
/// overstate it (measured on that pile: all seven equal the 40-step ones to four digits).
/// They now run beside the next stage (`smallest_eigenvalue_aside`); on one core they
/// would still cost their time.
const STAGE_LANCZOS_LARGE: usize = 20;

/// Counters of the whole path.
#[derive(Debug, Default, Clone)]
pub(super) struct Stats {
    newton: usize,
    line_search_cuts: usize,
    negative_curvature_steps: usize,
    gauss_newton_steps: usize,
    /// Gauss–Newton steps in a row since the last Newton step, stage start or FIRE run
    /// (`PLAIN_RETRY`).
    gn_run: usize,
    /// FIRE relaxations where Newton made no progress, and their force evaluations.
    fire_runs: usize,
    fire_iterations: usize,
    /// First stage (past the first) where a saddle was left by the continuation.
    buckled_at_g: Option<f64>,
    /// The earlier iteration (shifted full stiffness, a fixed step along negative
    /// curvature, no FIRE), the fallback where the continuation ends in no stable state.
    legacy: bool,
    first_indefinite_g: Option<f64>,
    opened: usize,
    closed: usize,
    per_stage: Vec<String>,
    halvings: usize,
    stages: usize,
    singular_steps: usize,
    /// Smallest λ_min/k of the solved intermediate equilibria, and its g.
    path_min: Option<(f64, f64)>,
    /// λ_min/k at the end of the first stage.
    first_lambda: Option<f64>,
    /// Residual accepted at the rounding floor (above `static.residual`).
    rounding_floor: Option<f64>,
    /// A pile of at least `LARGE_PILE` particles: fewer Lanczos steps at its stages.
    large: bool,
    /// `RunOptions::skip_path_spectrum`.
    skip_path_spectrum: bool,
    /// Where the path left the pile (`continuation::collapsed`): it stops there.
    collapse: Option<continuation::Collapse>,
}

/// Outcome of one Newton solve.
struct Solve {
    converged: bool,
    stress_change: f64,
    held_since: [Option<u64>; 2],
}

pub fn run(scene: &Scene, opts: &RunOptions) -> Result<ResultSet> {
    let t0 = Instant::now();
    // The shifted-Newton path first: on the reference piles it lands on MD's state (the
    // 30° L1 = 97 pile at g = 9.81 to 6e-10 of the largest stress), where the Gauss–Newton/
    // FIRE continuation leaves a saddle at g = 3.7 for another stable state 7.8e-2 away.
    // Where the shifted path does not reach a stable state within `LEGACY_BUDGET` Newton
    // iterations (big piles, buckling paths, most polydisperse members), the continuation.
    if build::initial_state(scene)?.len() >= LARGE_PILE {
        let mut res = run_with(scene, opts, false, t0)?;
        res.summary.notes.push(format!(
            "the Gauss–Newton/FIRE continuation alone: from {LARGE_PILE} particles the shifted-Newton path is not tried (its shift damps the soft modes of a big pile and it cannot solve the first stage)"
        ));
        return Ok(res);
    }
    let old = run_with(scene, opts, true, t0)?;
    if report::stable_and_converged(&old) {
        return Ok(old);
    }
    // Where the continuation reaches no stable state, or leaves the pile (an error, see
    // `continuation::collapsed`), the shifted path's converged state if it has one.
    let mut res = match run_with(scene, opts, false, t0) {
        Ok(r) if report::stable_and_converged(&r) || !old.summary.converged => r,
        Err(e) if !old.summary.converged => return Err(e),
        _ => return Ok(old),
    };
    res.summary.notes.push(format!(
        "the shifted-Newton path (tried first: it follows MD's branch on the reference piles) {}; this is the result of the Gauss–Newton/FIRE continuation",
        if old.summary.converged {
            "ended in an unstable state"
        } else {
            "did not converge within its budget"
        }
    ));
    Ok(res)
}

/// The Gauss–Newton/FIRE continuation alone, without the shifted path first: for tests
/// and for comparing the two paths' states on one scene.
pub fn run_continuation(scene: &Scene, opts: &RunOptions) -> Result<ResultSet> {
    run_with(scene, opts, false, Instant::now())
}

/// The shifted-Newton path alone (what `run` tries first), for tests.
pub fn run_shifted(scene: &Scene, opts: &RunOptions) -> Result<ResultSet> {
    run_with(scene, opts, true, Instant::now())
}

/// Piles from this size go straight to the continuation. The shifted path never solved
/// the first stage of the 30° L0 = 400 pile (26 867 particles: 60 iterations, 12 s of 35,
/// then the continuation anyway); every reference scene is below 2 000 particles and the
/// L0 = 200 pile (6 767) is still solved by it, so their results do not change.
const LARGE_PILE: usize = 10_000;

/// Newton iterations the shifted path may spend before the continuation takes over.
/// Measured on the shifted path: 24 (30° L0 = 100, g = 0.5), 61 (L0 = 200), 62 (L1 = 97
/// at g = 9.81); on L0 = 400 it cannot solve the first stage (see `ramp`) and hands over
/// at 60.
const LEGACY_BUDGET: usize = 150;

fn run_with(scene: &Scene, opts: &RunOptions, legacy: bool, t0: Instant) -> Result<ResultSet> {
    let state = build::initial_state(scene)?;
    let g = scene.protocol.g;
    let mut sys = make_system(scene, &state);
    sys.threads = opts.threads.max(1);
    sys.l.threads = sys.threads;
    let k = sys.k_ref();
    let mut stats = Stats {
        legacy,
        large: state.len() >= LARGE_PILE,
        skip_path_spectrum: opts.skip_path_spectrum,
        ..Stats::default()
    };
    let mut notes = Vec::new();

    let mut prev_set = sys.contact_set();
    let start_contacts = prev_set.len();
    let (mut converged, mut solve, step) = ramp(&mut sys, scene, &state, &mut stats, &mut prev_set);
    if let (Some(target), true) = (&state.target_diameter, converged) {
        notes.push(format!(
            "monodisperse pile static after {} Newton iterations; diameters grown in {GROW_STAGES} stages",
            stats.newton
        ));
        (converged, solve) = grow(&mut sys, scene, &state, target, &mut stats, &mut prev_set);
    }
    // On the shifted path a stage that left the pile is one it could not solve: it hands
    // over (not converged), and the continuation decides.
    if let (Some(c), false) = (&stats.collapse, legacy) {
        return Err(c.error());
    }
    let solve = solve.unwrap_or(Solve {
        converged: false,
        stress_change: f64::INFINITY,
        held_since: [None, None],
    });

    // Smallest eigenvalue of the final stiffness (the buckling indicator).
    let t_lambda = Instant::now();
    let lambda_over_k = smallest_eigenvalue(&mut sys, LANCZOS_STEPS) / k;
    if report::tracing() {
        report::trace(format_args!(
            "final λ_min {lambda_over_k:.6e} k in {:.2} s (at most {LANCZOS_STEPS} Lanczos steps)",
            t_lambda.elapsed().as_secs_f64()
        ));
    }
    let (path_min, path_min_g) = match stats.path_min {
        Some((l, gl)) if l < lambda_over_k => (l, gl),
        _ => (lambda_over_k, g),
    };
    let first_lambda = stats.first_lambda.unwrap_or(lambda_over_k);
    let near = path_min < NEAR_BUCKLING * first_lambda;
    let path_indefinite = stats.first_indefinite_g.is_some();

    let contacts = observe::contacts(&sys.p, &sys.nl, &sys.law, &state.walls, &sys.info);
    let records = report::records(&sys.p, &sys.info, &contacts);
    let residual = report::observed_residual(&sys.p, &contacts, g);
    let st = &scene.stop;
    let floor_ok = stats.rounding_floor.is_some() && residual < STAGE_RESIDUAL;
    if floor_ok {
        notes.push(format!(
            "residual {residual:.3e} m_i g is the rounding floor of the f64 positions (Newton made no progress below it), above static.residual = {:.1e}: accepted. MD meets that threshold here only because its dashpot forces on residual velocities are in the sum; its spring-only residual is larger",
            st.residual
        ));
    }
    let iters = stats.newton as u64;
    let criteria = report::criteria(&scene.stop, residual, floor_ok, &solve);
    let converged = converged && solve.converged && criteria.iter().all(|c| c.held);
    let converged_by = if converged {
        report::converged_text(&criteria, floor_ok)
    } else {
        format!(
            "not converged: the quasi-static path stopped after {} Newton iterations (stage halved to {:.1e} g); {}",
            iters,
            step / g,
            crate::io::criteria_values(&criteria)
        )
    };
    notes.push(format!(
        "method static: {} stages ({} halvings), {} Newton iterations ({} Gauss–Newton, {} with a singular stiffness), {} line-search cuts; contacts {} at the start, {} opened and {} closed along the path ({})",
        stats.stages,
        stats.halvings,
        stats.newton,
        stats.gauss_newton_steps,
        stats.singular_steps,
        stats.line_search_cuts,
        start_contacts,
        stats.opened,
        stats.closed,
        report::stage_list(&stats.per_stage)
    ));
    notes.push(report::linalg_note(&sys));
    report::continuation_note(&mut notes, &stats, lambda_over_k >= NEGATIVE);
    report::eigen_notes(
        &mut notes,
        &stats,
        [lambda_over_k, first_lambda, path_min, path_min_g],
    );
    let end = RunEnd::native(
        iters,
        converged,
        converged_by,
        criteria,
        0.0,
        t0.elapsed().as_secs_f64(),
        notes,
    );
    let mut res = ResultSet::assemble(
        scene,
        &opts.scene_file,
        &state.geometry,
        records,
        contacts,
        end,
    );
    let summary = &mut res.summary;
    summary.integrator = "static".into();
    summary.dt = 0.0;
    summary.ramp_steps = stats.stages as u64;
    summary.neighbor_builds = sys.nl.builds;
    summary.force_evaluations = sys.evaluations;
    summary.static_solver = Some(report::static_report(
        &stats,
        [lambda_over_k, path_min, path_min_g, first_lambda],
        near,
        path_indefinite,
    ));
    Ok(res)
}

/// Continuation in g with adaptive halving of a stage that does not converge; λ_min of
/// every equilibrium on the path goes into `stats`. Returns (converged, the last solve,
/// the last stage's size).
fn ramp(
    sys: &mut System,
    scene: &Scene,
    state: &InitialState,
    stats: &mut Stats,
    prev_set: &mut Vec<(i64, i64)>,
) -> (bool, Option<Solve>, f64) {
    let k = sys.k_ref();
    // Continuation in g with adaptive halving of a stage that does not converge.
    let g = scene.protocol.g;
    let mut g_done = 0.0;
    let mut step = g / scene.protocol.static_stages as f64;
    let mut solve: Option<Solve> = None;
    let mut converged = true;
    let mut pending = Vec::new();
    while g_done < g {
        if stats.legacy && stats.newton > LEGACY_BUDGET {
            converged = false;
            break;
        }
        let last = g_done + step >= g * (1.0 - 1e-12);
        let g_try = if last { g } else { g_done + step };
        let (x0, z0) = sys.positions();
        let final_stage = last && state.target_diameter.is_none();
        let s = newton(sys, g_try, scene, state, final_stage, stats);
        // A stage whose path left the pile (`stats.collapse`) failed like one that did not
        // converge: halved from its start, and the collapse is the answer only at MIN_STAGE.
        if !s.converged {
            // A stage the shifted path cannot solve in MAX_NEWTON iterations: its shift
            // (1e-3 k on the 30° L0 = 400 pile, against λ_min ≈ 1e-5 k) makes it linearly
            // convergent on the soft modes, and halving does not change that (measured: 60
            // iterations at g/8, then 16 at g/16, then 60 again at g/8). No reference run
            // that the shifted path solves ever halves: hand over to the continuation.
            if stats.legacy {
                converged = false;
                solve = Some(s);
                break;
            }
            if step > MIN_STAGE * g {
                sys.set_positions(&x0, &z0);
                step *= 0.5;
                stats.halvings += 1;
                stats.collapse = None;
                continue;
            }
            converged = false;
            solve = Some(s);
            break;
        }
        stats.stages += 1;
        report::record_changes(sys, prev_set, stats, &format!("g={g_try:.4e}"));
        // λ_min of every equilibrium on the path: it falls towards zero as g nears a
        // buckling point of the branch. Only the report reads it (the path does not depend
        // on it), so its Lanczos runs beside the next stage.
        if !last {
            let steps = if stats.large {
                STAGE_LANCZOS_LARGE
            } else {
                LANCZOS_STEPS
            };
            let at = stats.per_stage.len().checked_sub(1);
            let skip = stats.skip_path_spectrum;
            pending.extend(smallest_eigenvalue_aside(sys, steps, skip).map(|j| (at, g_try, j)));
        }
        g_done = g_try;
        solve = Some(s);
    }
    for (at, g_at, job) in pending {
        // A panic there is a bug here: re-raised, as if it had happened on this thread.
        let lam = job.join().unwrap_or_else(|p| std::panic::resume_unwind(p)) / k;
        stats.first_lambda.get_or_insert(lam);
        if let Some(s) = at.and_then(|i| stats.per_stage.get_mut(i)) {
            s.push_str(&format!(" λmin {lam:.3e} k"));
        }
        if stats.path_min.is_none_or(|(l, _)| lam < l) {
            stats.path_min = Some((lam, g_at));
        }
    }
    (converged, solve, step)
}

/// Grow the diameters of a polydisperse pile to `target` in `GROW_STAGES` stages, each
/// solved at full gravity. Returns (converged, the last solve).
fn grow(
    sys: &mut System,
    scene: &Scene,
    start: &InitialState,
    target: &[f64],
    stats: &mut Stats,
    prev_set: &mut Vec<(i64, i64)>,
) -> (bool, Option<Solve>) {
    let (mat, g) = (&scene.material, scene.protocol.g);
    let mut converged = true;
    let mut solve = None;
    let d0 = mat.d0;
    for s in 1..=GROW_STAGES {
        if stats.legacy && stats.newton > LEGACY_BUDGET {
            converged = false;
            break;
        }
        let frac = s as f64 / GROW_STAGES as f64;
        for (i, t) in target.iter().enumerate().skip(sys.p.first_mobile) {
            let d = d0 + (t - d0) * frac;
            sys.p.radius[i] = 0.5 * d;
            sys.p.mass[i] = build::mass_of(d, d0, mat.mass);
        }
        let r = newton(sys, g, scene, start, s == GROW_STAGES, stats);
        report::record_changes(sys, prev_set, stats, &format!("grow {s}"));
        // A stage that left the pile is not converged (`newton` stops at the collapse).
        let ok = r.converged;
        solve = Some(r);
        if !ok {
            converged = false;
            break;
        }
    }
    (converged, solve)
}

/// The energy system of a scene's initial state (for the FIRE comparison in the tests).
pub fn system_of(scene: &Scene) -> Result<System> {
    let state = build::initial_state(scene)?;
    Ok(make_system(scene, &state))
}

fn make_system(scene: &Scene, state: &InitialState) -> System {
    System::new(
        state.particles(),
        state.info.clone(),
        state.walls,
        build::contact_law(scene),
        scene.neighbor.skin * scene.material.d0,
    )
}

/// Newton iterations at gravity `g_stage` (criteria relative to the final `g`).
fn newton(
    sys: &mut System,
    g_stage: f64,
    scene: &Scene,
    start: &InitialState,
    final_stage: bool,
    stats: &mut Stats,
) -> Solve {
    let tol = if final_stage {
        // The MD residual is relative to the final weight; at the final stage g_stage = g.
        scene.stop.residual
    } else {
        STAGE_RESIDUAL
    };
    let d0 = 2.0 * sys.p.radius[sys.p.len() - 1].max(sys.p.radius[0]);
    let mut ev = sys.eval(g_stage, true);
    let mut prev_sigma: Option<Vec<[f64; 3]>> = None;
    let mut stress_change = f64::INFINITY;
    let mut held: [Option<u64>; 2] = [None, None];
    let mut history: Vec<f64> = Vec::new();
    let mut gn_mark = stats.gauss_newton_steps;
    let mut flat = false;
    // The last iterate was a full Newton step (plain factor, no cut) of at most ULP_STEPS
    // ulps of the largest coordinate.
    let mut ulp_step = false;
    stats.gn_run = 0;
    for _ in 0..MAX_NEWTON {
        // Every iterate, the equilibrium returned included, stays in the pile.
        if collapsed(sys, start, g_stage, stats) {
            break;
        }
        // Criteria at the current iterate. At small g the residual can stall above
        // `static.residual` at the rounding floor of f64 positions (k·ulp(x) against m g):
        // when Newton makes no progress for four iterations below STAGE_RESIDUAL, the floor
        // is accepted and reported.
        history.push(ev.residual);
        // Or at once when the last full Newton step was a few ulps of the positions and did
        // not halve the residual: the next ones cannot move the state either (on the 30°
        // L0 = 400 pile, three more iterates of 70 ms each, same residual, steps of 4e-14
        // d0). A step that still halved it (particles near x = 0 have finer ulps) goes on.
        let ulp_stall = std::mem::take(&mut ulp_step)
            && ev.residual < STAGE_RESIDUAL
            && history.len() > 1
            && ev.residual > 0.5 * history[history.len() - 2];
        let stalled = (history.len() > 4 && {
            let h = &history[history.len() - 5..];
            h[4] < STAGE_RESIDUAL && h[1..].iter().all(|&r| r > 0.5 * h[0])
        }) || ulp_stall;
        if final_stage && stalled && ev.residual >= tol {
            stats.rounding_floor = Some(ev.residual);
        }
        // A converged iterate must also be stable: an equilibrium with a clearly negative
        // stiffness eigenvalue is a saddle MD would leave, so Newton goes on from it along
        // the negative curvature (`direction`).
        let res_ok = (ev.residual < tol || (final_stage && stalled)) && (flat || !saddle(sys));
        if final_stage {
            held[0] = if res_ok {
                held[0].or(Some(stats.newton as u64))
            } else {
                None
            };
            if res_ok {
                let sig = sigma_of(sys);
                stress_change = match &prev_sigma {
                    Some(prev) => report::change(prev, &sig),
                    None => f64::INFINITY,
                };
                prev_sigma = Some(sig);
                if stress_change < scene.stop.stress_change {
                    held[1] = held[1].or(Some(stats.newton as u64));
                    return Solve {
                        converged: true,
                        stress_change,
                        held_since: held,
                    };
                }
                held[1] = None;
            } else {
                prev_sigma = Some(sigma_of(sys));
            }
        } else if res_ok {
            return Solve {
                converged: true,
                stress_change,
                held_since: held,
            };
        }
        // Gauss–Newton steps that do not halve the residual in STALL iterations: Newton
        // cannot make progress on an indefinite stiffness (an unstable branch); relax.
        let gn_stalled = !stats.legacy
            && history.len() > STALL
            && stats.gauss_newton_steps - gn_mark >= STALL
            && ev.residual > 0.5 * history[history.len() - 1 - STALL];
        if gn_stalled {
            ev = relax(sys, g_stage, ev.residual, stats);
            gn_mark = stats.gauss_newton_steps;
            stats.gn_run = 0;
            stats.newton += 1;
            continue;
        }
        // Newton direction from the factor of the stiffness.
        let (gn0, fac0, fail0) = (stats.gauss_newton_steps, sys.l.numeric, sys.l.failed);
        let d = direction(sys, &ev, g_stage, d0, stats, flat);
        let d = match d {
            Some(Dir::Newton(d)) => d,
            Some(Dir::Escape(v)) => {
                (ev, flat) = leave_saddle(sys, &ev, &v, g_stage, d0, stats);
                stats.newton += 1;
                continue;
            }
            None => break,
        };
        let cuts0 = stats.line_search_cuts;
        let act0 = ev.active;
        let accepted = line_search(sys, &ev, &d, g_stage, stats);
        stats.newton += 1;
        let r0 = ev.residual;
        let dmax = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        ulp_step = accepted.is_some()
            && stats.gauss_newton_steps == gn0
            && stats.line_search_cuts == cuts0
            && dmax <= ULP_STEPS * f64::EPSILON * largest_coordinate(sys);
        ev = accepted.unwrap_or_else(|| sys.eval(g_stage, true));
        if report::tracing() {
            let dmax = dmax / d0;
            report::trace(format_args!(
                "newton {} g {g_stage:.4e} shifted-path {} {} residual {r0:.3e} -> {:.3e} max|step| {dmax:.3e} d0 cuts {} active {act0} -> {} shift {:.1e} k factorisations {} ({} failed)",
                stats.newton, stats.legacy, if stats.gauss_newton_steps > gn0 { "gauss-newton" } else { "newton" },
                ev.residual, stats.line_search_cuts - cuts0, ev.active, sys.last_shift / sys.k_ref(),
                sys.l.numeric - fac0, sys.l.failed - fail0
            ));
        }
    }
    Solve {
        converged: false,
        stress_change,
        held_since: held,
    }
}

/// A Newton step of at most this many ulps of the largest coordinate is at the rounding
/// floor (`newton`): the floor's steps on the 30° L0 = 400 pile are 6 ulps (4.8e-13 d0 at
/// x ≈ 400 d0) and less, the last step before it 1e6 ulps.
const ULP_STEPS: f64 = 64.0;

/// The largest |x| or |z| of the pile (m): the scale of the positions' rounding.
fn largest_coordinate(sys: &System) -> f64 {
    let big = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    big(&sys.p.x).max(big(&sys.p.z))
}

/// Backtracking line search on E (rounding-aware) along `d`: the accepted state's
/// evaluation, with its stiffness assembled (the next iterate's: assembling it in every trial
/// costs less than evaluating the accepted state again, as cuts are rare). With no descent
/// even for tiny steps the state is a minimum to rounding and is kept (None).
fn line_search(sys: &mut System, ev: &Eval, d: &[f64], g: f64, stats: &mut Stats) -> Option<Eval> {
    let slope = sparse::dot(&ev.grad, d);
    let (x0, z0) = sys.positions();
    let mut alpha = 1.0;
    for _ in 0..40 {
        sys.displace(d, alpha);
        let trial = sys.eval(g, true);
        let tol_e = ev.energy_scale.max(trial.energy_scale);
        if trial.energy <= ev.energy + 1e-4 * alpha * slope.min(0.0) + tol_e {
            return Some(trial);
        }
        sys.set_positions(&x0, &z0);
        alpha *= 0.5;
        stats.line_search_cuts += 1;
    }
    None
}

fn norm(v: &[f64]) -> f64 {
    sparse::dot(v, v).sqrt()
}

fn sigma_of(sys: &System) -> Vec<[f64; 3]> {
    let cs = pair_contacts(sys);
    let d: Vec<f64> = sys.p.radius.iter().map(|r| 2.0 * r).collect();
    observe::sigma(&d, &cs)
}

/// Contacts of the current state without side-wall reactions (enough for the stress-change
/// criterion, whose side-wall terms converge with the rest).
fn pair_contacts(sys: &System) -> Vec<Contact> {
    // At rest (v = 0) the law's force is its elastic part, whatever its dashpot and clip.
    observe::contacts(&sys.p, &sys.nl, &sys.law, &sys.walls, &sys.info)
}
