//! Leapfrog as YADE's NewtonIntegrator: forces from (x_n, v_{n−1/2}), then kick and drift.

use super::{kick_drift, Integrator};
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
        kick_drift(p, dt, dt);
        if let Some(s) = field.spin() {
            s.kick(p, dt);
        }
    }
}
