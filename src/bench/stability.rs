//! Stability limits of each integrator: oscillators (measured and in theory) and a pile.

use super::with;
use crate::error::Error;
use crate::integrate::{self, oscillator};
use crate::scene::build::contact_law;
use crate::scene::{IntegratorKind, Scene};
use crate::solver::{self, RunOptions};
use serde::Serialize;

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

/// Stability limits: oscillators by bisection, and a pile by bisection on dt.
pub fn stability(scene: &Scene, quick: bool) -> Vec<StabilityRow> {
    let mat = &scene.material;
    let (w, zeta) = contact_law(scene).stiffest_mode(mat.mass);
    IntegratorKind::ALL
        .iter()
        .map(|&kind| {
            let undamped = oscillator::stable_limit_long(kind, 0.0, 1_000_000);
            let undamped_20k = oscillator::stable_limit(kind, 0.0);
            let damped = oscillator::stable_limit(kind, zeta);
            let (enforced, _) = integrate::dt_limit(kind, &contact_law(scene), mat.mass);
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
    let (w, _) = contact_law(scene).stiffest_mode(scene.material.mass);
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
