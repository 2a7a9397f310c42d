//! Helpers shared by the integration tests.
#![allow(dead_code)]

use pilestress::io::ResultSet;
use pilestress::scene::Scene;
use pilestress::solver::{self, RunOptions};
use std::path::PathBuf;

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
    let res =
        solver::run(&scene, name, &RunOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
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
