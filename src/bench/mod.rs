//! `pilestress bench`: what each integrator and time step costs and buys, where each breaks,
//! how the native solver compares with the peers, and how its cost scales.
//!
//! Every table is a CSV beside an SVG chart in the output directory; `bench.json` collects
//! the headline numbers. Timings are measurements of this machine, never test verdicts.
//!
//! The rooms: `machine` (what the timings depend on), `accuracy` (collisions and a pile
//! over dt), `pareto` (error against cost), `stability` (largest stable steps), `peers`
//! (time per atom-step and time to static against the peers), `scaling` (cost against
//! pile size), `charts` (the SVGs and the printed summary).

mod accuracy;
mod charts;
mod machine;
mod pareto;
mod peers;
mod scaling;
mod stability;

pub use accuracy::{collisions, pile_accuracy, CollisionRow, OrderRow, PileAccuracyRow};
pub use charts::{charts, summary_text};
pub use machine::Machine;
pub use pareto::{cheapest_for, pareto, ParetoRow};
pub use peers::{peers, static_speed, threads, PeerRow, StaticSpeedRow};
pub use scaling::{scaling, time_to_static, ScalingRow, TimeToStaticRow};
pub use stability::{stability, StabilityRow};

use crate::error::Result;
use crate::io::{write_dir_atomic, Kind, Out};
use crate::reference;
use crate::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub quick: bool,
    /// Directory of reference scenes (for the pile measurements).
    pub scenes: PathBuf,
    /// Peers to time besides native; missing ones are reported as skipped.
    pub engines: Vec<String>,
    /// Write into a directory that is not a pilestress bench directory (`--force`).
    pub force: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Where the reference scenes were read from: the directory, or the copy embedded in
    /// the binary when it does not exist here.
    pub reference: String,
    /// The machine the numbers were measured on: timings of different CPUs are never one
    /// series.
    pub machine: Machine,
    pub collisions: Vec<CollisionRow>,
    pub orders: Vec<OrderRow>,
    pub pile_accuracy: Vec<PileAccuracyRow>,
    /// Error of the static stresses against wall time over dt and static tolerance.
    pub pareto: Vec<ParetoRow>,
    /// The cheapest point with error ≤ 1e-6 (method, dt/limit, tolerance, wall seconds).
    pub cheapest_1e6: Option<String>,
    pub stability: Vec<StabilityRow>,
    pub peers: Vec<PeerRow>,
    pub scaling: Vec<ScalingRow>,
    pub static_speed: Vec<StaticSpeedRow>,
    /// Time to static against pile size (quasi-static solver, native MD, peers).
    pub time_to_static: Vec<TimeToStaticRow>,
    pub skipped: Vec<String>,
}

/// A copy of `scene` changed by `f`.
pub(crate) fn with(scene: &Scene, f: impl FnOnce(&mut Scene)) -> Scene {
    let mut s = scene.clone();
    f(&mut s);
    s
}

/// The largest |σ| component of any particle of `r`: the scale of a stress error.
pub(crate) fn stress_scale(r: &crate::io::ResultSet) -> f64 {
    r.stress
        .iter()
        .map(|s| s.sxx.abs().max(s.szz.abs()).max(s.sxz.abs()))
        .fold(0.0, f64::max)
}

/// Largest per-particle stress difference (any component) over `scale`.
pub(crate) fn stress_error(a: &crate::io::ResultSet, b: &crate::io::ResultSet, scale: f64) -> f64 {
    if a.stress.len() != b.stress.len() {
        return f64::NAN;
    }
    a.stress
        .iter()
        .zip(&b.stress)
        .map(|(a, b)| {
            (a.sxx - b.sxx)
                .abs()
                .max((a.szz - b.szz).abs())
                .max((a.sxz - b.sxz).abs())
        })
        .fold(0.0, f64::max)
        / scale
}

fn csv_of<T: Serialize>(rows: &[T]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        let _ = w.serialize(r);
    }
    w.into_inner().unwrap_or_default()
}

/// One line of progress on stderr: a full bench runs for tens of minutes (21 on a 2-core
/// machine with LAMMPS), and without these it said nothing until its table.
pub(crate) fn progress(what: std::fmt::Arguments) {
    eprintln!("bench: {what}");
}

