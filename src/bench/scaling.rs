//! Cost per atom-step against pile size.

use crate::scene::Scene;
use crate::solver;
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct ScalingRow {
    pub particles: usize,
    pub steps: u64,
    pub ns_per_atom_step: f64,
    pub bytes_per_particle: f64,
}

/// Time per step against particle count: 30° bumpy piles up to ~20 000 particles, a fixed
/// number of steps during the gravity ramp (contacts forming, the list rebuilt as needed).
pub fn scaling(quick: bool) -> Vec<ScalingRow> {
    let l0s: &[usize] = if quick {
        &[23, 60]
    } else {
        &[23, 50, 100, 200, 346]
    };
    let steps = if quick { 500 } else { 3000 };
    let mut rows = Vec::new();
    for &l0 in l0s {
        let text = format!("[pile]\nslope = 30\nl0 = {l0}\nbase = \"bumpy\"\n[protocol]\nramp_steps = {}\nmax_steps = {}\n", steps * 10, steps * 10 + 1);
        let Ok(scene) = Scene::from_toml_str(&text, "bench", &[]) else {
            continue;
        };
        let Ok(state) = crate::scene::build::initial_state(&scene) else {
            continue;
        };
        let n = state.len();
        let Ok(mut pile) = solver::Pile::new(&scene, state, false) else {
            continue;
        };
        let g = scene.protocol.g;
        let t0 = Instant::now();
        for s in 1..=steps {
            pile.advance(g * s as f64 / (steps * 10) as f64);
        }
        let wall = t0.elapsed().as_secs_f64();
        let mobile = n - pile.p.first_mobile;
        rows.push(ScalingRow {
            particles: n,
            steps,
            ns_per_atom_step: wall * 1e9 / (steps as f64 * mobile as f64),
            bytes_per_particle: pile.memory_bytes() as f64 / n as f64,
        });
    }
    rows
}
