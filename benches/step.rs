//! Micro-benchmarks of the hot paths, so that regressions show: the force loop, the
//! neighbour rebuild and one full step, on the settled 30° bumpy pile L1 = 97 (1717
//! particles) and the 60° pile L1 = 20.

use criterion::{criterion_group, criterion_main, Criterion};
use pilestress::force::ForceField;
use pilestress::scene::Scene;
use pilestress::solver::Pile;

fn pile(l0: usize, slope: u32) -> Pile {
    let text = format!(
        "[pile]\nslope = {slope}\nl0 = {l0}\nbase = \"bumpy\"\n[protocol]\nramp_steps = 2000\n"
    );
    let scene = Scene::from_toml_str(&text, "bench", &[]).expect("bench scene");
    let state = pilestress::scene::build::initial_state(&scene).expect("bench pile");
    let mut p = Pile::new(&scene, state, false).expect("bench pile");
    // Settle into contact so the loops see a loaded network.
    for s in 1..=3000u64 {
        p.advance(9.81 * (s.min(2000) as f64) / 2000.0);
    }
    p
}

fn benches(c: &mut Criterion) {
    for (name, l0, slope) in [("bumpy30_L1_97", 100, 30), ("bumpy60_L1_20", 21, 60)] {
        let mut p = pile(l0, slope);
        c.bench_function(&format!("force_loop/{name}"), |b| {
            b.iter(|| p.field.compute_forces(&mut p.p));
        });
        c.bench_function(&format!("neighbor_rebuild/{name}"), |b| {
            b.iter(|| p.field.neighbors.build(&p.p));
        });
        c.bench_function(&format!("step/{name}"), |b| {
            b.iter(|| p.advance(9.81));
        });
    }
}

criterion_group!(step, benches);
criterion_main!(step);
