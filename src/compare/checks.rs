//! The checks a comparison's verdict rests on, each with its value, limit and whether it
//! is applied (per-particle and per-contact checks are not in invariants-only mode), and
//! the verdict they give.

use super::metrics::ParticleStateDiff;
use super::{
    Check, ComponentError, ContactRef, ForceComparison, Mode, NetworkComparison, ParticleRef,
    RowComparison, SideInfo, ToleranceSet, Verdict,
};

/// The checks, in report order.
struct Checks(Vec<Check>);

impl Checks {
    fn push(
        &mut self,
        name: String,
        value: f64,
        limit: f64,
        unit: &str,
        applied: bool,
        detail: String,
    ) {
        self.0.push(Check {
            name,
            value,
            limit,
            unit: unit.to_string(),
            applied,
            passed: value <= limit,
            detail,
        })
    }
}

/// Every check of a comparison: each side's invariants, the row statistics, then (applied
/// only when `full`) per particle, per row profile, the networks and the contact forces.
pub(super) fn build_checks(
    tol: &ToleranceSet,
    full: bool,
    (a, b): (&SideInfo, &SideInfo),
    stress: &[ComponentError],
    rows: &[RowComparison],
    net: &NetworkComparison,
    forces: &ForceComparison,
) -> Vec<Check> {
    let mut out = Checks(Vec::new());
    for side in [a, b] {
        side_checks(&mut out, tol, side);
    }
    row_stat_checks(&mut out, tol, rows);
    particle_checks(&mut out, tol, full, stress, rows);
    network_checks(&mut out, tol, full, net, forces);
    out.0
}

/// At a fixed step: the same step on both sides, then positions and net forces per
/// particle (a moving pile's state is its positions, not only its contacts).
pub(super) fn fixed_step_checks(
    tol: &ToleranceSet,
    full: bool,
    (a, b): (&SideInfo, &SideInfo),
    state: &ParticleStateDiff,
) -> Vec<Check> {
    let mut out = Checks(Vec::new());
    out.push(
        "same step".into(),
        a.steps.abs_diff(b.steps) as f64,
        0.0,
        "steps",
        true,
        format!("A {} steps, B {} steps", a.steps, b.steps),
    );
    let worst = |p: &Option<ParticleRef>| p.map(|p| format!("worst {p}")).unwrap_or_default();
    out.push(
        "position per particle".into(),
        state.position,
        tol.position_abs,
        "d0",
        full,
        worst(&state.worst_position),
    );
    out.push(
        "net force per particle".into(),
        state.force,
        tol.particle_force_abs,
        "m0 g",
        full,
        worst(&state.worst_force),
    );
    out.0
}

/// A side's own checks: static state, base force, virial, row-1 load, stress consistency.
/// The first, second and fourth hold only at rest: at a fixed step they are reported, not
/// judged.
fn side_checks(out: &mut Checks, tol: &ToleranceSet, side: &SideInfo) {
    let l = &side.label;
    let at_rest = !tol.fixed_step;
    out.push(
        format!("{l}: static state reached"),
        if side.converged { 0.0 } else { 1.0 },
        0.0,
        "",
        at_rest,
        side.converged_by.clone(),
    );
    out.push(
        format!("{l}: base force = weight"),
        side.invariants.base_error,
        tol.base_error,
        "rel",
        at_rest,
        format!(
            "base {:.10e} N, weight {:.10e} N",
            side.invariants.base_force, side.invariants.weight
        ),
    );
    out.push(
        format!("{l}: virial"),
        side.invariants.virial_error,
        tol.virial_error,
        "rel",
        true,
        String::new(),
    );
    out.push(
        format!("{l}: row-{} mean load", side.row1),
        side.row1_load_error,
        tol.row1_load,
        "rel",
        at_rest,
        format!(
            "{:.10} m0 g, exact {:.10} m0 g",
            side.row1_mean_load, side.row1_expected_load
        ),
    );
    out.push(
        format!("{l}: stress.csv follows from contacts.csv"),
        side.stress_consistency,
        tol.stress_consistency,
        "m0 g/d0",
        true,
        String::new(),
    );
}

