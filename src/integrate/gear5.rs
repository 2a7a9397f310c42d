//! Fifth-order Gear predictor-corrector with six values per coordinate (Allen & Tildesley,
//! App. E): scaled derivatives r_k = dt^k/k! x^(k), k = 0..5, Pascal-triangle predictor,
//! one force evaluation with the predicted position and velocity, corrector r_k += c_k Δ
//! with Δ = dt²/2 a − r_2. The coefficients are those for forces that depend on velocity
//! (c_0 = 3/16 instead of 3/20), as the dashpot does.

use super::Integrator;
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

const C: [f64; 6] = [
    3.0 / 16.0,
    251.0 / 360.0,
    1.0,
    11.0 / 18.0,
    1.0 / 6.0,
    1.0 / 60.0,
];

pub struct Gear5 {
    /// Scaled derivatives 2..5 of x and z, interleaved per particle: [r2x r2z r3x r3z ...].
    r: Vec<[f64; 8]>,
}

impl Gear5 {
    pub fn new(n: usize) -> Self {
        Gear5 {
            r: vec![[0.0; 8]; n],
        }
    }
}

impl Integrator for Gear5 {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Gear5
    }
    fn init(&mut self, p: &Particles, dt: f64) {
        self.r.resize(p.len(), [0.0; 8]);
        let h = 0.5 * dt * dt;
        for i in p.first_mobile..p.len() {
            self.r[i] = [
                h * p.fx[i] * p.inv_mx[i],
                h * p.fz[i] * p.inv_mz[i],
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ];
        }
    }
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64) {
        let inv_dt = 1.0 / dt;
        for i in p.first_mobile..p.len() {
            let r = &mut self.r[i];
            let mut r1 = [p.vx[i] * dt, p.vz[i] * dt];
            let r0 = [&mut p.x[i], &mut p.z[i]];
            for (a, r0a) in r0.into_iter().enumerate() {
                let (r2, r3, r4, r5) = (r[a], r[2 + a], r[4 + a], r[6 + a]);
                *r0a += r1[a] + r2 + r3 + r4 + r5;
                r1[a] += 2.0 * r2 + 3.0 * r3 + 4.0 * r4 + 5.0 * r5;
                r[a] = r2 + 3.0 * r3 + 6.0 * r4 + 10.0 * r5;
                r[2 + a] = r3 + 4.0 * r4 + 10.0 * r5;
                r[4 + a] = r4 + 5.0 * r5;
            }
            p.vx[i] = r1[0] * inv_dt;
            p.vz[i] = r1[1] * inv_dt;
        }
        field.compute_forces(p);
        let h = 0.5 * dt * dt;
        for i in p.first_mobile..p.len() {
            let r = &mut self.r[i];
            let acc = [p.fx[i] * p.inv_mx[i], p.fz[i] * p.inv_mz[i]];
            for a in 0..2 {
                let delta = h * acc[a] - r[a];
                if a == 0 {
                    p.x[i] += C[0] * delta;
                    p.vx[i] += C[1] * delta * inv_dt;
                } else {
                    p.z[i] += C[0] * delta;
                    p.vz[i] += C[1] * delta * inv_dt;
                }
                r[a] += C[2] * delta;
                r[2 + a] += C[3] * delta;
                r[4 + a] += C[4] * delta;
                r[6 + a] += C[5] * delta;
            }
        }
    }
}
