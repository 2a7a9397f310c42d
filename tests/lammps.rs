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

mod common;

use common::*;
use pilestress::engines::lammps::Lammps;
use pilestress::engines::{find_binary, Engine, PeerOptions};
use pilestress::io::ResultSet;
use pilestress::scene::Scene;
use std::path::Path;

/// A scene compared per particle at the same step, and its tolerances (stress, contact
/// force). All are well-posed (a 1e-12 m jitter moves the state by 1e-13..1e-10) except
/// fig2b, whose flat-base state is ill-conditioned at g = 0.1 (a jitter can select another
/// state): with the identical start and protocol both engines still follow the same
/// trajectory to the same step, which is what this comparison checks.
struct Case {
    name: &'static str,
    stress_tol: f64,
    force_tol: f64,
}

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

fn scene_file(name: &str) -> String {
    format!("reference/scenes/{name}.toml")
}

/// The LAMMPS binary, or None (with a message) when it is absent and not required.
fn lmp() -> Option<std::path::PathBuf> {
    let required = std::env::var("PILESTRESS_REQUIRE_PEERS")
        .map(|v| v.to_lowercase().contains("lammps"))
        .unwrap_or(false);
    match find_binary(None, pilestress::engines::lammps::ENV_VAR, &["lmp"]) {
        Some(b) if b.is_file() => Some(b),
        _ => {
            assert!(
                !required,
                "PILESTRESS_REQUIRE_PEERS names lammps but no lmp was found (PATH or $PILESTRESS_LMP)"
            );
            println!("lmp not found: skipping the live LAMMPS comparison (set PILESTRESS_REQUIRE_PEERS=lammps to make this a failure)");
            None
        }
    }
}

fn run_lammps(bin: &Path, name: &str) -> ResultSet {
    let f = scene_file(name);
    let sc = Scene::load(Path::new(&f), &[]).expect("scene");
    let opts = PeerOptions {
        binary: Some(bin.to_path_buf()),
        scene_file: f.clone(),
        ..PeerOptions::default()
    };
    Lammps.run(&sc, &f, &opts).expect("LAMMPS run")
}

/// Per-particle and per-contact agreement of a LAMMPS result with native at the same step.
fn check_same_step(case: &Case, lmp: &ResultSet, what: &str) {
    assert!(lmp.summary.converged, "{what}: LAMMPS did not converge");
    let nat = native_at_step(&scene_file(case.name), lmp.summary.steps);
    let (ds, at) = stress_deviation(&nat, lmp);
    let (only_n, only_l, df) = contact_deviation(&nat, lmp);
    println!(
        "{what} {}: step {}: stress {ds:.3e} (particle {at}), contact force {df:.3e}, network only native {only_n}, only LAMMPS {only_l}",
        case.name, lmp.summary.steps
    );
    assert!(ds < case.stress_tol, "{what} {}: per-particle stress differs by {ds:.3e} of the largest component at particle {at} (tolerance {:.1e})", case.name, case.stress_tol);
    assert_eq!(
        (only_n, only_l),
        (0, 0),
        "{what} {}: contact networks differ",
        case.name
    );
    assert!(
        df < case.force_tol,
        "{what} {}: contact forces differ by {df:.3e} (tolerance {:.1e})",
        case.name,
        case.force_tol
    );
    assert_invariants(lmp, what);
}

#[test]
fn live_lammps_agrees_with_native() {
    let Some(bin) = lmp() else { return };
    for case in WELL_POSED {
        let l = run_lammps(&bin, case.name);
        check_same_step(case, &l, "live");
        // With each engine's own stopping rule.
        let nat = native(&scene_file(case.name));
        assert!(nat.summary.converged);
        let (ds, at) = stress_deviation(&nat, &l);
        println!(
            "live {}: own stopping rules (steps native {}, LAMMPS {}): stress {ds:.3e}",
            case.name, nat.summary.steps, l.summary.steps
        );
        assert!(
            ds < OWN_STOP_TOL,
            "{}: own-stop stress difference {ds:.3e} at particle {at}",
            case.name
        );
    }
}

#[test]
fn live_lammps_buckled_pile_invariants_and_row_means() {
    let Some(bin) = lmp() else { return };
    let l = run_lammps(&bin, BUCKLED);
    assert!(l.summary.converged);
    assert_invariants(&l, "live LAMMPS");
    let nat = native(&scene_file(BUCKLED));
    let dv = row_mean_deviation(&nat, &l);
    println!("live {BUCKLED}: row-mean V differs by at most {dv:.3e}");
    assert!(dv < ROW_MEAN_TOL, "row means differ by {dv:.3e}");
}

fn pinned(name: &str) -> ResultSet {
    let dir = format!("reference/lammps/{name}");
    let r = ResultSet::read(Path::new(&dir)).expect("pinned LAMMPS result");
    assert_eq!(r.summary.engine, "lammps");
    let sc = Scene::load(Path::new(&scene_file(name)), &[]).expect("scene");
    // Compared as parsed scenes (defaults filled in), so that a key added later with a
    // default that does not change the run does not invalidate the pins.
    let pinned_scene = Scene::from_toml_str(&r.scene_toml, &dir, &[]).expect("pinned scene.toml");
    assert_eq!(
        pinned_scene,
        sc,
        "{dir} was pinned for another version of the scene: re-pin with `pilestress pin lammps {} --out reference/lammps`",
        scene_file(name)
    );
    r
}

#[test]
fn native_agrees_with_pinned_lammps() {
    for case in WELL_POSED {
        let l = pinned(case.name);
        check_same_step(case, &l, "pinned");
    }
}

#[test]
fn native_agrees_with_pinned_lammps_buckled_pile() {
    let l = pinned(BUCKLED);
    assert_invariants(&l, "pinned LAMMPS");
    let nat = native(&scene_file(BUCKLED));
    assert_invariants(&nat, "native");
    let dv = row_mean_deviation(&nat, &l);
    println!("pinned {BUCKLED}: row-mean V differs by at most {dv:.3e}");
    assert!(dv < ROW_MEAN_TOL, "row means differ by {dv:.3e}");
}

#[test]
fn committed_decks_are_current() {
    let tmp = tempfile::tempdir().unwrap();
    let (done, _) =
        pilestress::cli::export_all(&Lammps, Path::new("reference/scenes"), tmp.path(), &[])
            .expect("export");
    assert!(!done.is_empty());
    let stale = || {
        "lammps_inputs/ is stale: regenerate with `pilestress export lammps --all reference/scenes --out lammps_inputs`"
    };
    let mut committed: Vec<String> = std::fs::read_dir("lammps_inputs")
        .expect("lammps_inputs/")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        // Decks of the other LAMMPS-family peer live in a subfolder (tests/liggghts.rs).
        .filter(|n| n != "liggghts")
        .collect();
    committed.sort();
    let mut fresh = done.clone();
    fresh.sort();
    assert_eq!(committed, fresh, "{}", stale());
    for name in &done {
        for f in ["in.pile", "data.pile"] {
            let a = std::fs::read(tmp.path().join(name).join(f)).unwrap();
            let b =
                std::fs::read(Path::new("lammps_inputs").join(name).join(f)).unwrap_or_default();
            assert!(a == b, "{name}/{f}: {}", stale());
        }
    }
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
    let l = pinned(case.name);
    check_same_step(&case, &l, "pinned");
}
