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
        p.fx.fill(0.0);
        p.fz[..first].fill(0.0);
        for (f, m) in p.fz[first..].iter_mut().zip(&p.mass[first..]) {
            *f = -m * g;
        }
        if self.law.clip {
            pair_forces::<true>(p, &self.neighbors.pairs, &self.law);
        } else {
            pair_forces::<false>(p, &self.neighbors.pairs, &self.law);
        }
        if let Some(zw) = self.walls.bottom {
            let law = self.law;
            for i in first..n {
                let pen = p.radius[i] - (p.z[i] - zw);
                if pen > 0.0 {
                    // Normal from the particle to the wall is (0, −1); v_n = v_z of the particle.
                    p.fz[i] += law.normal_force(pen, p.vz[i]);
                }
            }
        }
    }
}

/// The hot loop over the Verlet list. Pairs are sorted by i, so the force on i is summed in
/// registers and stored once per run of equal i; `CLIP` is a compile-time switch so the
/// common unclipped law has no branch.
#[inline(never)]
fn pair_forces<const CLIP: bool>(p: &mut Particles, pairs: &[(u32, u32)], law: &ContactLaw) {
    let n = p.len();
    let (x, z, vx, vz, rad) = (&p.x[..n], &p.z[..n], &p.vx[..n], &p.vz[..n], &p.radius[..n]);
    let (fx, fz) = (&mut p.fx[..n], &mut p.fz[..n]);
    let (k, mu) = (law.k, law.mu);
    let mut cur = usize::MAX;
    let (mut ax, mut az) = (0.0, 0.0);
    let (mut xi, mut zi, mut vxi, mut vzi, mut ri) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(i, j) in pairs {
        let (i, j) = (i as usize, j as usize);
        // Bounds: every pair was built from indices below n (NeighborList::build), and n is
        // the length of every slice here; the asserts are hoisted checks the optimiser keeps
        // out of the arithmetic.
        assert!(i < n && j < n);
        if i != cur {
            if cur != usize::MAX {
                fx[cur] += ax;
                fz[cur] += az;
            }
            cur = i;
            ax = 0.0;
            az = 0.0;
            xi = x[i];
            zi = z[i];
            vxi = vx[i];
            vzi = vz[i];
            ri = rad[i];
        }
        let dx = x[j] - xi;
        let dz = z[j] - zi;
        let reach = ri + rad[j];
        let r2 = dx * dx + dz * dz;
        if r2 >= reach * reach {
            continue;
        }
        let r = r2.sqrt();
        let inv = 1.0 / r;
        let nx = dx * inv;
        let nz = dz * inv;
        let vn = (vx[j] - vxi) * nx + (vz[j] - vzi) * nz;
        let mut f = k * (reach - r) - mu * vn;
        if CLIP {
            f = f.max(0.0);
        }
        let (px, pz) = (f * nx, f * nz);
        ax -= px;
        az -= pz;
        fx[j] += px;
        fz[j] += pz;
    }
    if cur != usize::MAX {
        fx[cur] += ax;
        fz[cur] += az;
    }
}
