//! Velocity Verlet, as LAMMPS `fix nve`: the force of step n+1 sees the half-step velocity.

use super::Integrator;
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

pub struct Verlet;

#[inline]
fn half_kick(p: &mut Particles, h: f64) {
    for i in p.first_mobile..p.len() {
        p.vx[i] += h * p.fx[i] * p.inv_mx[i];
        p.vz[i] += h * p.fz[i] * p.inv_mz[i];
    }
}

impl Integrator for Verlet {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Verlet
    }
    fn init(&mut self, _p: &Particles, _dt: f64) {}
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64) {
        half_kick(p, 0.5 * dt);
        for i in p.first_mobile..p.len() {
            p.x[i] += dt * p.vx[i];
            p.z[i] += dt * p.vz[i];
        }
        field.compute_forces(p);
        half_kick(p, 0.5 * dt);
    }
}
