//! Velocity Verlet, as LAMMPS `fix nve` (and `fix nve/sphere` for ω): the force of step
//! n+1 sees the half-step velocity and spin.

use super::{kick_drift, Integrator};
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

pub struct Verlet;

/// v += h F/m on the mobile particles.
#[inline]
fn half_kick(p: &mut Particles, h: f64) {
    let f = p.first_mobile;
    let (vx, vz) = (&mut p.vx[f..], &mut p.vz[f..]);
    super::kick(
        vx,
        vz,
        &p.fx[f..],
        &p.fz[f..],
        &p.inv_mx[f..],
        &p.inv_mz[f..],
        h,
    );
}

impl Integrator for Verlet {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Verlet
    }
    fn init(&mut self, _p: &Particles, _dt: f64) {}
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64) {
        // The frictionless pile's fused step does the same operations in one pass fewer
        // per half (and on two threads when asked).
        if field.verlet_step(p, dt) {
            return;
        }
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
