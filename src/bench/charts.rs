//! The charts of a bench report and its printed summary.

use super::{BenchReport, CollisionRow, PeerRow, StabilityRow};
use crate::report::plot::{BarChart, Chart, Series};
use crate::scene::IntegratorKind;
use std::fmt::Write as _;

/// Charts of a bench report, name → SVG.
pub fn charts(r: &BenchReport) -> Vec<(String, String)> {
    let mut out = Vec::new();
    collision_charts(r, &mut out);
    pareto_chart(r, &mut out);
    stability_chart(r, &mut out);
    peers_chart(r, &mut out);
    scaling_chart(r, &mut out);
    time_to_static_chart(r, &mut out);
    out
}

/// "1 thread" or "N threads", for the tables and the legends.
fn threads(n: usize) -> String {
    if n == 1 {
        "1 thread".into()
    } else {
        format!("{n} threads")
    }
}

/// Time to static against pile size, log-log, one series per engine: measured runs that
/// reached the static state only (sizes not run are in `skipped`, counted in the title).
fn time_to_static_chart(r: &BenchReport, out: &mut Vec<(String, String)>) {
    let not_run = r
        .skipped
        .iter()
        .filter(|s| s.starts_with("time to static"))
        .count();
    let title = format!(
        "Time to static, 30° bumpy piles at g = 0.5 (measured points only; {not_run} engine-size pairs not run, see skipped)"
    );
    let mut ch = Chart::new(&title, "particles", "wall time to static (s)").log(true, true);
    let mut lanes: Vec<&str> = r.time_to_static.iter().map(|t| t.engine.as_str()).collect();
    lanes.dedup();
    for lane in lanes {
        let rows = || r.time_to_static.iter().filter(|t| t.engine == lane);
        let pts = rows()
            .filter(|t| t.converged)
            .map(|t| (t.particles as f64, t.wall_seconds))
            .collect();
        // The legend names the threads (native as `run` by default, a peer on one core).
        let label = format!(
            "{lane} ({})",
            threads(rows().next().map_or(1, |t| t.threads))
        );
        ch = ch.with(Series::new(label, pts));
    }
    out.push(("time_to_static.svg".into(), ch.svg()));
}

/// The head-on collision: each error against force evaluations and against wall time.
fn collision_charts(r: &BenchReport, out: &mut Vec<(String, String)>) {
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
            for kind in IntegratorKind::ALL {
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
}

/// Error against cost of the static stresses, with the Pareto front as a staircase.
fn pareto_chart(r: &BenchReport, out: &mut Vec<(String, String)>) {
    if !r.pareto.is_empty() {
        let scene = &r.pareto[0].scene;
        let mut ch = Chart::new(
            &format!("Static stresses of {scene}: error against cost"),
            "wall time to static (s)",
            "max |Δσ| / max |σ| against a tight reference",
        )
        .log(true, true);
        ch.size = (700, 460);
        for m in IntegratorKind::ALL
            .iter()
            .map(|k| k.name())
            .chain(["static"])
        {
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
}

/// Largest stable steps, theory and measured, as bars.
fn stability_chart(r: &BenchReport, out: &mut Vec<(String, String)>) {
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
}

/// Time per atom-step of each engine relative to native, against pile size.
fn peers_chart(r: &BenchReport, out: &mut Vec<(String, String)>) {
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
            let mut pts: Vec<(f64, f64)> = r
                .peers
                .iter()
                .filter(|p| p.engine == e)
                .map(|p| (p.particles as f64, p.ratio_to_native))
                .collect();
            // By size: the 1001-particle pile of `threads` comes after the 1717 one.
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            ch = ch.with(Series::new(e, pts));
        }
        out.push(("peers.svg".into(), ch.svg()));
    }
}

/// The peers table: medians of paired rounds, their spread, and the headline ratios (each
/// peer against native's AVX2 run on one core; two threads against one, and their bits).
fn peers_text(rows: &[PeerRow], s: &mut String) {
    let _ = writeln!(
        s,
        "peers (ns per mobile atom-step, median of paired runs, wall and CPU; ratio to native's default):"
    );
    for p in rows {
        let _ = writeln!(
            s,
            "  {:<26} {:<24} {:>6} particles {:>9} steps {} runs {:>8.2} s ({:.2}–{:.2}) {:>8.2} ns ×{:<6.2} cpu {:>8.2} s {:>8.2} ns ×{:.2}",
            p.engine,
            p.scene,
            p.particles,
            p.steps,
            p.runs,
            p.wall_seconds,
            p.wall_min,
            p.wall_max,
            p.ns_per_atom_step,
            p.ratio_to_native,
            p.cpu_seconds,
            p.ns_per_atom_step_cpu,
            p.ratio_to_native_cpu
        );
    }
    for p in rows {
        if let (Some(r), false) = (p.ratio_to_avx2, p.engine.starts_with("native")) {
            let _ = writeln!(
                s,
                "  {}: native (avx2, one core) is ×{r:.2} faster per atom-step on {} (paired median of {} runs)",
                p.engine, p.scene, p.runs
            );
        }
        if let Some(same) = p.identical_to_one_thread {
            let _ = writeln!(
                s,
                "  {}: ×{:.2} the speed of one thread on {} (median of {} pairs of runs back to back; {:.2} s against {:.2} s on one; {:.1} % of the steps on two threads), output {}",
                p.engine,
                1.0 / p.ratio_to_native,
                p.scene,
                p.runs,
                p.wall_seconds,
                p.one_thread_seconds.unwrap_or(f64::NAN),
                100.0 * p.steps_on_two_threads.unwrap_or(f64::NAN),
                if same {
                    "bit-identical"
                } else {
                    "DIFFERENT from one thread"
                }
            );
        }
    }
}

/// Cost per atom-step against pile size.
fn scaling_chart(r: &BenchReport, out: &mut Vec<(String, String)>) {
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
}

/// A terminal summary of a bench report.
pub fn summary_text(r: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", r.machine.describe());
    let _ = writeln!(s, "reference scenes: {}", r.reference);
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
        peers_text(&r.peers, &mut s);
    }
    let _ = writeln!(s, "time to static (quasi-static solver against MD):");
    for r in &r.static_speed {
        let _ = writeln!(
            s,
            "  {:<24} {:<8} {:<7} {:<9} {:>8.3} s  static is ×{:.1} faster  {}",
            r.scene,
            r.engine,
            r.method,
            threads(r.threads),
            r.wall_seconds,
            r.speedup_of_static,
            r.note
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
    let lines: Vec<String> = r
        .time_to_static
        .iter()
        .map(|t| {
            let state = if t.converged { "static" } else { "not static" };
            format!(
                "  {:<14} {:<9} L0 = {:>4} {:>7} particles {:>9.3} s {state}",
                t.engine,
                threads(t.threads),
                t.l0,
                t.particles,
                t.wall_seconds
            )
        })
        .collect();
    let _ = writeln!(
        s,
        "time to static against pile size (g = 0.5):\n{}",
        lines.join("\n")
    );
    for k in &r.skipped {
        let _ = writeln!(s, "skipped: {k}");
    }
    s
}
