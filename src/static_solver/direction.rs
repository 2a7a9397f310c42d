//! The search direction of one Newton iterate: Newton's own where the stiffness factors,
//! the way out of a saddle where it has a clearly negative eigenvalue near equilibrium,
//! and a Gauss–Newton step on a stiffened, positive semidefinite stiffness elsewhere.

use super::continuation::Dir;
use super::spectrum::{factor_shifted, negative_direction, ESCAPE_RITZ_TOL};
use super::system::{Eval, System};
use super::{norm, sparse, Stats};

/// The Newton step −K⁻¹∇E. If K (overlapping contacts) is not positive definite: with a
/// clearly negative eigenvalue, add the direction of negative curvature (buckling); if
/// only singular (a mechanism of touching-but-not-overlapping contacts, as at the start),
/// put the touching pairs' springs in K; if still singular, shift K.
pub(super) fn direction(
    sys: &mut System,
    ev: &Eval,
    g_stage: f64,
    d0: f64,
    stats: &mut Stats,
    flat: bool,
) -> Option<Dir> {
    let rhs: Vec<f64> = ev.grad.iter().map(|v| -v).collect();
    let near = if stats.legacy {
        UNSTABLE_NEAR_LEGACY
    } else {
        UNSTABLE_NEAR
    };
    // In a run of Gauss–Newton steps far from equilibrium the stiffness stays indefinite
    // (measured on the 30° L0 = 400 pile: none of 26 such factorisations succeeded before
    // the run ended in FIRE, each 50 ms): it is tried every PLAIN_RETRY steps only. Near
    // equilibrium it is always tried, as its failure is what finds a saddle.
    let skip = !stats.legacy && ev.residual > near && !stats.gn_run.is_multiple_of(PLAIN_RETRY);
    if !skip && sys.factor() {
        stats.gn_run = 0;
        let mut d = rhs;
        sys.l.solve(&mut d);
        return Some(Dir::Newton(d));
    }
    // Far from equilibrium (the first iterates of a stage) negative curvature says nothing
    // about the pile and the stiffened step below is a fine descent direction: skip the
    // shift search and the Lanczos run there.
    let negative = if ev.residual <= near && !flat {
        let (shift, _) = factor_shifted(sys);
        let tol = if stats.legacy { 0.0 } else { ESCAPE_RITZ_TOL };
        negative_direction(sys, shift, tol)
    } else {
        None
    };
    if let Some(v) = negative {
        stats.negative_curvature_steps += 1;
        // A buckling point of the path is an equilibrium that is unstable (far from
        // equilibrium a particle resting on one neighbour is an inverted pendulum for a
        // moment, which says nothing about the pile: those iterates are not looked at).
        // The first stage starts from the unloaded lattice, where which contacts overlap is
        // rounding noise: its iterates are not a physical path.
        if stats.stages > 0 {
            stats.first_indefinite_g.get_or_insert(g_stage);
        }
        let gv: f64 = sparse::dot(&ev.grad, &v);
        // Deterministic sign: downhill, or towards the largest component when flat.
        let sign = if gv.abs() > 1e-12 * norm(&ev.grad) * norm(&v) {
            -gv.signum()
        } else {
            let imax = v
                .iter()
                .enumerate()
                .fold(
                    (0, 0.0f64),
                    |a, (i, x)| if x.abs() > a.1 { (i, x.abs()) } else { a },
                )
                .0;
            v[imax].signum()
        };
        if stats.legacy {
            let mut d = rhs;
            sys.l.solve(&mut d);
            let beta = 1e-3 * d0;
            d.iter_mut()
                .zip(&v)
                .for_each(|(a, b)| *a += sign * beta * b);
            return Some(Dir::Newton(d));
        }
        return Some(Dir::Escape(v.iter().map(|x| sign * x).collect()));
    }
    // Gauss–Newton: the material stiffness Σ k n nᵀ of the overlapping contacts (positive
    // semidefinite: the geometric term −f/r is what makes the full one indefinite), the
    // touching pairs' springs, and weak springs on the pairs within GN_GAP of touching.
    // Measured on the 30° L0 = 400 pile: a shift of the full stiffness needed 1e-3 k, ten
    // times λ_min of the pile's soft modes, so the step on those modes was a tenth of the
    // Newton step and the residual fell only linearly (hundreds of iterations).
    if !stats.legacy {
        sys.geometric = false;
        sys.weak_gap = GN_GAP * d0;
        sys.weak_weight = GN_WEAK;
    }
    sys.eval_near(g_stage, true, NEAR * d0);
    sys.geometric = true;
    sys.weak_gap = 0.0;
    sys.weak_weight = 0.0;
    let (_, shifted) = factor_shifted(sys);
    if shifted {
        stats.singular_steps += 1;
    }
    stats.gauss_newton_steps += usize::from(!stats.legacy);
    stats.gn_run += usize::from(!stats.legacy);
    let mut d = rhs;
    sys.l.solve(&mut d);
    d.iter().all(|x| x.is_finite()).then_some(Dir::Newton(d))
}

/// In a run of Gauss–Newton steps, the stiffness is factored every PLAIN_RETRY steps.
const PLAIN_RETRY: usize = 3;

/// Open pairs within this gap (in d0) get the weak spring of the Gauss–Newton stiffness:
/// about the largest gap between lattice neighbours under load (1.6e-3 d0 measured on the
/// L0 = 200 pile) times a hundred, so every lattice neighbour is in.
const GN_GAP: f64 = 0.1;
/// Weak spring in k: a particle that lost a support moves by about m g/(GN_WEAK k), 5e-3 d0
/// at the paper's k/m and g = 0.5, the scale of the overlaps; an open contact's spurious
/// force GN_WEAK·k·gap slows convergence on it by at most that fraction.
const GN_WEAK: f64 = 1e-2;

/// Residual (in m_i g) below which an iterate counts as an equilibrium for the buckling
/// indicator.
pub(super) const UNSTABLE_NEAR: f64 = 1e-2;
/// The same for the shifted-Newton path (its value before the continuation existed).
const UNSTABLE_NEAR_LEGACY: f64 = 1e-3;

/// Pairs within this distance (in d0) of touching join a singular stiffness.
const NEAR: f64 = 1e-6;
