//! Continuation of the Newton path past the points where it can make no progress: a
//! saddle (an unstable equilibrium, where the pile buckles) is left along its direction of
//! negative curvature and relaxed with FIRE, as MD's damped dynamics would move it, to a
//! state on the stable side at the same load; Newton goes on from there.

use super::direction::UNSTABLE_NEAR;
use super::fire;
use super::system::{Eval, System};
use super::Stats;
use crate::error::Error;
use crate::scene::build::{Escape, InitialState};

/// A search direction: a (Gauss–)Newton step, or the unit direction of negative curvature
/// out of a saddle.
pub(super) enum Dir {
    Newton(Vec<f64>),
    Escape(Vec<f64>),
}

/// Leave a saddle along the unit direction `v` of negative curvature: steps of ESCAPE_STEP
/// d0, doubled while the energy falls (the buckling chain moves until it meets its
/// neighbours and the energy rises again). Measured on the 30° L0 = 200 pile at g = 0.44:
/// the unstable mode is a diagonal chain of ~200 particles beside open gaps, λ = −1.8e-4 k;
/// a fixed step of 1e-3 d0 added to the shifted Newton step was pulled back to the saddle
/// by the next iterate, forty times over. Returns whether the energy fell.
pub(super) fn escape(sys: &mut System, ev: &Eval, v: &[f64], g: f64, d0: f64) -> bool {
    let (x0, z0) = sys.positions();
    let (mut best_t, mut best_e) = (0.0, ev.energy);
    let mut t = ESCAPE_STEP * d0;
    // The fall ½ λ t² is below the energy's rounding for the first steps: go on doubling
    // until the energy is clearly above its least so far.
    for _ in 0..24 {
        sys.set_positions(&x0, &z0);
        sys.displace(v, t);
        let trial = sys.eval(g, false);
        let tol = ev.energy_scale.max(trial.energy_scale);
        if trial.energy < best_e - tol {
            (best_t, best_e) = (t, trial.energy);
        } else if best_t > 0.0 && trial.energy > best_e + tol {
            break;
        }
        t *= 2.0;
    }
    sys.set_positions(&x0, &z0);
    sys.displace(v, best_t);
    best_t > 0.0
}

/// Gauss–Newton iterations without halving the residual before FIRE takes over. One:
/// FIRE takes a residual down a hundredfold in tens to hundreds of steps (0.02–0.15 s on
/// the 30° L0 = 400 pile) where each Gauss–Newton iterate (~70 ms) gains less than a
/// factor two. Measured against four (factorisations, FIRE steps, wall in the same
/// minutes): L0 = 400 at g = 0.5 83 and 13 984 against 111 and 13 025, 8.3 against 9.9 s;
/// at g = 0.45 115 and 19 697 against 179 and 17 371; L0 = 350 93 and 10 316 against 151
/// and 9 757, 6.5 against 7.5 s; L0 = 300 85 and 10 605 against 141 and 9 867, 5.5
/// against 6.8 s. Two was worse than both on L0 = 400 (135 factorisations).
pub(super) const STALL: usize = 1;
/// FIRE runs until the residual is this fraction of where Newton stalled (or below
/// FIRE_FLOOR m_i g), within FIRE_MAX force evaluations: then Newton goes on from a state
/// on the stable side. Measured on the 30° L0 = 400 pile at g = 0.5: 0.1 and 0.01 cost the
/// same (10.6 and 10.9 s); stopping FIRE as soon as the stiffness is positive definite
/// (looked at every 300 steps) cost twice as much, Newton falling back to the saddle.
const FIRE_GAIN: f64 = 0.01;
/// FIRE also runs at least to this fraction of `UNSTABLE_NEAR`, where the next iterate
/// looks for a saddle when the stiffness does not factor. Stopped at a hundredth of a larger
/// residual, FIRE left the state just above it (1.1e-2 to 1.3e-2 m_i g on the 30° L0 = 800
/// pile at g = 0.25): the next iterate took a Gauss–Newton step, which raised the residual
/// a hundredfold, and FIRE ran again, seven times over; at g = 0.3125 the run never got
/// out of that loop (stopped at 350 s).
const FIRE_NEAR: f64 = 0.5;
const FIRE_FLOOR: f64 = 1e-6;
const FIRE_MAX: usize = 20_000;

