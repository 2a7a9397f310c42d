//! Native vs LAMMPS agreement.
//!
//! (a) With `lmp` present: run the small reference scenes in LAMMPS and natively and compare
//!     per particle and per contact. When `PILESTRESS_REQUIRE_PEERS` names lammps, a
//!     missing `lmp` is a failure, otherwise the tests say so and pass.
//! (b) Without LAMMPS: compare the native solver against the pinned LAMMPS results in
//!     `reference/lammps/` (written by `pilestress pin lammps ... --out reference/lammps`).
//! (c) The committed decks in `lammps_inputs/` are what `pilestress export lammps --all
//!     reference/scenes --out lammps_inputs` writes today.
//!
//! Tolerances. Both engines start from the same positions and integrate the same velocity
//! Verlet sequence with the same ramp, so at the same step their states differ only by the
//! floating-point summation order, amplified by the pile's slow, weakly damped modes. Their
//! stop steps can differ, though: the stopping rule compares quantities (the stress change
//! between checks, ~1e-9 of the largest stress) that are as small as that rounding noise, and
//! LAMMPS evaluates the residual and stress with the step's (half-step velocity) forces. So:
//! - the primary comparison is at the same step (native re-run to LAMMPS's step count);
//!   measured: fnet and vacancy scenes 3e-13..1e-12, the slowly settling smallg 2e-10 and
//!   flat fig2b 7.5e-10 (relative to the largest stress component or contact force);
//!   tolerances are ~10-50x the measurement. A physics mismatch (a mass, the ramp, the
//!   dashpot, the wall) shows at 1e-4 or more.
//! - the comparison with each engine's own stopping rule is limited by the drift allowed by
//!   the criteria: measured 5e-13 where both stop at the same check, 3.5e-9 (smallg, 3
//!   checks apart) and 4.8e-8 (fig2b, 34 checks apart); tolerance 2e-7.

use crate::common::family::{self, Case};
use pilestress::engines::lammps::{self, Lammps};
use std::path::PathBuf;

// A scene compared per particle at the same step, and its tolerances (stress, contact
// force). All are well-posed (a 1e-12 m jitter moves the state by 1e-13..1e-10) except
// fig2b, whose flat-base state is ill-conditioned at g = 0.1 (a jitter can select another
// state): with the identical start and protocol both engines still follow the same
// trajectory to the same step, which is what this comparison checks.
const WELL_POSED: &[Case] = &[
    Case {
        name: "bumpy60_L1_20_smallg",
        stress_tol: 2e-9,
        force_tol: 2e-9,
    },
    Case {
        name: "fnet_bumpy30_L1_19_c_p1_15",
        stress_tol: 1e-11,
        force_tol: 2e-11,
    },
    Case {
        name: "fnet_bumpy30_L1_19_c_0",
        stress_tol: 1e-11,
        force_tol: 2e-11,
    },
    Case {
        name: "fig2b_flat30_L0_22",
        stress_tol: 1e-8,
        force_tol: 1e-8,
    },
    // At g = 0.01 (like the smallg pile) the loads are 1000 times smaller while the
    // rounding of positions is not, so the same-step noise is ~100 times that of g = 9.81:
    // measured 1.4e-10 (pinned) and 4.7e-11 (live); the smallg tolerance applies.
    Case {
        name: "figt_bumpy60_L1_20_vacancy_R7",
        stress_tol: 2e-9,
        force_tol: 2e-9,
    },
    // Squeezed bases (immobile row-0 discs overlapping each other, excluded from
    // interacting in both engines): measured 1.9e-12 and 3.6e-12, as c = 0.
    Case {
        name: "fnet_bumpy30_L1_19_c_m1_750",
        stress_tol: 1e-11,
        force_tol: 2e-11,
    },
    Case {
        name: "fnet_bumpy30_L1_19_c_m1_150",
        stress_tol: 1e-11,
        force_tol: 2e-11,
    },
];

/// Buckled 60° pile at g = 9.81: the per-particle pattern is not unique, compared on
/// invariants and row means.
const BUCKLED: &str = "fig1a_bumpy60_L1_20";

/// Own-stopping-rule tolerance (see the module comment).
const OWN_STOP_TOL: f64 = 2e-7;
/// Row-mean V (in units of m g / l) tolerance for the buckled pile: the row-1 mean load is
/// fixed by statics; higher rows agree as well as the states converge.
const ROW_MEAN_TOL: f64 = 1e-6;

/// The LAMMPS binary, or None (with a message) when it is absent and not required.
fn lmp() -> Option<PathBuf> {
    family::peer_binary("lammps", "LAMMPS", lammps::ENV_VAR, "lmp")
}

#[test]
fn live_lammps_agrees_with_native() {
    let Some(bin) = lmp() else { return };
    family::live_cases_agree(&Lammps, "LAMMPS", &bin, WELL_POSED, OWN_STOP_TOL);
}

#[test]
fn live_lammps_buckled_pile_invariants_and_row_means() {
    let Some(bin) = lmp() else { return };
    let l = family::run_peer(&Lammps, "LAMMPS", &bin, BUCKLED);
    assert!(l.summary.converged);
    family::buckled_agrees(&l, BUCKLED, "live LAMMPS", ROW_MEAN_TOL);
}

#[test]
fn native_agrees_with_pinned_lammps() {
    for case in WELL_POSED {
        let l = family::pinned("lammps", case.name);
        family::check_same_step(case, &l, "lammps", "LAMMPS", "pinned");
    }
}

#[test]
fn native_agrees_with_pinned_lammps_buckled_pile() {
    let l = family::pinned("lammps", BUCKLED);
    family::buckled_agrees(&l, BUCKLED, "pinned LAMMPS", ROW_MEAN_TOL);
}

#[test]
fn committed_decks_are_current() {
    // Decks of the other LAMMPS-family peer live in a subfolder (tests/it/liggghts.rs).
    family::committed_decks_are_current(&Lammps, "lammps_inputs", Some("liggghts"));
}

/// The 1717-particle pile (~90 s native on a loaded machine): `cargo test --release --test
/// lammps -- --ignored`. Measured: both engines stop at step 407000, stress 2.5e-12,
/// contact force 4.5e-12.
#[test]
fn native_agrees_with_pinned_lammps_fig1b() {
    let case = Case {
        name: "fig1b_bumpy30_L1_97",
        stress_tol: 1e-10,
        force_tol: 1e-10,
    };
    let l = family::pinned("lammps", case.name);
    family::check_same_step(&case, &l, "lammps", "LAMMPS", "pinned");
}
