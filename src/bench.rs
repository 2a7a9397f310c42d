//! `pilestress bench`: what each integrator and time step costs and buys, where each breaks,
//! how the native solver compares with the peers, and how its cost scales.
//!
//! Every table is a CSV beside an SVG chart in the output directory; `bench.json` collects
//! the headline numbers. Timings are measurements of this machine, never test verdicts.

use crate::analytic::{closed_form, simulate, Collision};
use crate::engines::{self, PeerOptions};
use crate::error::{Error, Result};
use crate::integrate::{self, oscillator};
use crate::io::{write_dir_atomic, Kind, Out};
use crate::model::ContactLaw;
use crate::report::plot::{BarChart, Chart, Series};
use crate::scene::build::contact_law;
use crate::scene::{IntegratorKind, Scene};
use crate::solver::{self, RunOptions};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

const KINDS: [IntegratorKind; 3] = [
    IntegratorKind::Gear5,
    IntegratorKind::Verlet,
    IntegratorKind::Leapfrog,
];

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
pub struct CollisionRow {
    pub integrator: String,
    pub partner: String,
    pub dt_over_tc: f64,
    pub dt: f64,
    pub eps_rel_error: f64,
    pub tc_rel_error: f64,
    pub ymax_rel_error: f64,
    pub force_evaluations: f64,
    pub wall_seconds: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct OrderRow {
    pub integrator: String,
    pub measure: String,
    /// Slope of log(error) against log(dt) over the sweep: the observed order.
    pub observed_order: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PileAccuracyRow {
    pub integrator: String,
    pub dt: f64,
    pub dt_over_tc: f64,
    pub converged: bool,
    /// Largest |Δσ| of a particle over the largest |σ| of the reference state.
    pub stress_error: f64,
    pub steps: u64,
    pub force_evaluations: u64,
    pub wall_seconds: f64,
    pub note: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct StabilityRow {
    pub integrator: String,
    /// Measured largest ω0·dt at which the undamped oscillator does not grow over 10⁶ steps
    /// (`oscillator::stable_limit_long`): the limit for a pile relaxed for ~10⁶ steps.
    pub undamped: f64,
    /// Theory: largest ω0·dt with spectral radius ≤ 1 of the scheme's step map (2 for
    /// Störmer's schemes; Gear's 6×6 map by bisection).
    pub undamped_theory: f64,
    /// Spectral radius of the step map at `undamped` (1 at or below the theory limit).
    pub radius_at_undamped: f64,
    /// The short measurement (energy below 1e8 × its start for 20 000 steps): blind to
    /// growth slower than 4.6e-4 per step.
    pub undamped_20k: f64,
    /// Spectral radius at `undamped_20k`: 1e4^(1/20 000) = 1 + 4.6e-4 where the growth is
    /// what stops the short run.
    pub radius_at_undamped_20k: f64,
    /// Measured on the damped oscillator of the pile's stiffest mode (damping ratio zeta).
    pub damped: f64,
    pub zeta: f64,
    /// Measured largest stable dt on a pile, in units of 1/ω_max.
    pub pile: f64,
    /// The limit `pilestress run` enforces, in units of 1/ω_max.
    pub enforced: f64,
}

/// One point of the speed–accuracy study: a method (integrator and dt, or the quasi-static
/// solver) run to the static state at one tolerance (`static.residual`, `.ke_over_pe` and
/// `.stress_change` all set to it), its static stresses against a tight reference.
#[derive(Debug, Clone, Serialize)]
pub struct ParetoRow {
    pub scene: String,
    /// "verlet", "leapfrog", "gear5" (MD) or "static" (quasi-static solver).
    pub method: String,
    /// Time step (s); NaN for the static solver.
    pub dt: f64,
    /// dt over the limit `run` enforces for this integrator (NaN for static).
    pub dt_over_limit: f64,
    pub tolerance: f64,
    pub converged: bool,
    /// Largest per-particle |Δσ| (any component) over max |σ| of the reference.
    pub stress_error: f64,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub steps: u64,
    /// No other point is both faster (wall) and at least as accurate.
    pub pareto: bool,
    pub note: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct PeerRow {
    pub engine: String,
    pub scene: String,
    pub particles: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    /// CPU time of the run (native: this thread; peers: the child processes), less
    /// sensitive than wall time to other jobs on a shared machine.
    pub cpu_seconds: f64,
    /// Per mobile particle and step, from the wall time (includes start-up and I/O).
    pub ns_per_atom_step: f64,
    pub ns_per_atom_step_cpu: f64,
    /// Wall time per atom-step over native's (the default instruction set).
    pub ratio_to_native: f64,
    pub ratio_to_native_cpu: f64,
    pub note: String,
}

/// CPU seconds used so far by this thread, and by the waited-for child processes.
fn cpu_clocks() -> (f64, f64) {
    // SAFETY: plain libc calls writing into the structs passed.
    unsafe {
        let mut ts: libc::timespec = std::mem::zeroed();
        libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts);
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru);
        let tv = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
        (
            ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64,
            tv(ru.ru_utime) + tv(ru.ru_stime),
        )
    }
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

#[derive(Debug, Clone, Serialize)]
pub struct ScalingRow {
    pub particles: usize,
    pub steps: u64,
    pub ns_per_atom_step: f64,
    pub bytes_per_particle: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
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
    pub skipped: Vec<String>,
}

/// What a timing depends on: the CPU model, its cores, the instruction sets it has and
/// the one the pair kernel uses by default.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub cpu_model: String,
    pub cores: usize,
    /// Instruction sets of the pair kernel this CPU can run, slowest first.
    pub isa_available: Vec<String>,
    /// The set `run` uses unless `--isa` says otherwise (the fastest available).
    pub isa_default: String,
}

impl Machine {
    pub fn this() -> Machine {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into());
        Machine {
            cpu_model,
            cores: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            isa_available: crate::force::Isa::available()
                .iter()
                .map(|i| i.name().to_string())
                .collect(),
            isa_default: crate::force::Isa::detect().name().to_string(),
        }
    }

    /// One line for the printed table.
    pub fn describe(&self) -> String {
        format!(
            "machine: {}, {} cores; pair-kernel instruction sets {} (default {})",
            self.cpu_model,
            self.cores,
            self.isa_available.join(", "),
            self.isa_default
        )
    }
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

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

fn log_sweep(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1).max(1) as f64))
        .collect()
}

