//! Native against the installed peers: time per atom-step on identical scenes, and time
//! to static of the quasi-static solver against MD.

use super::machine::cpu_clocks;
use crate::engines::{self, PeerOptions};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct PeerRow {
    pub engine: String,
    pub scene: String,
    pub particles: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    /// CPU time of the run (native: this process, both threads of a two-thread run; peers:
    /// the child processes), less sensitive than wall time to other jobs on a shared machine.
    pub cpu_seconds: f64,
    /// Per mobile particle and step, from the wall time (includes start-up and I/O).
    pub ns_per_atom_step: f64,
    pub ns_per_atom_step_cpu: f64,
    /// Wall time per atom-step over native's (the default instruction set).
    pub ratio_to_native: f64,
    pub ratio_to_native_cpu: f64,
    pub note: String,
}

/// Time to static of the quasi-static solver against MD (native and peers), one run each.
#[derive(Debug, Clone, Serialize)]
pub struct StaticSpeedRow {
    pub scene: String,
    pub engine: String,
    pub method: String,
    pub wall_seconds: f64,
    pub speedup_of_static: f64,
    pub note: String,
}

/// Wall and CPU time per atom-step of native and the installed peers on identical scenes,
/// in one run on this machine. Native runs once per instruction set of its pair kernel (the
/// default, the fastest, first) on one thread, so the table also shows what SIMD buys, then
/// with the default set on two threads (on a machine with two cores or more).
pub fn peers(
    scenes: &[(String, Scene)],
    engines_wanted: &[String],
    skipped: &mut Vec<String>,
) -> Vec<PeerRow> {
    let mut rows = Vec::new();
    let default_isa = crate::force::Isa::detect();
    let mut isas = vec![default_isa];
    isas.extend(
        crate::force::Isa::available()
            .into_iter()
            .rev()
            .filter(|i| *i != default_isa),
    );
    for (name, scene) in scenes {
        let mut native = (f64::NAN, f64::NAN);
        let mut push = |engine: String, r: &crate::io::ResultSet, wall: f64, cpu: f64| {
            let atom_steps = r.summary.steps.max(1) as f64 * r.summary.n_mobile.max(1) as f64;
            let (ns, ns_cpu) = (wall * 1e9 / atom_steps, cpu * 1e9 / atom_steps);
            if native.0.is_nan() {
                native = (ns, ns_cpu);
            }
            rows.push(PeerRow {
                engine,
                scene: name.clone(),
                particles: r.summary.n_particles,
                steps: r.summary.steps,
                wall_seconds: wall,
                cpu_seconds: cpu,
                ns_per_atom_step: ns,
                ns_per_atom_step_cpu: ns_cpu,
                ratio_to_native: ns / native.0,
                ratio_to_native_cpu: ns_cpu / native.1,
                note: if r.summary.converged {
                    "static".into()
                } else {
                    "not converged".into()
                },
            });
        };
        // One thread per instruction set, then the default set on every core (at most the
        // two the step uses): the one-core ratio and the threads' speed-up in one table.
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut runs: Vec<(crate::force::Isa, usize)> = isas.iter().map(|&i| (i, 1)).collect();
        if cores > 1 {
            runs.push((default_isa, cores.min(2)));
        }
        for (isa, threads) in runs {
            let opts = RunOptions {
                isa: Some(isa),
                threads,
                ..Default::default()
            };
            let label = match threads {
                1 => format!("native ({})", isa.name()),
                t => format!("native ({}, {t} threads)", isa.name()),
            };
            let (t0, c0) = (Instant::now(), cpu_clocks().0);
            match solver::run(scene, &opts) {
                Ok(r) => push(label, &r, t0.elapsed().as_secs_f64(), cpu_clocks().0 - c0),
                Err(err) => skipped.push(format!("{label} on {name}: {err}")),
            }
        }
        for e in engines::all() {
            if e.name() == "native" || !engines_wanted.iter().any(|w| w == e.name()) {
                continue;
            }
            if e.version(None).is_none() {
                skipped.push(format!("{}: not installed", e.name()));
                continue;
            }
            // As the engine must run it (e.g. YADE integrates with leapfrog).
            let sc = e.adapt(scene);
            let (t0, c0) = (Instant::now(), cpu_clocks().1);
            match e.run(&sc, &PeerOptions::default()) {
                Ok(r) => push(
                    e.name().to_string(),
                    &r,
                    t0.elapsed().as_secs_f64(),
                    cpu_clocks().1 - c0,
                ),
                Err(err) => skipped.push(format!(
                    "{} on {name}: {}",
                    e.name(),
                    err.to_string().lines().next().unwrap_or_default()
                )),
            }
        }
    }
    rows
}

/// Time to static: native quasi-static, native MD and the installed MD peers, in one run.
/// MD runs already timed by `peers` on the same scene are reused, not repeated (a YADE run
/// of the 1717-particle pile takes ~10 minutes).
pub fn static_speed(
    name: &str,
    scene: &Scene,
    timed: &[PeerRow],
    engines_wanted: &[String],
    skipped: &mut Vec<String>,
) -> Vec<StaticSpeedRow> {
    let mut rows = Vec::new();
    let mut st = scene.clone();
    st.protocol.method = crate::scene::Method::Static;
    let t0 = Instant::now();
    let res = solver::run(&st, &RunOptions::default());
    let t_static = t0.elapsed().as_secs_f64();
    let note = match &res {
        Ok(r) if r.summary.converged => "static".to_string(),
        Ok(r) => r.summary.converged_by.clone(),
        Err(e) => e.to_string(),
    };
    rows.push(StaticSpeedRow {
        scene: name.into(),
        engine: "native".into(),
        method: "static".into(),
        wall_seconds: t_static,
        speedup_of_static: 1.0,
        note,
    });
    for e in engines::all() {
        if e.name() != "native" && !engines_wanted.iter().any(|w| w == e.name()) {
            continue;
        }
        if e.version(None).is_none() || e.supports(scene).is_err() {
            continue;
        }
        // Native's first row in `peers` is its default instruction set, as run here.
        let label = if e.name() == "native" {
            format!("native ({})", crate::force::Isa::detect().name())
        } else {
            e.name().to_string()
        };
        if let Some(p) = timed.iter().find(|p| p.scene == name && p.engine == label) {
            rows.push(StaticSpeedRow {
                scene: name.into(),
                engine: e.name().into(),
                method: "md".into(),
                wall_seconds: p.wall_seconds,
                speedup_of_static: p.wall_seconds / t_static,
                note: format!("{} steps (the run timed in peers)", p.steps),
            });
            continue;
        }
        let sc = e.adapt(scene);
        let t = Instant::now();
        match e.run(&sc, &PeerOptions::default()) {
            Ok(r) => {
                let w = t.elapsed().as_secs_f64();
                rows.push(StaticSpeedRow {
                    scene: name.into(),
                    engine: e.name().into(),
                    method: "md".into(),
                    wall_seconds: w,
                    speedup_of_static: w / t_static,
                    note: format!("{} steps", r.summary.steps),
                });
            }
            Err(err) => skipped.push(format!(
                "{} on {name} (time to static): {}",
                e.name(),
                err.to_string().lines().next().unwrap_or_default()
            )),
        }
    }
    rows
}
