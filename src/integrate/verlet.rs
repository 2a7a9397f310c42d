//! Velocity Verlet, as LAMMPS `fix nve` (and `fix nve/sphere` for ω): the force of step
//! n+1 sees the half-step velocity and spin.

use super::{kick_drift, Integrator};
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

pub struct Verlet;

/// v += h F/m on the mobile particles (slices zipped so that the loop vectorises).
#[inline]
fn half_kick(p: &mut Particles, h: f64) {
    let f = p.first_mobile;
    for (((vx, vz), (fx, fz)), (imx, imz)) in p.vx[f..]
        .iter_mut()
        .zip(&mut p.vz[f..])
        .zip(p.fx[f..].iter().zip(&p.fz[f..]))
        .zip(p.inv_mx[f..].iter().zip(&p.inv_mz[f..]))
    {
        *vx += h * fx * imx;
        *vz += h * fz * imz;
    }
}

impl Integrator for Verlet {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Verlet
    }
    fn init(&mut self, _p: &Particles, _dt: f64) {}
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64) {
        kick_drift(p, 0.5 * dt, dt);
        if let Some(s) = field.spin() {
            s.kick(p, 0.5 * dt);
        }
        field.compute_forces(p);
        half_kick(p, 0.5 * dt);
        if let Some(s) = field.spin() {
            s.kick(p, 0.5 * dt);
        }
    }
}