/// Least-squares slope of log y against log x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    num / den
}

/// Collision accuracy against the closed forms over dt = t_c/10 … t_c/2000.
pub fn collisions(quick: bool) -> (Vec<CollisionRow>, Vec<OrderRow>) {
    let mat = crate::scene::Material::default();
    let law = ContactLaw::linear(mat.k(), mat.mu(), false);
    let v0 = 0.1;
    let divs = log_sweep(10.0, 2000.0, if quick { 5 } else { 12 });
    let mut rows = Vec::new();
    let mut orders = Vec::new();
    for kind in KINDS {
        for fixed in [false, true] {
            let m_ij = if fixed { mat.mass } else { 0.5 * mat.mass };
            let cf: Collision = closed_form(mat.k(), mat.mu(), m_ij, v0);
            let mut e_pts = Vec::new();
            for &div in &divs {
                let dt = cf.t_c / div;
                let reps = (20_000.0 / div).ceil() as usize;
                let t0 = Instant::now();
                let mut c = simulate(kind, dt, law, mat.mass, mat.d0, v0, fixed);
                for _ in 1..reps {
                    c = simulate(kind, dt, law, mat.mass, mat.d0, v0, fixed);
                }
                let wall = t0.elapsed().as_secs_f64() / reps as f64;
                let row = CollisionRow {
                    integrator: kind.name().into(),
                    partner: if fixed {
                        "immobile".into()
                    } else {
                        "mobile".into()
                    },
                    dt_over_tc: 1.0 / div,
                    dt,
                    eps_rel_error: rel(c.eps, cf.eps),
                    tc_rel_error: rel(c.t_c, cf.t_c),
                    ymax_rel_error: rel(c.max_overlap, cf.max_overlap),
                    force_evaluations: (c.t_c / dt).round(),
                    wall_seconds: wall,
                };
                e_pts.push((dt, row.eps_rel_error));
                rows.push(row);
            }
            if !fixed {
                orders.push(OrderRow {
                    integrator: kind.name().into(),
                    measure: "eps".into(),
                    observed_order: slope(&e_pts),
                });
                let y_pts: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.integrator == kind.name() && r.partner == "mobile")
                    .map(|r| (r.dt, r.ymax_rel_error))
                    .collect();
                orders.push(OrderRow {
                    integrator: kind.name().into(),
                    measure: "y_max".into(),
                    observed_order: slope(&y_pts),
                });
            }
        }
    }
    (rows, orders)
}