/// Continuation past an unstable point: FIRE (damped dynamics) from the current state at
/// gravity g, as MD would move, to FIRE_GAIN of the residual where Newton stalled (at most
/// FIRE_NEAR · UNSTABLE_NEAR, at least FIRE_FLOOR); Newton goes on from there. Returns the
/// new evaluation with the stiffness assembled.
pub(super) fn relax(sys: &mut System, g: f64, residual: f64, stats: &mut Stats) -> Eval {
    let tol = (FIRE_GAIN * residual).clamp(FIRE_FLOOR, FIRE_NEAR * UNSTABLE_NEAR);
    let t0 = std::time::Instant::now();
    let r = fire::relax(sys, g, tol, FIRE_MAX);
    stats.fire_runs += 1;
    stats.fire_iterations += r.iterations;
    if super::report::tracing() {
        let s = t0.elapsed().as_secs_f64();
        super::report::trace(format_args!(
            "FIRE g {g:.4e} residual {residual:.3e} -> {:.3e} in {} steps, {s:.2} s ({:.0} us a step, {} thread{})",
            r.residual,
            r.iterations,
            1e6 * s / r.iterations.max(1) as f64,
            if r.two_threads { 2 } else { 1 },
            if r.two_threads { "s" } else { "" }
        ));
    }
    sys.eval(g, true)
}

/// First step out of a saddle, in d0.
const ESCAPE_STEP: f64 = 1e-4;

/// Out of the saddle along `v`: a FIRE relaxation from the lowest point of the ray, or,
/// when the energy does not fall along the mode to rounding (a sliding mode of a
/// frictionless flat base, λ ≈ −1e-8 k), no saddle at all (returns `flat` = true).
pub(super) fn leave_saddle(
    sys: &mut System,
    ev: &Eval,
    v: &[f64],
    g: f64,
    d0: f64,
    stats: &mut Stats,
) -> (Eval, bool) {
    if escape(sys, ev, v, g, d0) {
        if stats.stages > 0 {
            stats.buckled_at_g.get_or_insert(g);
        }
        (relax(sys, g, ev.residual, stats), false)
    } else {
        (sys.eval(g, true), true)
    }
}

/// Where the path left the pile: a collapse, not a static state of it.
#[derive(Debug, Clone)]
pub(super) struct Collapse {
    g: f64,
    iteration: usize,
    escape: Escape,
}

impl Collapse {
    /// The run's error: no static state at this g, and where the pile went.
    pub(super) fn error(&self) -> Error {
        Error::Other(format!(
            "no static state found: the quasi-static path (the Gauss–Newton/FIRE continuation, its stages halved where they left it) left the pile at g = {:.4e} m/s^2, Newton iteration {}: particle {} {} Either the pile collapses at this g (then MD blows up too: end or edge particles squeezed out) or the path diverged (a step threw a particle out); `--method md` tells which, and `--method auto` runs it.",
            self.g,
            self.iteration,
            self.escape.particle,
            self.escape.what
        ))
    }
}

/// Whether the current state has left the pile (`InitialState::escaped`, MD's blow-up
/// criterion): then it is recorded in `stats` and the path stops. Measured on the flat 60°
/// L0 = 40 pile at g = 3: without the check the FIRE continuation relaxed the squeezed-out
/// heap for 48 s (789 iterations) into a "static state" spread over ten times the pile's
/// width, which `figures` took for the pile's. A stage can also leave the pile by diverging
/// (the Hertz 60° L1 = 20 pile at matched stiffness: a particle thrown 2 500 d0 below the
/// base by FIRE at the first stage), so `ramp` halves such a stage from its start as one
/// that did not converge; only at the smallest stage is the collapse the run's answer.
pub(super) fn collapsed(sys: &System, start: &InitialState, g: f64, stats: &mut Stats) -> bool {
    if stats.collapse.is_some() {
        return true;
    }
    let Some(escape) = start.escaped(&sys.p.x, &sys.p.z, sys.p.first_mobile) else {
        return false;
    };
    stats.collapse = Some(Collapse {
        g,
        iteration: stats.newton,
        escape,
    });
    true
}
