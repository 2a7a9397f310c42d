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

/// Time to static of one engine at one pile size.
#[derive(Debug, Clone, Serialize)]
pub struct TimeToStaticRow {
    /// "native static", "native md" or a peer's name (MD).
    pub engine: String,
    /// Threads of the run: native runs as `pilestress run` does by default (all cores,
    /// `RunOptions::threads`), a peer as its adapter runs it (one process, one core).
    pub threads: usize,
    pub l0: usize,
    pub particles: usize,
    pub wall_seconds: f64,
    pub converged: bool,
    pub note: String,
}

/// Pile sizes of the time-to-static chart (30° bumpy piles): about 10², 4·10², 1.7·10³,
/// 6.8·10³, 2.7·10⁴ and 1.1·10⁵ particles.
const L0S: [usize; 6] = [25, 50, 100, 200, 400, 800];
/// Gravity of the chart's piles: small enough that the 30° pile does not buckle on the
/// path up to L0 = 200 (at 9.81 it buckles from L0 = 200, at g ≈ 3.7).
const CHART_G: f64 = 0.5;

/// Time to static against pile size for the quasi-static solver, native MD and LAMMPS
/// when it is in `engines` and installed (the other peers are slower MD of the same model,
/// timed per step in `peers`). Each engine goes up in size until a run takes more
/// than `budget` seconds; the larger sizes are not run and are listed in the returned
/// `not_run` (never extrapolated). `--quick`: the two smallest sizes, a 20 s budget.
pub fn time_to_static(quick: bool, engines: &[String]) -> (Vec<TimeToStaticRow>, Vec<String>) {
    let (sizes, budget) = if quick {
        (&L0S[..2], 20.0)
    } else {
        (&L0S[..], 120.0)
    };
    let mut rows = Vec::new();
    let mut not_run = Vec::new();
    let mut lanes: Vec<String> = vec!["native static".into(), "native md".into()];
    lanes.extend(
        crate::engines::all()
            .iter()
            .filter(|e| e.name() == "lammps" && engines.iter().any(|w| w == e.name()))
            .filter(|e| e.version(None).is_some())
            .map(|e| e.name().to_string()),
    );
    for lane in &lanes {
        // Quick: a peer on the smallest pile only.
        let sizes = if quick && !lane.starts_with("native") {
            &sizes[..1]
        } else {
            sizes
        };
        if sizes.len() < L0S.len() {
            let rest: Vec<String> = L0S[sizes.len()..].iter().map(|l| l.to_string()).collect();
            not_run.push(format!(
                "time to static, {lane}, L0 = {}: not run (--quick)",
                rest.join(", ")
            ));
        }
        for (k, &l0) in sizes.iter().enumerate() {
            let Some(row) = time_one(lane, l0, budget) else {
                not_run.push(format!(
                    "time to static, {lane}, L0 = {l0}: the scene could not be built"
                ));
                continue;
            };
            super::progress(format_args!(
                "time to static, {lane}, L0 = {l0} ({} particles): {:.2} s, {}",
                row.particles,
                row.wall_seconds,
                if row.converged {
                    "static"
                } else {
                    "not static"
                }
            ));
            let over = row.wall_seconds > budget || !row.converged;
            // The next size's time on the trend of the last two (a native run has no time
            // limit: an MD run of 10⁵ particles to static would take hours).
            let next = predicted_next(rows.last(), &row, sizes.get(k + 1));
            let (took, particles) = (row.wall_seconds, row.particles);
            rows.push(row);
            let why = if over {
                format!("L0 = {l0} took over the {budget:.0} s budget or did not reach the static state")
            } else if let Some(t) = next.filter(|&t| t > trend_limit(lane) * budget) {
                format!(
                    "on the trend of the last two sizes (L0 = {l0}: {took:.1} s for {particles} particles) it would take ~{t:.0} s, over {} × the {budget:.0} s budget",
                    trend_limit(lane)
                )
            } else {
                continue;
            };
            for &l in &sizes[k + 1..] {
                not_run.push(format!("time to static, {lane}, L0 = {l}: not run ({why})"));
            }
            break;
        }
    }
    (rows, not_run)
}

/// How many budgets a lane's trend may predict for its next size before that size is not
/// started. MD lanes: 4 (their cost is steps × particles, which the trend follows; a peer
/// is stopped at 4 budgets anyway). The static solver: 1, because its Newton iterates and
/// FIRE steps grow with the size too, faster than its last two sizes say (measured: the
/// 30° L0 = 800 pile took 516 s in one bench run where the trend through L0 = 200 and 400
/// said ~67 s), and a native run has no time limit.
fn trend_limit(lane: &str) -> f64 {
    if lane == "native static" {
        1.0
    } else {
        4.0
    }
}