/// Stability limits: oscillators by bisection, and a pile by bisection on dt.
pub fn stability(scene: &Scene, quick: bool) -> Vec<StabilityRow> {
    let mat = &scene.material;
    let (w, zeta) = contact_law(mat).stiffest_mode(mat.mass);
    KINDS
        .iter()
        .map(|&kind| {
            let undamped = oscillator::stable_limit_long(kind, 0.0, 1_000_000);
            let undamped_20k = oscillator::stable_limit(kind, 0.0);
            let damped = oscillator::stable_limit(kind, zeta);
            let (enforced, _) = integrate::dt_limit(kind, &contact_law(mat), mat.mass);
            let pile = pile_limit(scene, kind, if quick { 2000 } else { 20_000 }) * w;
            StabilityRow {
                integrator: kind.name().into(),
                undamped,
                undamped_theory: integrate::theoretical_limit(kind).unwrap_or(f64::NAN),
                radius_at_undamped: integrate::spectral_radius(kind, undamped),
                undamped_20k,
                radius_at_undamped_20k: integrate::spectral_radius(kind, undamped_20k),
                damped,
                zeta,
                pile,
                enforced: enforced * w,
            }
        })
        .collect()
}

/// Largest dt at which the pile runs `steps` steps without blowing up (bisection, 2 %).
fn pile_limit(scene: &Scene, kind: IntegratorKind, steps: u64) -> f64 {
    let (w, _) = contact_law(&scene.material).stiffest_mode(scene.material.mass);
    let stable = |dt: f64| {
        let s = with(scene, |s| {
            s.protocol.integrator = kind;
            s.protocol.dt = dt;
            s.protocol.ramp_steps = (steps / 2).max(1);
            s.protocol.max_steps = steps;
        });
        let opts = RunOptions {
            allow_unstable: true,
            ..Default::default()
        };
        !matches!(solver::run(&s, &opts), Err(Error::BlowUp { .. }))
    };
    let (mut lo, mut hi) = (0.05 / w, 4.0 / w);
    if !stable(lo) {
        return 0.0;
    }
    while (hi - lo) / lo > 0.02 {
        let mid = (lo * hi).sqrt();
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

fn with(scene: &Scene, f: impl FnOnce(&mut Scene)) -> Scene {
    let mut s = scene.clone();
    f(&mut s);
    s
}

/// Static stresses of a pile over the dt sweep against a converged reference (gear5 at
/// the smallest dt). The gravity ramp keeps its duration in seconds.
pub fn pile_accuracy(scene: &Scene, quick: bool) -> Vec<PileAccuracyRow> {
    let t_c = closed_form(
        scene.material.k(),
        scene.material.mu(),
        0.5 * scene.material.mass,
        1.0,
    )
    .t_c;
    let ramp_time = scene.protocol.ramp_steps as f64 * scene.protocol.dt;
    let divs = if quick {
        vec![20.0, 100.0, 300.0]
    } else {
        log_sweep(10.0, 2000.0, 8)
    };
    let run = |kind: IntegratorKind, div: f64| {
        let dt = t_c / div;
        let s = with(scene, |s| {
            s.protocol.integrator = kind;
            s.protocol.dt = dt;
            s.protocol.ramp_steps = (ramp_time / dt).round() as u64;
            s.protocol.max_steps = (s.protocol.max_steps as f64 * (1e-5 / dt).max(1.0)) as u64;
            s.stop.check_every = ((1e-2 / dt).round() as u64).max(1);
        });
        let t0 = Instant::now();
        let r = solver::run(&s, &RunOptions::default());
        (dt, r, t0.elapsed().as_secs_f64())
    };
    let ref_div = *divs.last().unwrap_or(&300.0) * 2.0;
    let (_, reference, _) = run(IntegratorKind::Gear5, ref_div);
    let Ok(reference) = reference else {
        return Vec::new();
    };
    let scale = reference
        .stress
        .iter()
        .map(|s| s.sxx.abs().max(s.szz.abs()).max(s.sxz.abs()))
        .fold(0.0, f64::max);
    let mut rows = Vec::new();
    for kind in KINDS {
        for &div in &divs {
            let (dt, r, wall) = run(kind, div);
            let row = match r {
                Ok(r) => {
                    let err = stress_error(&r, &reference, scale);
                    PileAccuracyRow {
                        integrator: kind.name().into(),
                        dt,
                        dt_over_tc: 1.0 / div,
                        converged: r.summary.converged,
                        stress_error: err,
                        steps: r.summary.steps,
                        force_evaluations: r.summary.force_evaluations,
                        wall_seconds: wall,
                        note: String::new(),
                    }
                }
                Err(e) => PileAccuracyRow {
                    integrator: kind.name().into(),
                    dt,
                    dt_over_tc: 1.0 / div,
                    converged: false,
                    stress_error: f64::NAN,
                    steps: 0,
                    force_evaluations: 0,
                    wall_seconds: wall,
                    note: e.to_string().lines().next().unwrap_or_default().to_string(),
                },
            };
            rows.push(row);
        }
    }
    rows
}

/// Largest per-particle stress difference (any component) over `scale`.
fn stress_error(a: &crate::io::ResultSet, b: &crate::io::ResultSet, scale: f64) -> f64 {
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

/// The trade a user makes: error of the static stresses against wall time, over dt (as a
/// fraction of the limit `run` enforces, toward it) and the static tolerance (the three
/// criteria `static.residual`, `.ke_over_pe`, `.stress_change` set together, loose to
/// tight), for each integrator and for the quasi-static solver. The reference is the
/// quasi-static solver at residual 1e-12 (it stops at the rounding floor of the f64
/// positions) and stress change 1e-10. The gravity ramp keeps its duration in
/// seconds; the criteria are checked every 10 ms of simulated time.
pub fn pareto(name: &str, scene: &Scene, quick: bool) -> Vec<ParetoRow> {
    let mat = &scene.material;
    let ramp_time = scene.protocol.ramp_steps as f64 * scene.protocol.dt;
    let tols: &[f64] = if quick {
        &[1e-3, 1e-6, 1e-9]
    } else {
        &[1e-3, 1e-5, 1e-7, 1e-9]
    };
    let fracs: &[f64] = if quick {
        &[0.9, 0.3]
    } else {
        &[0.9, 0.6, 0.3, 0.1]
    };
    let tight = |s: &mut Scene, tol: f64| {
        s.stop.residual = tol;
        s.stop.ke_over_pe = tol;
        s.stop.stress_change = tol;
    };
    // Best of up to three runs while they take under 0.3 s together: the cheap points are
    // the ones other jobs on a shared machine distort most.
    let timed = |s: &Scene| {
        let (mut best, mut best_cpu, mut spent) = (f64::INFINITY, f64::INFINITY, 0.0);
        let mut out = None;
        for _ in 0..3 {
            let (t0, c0) = (Instant::now(), cpu_clocks().0);
            let r = solver::run(s, &RunOptions::default());
            let (w, c) = (t0.elapsed().as_secs_f64(), cpu_clocks().0 - c0);
            best = best.min(w);
            best_cpu = best_cpu.min(c);
            spent += w;
            let failed = r.is_err();
            out = Some(r);
            if failed || spent > 0.3 {
                break;
            }
        }
        let r = out.unwrap_or_else(|| solver::run(s, &RunOptions::default()));
        (r, best, best_cpu)
    };
    // Residual 1e-12 ends at the rounding floor of the positions (accepted, ~5e-9 m g at
    // small g); the last Newton steps still move the stresses by ~1e-10, so the stress
    // change is asked to 1e-10: errors below ~1e-10 are the reference's own.
    let reference = with(scene, |s| {
        s.protocol.method = crate::scene::Method::Static;
        tight(s, 1e-12);
        s.stop.stress_change = 1e-10;
    });
    let Ok(reference) = timed(&reference).0 else {
        return Vec::new();
    };
    let scale = reference
        .stress
        .iter()
        .map(|s| s.sxx.abs().max(s.szz.abs()).max(s.sxz.abs()))
        .fold(0.0, f64::max);
    let mut rows = Vec::new();
    let mut push = |method: &str,
                    dt: f64,
                    frac: f64,
                    tol: f64,
                    (r, wall, cpu): (Result<crate::io::ResultSet>, f64, f64)| {
        let (converged, err, steps, note) = match r {
            Ok(r) => (
                r.summary.converged,
                stress_error(&r, &reference, scale),
                r.summary.steps,
                if r.summary.converged {
                    String::new()
                } else {
                    r.summary.converged_by.clone()
                },
            ),
            Err(e) => (
                false,
                f64::NAN,
                0,
                e.to_string().lines().next().unwrap_or_default().to_string(),
            ),
        };
        rows.push(ParetoRow {
            scene: name.into(),
            method: method.into(),
            dt,
            dt_over_limit: frac,
            tolerance: tol,
            converged,
            stress_error: err,
            wall_seconds: wall,
            cpu_seconds: cpu,
            steps,
            pareto: false,
            note,
        });
    };
    for kind in [
        IntegratorKind::Verlet,
        IntegratorKind::Leapfrog,
        IntegratorKind::Gear5,
    ] {
        let (limit, _) = integrate::dt_limit(kind, &contact_law(mat), mat.mass);
        for &frac in fracs {
            for &tol in tols {
                let dt = frac * limit;
                let s = with(scene, |s| {
                    s.protocol.integrator = kind;
                    s.protocol.dt = dt;
                    s.protocol.ramp_steps = ((ramp_time / dt).round() as u64).max(1);
                    s.protocol.max_steps =
                        (s.protocol.max_steps as f64 * (1e-5 / dt).max(1.0)) as u64;
                    s.stop.check_every = ((1e-2 / dt).round() as u64).max(1);
                    tight(s, tol);
                });
                push(kind.name(), dt, frac, tol, timed(&s));
            }
        }
    }
    for &tol in tols {
        let s = with(scene, |s| {
            s.protocol.method = crate::scene::Method::Static;
            tight(s, tol);
        });
        push("static", f64::NAN, f64::NAN, tol, timed(&s));
    }
    mark_pareto(&mut rows);
    rows
}

/// Mark the converged points that no other converged point beats on both wall time and
/// error (the Pareto front).
fn mark_pareto(rows: &mut [ParetoRow]) {
    let pts: Vec<Option<(f64, f64)>> = rows
        .iter()
        .map(|r| {
            (r.converged && r.stress_error.is_finite()).then_some((r.wall_seconds, r.stress_error))
        })
        .collect();
    for (k, r) in rows.iter_mut().enumerate() {
        r.pareto = match pts[k] {
            None => false,
            Some((w, e)) => !pts.iter().enumerate().any(|(j, p)| {
                j != k && p.is_some_and(|(wj, ej)| wj <= w && ej <= e && (wj < w || ej < e))
            }),
        };
    }
}

/// The cheapest converged point with error ≤ `target`, in words.
pub fn cheapest_for(rows: &[ParetoRow], target: f64) -> Option<String> {
    rows.iter()
        .filter(|r| r.converged && r.stress_error <= target)
        .min_by(|a, b| a.wall_seconds.total_cmp(&b.wall_seconds))
        .map(|r| {
            let how = if r.method == "static" {
                "quasi-static solver".to_string()
            } else {
                format!("{} at dt = {:.2} × its limit", r.method, r.dt_over_limit)
            };
            format!(
                "{how}, tolerance {:.0e}: error {:.1e} in {:.3} s wall",
                r.tolerance, r.stress_error, r.wall_seconds
            )
        })
}

/// Wall and CPU time per atom-step of native and the installed peers on identical scenes,
/// in one run on this machine. Native runs once per instruction set of its pair kernel (the
/// default, the fastest, first), so the table also shows what SIMD buys.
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
        for &isa in &isas {
            let opts = RunOptions {
                isa: Some(isa),
                ..Default::default()
            };
            let (t0, c0) = (Instant::now(), cpu_clocks().0);
            match solver::run(scene, &opts) {
                Ok(r) => push(
                    format!("native ({})", isa.name()),
                    &r,
                    t0.elapsed().as_secs_f64(),
                    cpu_clocks().0 - c0,
                ),
                Err(err) => skipped.push(format!("native ({}) on {name}: {err}", isa.name())),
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
            let mut sc = scene.clone();
            if e.name() == "yade" {
                sc.protocol.integrator = IntegratorKind::Leapfrog;
            }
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

fn csv_of<T: Serialize>(rows: &[T]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        let _ = w.serialize(r);
    }
    w.into_inner().unwrap_or_default()
}

/// Charts of a bench report, name → SVG.
pub fn charts(r: &BenchReport) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (measure, label, pick) in [
        (
            "eps",
            "|Δε/ε|",
            (|c: &CollisionRow| c.eps_rel_error) as fn(&CollisionRow) -> f64,
        ),
        ("tc", "|Δt_c/t_c|", |c: &CollisionRow| c.tc_rel_error),
        ("ymax", "|Δy_max/y_max|", |c: &CollisionRow| {
            c.ymax_rel_error
        }),
    ] {
        for (xname, xlabel, xpick) in [
            (
                "evals",
                "force evaluations per contact",
                (|c: &CollisionRow| c.force_evaluations) as fn(&CollisionRow) -> f64,
            ),
            ("wall", "wall time per collision (s)", |c: &CollisionRow| {
                c.wall_seconds
            }),
        ] {
            let mut ch = Chart::new(
                &format!("Head-on collision, two mobile discs: {label}"),
                xlabel,
                label,
            )
            .log(true, true);
            for kind in KINDS {
                let pts = r
                    .collisions
                    .iter()
                    .filter(|c| c.integrator == kind.name() && c.partner == "mobile")
                    .map(|c| (xpick(c), pick(c)))
                    .collect();
                // Wall times are noisy: joining them in dt order draws a zigzag.
                ch = ch.with(if xname == "wall" {
                    Series::scatter(kind.name(), pts)
                } else {
                    Series::new(kind.name(), pts)
                });
            }
            out.push((
                format!("accuracy_collision_{measure}_vs_{xname}.svg"),
                ch.svg(),
            ));
        }
    }
    if !r.pareto.is_empty() {
        let scene = &r.pareto[0].scene;
        let mut ch = Chart::new(
            &format!("Static stresses of {scene}: error against cost"),
            "wall time to static (s)",
            "max |Δσ| / max |σ| against a tight reference",
        )
        .log(true, true);
        ch.size = (700, 460);
        for m in ["verlet", "leapfrog", "gear5", "static"] {
            let pts = r
                .pareto
                .iter()
                .filter(|p| p.method == m && p.converged)
                .map(|p| (p.wall_seconds, p.stress_error.max(1e-16)))
                .collect();
            let label = if m == "static" {
                "quasi-static solver".to_string()
            } else {
                format!("{m} (MD)")
            };
            ch = ch.with(Series::scatter(label, pts));
        }
        let mut front: Vec<(f64, f64)> = r
            .pareto
            .iter()
            .filter(|p| p.pareto)
            .map(|p| (p.wall_seconds, p.stress_error.max(1e-16)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        // A staircase: each front point holds until the next, cheaper-to-better one.
        let mut stairs = Vec::new();
        for (k, p) in front.iter().enumerate() {
            if k > 0 {
                stairs.push((p.0, front[k - 1].1));
            }
            stairs.push(*p);
        }
        // Carried to the right edge: everything to the right of the front is dominated.
        if let (Some(last), Some(w)) = (
            front.last(),
            r.pareto
                .iter()
                .filter(|p| p.converged)
                .map(|p| p.wall_seconds)
                .reduce(f64::max),
        ) {
            if w > last.0 {
                stairs.push((w, last.1));
            }
        }
        ch = ch.with(Series {
            markers: false,
            color: Some((0, 0, 0)),
            ..Series::new("Pareto front", stairs)
        });
        out.push(("accuracy_pile_pareto.svg".into(), ch.svg()));
    }
    let integrators: Vec<String> = r.stability.iter().map(|s| s.integrator.clone()).collect();
    let col = |pick: fn(&StabilityRow) -> f64| r.stability.iter().map(pick).collect::<Vec<_>>();
    let ch = BarChart {
        title: "Largest stable step ω·dt (ω: the undamped or the stiffest pile mode)".into(),
        x_label: "integrator".into(),
        y_label: "ω·dt".into(),
        log_y: false,
        categories: integrators,
        groups: vec![
            (
                "theory, undamped (spectral radius ≤ 1)".into(),
                col(|s| s.undamped_theory),
            ),
            ("measured, undamped (10⁶ steps)".into(), col(|s| s.undamped)),
            (
                "measured, damped (ζ of the stiffest mode)".into(),
                col(|s| s.damped),
            ),
            ("measured, pile".into(), col(|s| s.pile)),
        ],
        size: (640, 420),
        value_labels: true,
    };
    out.push(("stability.svg".into(), ch.svg()));
    if !r.peers.is_empty() {
        // x: the scene's particle count, so the two piles (231 and 1717) sit where they are.
        let mut ch = Chart::new(
            "Wall time per atom-step relative to native (default instruction set)",
            "particles in the pile",
            "ratio to native",
        )
        .log(true, true);
        // Distinct names in first-seen order (rows are grouped by scene, so engines repeat).
        let distinct = |names: Vec<String>| {
            let mut v: Vec<String> = Vec::new();
            for n in names {
                if !v.contains(&n) {
                    v.push(n);
                }
            }
            v
        };
        let engines = distinct(r.peers.iter().map(|p| p.engine.clone()).collect());
        for e in engines {
            let pts = r
                .peers
                .iter()
                .filter(|p| p.engine == e)
                .map(|p| (p.particles as f64, p.ratio_to_native))
                .collect();
            ch = ch.with(Series::new(e, pts));
        }
        out.push(("peers.svg".into(), ch.svg()));
    }
    let ch = Chart::new(
        "Cost per atom-step against pile size",
        "particles",
        "ns per atom-step",
    )
    .log(true, false)
    .with(Series::new(
        "native",
        r.scaling
            .iter()
            .map(|s| (s.particles as f64, s.ns_per_atom_step))
            .collect(),
    ));
    out.push(("scaling.svg".into(), ch.svg()));
    out
}

/// Run everything and write DIR.
pub fn run(opts: &BenchOptions, out: &Path) -> Result<BenchReport> {
    let out = &Out::new(out, Kind::Bench, opts.force);
    // Refuse a location that cannot take the result before the runs, not after.
    out.check()?;
    crate::engines::check_names(&opts.engines, "bench --engines")?;
    let load = |name: &str| Scene::load(&opts.scenes.join(format!("{name}.toml")), &[]);
    let small = load("fig1b_bumpy30_L1_20")?;
    let (collisions, orders) = collisions(opts.quick);
    let stability = stability(&small, opts.quick);
    let pile_accuracy = pile_accuracy(&small, opts.quick);
    // The speed–accuracy study: the well-posed 60° pile at small g (quick: L1 = 8).
    let pareto_name = "bumpy60_L1_20_smallg";
    let pareto_scene = Scene::load(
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
    let peers = peers(&peer_scenes, &opts.engines, &mut skipped);
    let scaling = scaling(opts.quick);
    let speed_scene = if opts.quick {
        "fig1b_bumpy30_L1_20"
    } else {
        "fig1b_bumpy30_L1_97"
    };
    let static_speed = static_speed(
        speed_scene,
        &load(speed_scene)?,
        &peers,
        &opts.engines,
        &mut skipped,
    );
    let report = BenchReport {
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

/// A terminal summary of a bench report.
pub fn summary_text(r: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", r.machine.describe());
    let _ = writeln!(s, "stability (largest stable ω·dt; undamped measured over 10⁶ steps, ρ = spectral radius of the step map there; the 20 000-step measurement beside it):");
    let _ = writeln!(
        s,
        "  {:<9} {:>9} {:>9} {:>12} {:>9} {:>12} {:>14} {:>8} {:>9}",
        "scheme",
        "undamped",
        "theory",
        "ρ − 1",
        "20k steps",
        "ρ − 1",
        "damped(ζ)",
        "pile",
        "enforced"
    );
    for st in &r.stability {
        let _ = writeln!(
            s,
            "  {:<9} {:>9.6} {:>9.6} {:>12.2e} {:>9.4} {:>12.2e} {:>8.4}({:.2}) {:>8.4} {:>9.4}",
            st.integrator,
            st.undamped,
            st.undamped_theory,
            st.radius_at_undamped - 1.0,
            st.undamped_20k,
            st.radius_at_undamped_20k - 1.0,
            st.damped,
            st.zeta,
            st.pile,
            st.enforced
        );
    }
    if let Some(c) = &r.cheapest_1e6 {
        let _ = writeln!(s, "cheapest to static stresses within 1e-6: {c}");
    }
    let _ = writeln!(s, "observed order (slope of error against dt):");
    for o in &r.orders {
        let _ = writeln!(
            s,
            "  {:<9} {:<6} {:>6.2}",
            o.integrator, o.measure, o.observed_order
        );
    }
    if !r.peers.is_empty() {
        let _ = writeln!(
            s,
            "peers (ns per mobile atom-step, wall and CPU; ratio to native's default):"
        );
        for p in &r.peers {
            let _ = writeln!(
                s,
                "  {:<16} {:<24} {:>6} particles {:>9} steps {:>8.2} s {:>8.2} ns ×{:<6.2} cpu {:>8.2} s {:>8.2} ns ×{:.2}",
                p.engine,
                p.scene,
                p.particles,
                p.steps,
                p.wall_seconds,
                p.ns_per_atom_step,
                p.ratio_to_native,
                p.cpu_seconds,
                p.ns_per_atom_step_cpu,
                p.ratio_to_native_cpu
            );
        }
    }
    let _ = writeln!(s, "time to static (quasi-static solver against MD):");
    for r in &r.static_speed {
        let _ = writeln!(
            s,
            "  {:<24} {:<8} {:<7} {:>8.3} s  static is ×{:.1} faster  {}",
            r.scene, r.engine, r.method, r.wall_seconds, r.speedup_of_static, r.note
        );
    }
    let _ = writeln!(s, "scaling:");
    for sc in &r.scaling {
        let _ = writeln!(
            s,
            "  {:>6} particles {:>8.2} ns/atom-step {:>7.0} bytes/particle",
            sc.particles, sc.ns_per_atom_step, sc.bytes_per_particle
        );
    }
    for k in &r.skipped {
        let _ = writeln!(s, "skipped: {k}");
    }
    s
}