/// Row statistics: largest difference of a row's mean and standard deviation of V.
fn row_stat_checks(out: &mut Checks, tol: &ToleranceSet, rows: &[RowComparison]) {
    let (mut dmean, mut wmean) = (0.0f64, 0usize);
    let (mut dstd, mut wstd) = (0.0f64, 0usize);
    for r in rows {
        let dm = (r.mean_v_a - r.mean_v_b).abs();
        if dm > dmean {
            dmean = dm;
            wmean = r.row;
        }
        let ds = (r.std_v_a - r.std_v_b).abs();
        if ds > dstd {
            dstd = ds;
            wstd = r.row;
        }
    }
    out.push(
        "row mean V".into(),
        dmean,
        tol.row_mean_v,
        "S",
        true,
        format!("worst row {wmean}"),
    );
    out.push(
        "row std V".into(),
        dstd,
        tol.row_std_v,
        "S",
        true,
        format!("worst row {wstd}"),
    );
}

/// Per particle (each component, absolute and over the row scale) and per row profile.
fn particle_checks(
    out: &mut Checks,
    tol: &ToleranceSet,
    full: bool,
    stress: &[ComponentError],
    rows: &[RowComparison],
) {
    for e in stress {
        out.push(
            format!("{} per particle", e.component),
            e.max_abs,
            tol.stress_abs,
            "m0 g/d0",
            full,
            e.worst_abs
                .map(|p| format!("worst {p}"))
                .unwrap_or_default(),
        );
        out.push(
            format!("{} per particle / row scale", e.component),
            e.max_rel,
            tol.stress_rel,
            "rel",
            full,
            e.worst_rel
                .map(|p| format!("worst {p}"))
                .unwrap_or_default(),
        );
    }
    for (name, f) in [
        (
            "profile V(X)",
            &(|r: &RowComparison| r.max_dv) as &dyn Fn(&RowComparison) -> f64,
        ),
        ("profile H(X)", &|r: &RowComparison| r.max_dh),
        ("profile Q(X)", &|r: &RowComparison| r.max_dq),
    ] {
        let (mut worst, mut wr) = (0.0f64, 0usize);
        for r in rows {
            if f(r) > worst {
                worst = f(r);
                wr = r.row;
            }
        }
        out.push(
            name.into(),
            worst,
            tol.profile_abs,
            "S",
            full,
            format!("worst row {wr}"),
        );
    }
}

/// The networks (contacts of one side only) and the forces on shared contacts.
fn network_checks(
    out: &mut Checks,
    tol: &ToleranceSet,
    full: bool,
    net: &NetworkComparison,
    forces: &ForceComparison,
) {
    let first = |v: &[ContactRef]| {
        v.first()
            .map(|c| {
                format!(
                    "first: {c}{}",
                    if v.len() > 1 {
                        format!(" (+{} more)", v.len() - 1)
                    } else {
                        String::new()
                    }
                )
            })
            .unwrap_or_default()
    };
    for (side, only) in [("A", &net.only_in_a), ("B", &net.only_in_b)] {
        out.push(
            format!("contacts only in {side}"),
            only.len() as f64,
            tol.unmatched_contacts as f64,
            "count",
            full,
            first(only),
        );
    }
    out.push(
        "contact force |dfn|".into(),
        forces.max_abs,
        tol.force_abs,
        "m0 g",
        full,
        forces
            .worst_abs
            .as_ref()
            .map(|c| format!("worst {c}"))
            .unwrap_or_default(),
    );
    out.push(
        "contact force |dfn| / fn".into(),
        forces.max_rel,
        tol.force_rel,
        "rel",
        full,
        forces
            .worst_rel
            .as_ref()
            .map(|c| format!("worst {c}"))
            .unwrap_or_default(),
    );
}

/// The verdict of the applied checks that failed (`failed`, by name), in `mode`, with
/// the sentence that says why.
pub(super) fn verdict(failed: &[String], mode: &Mode, tol: &ToleranceSet) -> (Verdict, String) {
    if !failed.is_empty() {
        (
            Verdict::Disagree,
            format!("{} check(s) failed: {}", failed.len(), failed.join("; ")),
        )
    } else {
        match mode {
            Mode::Full => (
                Verdict::Agree,
                format!(
                    "every check of tolerance set {:?} passed, per particle and per contact",
                    tol.name
                ),
            ),
            Mode::InvariantsOnly { reason } => (
                Verdict::AgreeOnInvariantsOnly,
                format!(
                    "invariants and row statistics agree; per-particle and per-contact differences are reported but not judged: {reason}"
                ),
            ),
        }
    }
}