/// The wall time of the next size on the power law through the last two rows of a lane
/// (exponent at least 1: the cost never grows slower than the particle count), None
/// without two rows. Only decides what is not run; the chart plots measurements only.
fn predicted_next(
    prev: Option<&TimeToStaticRow>,
    last: &TimeToStaticRow,
    next_l0: Option<&usize>,
) -> Option<f64> {
    let (prev, &next_l0) = (prev?, next_l0?);
    if prev.engine != last.engine || prev.wall_seconds <= 0.0 || last.wall_seconds <= 0.0 {
        return None;
    }
    let ratio = last.particles as f64 / prev.particles as f64;
    let p = ((last.wall_seconds / prev.wall_seconds).ln() / ratio.ln()).max(1.0);
    // The pile's particle count grows as L0²: the next size's ratio from the base lengths.
    let next_ratio = (next_l0 as f64 / last.l0 as f64).powi(2);
    Some(last.wall_seconds * next_ratio.powf(p))
}

/// One timed run of `lane` on the 30° bumpy pile of base length `l0` at `CHART_G`.
fn time_one(lane: &str, l0: usize, budget: f64) -> Option<TimeToStaticRow> {
    let method = if lane == "native static" {
        "static"
    } else {
        "md"
    };
    let text = format!(
        "[pile]\nslope = 30\nl0 = {l0}\nbase = \"bumpy\"\n[protocol]\ng = {CHART_G}\nmethod = \"{method}\"\n"
    );
    let scene = Scene::from_toml_str(&text, "bench", &[]).ok()?;
    let particles = crate::scene::build::initial_state(&scene).ok()?.len();
    let native = lane.starts_with("native");
    // Native on all cores, as `pilestress run` by default, so the time is the one a user
    // waits (on one thread the 30° L0 = 400 pile took 15.8 s against 10.3 s on two,
    // farm-bench medians of 4 pairs in a slow hour).
    let threads = if native {
        crate::jobs::default_workers()
    } else {
        1
    };
    let t0 = Instant::now();
    let outcome = if native {
        let opts = crate::run::RunOptions {
            threads,
            ..Default::default()
        };
        crate::run::run(&scene, &opts)
    } else {
        let engine = crate::engines::all()
            .into_iter()
            .find(|e| e.name() == lane)?;
        let opts = crate::engines::PeerOptions {
            // A peer past four budgets is stopped: its point is then not plotted.
            time_limit: std::time::Duration::from_secs_f64(4.0 * budget),
            ..Default::default()
        };
        engine.run(&engine.adapt(&scene), &opts)
    };
    let wall_seconds = t0.elapsed().as_secs_f64();
    let (converged, note) = match &outcome {
        Ok(r) => (r.summary.converged, r.summary.converged_by.clone()),
        Err(e) => (false, e.to_string()),
    };
    Some(TimeToStaticRow {
        engine: lane.into(),
        threads,
        l0,
        particles,
        wall_seconds,
        converged,
        note,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(l0: usize, particles: usize, wall_seconds: f64) -> TimeToStaticRow {
        TimeToStaticRow {
            engine: "native static".into(),
            threads: 1,
            l0,
            particles,
            wall_seconds,
            converged: true,
            note: String::new(),
        }
    }

    #[test]
    fn the_next_size_follows_the_power_law_of_the_last_two() {
        // t ∝ N² from 1 s to 16 s over four times the particles: the next doubling of L0
        // (four times the particles again) predicts 16 · 4² = 256 s.
        let (a, b) = (row(200, 6767, 1.0), row(400, 4 * 6767, 16.0));
        let t = predicted_next(Some(&a), &b, Some(&800)).unwrap();
        approx::assert_relative_eq!(t, 256.0, max_relative = 1e-12);
        // A cost growing slower than N (start-up dominated) is taken as linear: 4 · 2 s.
        let (a, b) = (row(25, 100, 1.9), row(50, 400, 2.0));
        let t = predicted_next(Some(&a), &b, Some(&100)).unwrap();
        approx::assert_relative_eq!(t, 8.0, max_relative = 1e-12);
        // No previous row, or no next size: no prediction.
        assert!(predicted_next(None, &b, Some(&100)).is_none());
        assert!(predicted_next(Some(&a), &b, None).is_none());
    }
}
