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
    /// Timed runs of this engine on this scene (see `ROUNDS`).
    pub runs: usize,
    /// Median over the runs.
    pub wall_seconds: f64,
    pub wall_min: f64,
    pub wall_max: f64,
    /// CPU time of the run (native: this process, both threads of a two-thread run; peers:
    /// the child processes), less sensitive than wall time to other jobs on a shared machine.
    pub cpu_seconds: f64,
    /// Per mobile particle and step, from the median wall time (includes start-up and I/O).
    pub ns_per_atom_step: f64,
    pub ns_per_atom_step_cpu: f64,
    /// Median over the rounds of this run's wall time over native's (default instruction
    /// set, one thread) in the same round: paired, so that a slow phase of the machine
    /// touches both sides of a ratio.
    pub ratio_to_native: f64,
    pub ratio_to_native_cpu: f64,
    /// The same paired median against native's AVX2 run on one thread (the common case: the
    /// default on an AVX2-only CPU), when this CPU has AVX2.
    pub ratio_to_avx2: Option<f64>,
    /// A native run on more than one thread: were its particles, contacts and stresses
    /// bit-identical to the one-thread run of the default instruction set?
    pub identical_to_one_thread: Option<bool>,
    /// A native run on more than one thread: the median wall time of the one-thread runs
    /// it was paired with (`threads`; not the one-thread row's of the peers' table, timed in
    /// other minutes).
    pub one_thread_seconds: Option<f64>,
    /// A native run asked for two threads: the median over its runs of the share of the
    /// steps that ran on two (the rest on one, where the pace found one faster; 0 for a
    /// pile that stays serial).
    pub steps_on_two_threads: Option<f64>,
    pub note: String,
}

/// Time to static of the quasi-static solver against MD (native and peers), one run each.
#[derive(Debug, Clone, Serialize)]
pub struct StaticSpeedRow {
    pub scene: String,
    pub engine: String,
    pub method: String,
    /// Threads of the run (the static run as `pilestress run` by default, all cores; the MD
    /// runs are the one-thread runs of `peers`).
    pub threads: usize,
    pub wall_seconds: f64,
    pub speedup_of_static: f64,
    pub note: String,
}

/// Rounds of timed runs: each round runs every engine once, in the same order, so the
/// ratios pair runs that were close in time. Single runs of LAMMPS on this kind of machine
/// differed by 20 % (98 and 121 ns per atom-step), more than the gains being measured.
const ROUNDS: usize = 3;

/// Rounds of the two-thread comparison (`threads`): its pairs are a one-thread and a
/// two-thread run back to back, a few seconds each, and on this kind of 2-core machine the
/// ratio of a pair spread ×1.34–×2.07 within one bench run (the 1717-particle pile, three
/// rounds, the speed of the machine changing ×2 within minutes): the median of seven
/// halves the spread of the median of three.
pub const THREAD_ROUNDS: usize = 7;

/// An engine whose first run took longer than this runs once (a YADE run of the
/// 1717-particle pile takes ~10 minutes; its spread does not decide any ratio quoted).
const REPEAT_BELOW_SECONDS: f64 = 100.0;

/// One engine as `peers` times it.
enum Lane {
    Native {
        isa: crate::force::Isa,
        threads: usize,
    },
    Peer(Box<dyn crate::engines::Engine>),
}

/// The timed runs of one lane.
struct Timed {
    label: String,
    lane: Lane,
    walls: Vec<f64>,
    cpus: Vec<f64>,
    /// The first run's result (bits, steps, sizes).
    first: Option<crate::io::ResultSet>,
    /// Of each run asked for two threads, the share of its steps that ran on two (the
    /// pace chose the faster way as it ran).
    on_two: Vec<f64>,
    failed: bool,
}

/// Wall and CPU time per atom-step of native and the installed peers on identical scenes,
/// in one run on this machine, as medians of `ROUNDS` paired rounds. Native runs with the
/// default (fastest) instruction set of its pair kernel on one thread, then once per other
/// instruction set, so the table also shows what SIMD buys; two threads are timed apart
/// (`threads`).
pub fn peers(
    scenes: &[(String, Scene)],
    engines_wanted: &[String],
    skipped: &mut Vec<String>,
) -> Vec<PeerRow> {
    time_lanes(scenes, skipped, ROUNDS, |skipped| {
        lanes(engines_wanted, skipped)
    })
}

