//! Checks of the native solver against closed forms: collisions for every integrator, and
//! the rigid solution of the 60° bumpy pile at small g.

use super::AnalyticCheck;
use crate::analytic;
use crate::io::ResultSet;
use crate::model::ContactLaw;
use crate::observe::profile;
use crate::scene::{IntegratorKind, Material};

/// Analytic checks of the native solver: collisions against the closed forms for every
/// integrator (tolerances as in tests/it/collision.rs: 0.6 dt/t_c for ε, one step for t_c).
pub fn analytic_checks() -> Vec<AnalyticCheck> {
    let m = Material::default();
    let law = ContactLaw::linear(m.k(), m.mu(), false);
    let mut out = Vec::new();
    for fixed in [false, true] {
        let m_ij = if fixed { m.mass } else { 0.5 * m.mass };
        let cf = analytic::closed_form(m.k(), m.mu(), m_ij, 0.1);
        for kind in IntegratorKind::ALL {
            let dt = cf.t_c / 100.0;
            let c = analytic::simulate(kind, dt, law, m.mass, m.d0, 0.1, fixed);
            let partner = if fixed { "immobile" } else { "mobile" };
            out.push(AnalyticCheck {
                name: format!(
                    "collision with a {partner} partner, {}, dt = t_c/100: ε",
                    kind.name()
                ),
                value: c.eps,
                expected: cf.eps,
                tolerance: 0.006 * cf.eps,
                passed: (c.eps - cf.eps).abs() < 0.006 * cf.eps,
            });
            out.push(AnalyticCheck {
                name: format!(
                    "collision with a {partner} partner, {}, dt = t_c/100: t_c (s)",
                    kind.name()
                ),
                value: c.t_c,
                expected: cf.t_c,
                tolerance: dt,
                passed: (c.t_c - cf.t_c).abs() < dt,
            });
        }
    }
    out
}

/// Row-1 loads and V(1) of the 60° bumpy pile at small g against the rigid solution.
pub(super) fn diamond_checks(r: &ResultSet) -> Vec<AnalyticCheck> {
    let row1 = profile::row(&r.stress, 1);
    let l1 = row1.len() as f64;
    let tol = 20.0 * r.summary.max_overlap_over_d0;
    let worst_v = row1
        .iter()
        .map(|s| (s.v - l1 / (l1 + 1.0)).abs())
        .fold(0.0, f64::max);
    let mean_load =
        row1.iter().map(|s| r.particles[s.id].fz).sum::<f64>() / l1 / (r.summary.m0 * r.summary.g);
    vec![
        AnalyticCheck {
            name: format!(
                "60° bumpy pile at small g: V(1) = L1/(L1+1) = {:.6} (largest deviation)",
                l1 / (l1 + 1.0)
            ),
            value: worst_v,
            expected: 0.0,
            tolerance: tol,
            passed: worst_v < tol,
        },
        AnalyticCheck {
            name:
                "60° bumpy pile at small g: mean contact-force sum of row 1 / m0 g = 1 (own weight)"
                    .into(),
            value: mean_load,
            expected: 1.0,
            tolerance: 1e-8,
            passed: (mean_load - 1.0).abs() < 1e-8,
        },
    ]
}
