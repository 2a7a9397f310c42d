//! Native vs LIGGGHTS agreement (and LIGGGHTS vs the pinned LAMMPS results).
//!
//! (a) With `liggghts` present: run the small reference scenes in LIGGGHTS and natively and
//!     compare per particle and per contact. When `PILESTRESS_REQUIRE_PEERS` names liggghts,
//!     a missing binary is a failure, otherwise the tests say so and pass.
//! (b) Without LIGGGHTS: compare the native solver against the pinned LIGGGHTS results in
//!     `reference/liggghts/` (`pilestress pin liggghts ... --out reference/liggghts`).
//! (c) The committed decks in `lammps_inputs/liggghts/` are what `pilestress export
//!     liggghts --all reference/scenes --out lammps_inputs/liggghts` writes today.
//!
//! Tolerances. LIGGGHTS integrates the same velocity-Verlet sequence from the same start
//! with the same ramp. Without `fix halt` the check loop restarts `run ... pre no` every
//! `static.check_every` steps; measured, this does not perturb the trajectory: on
//! bumpy60_L1_20_smallg at step 386000 LIGGGHTS and LAMMPS's uninterrupted run agree to
//! 3e-16 of the largest stress (on the R7 vacancy pile at step 405000: 4.9e-11). The
//! comparison with native is at the same step (native re-run to LIGGGHTS's step count);
//! the measured deviations are listed per case below, they equal LAMMPS's own deviations
//! from native (rounding order, amplified by the slowly settling modes of the 60° piles),
//! and the tolerances are ~10x the measurement. A physics mismatch (a mass, the ramp, the
//! dashpot, the wall) shows at 1e-4 or more.
//! LIGGGHTS's KE/PE uses a lower bound of the elastic energy (see src/engines/liggghts.rs),
//! so its stop step can only be later than with the exact PE: the own-stop comparison is
//! bounded by the drift the criteria allow, as for LAMMPS.

use crate::common;

use crate::common::family::{self, Case};
use crate::common::stress_deviation;
use pilestress::engines::liggghts::{self, Liggghts};
use std::path::PathBuf;

// A well-posed scene and its same-step tolerances (stress, contact force), relative to
// the largest stress component / contact force.
const WELL_POSED: &[Case] = &[
    // Measured at step 386000: stress 1.07e-10, contact force 1.08e-10: the same numbers,
    // at the same particle, as a live LAMMPS run against native (the slowly settling pile
    // amplifies the rounding-order difference between native and both peers).
    Case {
        name: "bumpy60_L1_20_smallg",
        stress_tol: 1e-9,
        force_tol: 1e-9,
    },
    // Measured at step 61000: stress 1.6e-12, contact force 4.3e-12 (LAMMPS: ~1e-12).
    Case {
        name: "fnet_bumpy30_L1_19_c_p1_15",
        stress_tol: 2e-11,
        force_tol: 5e-11,
    },
    // Measured at step 47000: stress 4.5e-13, contact force 9.9e-13.
    Case {
        name: "fnet_bumpy30_L1_19_c_0",
        stress_tol: 5e-12,
        force_tol: 1e-11,
    },
    // Measured at step 400000: stress 1.14e-10, contact force 1.37e-10; a live LAMMPS run
    // gives 4.7e-11 against native at its step 405000, and LAMMPS vs LIGGGHTS at 405000 is
    // 4.9e-11. Rounding amplified by the pile's slow modes, not physics (1e-4 or more).
    Case {
        name: "figt_bumpy60_L1_20_vacancy_R7",
        stress_tol: 1e-9,
        force_tol: 1e-9,
    },
];

/// Buckled 60° pile at g = 9.81: the per-particle pattern is not unique, compared on
/// invariants and row means.
const BUCKLED: &str = "fig1a_bumpy60_L1_20";

/// Own-stopping-rule tolerance (as for LAMMPS: the drift the criteria allow).
const OWN_STOP_TOL: f64 = 2e-7;
/// Row-mean V (in units of m g / l) tolerance for the buckled pile.
const ROW_MEAN_TOL: f64 = 1e-6;

/// The LIGGGHTS binary, or None (with a message) when it is absent and not required.
fn liggghts() -> Option<PathBuf> {
    family::peer_binary("liggghts", "LIGGGHTS", liggghts::ENV_VAR, "liggghts")
}

#[test]
fn live_liggghts_agrees_with_native() {
    let Some(bin) = liggghts() else { return };
    family::live_cases_agree(&Liggghts, "LIGGGHTS", &bin, WELL_POSED, OWN_STOP_TOL);
}

#[test]
fn live_liggghts_buckled_pile_invariants_and_row_means() {
    let Some(bin) = liggghts() else { return };
    let l = family::run_peer(&Liggghts, "LIGGGHTS", &bin, BUCKLED);
    assert!(l.summary.converged);
    family::buckled_agrees(&l, BUCKLED, "live LIGGGHTS", ROW_MEAN_TOL);
}

#[test]
fn native_agrees_with_pinned_liggghts() {
    for case in WELL_POSED {
        let l = family::pinned("liggghts", case.name);
        family::check_same_step(case, &l, "liggghts", "LIGGGHTS", "pinned");
    }
}

#[test]
fn native_agrees_with_pinned_liggghts_buckled_pile() {
    let l = family::pinned("liggghts", BUCKLED);
    family::buckled_agrees(&l, BUCKLED, "pinned LIGGGHTS", ROW_MEAN_TOL);
    // Reported, not asserted: the buckled pattern is not unique (it flips under a 1e-12 m
    // jitter), yet the same protocol lands every engine on the same pattern.
    let same = common::native_at_step(&family::scene_file(BUCKLED), l.summary.steps);
    let (ds, at) = stress_deviation(&same, &l);
    let m = family::pinned("lammps", BUCKLED);
    let (dm, atm) = stress_deviation(&m, &l);
    println!(
        "pinned {BUCKLED}: per-particle stress native (same step {}) vs LIGGGHTS {ds:.3e} (particle {at}); LAMMPS ({} steps) vs LIGGGHTS {dm:.3e} (particle {atm})",
        l.summary.steps, m.summary.steps
    );
}

/// The two LAMMPS-family peers against each other on their pinned results (no binary
/// needed). Where both stop at the same step the comparison is direct. Measured: smallg
/// 1.7e-10 (the pinned LAMMPS result still lists the immobile–immobile base pairs with
/// ~1e-17 N rounding forces; a live LAMMPS run agrees with LIGGGHTS to 3e-16), fnet 1e-12
/// and 2.6e-13; R7 stops at 405000 vs 400000: 1.4e-10.
#[test]
fn pinned_liggghts_agrees_with_pinned_lammps() {
    for case in WELL_POSED {
        let l = family::pinned("liggghts", case.name);
        let m = family::pinned("lammps", case.name);
        let (ds, at) = stress_deviation(&m, &l);
        println!(
            "{}: steps LAMMPS {}, LIGGGHTS {}: stress {ds:.3e} (particle {at})",
            case.name, m.summary.steps, l.summary.steps
        );
        let tol = if m.summary.steps == l.summary.steps {
            case.stress_tol
        } else {
            OWN_STOP_TOL
        };
        assert!(ds < tol, "{}: LAMMPS vs LIGGGHTS {ds:.3e}", case.name);
    }
}

#[test]
fn committed_decks_are_current() {
    family::committed_decks_are_current(&Liggghts, "lammps_inputs/liggghts", None);
}