/// Native on the default instruction set on one thread and on two (on a machine with two
/// cores or more; checked bit for bit against one thread), nothing else, in `rounds` pairs
/// of runs back to back, each ratio a pair's: the peers' runs would only add minutes
/// between the two runs of a pair.
pub fn threads(
    scenes: &[(String, Scene)],
    skipped: &mut Vec<String>,
    rounds: usize,
) -> Vec<PeerRow> {
    let isa = crate::force::Isa::detect();
    let cores = crate::jobs::default_workers();
    time_lanes(scenes, skipped, rounds, |_| {
        let mut lanes = vec![timed(Lane::Native { isa, threads: 1 })];
        if cores > 1 {
            lanes.push(timed(Lane::Native {
                isa,
                threads: cores.min(2),
            }));
        }
        lanes
    })
}

/// The paired rounds of `lanes` on each scene, and their table rows.
fn time_lanes(
    scenes: &[(String, Scene)],
    skipped: &mut Vec<String>,
    rounds: usize,
    lanes: impl Fn(&mut Vec<String>) -> Vec<Timed>,
) -> Vec<PeerRow> {
    let mut rows = Vec::new();
    for (name, scene) in scenes {
        let mut lanes = lanes(skipped);
        for round in 0..rounds {
            // Every other round in the reverse order, so that no lane is always the first
            // (or the last) of its round: a drift of the machine's speed within a round then
            // tilts the pairs one way and the other, not every pair the same way.
            let order: Vec<usize> = if round % 2 == 0 {
                (0..lanes.len()).collect()
            } else {
                (0..lanes.len()).rev().collect()
            };
            for k in order {
                let t = &mut lanes[k];
                let once = t.walls.first().is_some_and(|&w| w > REPEAT_BELOW_SECONDS);
                if t.failed || (round > 0 && once) {
                    continue;
                }
                run_lane(t, name, scene, skipped);
                match t.walls.last() {
                    Some(w) if !t.failed => super::progress(format_args!(
                        "peers, {name}, {}, round {}/{rounds}: {w:.2} s",
                        t.label,
                        round + 1
                    )),
                    _ => super::progress(format_args!("peers, {name}, {}: failed", t.label)),
                }
            }
        }
        rows.extend(rows_of(name, &lanes));
    }
    rows
}

/// Native on the default instruction set, once per other set, then each wanted peer that is
/// installed.
fn lanes(engines_wanted: &[String], skipped: &mut Vec<String>) -> Vec<Timed> {
    let default_isa = crate::force::Isa::detect();
    let mut isas = vec![default_isa];
    isas.extend(
        crate::force::Isa::available()
            .into_iter()
            .rev()
            .filter(|i| *i != default_isa),
    );
    let mut lanes: Vec<Lane> = isas
        .iter()
        .map(|&isa| Lane::Native { isa, threads: 1 })
        .collect();
    for e in engines::all() {
        if e.name() == "native" || !engines_wanted.iter().any(|w| w == e.name()) {
            continue;
        }
        if e.version(None).is_none() {
            skipped.push(format!("{}: not installed", e.name()));
            continue;
        }
        lanes.push(Lane::Peer(e));
    }
    lanes.into_iter().map(timed).collect()
}

/// A lane not yet run, named for the table.
fn timed(lane: Lane) -> Timed {
    Timed {
        label: match &lane {
            Lane::Native { isa, threads: 1 } => format!("native ({})", isa.name()),
            Lane::Native { isa, threads } => format!("native ({}, {threads} threads)", isa.name()),
            Lane::Peer(e) => e.name().to_string(),
        },
        lane,
        walls: Vec::new(),
        cpus: Vec::new(),
        first: None,
        on_two: Vec::new(),
        failed: false,
    }
}

