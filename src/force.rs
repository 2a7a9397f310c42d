//! Force evaluation of a pile: neighbours → contact law → gravity, into `Particles::fx/fz`.
//!
//! The integrators see only the `ForceField` trait, so the same scheme code runs on a pile
//! and on the analytic test oscillators (`integrate::oscillator`).

use crate::model::{ContactLaw, Particles, Walls};
use crate::neighbor::NeighborList;

/// Something that fills `p.fx`, `p.fz` from the current positions and velocities.
pub trait ForceField {
    fn compute_forces(&mut self, p: &mut Particles);
}

/// The pile's force field: pair contacts from the Verlet list, the flat bottom wall, gravity.
/// Side walls are constraints (zero inverse mass along x), not forces.
#[derive(Debug, Clone)]
pub struct PileField {
    pub law: ContactLaw,
    pub walls: Walls,
    /// Current gravity (m/s²), set by the protocol before each step.
    pub g: f64,
    pub neighbors: NeighborList,
    /// Force evaluations so far (for the cost axis of `pilestress bench`).
    pub evaluations: u64,
}

impl PileField {
    pub fn new(law: ContactLaw, walls: Walls, skin: f64) -> Self {
        PileField {
            law,
            walls,
            g: 0.0,
            neighbors: NeighborList::new(skin),
            evaluations: 0,
        }
    }
}

impl ForceField for PileField {
    fn compute_forces(&mut self, p: &mut Particles) {
        self.evaluations += 1;
        if self.neighbors.needs_rebuild(p) {
            self.neighbors.build(p);
        }
        let n = p.len();
        let first = p.first_mobile;
        let g = self.g;
        // Gravity on mobile particles only; fixed ones carry no force of their own.
        p.fx[..first].fill(0.0);
        p.fz[..first].fill(0.0);
        for i in first..n {
            p.fx[i] = 0.0;
            p.fz[i] = -p.mass[i] * g;
        }
        let law = self.law;
        let (x, z, vx, vz, rad) = (&p.x, &p.z, &p.vx, &p.vz, &p.radius);
        let (fx, fz) = (&mut p.fx, &mut p.fz);
        for &(i, j) in &self.neighbors.pairs {
            let (i, j) = (i as usize, j as usize);
            let dx = x[j] - x[i];
            let dz = z[j] - z[i];
            let reach = rad[i] + rad[j];
            let r2 = dx * dx + dz * dz;
            if r2 >= reach * reach {
                continue;
            }
            let r = r2.sqrt();
            let inv = 1.0 / r;
            let nx = dx * inv;
            let nz = dz * inv;
            let vn = (vx[j] - vx[i]) * nx + (vz[j] - vz[i]) * nz;
            let f = law.normal_force(reach - r, vn);
            let (px, pz) = (f * nx, f * nz);
            fx[i] -= px;
            fz[i] -= pz;
            fx[j] += px;
            fz[j] += pz;
        }
        if let Some(zw) = self.walls.bottom {
            for i in first..n {
                let pen = rad[i] - (z[i] - zw);
                if pen > 0.0 {
                    // Normal from the particle to the wall is (0, −1); v_n = v_z of the particle.
                    fz[i] += law.normal_force(pen, vz[i]);
                }
            }
        }
    }
}
