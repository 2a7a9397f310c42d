//! The bottom of the stiffness's spectrum on the current state: the shifted factorisation
//! that makes an indefinite stiffness factor, its smallest eigenvalue (the buckling
//! indicator) and the direction of negative curvature at a saddle.

use super::eigen;
use super::sparse;
use super::system::System;

/// Smallest eigenvalue of the stiffness of the current state (N/m). Newton returns with
/// the stiffness of its last iterate assembled, so it is not assembled again. At most
/// `steps` Lanczos steps, fewer once converged to RITZ_TOL.
pub(super) fn smallest_eigenvalue(sys: &mut System, steps: usize) -> f64 {
    let (shift, _) = factor_shifted(sys);
    eigen::smallest_to(&sys.l, shift, steps, RITZ_TOL).0
}

/// Relative residual bound of the Ritz pair at which the reported λ_min is taken: its
/// error is then of order 1e-20 relative, far below the digits reported.
const RITZ_TOL: f64 = 1e-10;

/// The same for the path's intermediate equilibria (`smallest_eigenvalue_aside`): the notes
/// give them to four digits and the near-buckling test compares them with a tenth of the
/// first, so a relative residual bound of 1e-5 (an error of at most 1e-5, of order 1e-10
/// where the value is isolated) is ample. Measured on the 30° L0 = 400 pile: 67 solves
/// over its seven stages instead of 100, every value the same to four digits. They are
/// solves on the second core, which the path's two-thread factorisations and FIRE runs
/// need (the run took 10.1 s without these values against 11.1 s with them, 6 pairs).
const STAGE_RITZ_TOL: f64 = 1e-5;

/// As `smallest_eigenvalue`, on another thread and to STAGE_RITZ_TOL: the factorisation is
/// done here, the Lanczos solves (the bulk: up to 20 solves of ~8 ms on the 30° L0 = 400
/// pile) on a copy of the factor there; the value does not depend on the threads' timing.
/// With `skip`, the factorisation only (the shift it finds is where the next one starts:
/// the path stays the same bits) and no value.
pub(super) fn smallest_eigenvalue_aside(
    sys: &mut System,
    steps: usize,
    skip: bool,
) -> Option<std::thread::JoinHandle<f64>> {
    let (shift, _) = factor_shifted(sys);
    if skip {
        return None;
    }
    let factor = sys.l.snapshot();
    Some(std::thread::spawn(move || {
        eigen::smallest_to(&factor, shift, steps, STAGE_RITZ_TOL).0
    }))
}

/// Factor the assembled stiffness, shifting it until it is positive definite. Returns the
/// shift (0 when the stiffness itself is positive definite) and whether it was needed.
pub(super) fn factor_shifted(sys: &mut System) -> (f64, bool) {
    if sys.factor() {
        return (0.0, false);
    }
    // Coarse steps: each failed try costs a partial factorisation. 1e-8 k covers rounding
    // on a singular stiffness; compressed contacts lower eigenvalues by at most f/r, about
    // the largest overlap/d0 (≈ 1e-2) times k.
    // Start near the shift that worked last time (the spectrum moves little between
    // iterates), above any shift already known to fail on this same stiffness: each failed
    // try costs a factorisation.
    let mut shift = (sys.last_shift * 0.01).max(1e-10 * sys.k_ref());
    while sys.known_to_fail(shift) {
        shift *= 10.0;
    }
    loop {
        if sys.factor_shift(shift) || shift > 1e6 * sys.k_ref() {
            sys.last_shift = shift;
            return (shift, true);
        }
        shift *= 10.0;
    }
}

/// Lanczos steps for a saddle's direction of negative curvature, and the Ritz residual
/// bound at which the continuation's escape stops earlier (`direction`): it only needs a
/// direction downhill in curvature (confirmed by the Rayleigh quotient), not the
/// eigenvector to rounding. Measured on the 30° L0 = 400 pile at g = 0.5: 127 solves on
/// the path instead of 149 (four saddles, ~0.2 s), the same factorisations and FIRE steps,
/// stresses within 4.3e-12; on L0 = 350 and 300 the same counts to a few FIRE steps. The
/// shifted path and the stability check (`saddle`) keep all the steps, so the reference
/// scenes' bits do not change.
const ESCAPE_LANCZOS: usize = 20;
pub(super) const ESCAPE_RITZ_TOL: f64 = 1e-6;

/// λ/k below which the stiffness has a genuinely negative direction (not rounding on a
/// singular one).
pub(super) const NEGATIVE: f64 = -1e-8;

/// The assembled stiffness has a clearly negative eigenvalue (confirmed by its Rayleigh
/// quotient).
pub(super) fn saddle(sys: &mut System) -> bool {
    if sys.factor() {
        return false;
    }
    let (shift, _) = factor_shifted(sys);
    negative_direction(sys, shift, 0.0).is_some()
}

/// Direction of most negative curvature of the assembled stiffness, given the factor of
/// K + shift·I, if its eigenvalue is clearly negative; its Lanczos run stops at the Ritz
/// residual bound `tol` (0: all ESCAPE_LANCZOS steps).
pub(super) fn negative_direction(sys: &System, shift: f64, tol: f64) -> Option<Vec<f64>> {
    let (lam, v) = eigen::smallest_to(&sys.l, shift, ESCAPE_LANCZOS, tol);
    // Confirm with the Rayleigh quotient on K itself: the Lanczos value of a singular K
    // factored with a shift carries the shift's rounding.
    let mut kv = vec![0.0; v.len()];
    sys.a.matvec(&v, &mut kv);
    let rayleigh = sparse::dot(&v, &kv) / sparse::dot(&v, &v).max(f64::MIN_POSITIVE);
    (lam < NEGATIVE * sys.k_ref() && rayleigh < NEGATIVE * sys.k_ref()).then_some(v)
}
