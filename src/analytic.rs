//! Closed forms of the paper's Sec. III (two-particle contacts) and a numerical collision
//! experiment that runs them through the real force loop and integrators.
//!
//! For the linear spring-dashpot, y'' + 2γ y' + ω0² y = 0 during contact with
//! ω0² = k/m_ij and γ = mu/(2 m_ij), m_ij the reduced mass (m/2 for two equal mobile
//! particles, m against an immobile partner): ω = √(ω0² − γ²), t_c = π/ω,
//! ε = exp(−γ t_c), y_max = (v0/ω0) exp[−(γ/ω) arcsin(ω/ω0)].

use crate::force::{ForceField, PileField};
use crate::integrate;
use crate::model::{ContactLaw, Particles, Walls};
use crate::scene::IntegratorKind;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Contact duration (s).
    pub t_c: f64,
    /// Coefficient of restitution.
    pub eps: f64,
    /// Largest overlap (m).
    pub max_overlap: f64,
}

/// Closed forms for reduced mass `m_ij`, spring k, dashpot mu, impact speed v0.
pub fn closed_form(k: f64, mu: f64, m_ij: f64, v0: f64) -> Collision {
    let w0 = (k / m_ij).sqrt();
    let gamma = mu / (2.0 * m_ij);
    let w = (w0 * w0 - gamma * gamma).sqrt();
    let t_c = std::f64::consts::PI / w;
    Collision {
        t_c,
        eps: (-gamma * t_c).exp(),
        max_overlap: v0 / w0 * (-(gamma / w) * (w / w0).asin()).exp(),
    }
}

/// Head-on collision of particle 1 (mobile, mass m, speed v0 towards particle 0) with
/// particle 0, which is mobile of mass m or immobile. Runs the pile force loop with no
/// gravity; contact times are located to sub-step accuracy by linear interpolation of the
/// overlap between steps; ε is measured from the relative speed after separation.
pub fn simulate(
    kind: IntegratorKind,
    dt: f64,
    law: ContactLaw,
    m: f64,
    d: f64,
    v0: f64,
    partner_fixed: bool,
) -> Collision {
    // Start with a gap of a quarter of a step's travel so the first contact falls between steps.
    let gap = 0.37 * v0 * dt;
    let mut p = Particles {
        x: vec![0.0, d + gap],
        z: vec![0.0, 0.0],
        vx: vec![0.0, -v0],
        vz: vec![0.0; 2],
        fx: vec![0.0; 2],
        fz: vec![0.0; 2],
        radius: vec![0.5 * d; 2],
        mass: vec![m; 2],
        inv_mx: vec![if partner_fixed { 0.0 } else { 1.0 / m }, 1.0 / m],
        inv_mz: vec![if partner_fixed { 0.0 } else { 1.0 / m }, 1.0 / m],
        first_mobile: if partner_fixed { 1 } else { 0 },
    };
    if partner_fixed {
        p.vx[0] = 0.0;
    }
    let mut field = PileField::new(law, Walls::default(), 0.2 * d);
    field.compute_forces(&mut p);
    let mut integ = integrate::make(kind, 2);
    integ.init(&p, dt);
    let overlap = |p: &Particles| d - (p.x[1] - p.x[0]);
    let mut t = 0.0;
    let mut prev = overlap(&p);
    let (mut t_in, mut t_out) = (None, None);
    let mut max_ov: f64 = 0.0;
    for _ in 0..10_000_000u64 {
        integ.step(&mut p, &mut field, dt);
        t += dt;
        let ov = overlap(&p);
        max_ov = max_ov.max(ov);
        if t_in.is_none() && ov > 0.0 {
            t_in = Some(t - dt * ov / (ov - prev));
        } else if t_in.is_some() && ov <= 0.0 {
            t_out = Some(t - dt * ov / (ov - prev));
            // One more step so that a scheme whose velocity lags its position has left the contact.
            integ.step(&mut p, &mut field, dt);
            break;
        }
        prev = ov;
    }
    let v_rel = p.vx[1] - p.vx[0];
    Collision {
        t_c: t_out.unwrap_or(f64::NAN) - t_in.unwrap_or(f64::NAN),
        eps: v_rel / v0,
        max_overlap: max_ov,
    }
}