/// Run everything and write DIR.
pub fn run(opts: &BenchOptions, out: &Path) -> Result<BenchReport> {
    let out = &Out::new(out, Kind::Bench, opts.force);
    // Refuse a location that cannot take the result before the runs, not after.
    out.check()?;
    crate::engines::check_names(&opts.engines, "bench --engines")?;
    let load = |name: &str| reference::load_scene(&opts.scenes.join(format!("{name}.toml")), &[]);
    let small = load("fig1b_bumpy30_L1_20")?;
    progress(format_args!("collisions and integrator order"));
    let (collisions, orders) = collisions(opts.quick);
    progress(format_args!("stability limits"));
    let stability = stability(&small, opts.quick);
    progress(format_args!("pile accuracy against dt"));
    let pile_accuracy = pile_accuracy(&small, opts.quick);
    progress(format_args!("speed against accuracy (Pareto)"));
    // The speed–accuracy study: the well-posed 60° pile at small g (quick: L1 = 8).
    let pareto_name = "bumpy60_L1_20_smallg";
    let pareto_scene = reference::load_scene(
        &opts.scenes.join(format!("{pareto_name}.toml")),
        &if opts.quick {
            vec!["pile.l0=9".to_string()]
        } else {
            vec![]
        },
    )?;
    let pareto = pareto(
        if opts.quick {
            "bumpy60_L1_8_smallg"
        } else {
            pareto_name
        },
        &pareto_scene,
        opts.quick,
    );
    let cheapest_1e6 = cheapest_for(&pareto, 1e-6);
    let mut skipped = Vec::new();
    let mut peer_scenes = vec![(
        "fig1a_bumpy60_L1_20".to_string(),
        load("fig1a_bumpy60_L1_20")?,
    )];
    if !opts.quick {
        peer_scenes.push((
            "fig1b_bumpy30_L1_97".to_string(),
            load("fig1b_bumpy30_L1_97")?,
        ));
    }
    let mut peers = peers(&peer_scenes, &opts.engines, &mut skipped);
    // Two threads against one on the peers' scenes and, in a full run, at the smallest size
    // they are asked to pay off at (1001 particles).
    progress(format_args!("two threads against one"));
    let mut thread_scenes = peer_scenes.clone();
    if !opts.quick {
        let scene = reference::load_scene(
            &opts.scenes.join("fig1b_bumpy30_L1_97.toml"),
            &["pile.l0=76".to_string()],
        )?;
        thread_scenes.push(("bumpy30_L0_76".to_string(), scene));
    }
    let rounds = if opts.quick { 3 } else { peers::THREAD_ROUNDS };
    for row in threads(&thread_scenes, &mut skipped, rounds) {
        // A scene of the peers' table has its one-thread row there already: the two-thread
        // row goes under it (its ratio is to the one-thread run of its own pair).
        let two = row.identical_to_one_thread.is_some();
        match peers.iter().position(|r| r.scene == row.scene) {
            Some(_) if !two => {}
            Some(k) => peers.insert(k + 1, row),
            None => peers.push(row),
        }
    }
    progress(format_args!("cost per atom-step against pile size"));
    let scaling = scaling(opts.quick);
    let (time_to_static, not_run) = time_to_static(opts.quick, &opts.engines);
    skipped.extend(not_run);
    let speed_scene = if opts.quick {
        "fig1b_bumpy30_L1_20"
    } else {
        "fig1b_bumpy30_L1_97"
    };
    progress(format_args!("time to static on {speed_scene}"));
    let static_speed = static_speed(
        speed_scene,
        &load(speed_scene)?,
        &peers,
        &opts.engines,
        &mut skipped,
    );
    let report = BenchReport {
        reference: reference::describe(&opts.scenes),
        machine: Machine::this(),
        collisions,
        orders,
        pile_accuracy,
        pareto,
        cheapest_1e6,
        stability,
        peers,
        scaling,
        static_speed,
        time_to_static,
        skipped,
    };
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("accuracy_collision.csv".into(), csv_of(&report.collisions)),
        ("observed_order.csv".into(), csv_of(&report.orders)),
        ("accuracy_pile.csv".into(), csv_of(&report.pile_accuracy)),
        ("accuracy_pareto.csv".into(), csv_of(&report.pareto)),
        ("stability.csv".into(), csv_of(&report.stability)),
        ("peers.csv".into(), csv_of(&report.peers)),
        ("scaling.csv".into(), csv_of(&report.scaling)),
        ("static_speed.csv".into(), csv_of(&report.static_speed)),
        ("time_to_static.csv".into(), csv_of(&report.time_to_static)),
        (
            "bench.json".into(),
            serde_json::to_vec_pretty(&report).unwrap_or_default(),
        ),
    ];
    for (name, svg) in charts(&report) {
        files.push((name, svg.into_bytes()));
    }
    let refs: Vec<(&str, &[u8])> = files
        .iter()
        .map(|(n, b)| (n.as_str(), b.as_slice()))
        .collect();
    write_dir_atomic(out, &refs)?;
    Ok(report)
}
