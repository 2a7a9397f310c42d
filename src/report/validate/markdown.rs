//! The report as Markdown (report.md).

use super::{PairResult, Validation};
use crate::compare::Verdict;
use std::fmt::Write as _;

pub(super) fn verdict_cell(p: &PairResult) -> String {
    if p.verdict == Verdict::Agree.label() {
        format!("agree ({:.1e})", p.max_stress_rel)
    } else if p.verdict == Verdict::AgreeOnInvariantsOnly.label() {
        "invariants only: agree (state not unique)".into()
    } else if p.verdict == Verdict::ModelDifference.label() {
        format!(
            "MODEL DIFFERENCE ({:.1e} of the largest stress): {}",
            p.deviation,
            model_names(p)
        )
    } else {
        format!("DISAGREE: {}", p.failed.join(", "))
    }
}

/// The names of a pair's model differences ("liggghts: lever arm, …").
pub(super) fn model_names(p: &PairResult) -> String {
    p.model_differences
        .iter()
        .map(|d| d.split(" — ").next().unwrap_or_default())
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn markdown(v: &Validation, claims: Option<&str>) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# pilestress validation report\n");
    let _ = writeln!(
        m,
        "**Result: {}**\n",
        if v.passed {
            "PASSED — every well-posed comparison agrees"
        } else {
            "FAILED — see the disagreements below"
        }
    );
    let _ = writeln!(m, "## Engines\n\n| engine | version |\n|---|---|");
    for (e, ver) in &v.engines {
        let _ = writeln!(m, "| {e} | {ver} |");
    }
    for s in &v.skipped {
        let _ = writeln!(m, "\n- skipped {s}");
    }
    if v.scenes
        .iter()
        .flat_map(|s| &s.pairs)
        .any(|p| p.protocol != "static state")
    {
        let _ = writeln!(m, "\nProtocols: each comparison names its own. At a *fixed step* both runs stop at the same step {} steps after the gravity ramp and every particle is compared there (positions, net forces, stresses, contacts; tolerance set `fixed-step`): the state there is a function of the protocol, so it is held to identical-protocol tolerances even where the static state is not unique. The pinned results and the analytic checks compare *static states*.", super::FIXED_STEPS_AFTER_RAMP);
    }
    let _ = writeln!(m, "\n## Summary matrix\n\n| scene | particles | well-posed | comparisons |\n|---|---|---|---|");
    for s in &v.scenes {
        let cells: Vec<String> = s
            .pairs
            .iter()
            .map(|p| format!("{} vs {} ({}): {}", p.a, p.b, p.protocol, verdict_cell(p)))
            .collect();
        let wp = match s.well_posed {
            Some(true) => "yes".to_string(),
            Some(false) => "no".to_string(),
            None => "?".to_string(),
        };
        let mut row = cells.join("<br>");
        if let Some(e) = &s.error {
            row.push_str(&format!(
                "<br>ERROR: {}",
                e.lines().next().unwrap_or_default()
            ));
        }
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} |",
            s.scene,
            s.particles,
            wp,
            if row.is_empty() {
                "native only".into()
            } else {
                row
            }
        );
    }
    well_posedness(&mut m, v);
    model_differences(&mut m, v);
    let _ = writeln!(m, "\n## Analytic checks of the native solver\n\n| check | value | expected | tolerance | result |\n|---|---|---|---|---|");
    for a in &v.analytic {
        let _ = writeln!(
            m,
            "| {} | {:.6e} | {:.6e} | {:.1e} | {} |",
            a.name,
            a.value,
            a.expected,
            a.tolerance,
            if a.passed { "pass" } else { "FAIL" }
        );
    }
    engine_runs(&mut m, v);
    let _ = writeln!(m, "\n## Stability limits (largest stable ω·dt)\n\nUndamped: measured as the largest ω·dt at which the oscillator's amplitude does not grow over 10⁶ steps; theory: spectral radius ρ ≤ 1 of the scheme's step map; the 20 000-step measurement (energy below 1e8 × its start) misses growth slower than ρ = 1 + 4.6e-4.\n\n| integrator | undamped (10⁶ steps) | theory | ρ − 1 there | 20 000 steps | ρ − 1 there | damped (ζ) | pile | enforced by `run` |\n|---|---|---|---|---|---|---|---|---|");
    for s in &v.stability {
        let _ = writeln!(
            m,
            "| {} | {:.6} | {:.6} | {:.1e} | {:.4} | {:.1e} | {:.4} ({:.2}) | {:.4} | {:.4} |",
            s.integrator,
            s.undamped,
            s.undamped_theory,
            s.radius_at_undamped - 1.0,
            s.undamped_20k,
            s.radius_at_undamped_20k - 1.0,
            s.damped,
            s.zeta,
            s.pile,
            s.enforced
        );
    }
    let _ = writeln!(m, "\n## Speed against accuracy (head-on collision, two mobile discs)\n\n| integrator | dt/t_c | force evaluations | abs(Δε/ε) | abs(Δt_c/t_c) |\n|---|---|---|---|---|");
    for c in v.accuracy.iter().filter(|c| c.partner == "mobile") {
        let _ = writeln!(
            m,
            "| {} | {:.2e} | {:.0} | {:.2e} | {:.2e} |",
            c.integrator, c.dt_over_tc, c.force_evaluations, c.eps_rel_error, c.tc_rel_error
        );
    }
    let _ = writeln!(
        m,
        "\nThe full sweep, the pile accuracy and the peers: `pilestress bench --out DIR`."
    );
    match claims {
        Some(c) => {
            let _ = writeln!(m, "\n## Paper claims\n\n```\n{c}\n```");
        }
        None => {
            let _ = writeln!(m, "\n## Paper claims\n\nNot included: run `pilestress figures --out DIR` and pass `--claims DIR/claims.csv`.");
        }
    }
    let _ = writeln!(m, "\n## Environment\n\n- date (UTC): {}\n- pilestress {} (commit {})\n- machine: {}\n- scene parameters: every scene file of `reference/scenes/` with its defaults is in each result's `scene.toml`; the scenes run here are listed above.", v.date, v.version, v.commit, v.machine);
    m
}