/// One timed run of a lane; a failure is listed in `skipped` and ends the lane.
fn run_lane(t: &mut Timed, name: &str, scene: &Scene, skipped: &mut Vec<String>) {
    let (t0, c0) = (Instant::now(), cpu_clocks());
    let res = match &t.lane {
        Lane::Native { isa, threads } => {
            let opts = RunOptions {
                isa: Some(*isa),
                threads: *threads,
                ..Default::default()
            };
            solver::run(scene, &opts)
        }
        // As the engine must run it (e.g. YADE integrates with leapfrog).
        Lane::Peer(e) => e.run(&e.adapt(scene), &PeerOptions::default()),
    };
    let wall = t0.elapsed().as_secs_f64();
    let c1 = cpu_clocks();
    let cpu = match t.lane {
        Lane::Native { .. } => c1.0 - c0.0,
        Lane::Peer(_) => c1.1 - c0.1,
    };
    match res {
        Ok(r) => {
            t.walls.push(wall);
            let [one, two] = r.threads;
            if one + two > 0 {
                t.on_two.push(two as f64 / (one + two) as f64);
            }
            t.cpus.push(cpu);
            if t.first.is_none() {
                t.first = Some(r);
            }
        }
        Err(err) => {
            t.failed = true;
            skipped.push(format!(
                "{} on {name}: {}",
                t.label,
                err.to_string().lines().next().unwrap_or_default()
            ));
        }
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let k = s.len() / 2;
    if s.len() % 2 == 1 {
        s[k]
    } else {
        0.5 * (s[k - 1] + s[k])
    }
}

/// The same output bytes: every file `run` writes (`ResultSet::files`, the project's own
/// definition of the output) except summary.json, which holds the wall time.
fn same_bits(a: &crate::io::ResultSet, b: &crate::io::ResultSet) -> bool {
    let bytes = |r: &crate::io::ResultSet| {
        r.files().ok().map(|f| {
            f.into_iter()
                .filter(|(n, _)| *n != "summary.json")
                .collect::<Vec<_>>()
        })
    };
    let (fa, fb) = (bytes(a), bytes(b));
    a.summary.steps == b.summary.steps && fa.is_some() && fa == fb
}

/// The table rows of one scene's lanes; ratios pair each run with native's of its round.
fn rows_of(name: &str, lanes: &[Timed]) -> Vec<PeerRow> {
    let Some(base) = lanes.first().filter(|b| !b.walls.is_empty()) else {
        return Vec::new();
    };
    let paired = |mine: &[f64], theirs: &[f64]| -> f64 {
        let r: Vec<f64> = mine.iter().zip(theirs).map(|(m, n)| m / n).collect();
        median(&r)
    };
    let avx2 = lanes.iter().find(|t| {
        matches!(
            t.lane,
            Lane::Native {
                isa: crate::force::Isa::Avx2,
                threads: 1
            }
        ) && !t.walls.is_empty()
    });
    lanes
        .iter()
        .filter_map(|t| {
            let r = t.first.as_ref()?;
            let atom_steps = r.summary.steps.max(1) as f64 * r.summary.n_mobile.max(1) as f64;
            let (wall, cpu) = (median(&t.walls), median(&t.cpus));
            let identical = match (&t.lane, &base.first) {
                (Lane::Native { threads, .. }, Some(b)) if *threads > 1 => Some(same_bits(r, b)),
                _ => None,
            };
            Some(PeerRow {
                engine: t.label.clone(),
                scene: name.to_string(),
                particles: r.summary.n_particles,
                steps: r.summary.steps,
                runs: t.walls.len(),
                wall_seconds: wall,
                wall_min: t.walls.iter().copied().fold(f64::INFINITY, f64::min),
                wall_max: t.walls.iter().copied().fold(0.0, f64::max),
                cpu_seconds: cpu,
                ns_per_atom_step: wall * 1e9 / atom_steps,
                ns_per_atom_step_cpu: cpu * 1e9 / atom_steps,
                ratio_to_native: paired(&t.walls, &base.walls),
                ratio_to_native_cpu: paired(&t.cpus, &base.cpus),
                ratio_to_avx2: avx2.map(|a| paired(&t.walls, &a.walls)),
                identical_to_one_thread: identical,
                one_thread_seconds: identical.map(|_| median(&base.walls)),
                steps_on_two_threads: (!t.on_two.is_empty()).then(|| median(&t.on_two)),
                note: if r.summary.converged {
                    "static".into()
                } else {
                    "not converged".into()
                },
            })
        })
        .collect()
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
    let threads = crate::jobs::default_workers();
    let opts = RunOptions {
        threads,
        ..Default::default()
    };
    let t0 = Instant::now();
    let res = solver::run(&st, &opts);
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
        threads,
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
                threads: 1,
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
                    threads: 1,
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
