//! Time integrators behind one small trait. Each scheme keeps its own scratch arrays and
//! states its stability limit on the undamped oscillator (ω0·dt below the limit).
//!
//! - `Verlet`: velocity Verlet exactly as LAMMPS's `fix nve` (half kick, drift, force with
//!   the half-step velocity, half kick). Time-reversible and symplectic without damping.
//! - `Leapfrog`: YADE's NewtonIntegrator: v += dt F(x, v)/m, then x += dt v.
//! - `Gear5`: the paper's fifth-order (six-value) Gear predictor-corrector.
//!
//! A frictional field has a `Spin` (`ForceField::spin`): Verlet and leapfrog advance ω with
//! the torque exactly as v with the force; Gear is refused for friction (scene validation).

pub mod gear5;
pub mod leapfrog;
pub mod oscillator;
pub mod rotation;
pub mod verlet;

use crate::force::ForceField;
use crate::model::{ContactLaw, Particles};
use crate::scene::IntegratorKind;

pub trait Integrator: Send {
    fn kind(&self) -> IntegratorKind;
    /// Prepare scratch state; forces at the start are already in `p`.
    fn init(&mut self, p: &Particles, dt: f64);
    /// Advance one step of length dt.
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64);
    /// Masses or radii changed between steps (polydisperse growth): scratch stays valid.
    fn masses_changed(&mut self, _p: &Particles) {}
}

/// Kick (v += h F/m) then drift (x += dt v) on the mobile particles, fused into one pass:
/// per particle the operations and their order are those of two separate loops, so the bits
/// are too. Velocity Verlet's first half uses h = dt/2, leapfrog h = dt.
#[inline]
pub(crate) fn kick_drift(p: &mut Particles, h: f64, dt: f64) {
    let f = p.first_mobile;
    for ((((x, z), (vx, vz)), (fx, fz)), (imx, imz)) in p.x[f..]
        .iter_mut()
        .zip(&mut p.z[f..])
        .zip(p.vx[f..].iter_mut().zip(&mut p.vz[f..]))
        .zip(p.fx[f..].iter().zip(&p.fz[f..]))
        .zip(p.inv_mx[f..].iter().zip(&p.inv_mz[f..]))
    {
        *vx += h * fx * imx;
        *vz += h * fz * imz;
        *x += dt * *vx;
        *z += dt * *vz;
    }
}

/// Kick v += h F/m over aligned slices (the half kicks of velocity Verlet; zipped so that
/// the loop vectorises).
#[inline]
pub(crate) fn kick(
    vx: &mut [f64],
    vz: &mut [f64],
    fx: &[f64],
    fz: &[f64],
    imx: &[f64],
    imz: &[f64],
    h: f64,
) {
    for (((vx, vz), (fx, fz)), (imx, imz)) in vx
        .iter_mut()
        .zip(vz.iter_mut())
        .zip(fx.iter().zip(fz))
        .zip(imx.iter().zip(imz))
    {
        *vx += h * fx * imx;
        *vz += h * fz * imz;
    }
}

pub fn make(kind: IntegratorKind, n: usize) -> Box<dyn Integrator> {
    match kind {
        IntegratorKind::Verlet => Box::new(verlet::Verlet),
        IntegratorKind::Leapfrog => Box::new(leapfrog::Leapfrog),
        IntegratorKind::Gear5 => Box::new(gear5::Gear5::new(n)),
    }
}

/// Theoretical largest stable ω0·dt on the undamped oscillator: 2 for velocity Verlet and
/// leapfrog (both are Störmer's scheme in the positions, x_{n+1} − 2x_n + x_{n−1} = −h² x_n,
/// whose roots stay on the unit circle while |2 − h²| ≤ 2). The Gear scheme has no closed
/// form: the largest h with spectral radius ≤ 1 of its 6×6 step map, by bisection
/// (`gear5::stable_limit_theory`, 0.312972).
pub fn theoretical_limit(kind: IntegratorKind) -> Option<f64> {
    match kind {
        IntegratorKind::Verlet | IntegratorKind::Leapfrog => Some(2.0),
        IntegratorKind::Gear5 => Some(gear5::stable_limit_theory(0.0)),
    }
}

/// Largest stable time step for a pile with contact law `law` and lightest particle m_min.
///
/// The dashpot matrix of a spring-dashpot network is mu/k times its stiffness matrix, so
/// each normal mode ω is a damped oscillator with damping ratio ζ = mu ω / (2k). The
/// stiffest mode (the law's `stiffest_mode`) therefore sets the limit, measured by
/// bisection on that damped oscillator with the integrator's own code. Returns
/// (dt_limit, omega_max).
pub fn dt_limit(kind: IntegratorKind, law: &ContactLaw, m_min: f64) -> (f64, f64) {
    let (w, zeta) = law.stiffest_mode(m_min);
    (oscillator::stable_limit(kind, zeta) / w, w)
}

/// `dt_limit`'s time step for the stiffest mode (ω, ζ), if `dt` is beyond it; None if `dt`
/// is stable, told from as few bisection steps as it takes (`oscillator::limit_if`).
pub fn dt_beyond_limit(kind: IntegratorKind, (w, zeta): (f64, f64), dt: f64) -> Option<f64> {
    oscillator::limit_if(kind, zeta, |lo| dt > lo / w).map(|lo| lo / w)
}

/// Spectral radius of one step of the scheme on the undamped oscillator at ω0·dt = h.
/// Störmer (Verlet, leapfrog): x_{n+1} = (2 − h²) x_n − x_{n−1}, roots of
/// λ² − (2 − h²) λ + 1 = 0, on the unit circle while |2 − h²| ≤ 2, else
/// |b| + √(b² − 1) with b = (2 − h²)/2. Gear: the 6×6 map of `gear5::amplification_matrix`.
pub fn spectral_radius(kind: IntegratorKind, h: f64) -> f64 {
    match kind {
        IntegratorKind::Verlet | IntegratorKind::Leapfrog => {
            let b = 0.5 * (2.0 - h * h);
            if b.abs() <= 1.0 {
                1.0
            } else {
                b.abs() + (b * b - 1.0).sqrt()
            }
        }
        IntegratorKind::Gear5 => gear5::spectral_radius(h, 0.0),
    }
}