/// Every run: engine, live or pinned, integrator, protocol, how it stopped, steps, time.
fn engine_runs(m: &mut String, v: &Validation) {
    let _ = writeln!(m, "\n## Engine runs\n\n| scene | engine | source | integrator | protocol | status | steps | wall s |\n|---|---|---|---|---|---|---|---|");
    for s in &v.scenes {
        for r in &s.runs {
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {} | {:.2} |",
                s.scene,
                r.engine,
                r.source,
                r.integrator,
                r.protocol,
                r.status,
                r.steps,
                r.wall_seconds
            );
        }
    }
}

/// The pairs whose engines run different models (`compare::models`): the deviation, the
/// verdict with its band, and every named difference with its reason.
fn model_differences(m: &mut String, v: &Validation) {
    let pairs: Vec<(&str, &PairResult)> = v
        .scenes
        .iter()
        .flat_map(|s| s.pairs.iter().map(move |p| (s.scene.as_str(), p)))
        .filter(|(_, p)| !p.model_differences.is_empty())
        .collect();
    if pairs.is_empty() {
        return;
    }
    let _ = writeln!(m, "\n## Model differences\n\nWhere a peer cannot run pilestress's model exactly (README \"Tangential models\", \"The Hertz law\"), the difference is named with its reason. A dashpot-only difference (Hertz) is compared at rest as usual; a different tangential model changes the state itself, so the comparison judges the invariants and holds the per-particle deviation to the band measured for that scene and pair (verdict MODEL DIFFERENCE, not a failure; outside its band, DISAGREE).\n\n| scene | pair | protocol | deviation / largest stress | verdict | differences |\n|---|---|---|---|---|---|");
    for (scene, p) in pairs {
        let _ = writeln!(
            m,
            "| {scene} | {} vs {} | {} | {:.2e} | {} — {} | {} |",
            p.a,
            p.b,
            p.protocol,
            p.deviation,
            p.verdict,
            p.reason,
            p.model_differences.join("<br>")
        );
    }
}

/// Every scene's well-posedness and why (declared, or the jitter reruns with their numbers).
fn well_posedness(m: &mut String, v: &Validation) {
    let _ = writeln!(m, "\n## Well-posedness\n");
    for s in &v.scenes {
        let wp = match s.well_posed {
            Some(true) => "yes",
            Some(false) => "no",
            None => "?",
        };
        let _ = writeln!(m, "- {}: {wp} — {}", s.scene, s.well_posed_reason);
    }
}
