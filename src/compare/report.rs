//! The comparison as a table for a terminal: units in every header, thresholds stated,
//! worst particles and contacts named.

use super::{Comparison, Mode};
use std::fmt::Write;

fn g(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.3e}")
    }
}

/// Render `c` as plain text.
pub fn render(c: &Comparison) -> String {
    let mut o = String::new();
    header(&mut o, c);
    model_differences(&mut o, c);
    well_posedness(&mut o, c);
    invariants(&mut o, c);
    stress(&mut o, c);
    rows(&mut o, c);
    network(&mut o, c);
    checks(&mut o, c);
    o
}

/// The two sides, units, tolerance set and mode.
fn header(o: &mut String, c: &Comparison) {
    let _ = writeln!(
        o,
        "pilestress compare — scene {} ({} particles)",
        c.scene, c.n_particles
    );
    for s in [&c.a, &c.b] {
        let _ = writeln!(
            o,
            "  {} = {}: {} ({}), {}, dt = {:e} s, {} steps, {}",
            s.label,
            s.source,
            s.engine,
            s.engine_version,
            s.integrator,
            s.dt,
            s.steps,
            if s.converged { "static" } else { "NOT STATIC" }
        );
    }
    let _ = writeln!(
        o,
        "  units: stress in m0 g/d0 = {:.4e} N/m, force in m0 g = {:.4e} N (m0 = {:e} kg, g = {} m/s², d0 = {:e} m); V, H, Q = sigma l/(m g)",
        c.stress_unit, c.force_unit, c.m0, c.g, c.d0
    );
    let _ = writeln!(
        o,
        "  tolerance set: {} — {}",
        c.tolerance.name, c.tolerance.description
    );
    if c.tolerance_requested != c.tolerance.name {
        let _ = writeln!(
            o,
            "    ({} was asked for; a state that is not unique is judged by the invariants-only set)",
            c.tolerance_requested
        );
    }
    match &c.mode {
        Mode::Full => {
            let _ = writeln!(o, "  mode: per particle and per contact");
        }
        Mode::InvariantsOnly { reason } => {
            let _ = writeln!(o, "  mode: INVARIANTS AND ROW STATISTICS ONLY — {reason}");
        }
    }
}

/// The well-posedness check and its jittered reruns, when one ran or was declared.
fn well_posedness(o: &mut String, c: &Comparison) {
    if let Some(s) = &c.sensitivity {
        let _ = writeln!(
            o,
            "  well-posedness ({}): {} — {}",
            s.source,
            if s.well_posed {
                "well-posed"
            } else {
                "NOT well-posed"
            },
            s.reason
        );
        if !s.movements.is_empty() {
            let _ = writeln!(
                o,
                "    jitter {:e} m; unjittered run {} steps",
                s.jitter, s.steps_unjittered
            );
            let _ = writeln!(
                o,
                "    {:>6} {:>8} {:>16} {:>12} {:>8} {:>8} {:>10} {:>14} {:>12}  worst particle",
                "seed",
                "moved",
                "max|dsig| m0g/d0",
                "/row scale",
                "opened",
                "closed",
                "Jaccard",
                "max|dfn| m0g",
                "d std V"
            );
            for m in &s.movements {
                let _ = writeln!(
                    o,
                    "    {:>6} {:>8} {:>16} {:>12} {:>8} {:>8} {:>10.6} {:>14} {:>12}  {}",
                    m.seed,
                    if m.within { "no" } else { "YES" },
                    g(m.stress_abs),
                    g(m.stress_rel),
                    m.contacts_only_unjittered,
                    m.contacts_only_jittered,
                    m.jaccard,
                    g(m.force_abs),
                    g(m.row_std_v),
                    m.worst.map(|p| p.to_string()).unwrap_or_else(|| "-".into())
                );
            }
        }
    }
}

/// Each side's invariants, recomputed from its files.
fn invariants(o: &mut String, c: &Comparison) {
    let _ = writeln!(
        o,
        "\nInvariants (recomputed from particles.csv and contacts.csv)"
    );
    let _ = writeln!(
        o,
        "  {:<4} {:>14} {:>12} {:>6} {:>16} {:>16} {:>12} {:>16}",
        "side",
        "|base/W - 1|",
        "virial err",
        "row",
        "mean load/m0g",
        "exact/m0g",
        "rel err",
        "stress.csv err"
    );
    for s in [&c.a, &c.b] {
        let _ = writeln!(
            o,
            "  {:<4} {:>14} {:>12} {:>6} {:>16.10} {:>16.10} {:>12} {:>16}",
            s.label,
            g(s.invariants.base_error),
            g(s.invariants.virial_error),
            s.row1,
            s.row1_mean_load,
            s.row1_expected_load,
            g(s.row1_load_error),
            g(s.stress_consistency)
        );
    }
}

/// Per-particle stress errors, then the field-level difference.
fn stress(o: &mut String, c: &Comparison) {
    let _ = writeln!(o, "\nPer-particle stress (sigma, compression positive)");
    let _ = writeln!(
        o,
        "  {:<5} {:>14}  {:<28} {:>14}  {:<28}",
        "comp", "max|d| m0g/d0", "worst particle", "max|d|/row", "worst particle"
    );
    for e in &c.stress {
        let _ = writeln!(
            o,
            "  {:<5} {:>14}  {:<28} {:>14}  {:<28}",
            e.component,
            g(e.max_abs),
            e.worst_abs
                .map(|p| p.to_string())
                .unwrap_or_else(|| "-".into()),
            g(e.max_rel),
            e.worst_rel
                .map(|p| p.to_string())
                .unwrap_or_else(|| "-".into())
        );
    }

    o.push_str(&super::fields::render(&c.fields, c.d0));
}

