//! Helpers shared by the integration tests, and small comparison helpers for engine-agreement tests (the full `pilestress compare` lives
//! in `src/compare/`; these are deliberately minimal and local to the tests).
#![allow(dead_code)]

pub mod family;

/// Whether `PILESTRESS_REQUIRE_PEERS` names `what` (names separated by commas or spaces, any
/// case): a test that needs a missing program then fails instead of skipping. CI names every
/// peer and viewer, so nothing it can run is skipped there.
pub fn required(what: &str) -> bool {
    std::env::var("PILESTRESS_REQUIRE_PEERS").is_ok_and(|v| {
        v.split(|c: char| c == ',' || c.is_whitespace())
            .any(|w| w.eq_ignore_ascii_case(what))
    })
}

/// The first line of a YADE script written by a test: YADE makes a folder /tmp/yade-XXXXXX
/// for every batch run and leaves it behind; this removes the run's own when it exits (as
/// the driver does, `yade_scripts/driver.py`).
pub const YADE_CLEANUP: &str = "import atexit, os, shutil; atexit.register(shutil.rmtree, os.path.dirname(O.tmpFilename()), ignore_errors=True)\n";

use pilestress::io::ResultSet;
use pilestress::observe::{contact_key, profile};
use pilestress::scene::Scene;
use pilestress::solver::{self, RunOptions};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Overlap below which a contact is not counted in the network comparison: pairs that
/// touch exactly at the start carry ~1e-17 N and may or may not show a rounding overlap.
pub const OVERLAP_THRESHOLD_D0: f64 = 1e-9;

/// Largest per-particle stress difference (any of xx, zz, xz) relative to the largest
/// stress component of `a`, and the particle where it occurs.
pub fn stress_deviation(a: &ResultSet, b: &ResultSet) -> (f64, usize) {
    assert_eq!(a.stress.len(), b.stress.len(), "different particle counts");
    let scale = a
        .stress
        .iter()
        .flat_map(|s| [s.sxx, s.szz, s.sxz])
        .map(f64::abs)
        .fold(0.0, f64::max);
    let mut worst = (0.0, 0);
    for (x, y) in a.stress.iter().zip(&b.stress) {
        assert_eq!(x.id, y.id);
        for d in [x.sxx - y.sxx, x.szz - y.szz, x.sxz - y.sxz] {
            if d.abs() / scale > worst.0 {
                worst = (d.abs() / scale, x.id);
            }
        }
    }
    worst
}

/// Network and force comparison: (contacts only in a, only in b, largest |Δf_n| on shared
/// contacts relative to the largest f_n of a).
pub fn contact_deviation(a: &ResultSet, b: &ResultSet) -> (usize, usize, f64) {
    let d0 = a.summary.d0;
    let net = |r: &ResultSet| -> BTreeMap<(i64, i64), f64> {
        r.contacts
            .iter()
            // Side-wall reactions have zero overlap by construction: always in the network.
            .filter(|c| c.overlap > OVERLAP_THRESHOLD_D0 * d0 || c.j < -1)
            .map(|c| (contact_key(c), c.fn_))
            .collect()
    };
    let (na, nb) = (net(a), net(b));
    let fmax = na.values().map(|f| f.abs()).fold(0.0, f64::max);
    let only_a = na.keys().filter(|k| !nb.contains_key(k)).count();
    let only_b = nb.keys().filter(|k| !na.contains_key(k)).count();
    let df = na
        .iter()
        .filter_map(|(k, f)| nb.get(k).map(|g| (f - g).abs() / fmax))
        .fold(0.0, f64::max);
    (only_a, only_b, df)
}

/// Largest difference of the row-mean vertical stress V between two results.
pub fn row_mean_deviation(a: &ResultSet, b: &ResultSet) -> f64 {
    let (ra, rb) = (profile::row_stats(&a.stress), profile::row_stats(&b.stress));
    assert_eq!(ra.len(), rb.len());
    ra.iter()
        .zip(&rb)
        .map(|(x, y)| (x.mean_v - y.mean_v).abs())
        .fold(0.0, f64::max)
}

/// The native state after exactly `steps` steps of the scene's protocol: the stopping rule
/// is switched off (unreachable KE threshold), so the run ends at `protocol.max_steps`.
/// Comparing engines at the same step removes the difference of their stop steps.
pub fn native_at_step(scene_file: &str, steps: u64) -> ResultSet {
    let sc = Scene::load(
        std::path::Path::new(scene_file),
        &[
            "static.ke_over_pe=1e-300".to_string(),
            format!("protocol.max_steps={steps}"),
        ],
    )
    .expect("scene");
    let r = solver::run(&sc, &RunOptions::default()).expect("native run");
    assert_eq!(r.summary.steps, steps);
    r
}

/// The native result with its own stopping rule.
pub fn native(scene_file: &str) -> ResultSet {
    let sc = Scene::load(std::path::Path::new(scene_file), &[]).expect("scene");
    solver::run(&sc, &RunOptions::default()).expect("native run")
}

/// Invariants every static state must satisfy.
pub fn assert_invariants(r: &ResultSet, what: &str) {
    let inv = &r.summary.invariants;
    // Residual < 1e-8 m g per particle bounds the base-force error well below 1e-7.
    assert!(
        inv.base_error < 1e-7,
        "{what}: base force / weight error {}",
        inv.base_error
    );
    assert!(
        inv.virial_error < 1e-12,
        "{what}: virial error {}",
        inv.virial_error
    );
}

pub fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("reference/scenes")
        .join(format!("{name}.toml"))
}

pub fn load(name: &str, set: &[&str]) -> Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    Scene::load(&scene_path(name), &set).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Run a reference scene natively; panics with the error (tests only).
pub fn run(name: &str, set: &[&str]) -> ResultSet {
    let scene = load(name, set);
    let res = solver::run(&scene, &RunOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        res.summary.converged,
        "{name}: {}",
        res.summary.converged_by
    );
    res
}

pub fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_pilestress"))
}
