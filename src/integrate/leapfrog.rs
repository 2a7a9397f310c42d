//! Leapfrog as YADE's NewtonIntegrator: forces from (x_n, v_{n−1/2}), then kick and drift.

use super::Integrator;
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

pub struct Leapfrog;

impl Integrator for Leapfrog {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Leapfrog
    }
    fn init(&mut self, _p: &Particles, _dt: f64) {}
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64) {
        field.compute_forces(p);
        for i in p.first_mobile..p.len() {
            p.vx[i] += dt * p.fx[i] * p.inv_mx[i];
            p.vz[i] += dt * p.fz[i] * p.inv_mz[i];
            p.x[i] += dt * p.vx[i];
            p.z[i] += dt * p.vz[i];
        }
    }
}