/// Row profiles and row statistics.
fn rows(o: &mut String, c: &Comparison) {
    let _ = writeln!(
        o,
        "\nRows: profile deviations (max over the row) and statistics of V"
    );
    let _ = writeln!(
        o,
        "  {:>4} {:>4} {:>12} {:>11} {:>11} {:>11} {:>12} {:>12} {:>11} {:>11}",
        "row",
        "n",
        "scale m0g/d0",
        "max|dV|",
        "max|dH|",
        "max|dQ|",
        "mean V A",
        "mean V B",
        "std V A",
        "std V B"
    );
    for r in &c.rows {
        let _ = writeln!(
            o,
            "  {:>4} {:>4} {:>12.5} {:>11} {:>11} {:>11} {:>12.8} {:>12.8} {:>11.3e} {:>11.3e}",
            r.row,
            r.count,
            r.scale,
            g(r.max_dv),
            g(r.max_dh),
            g(r.max_dq),
            r.mean_v_a,
            r.mean_v_b,
            r.std_v_a,
            r.std_v_b
        );
    }
}

/// The contact networks and the forces on shared contacts.
fn network(o: &mut String, c: &Comparison) {
    let n = &c.network;
    let _ = writeln!(o, "\nContact network");
    let _ = writeln!(
        o,
        "  threshold: overlap > {:.3e} m ({:.3e} d0) or |fn| > {:.3e} N ({:e} m0 g)",
        n.threshold.overlap,
        n.threshold.overlap_over_d0,
        n.threshold.force,
        n.threshold.force_over_m0g
    );
    let _ = writeln!(
        o,
        "  counted A {}  B {}  (below threshold: A {}, B {})   in both {}   only in A {}   only in B {}   Jaccard {:.6}",
        n.counted_a, n.counted_b, n.ignored_a, n.ignored_b, n.in_both, n.only_in_a.len(), n.only_in_b.len(), n.jaccard
    );
    for (label, list) in [("only in A", &n.only_in_a), ("only in B", &n.only_in_b)] {
        for cr in list.iter().take(10) {
            let _ = writeln!(o, "    {label}: {cr}");
        }
        if list.len() > 10 {
            let _ = writeln!(
                o,
                "    {label}: ... {} more (see compare.json)",
                list.len() - 10
            );
        }
    }
    let f = &c.forces;
    let _ = writeln!(
        o,
        "  forces on {} shared contacts: max |dfn| = {} m0 g at {}; max |dfn|/fn = {} at {} (contacts with fn >= {:e} m0 g)",
        f.shared,
        g(f.max_abs),
        f.worst_abs.as_ref().map(|x| x.to_string()).unwrap_or_else(|| "-".into()),
        g(f.max_rel),
        f.worst_rel.as_ref().map(|x| x.to_string()).unwrap_or_else(|| "-".into()),
        f.rel_floor
    );
}

/// The known model differences of the two engines on this scene (`models`), each with its
/// reason, the deviation they leave and the band it is held to.
fn model_differences(o: &mut String, c: &Comparison) {
    if c.model.differences.is_empty() {
        return;
    }
    let fixed = c.tolerance.fixed_step;
    let _ = writeln!(
        o,
        "\nKnown model differences ({} vs {}){}",
        c.a.engine,
        c.b.engine,
        if c.model.changes_state(fixed) {
            ": they change the state compared, so the per-particle deviation is reported as theirs"
        } else {
            ": dynamics only, the static states compared are not affected"
        }
    );
    for d in &c.model.differences {
        let _ = writeln!(
            o,
            "  - {}: {}{} — {}",
            d.engine,
            d.name,
            if d.dynamics_only {
                " (dynamics only)"
            } else {
                ""
            },
            d.reason
        );
    }
    let _ = writeln!(
        o,
        "  per-particle deviation: {} of the largest stress; {}",
        g(c.deviation),
        match &c.model.band {
            _ if !c.model.changes_state(fixed) => "judged by the tolerance set below".into(),
            Some(b) => format!("band [{}, {}] ({})", g(b.low), g(b.high), b.how),
            None => "no band measured for this scene, pair and protocol: not judged".into(),
        }
    );
}

/// The checks and the verdict.
fn checks(o: &mut String, c: &Comparison) {
    let _ = writeln!(o, "\nChecks ({})", c.tolerance.name);
    let w = c
        .checks
        .iter()
        .map(|k| k.name.chars().count())
        .max()
        .unwrap_or(10);
    let _ = writeln!(
        o,
        "  {:<w$} {:>11} {:>11} {:<8} {:<9} detail",
        "check", "value", "limit", "unit", "result"
    );
    for k in &c.checks {
        let result = match (k.applied, k.passed) {
            (false, true) => "(ok)",
            (false, false) => "(>limit)",
            (true, true) => "pass",
            (true, false) => "FAIL",
        };
        let _ = writeln!(
            o,
            "  {:<w$} {:>11} {:>11} {:<8} {:<9} {}",
            k.name,
            g(k.value),
            g(k.limit),
            k.unit,
            result,
            k.detail
        );
    }
    if c.checks.iter().any(|k| !k.applied) {
        let _ = writeln!(o, "  (ok)/(>limit): reported against the identical-protocol limit, not judged in this mode");
    }
    let _ = writeln!(o, "\nVerdict: {} — {}", c.verdict.label(), c.verdict_reason);
}
