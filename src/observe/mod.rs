//! Observables of a static state, engine-neutral: every engine's result goes through the
//! same code, so a difference between engines is a difference of states, not of analysis.
//!
//! - Contacts: every pair (and particle–wall) with positive overlap; side walls contribute
//!   their constraint reaction.
//! - Per-particle stress, compression positive: σ_i = −(1/V_i) Σ_c q_c ⊗ f_c, with f_c the
//!   force on i at contact c and q_c = (r_i − δ_c/2) n_c the vector from the centre to the
//!   middle of the overlap (for equal discs, half the branch vector, like LAMMPS's
//!   stress/atom). V_i = (√3/2) d_i², the Voronoi cell of a disc in a close-packed triangular
//!   lattice. With these choices Σ_i σ_i V_i = −Σ_c l_c ⊗ f_c exactly (the contact virial).
//! - S = σ l/(m g): l the width of the lowest mobile row, m the mass of the mobile particles.
//!   For the 60° bumpy pile, whose row-1 particles each carry (L1+1)/2 m0 g, this gives
//!   V(1) = L1/(L1+1) = 1 − 1/(L1+1): the paper's "V = 1" counts only the force from below
//!   (f_z = d0 σ_zz), while the contact average sees (load below + load above)/2.

pub mod fields;
pub mod profile;

use crate::model::Walls;
use crate::model::{ContactLaw, ParticleInfo, Particles, WALL_BOTTOM, WALL_LEFT, WALL_RIGHT};
use crate::neighbor::NeighborList;
use serde::{Deserialize, Serialize};

/// One contact; `j` is a particle id, or a wall code (−1 bottom, −2 left, −3 right).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    pub i: usize,
    pub j: i64,
    /// Unit normal from i towards j (or towards the wall).
    pub nx: f64,
    pub nz: f64,
    /// Overlap δ (m), positive in contact.
    pub overlap: f64,
    /// Normal force (N), positive repulsive, dashpot included.
    pub fn_: f64,
    /// Force on i (N), normal and tangential.
    pub fx: f64,
    pub fz: f64,
    /// Tangential force on i (N) along t = (−nz, nx); 0 without friction.
    pub ft: f64,
    /// The contact slides: |ft| = mu·fn (Coulomb limit); false without friction.
    pub sliding: bool,
}

impl Contact {
    pub fn is_wall(&self) -> bool {
        self.j < 0
    }
}

/// Per-particle record as in `particles.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleRecord {
    pub id: usize,
    pub row: usize,
    pub index: usize,
    pub x: f64,
    pub z: f64,
    pub d: f64,
    pub mass: f64,
    pub fixed: bool,
    /// Held in x by a side wall (not a column of particles.csv; derived from the scene).
    #[serde(skip)]
    pub x_fixed: bool,
    /// Sum of the contact forces on the particle, walls included (N).
    pub fx: f64,
    pub fz: f64,
}

/// Stress of one particle as in `stress.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StressRecord {
    pub id: usize,
    pub row: usize,
    #[serde(rename = "X")]
    pub x_scaled: f64,
    /// σ components (N/m, 2D stress), compression positive.
    pub sxx: f64,
    pub szz: f64,
    pub sxz: f64,
    #[serde(rename = "V")]
    pub v: f64,
    #[serde(rename = "H")]
    pub h: f64,
    #[serde(rename = "Q")]
    pub q: f64,
    /// Principal values of S (dimensionless), smax ≥ smin.
    pub smax: f64,
    pub smin: f64,
    /// Angle of the major axis from the horizontal, counter-clockwise, in degrees [0, 180)
    /// (NaN, an empty cell in stress.csv, where S is isotropic: no major axis).
    #[serde(with = "crate::io::undefined_cell")]
    pub phi: f64,
    /// smin/smax (NaN, an empty cell in stress.csv, where smax = 0: no contacts).
    #[serde(with = "crate::io::undefined_cell")]
    pub s: f64,
}

/// Scale of the pile for S = σ l/(m g).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scale {
    pub l: f64,
    pub x_left: f64,
    pub mass: f64,
    pub g: f64,
}

/// Where two particles touch: n from i to j, the overlap, the relative velocity v_j − v_i
/// and its normal part. One place for the frictionless observation and the frictional pass.
pub(crate) struct Touch {
    pub nx: f64,
    pub nz: f64,
    pub delta: f64,
    pub dvx: f64,
    pub dvz: f64,
    pub vn: f64,
}

/// The touch of pair (i, j), None when it does not touch.
#[inline]
pub(crate) fn pair_touch(p: &Particles, i: usize, j: usize) -> Option<Touch> {
    let dx = p.x[j] - p.x[i];
    let dz = p.z[j] - p.z[i];
    let reach = p.radius[i] + p.radius[j];
    let r2 = dx * dx + dz * dz;
    if r2 >= reach * reach {
        return None;
    }
    let r = r2.sqrt();
    let (nx, nz) = (dx / r, dz / r);
    let (dvx, dvz) = (p.vx[j] - p.vx[i], p.vz[j] - p.vz[i]);
    Some(Touch {
        nx,
        nz,
        delta: reach - r,
        dvx,
        dvz,
        vn: dvx * nx + dvz * nz,
    })
}

/// Contacts with positive overlap of the current state, with forces from the law.
pub fn contacts(
    p: &Particles,
    nl: &NeighborList,
    law: &ContactLaw,
    walls: &Walls,
    info: &[ParticleInfo],
) -> Vec<Contact> {
    let mut out = Vec::new();
    let mut push_pair = |i: usize, j: usize| {
        let Some(Touch {
            nx, nz, delta, vn, ..
        }) = pair_touch(p, i, j)
        else {
            return;
        };
        let reff = crate::model::law::reff(p.radius[i], p.radius[j]);
        let f = law.normal_force(delta, vn, reff);
        out.push(Contact {
            i,
            j: j as i64,
            nx,
            nz,
            overlap: delta,
            fn_: f,
            fx: -f * nx,
            fz: -f * nz,
            ft: 0.0,
            sliding: false,
        });
    };
    candidate_pairs(p, nl, &mut push_pair);
    if let Some(zw) = walls.bottom {
        for i in p.first_mobile..p.len() {
            if let Some(c) = bottom_wall_contact(i, p.z[i], p.vz[i], p.radius[i], zw, law) {
                out.push(c);
            }
        }
    }
    add_side_wall_reactions(&mut out, info, p.len(), walls);
    out
}

/// Every pair of the list `nl`, in list order, or of a fresh list if `nl` would need a
/// rebuild: observation must not depend on when the list was last rebuilt (a stale list
/// may miss a new contact; a fresh one has the same pairs in contact).
pub fn candidate_pairs(p: &Particles, nl: &NeighborList, f: &mut dyn FnMut(usize, usize)) {
    if nl.needs_rebuild(p) {
        let mut fresh = NeighborList::new(nl.skin());
        fresh.build(p);
        fresh.pairs().for_each(|(i, j)| f(i, j));
    } else {
        nl.pairs().for_each(|(i, j)| f(i, j));
    }
}

/// A side wall holds its particle in x: in the static state its reaction balances the x
/// force of the particle's other contacts. Added as a wall contact with zero overlap.
pub fn add_side_wall_reactions(
    contacts: &mut Vec<Contact>,
    info: &[ParticleInfo],
    n: usize,
    walls: &Walls,
) {
    let mut sum_fx = vec![0.0; n];
    for c in contacts.iter() {
        sum_fx[c.i] += c.fx;
        if c.j >= 0 {
            sum_fx[c.j as usize] -= c.fx;
        }
    }
    if walls.left.is_none() && walls.right.is_none() {
        return;
    }
    for p in info.iter().filter(|p| p.x_fixed) {
        let reaction = -sum_fx[p.id];
        let left = p.index == 1;
        let nx = if left { -1.0 } else { 1.0 };
        contacts.push(Contact {
            i: p.id,
            j: if left { WALL_LEFT } else { WALL_RIGHT },
            nx,
            nz: 0.0,
            overlap: 0.0,
            fn_: -reaction * nx,
            fx: reaction,
            fz: 0.0,
            ft: 0.0,
            sliding: false,
        });
    }
}

/// Sum of contact forces per particle (N), walls included.
pub fn contact_force_sums(n: usize, contacts: &[Contact]) -> (Vec<f64>, Vec<f64>) {
    let (mut fx, mut fz) = (vec![0.0; n], vec![0.0; n]);
    for c in contacts {
        fx[c.i] += c.fx;
        fz[c.i] += c.fz;
        if c.j >= 0 {
            fx[c.j as usize] -= c.fx;
            fz[c.j as usize] -= c.fz;
        }
    }
    (fx, fz)
}

/// Torque of the contacts on each particle (N m, counter-clockwise): f_t times the lever,
/// r − δ/2 at a particle contact (both partners turn the same way) and the full radius at
/// the bottom wall (LAMMPS's `fix wall/gran`, see `force::friction`); 0 without friction.
pub fn torque_sums(radius: &[f64], contacts: &[Contact]) -> Vec<f64> {
    let mut t = vec![0.0; radius.len()];
    for c in contacts {
        if c.j >= 0 {
            t[c.i] += (radius[c.i] - 0.5 * c.overlap) * c.ft;
            t[c.j as usize] += (radius[c.j as usize] - 0.5 * c.overlap) * c.ft;
        } else if c.j == WALL_BOTTOM {
            t[c.i] += radius[c.i] * c.ft;
        }
    }
    t
}

/// Cell area V_i of a disc of diameter d (m²): (√3/2) d².
pub fn cell_area(d: f64) -> f64 {
    0.5 * 3f64.sqrt() * d * d
}

/// Σ_c q_c ⊗ f_c per particle as (xx, zz, xz, zx), not yet divided by −V_i.
pub fn moment_sums(radius: &[f64], contacts: &[Contact]) -> Vec<[f64; 4]> {
    let mut m = vec![[0.0; 4]; radius.len()];
    for c in contacts {
        let qi = radius[c.i] - 0.5 * c.overlap;
        let (qx, qz) = (qi * c.nx, qi * c.nz);
        let a = &mut m[c.i];
        a[0] += qx * c.fx;
        a[1] += qz * c.fz;
        a[2] += qx * c.fz;
        a[3] += qz * c.fx;
        if c.j >= 0 {
            let j = c.j as usize;
            let qj = radius[j] - 0.5 * c.overlap;
            // q_j = −qj n, f_j = −f_i: the product keeps its sign.
            let (qx, qz) = (qj * c.nx, qj * c.nz);
            let b = &mut m[j];
            b[0] += qx * c.fx;
            b[1] += qz * c.fz;
            b[2] += qx * c.fz;
            b[3] += qz * c.fx;
        }
    }
    m
}

/// Per-particle σ (xx, zz, xz), compression positive, symmetrised.
pub fn sigma(diameter: &[f64], contacts: &[Contact]) -> Vec<[f64; 3]> {
    let radius: Vec<f64> = diameter.iter().map(|d| 0.5 * d).collect();
    moment_sums(&radius, contacts)
        .iter()
        .zip(diameter)
        .map(|(m, &d)| {
            let v = cell_area(d);
            [-m[0] / v, -m[1] / v, -0.5 * (m[2] + m[3]) / v]
        })
        .collect()
}

/// Principal values (max, min) and angle of the major axis (degrees, [0, 180)) of a
/// symmetric 2×2 tensor.
pub fn principal(xx: f64, zz: f64, xz: f64) -> (f64, f64, f64) {
    let plus = 0.5 * (xx + zz);
    let minus = 0.5 * (xx - zz);
    let rad = (minus * minus + xz * xz).sqrt();
    let mut phi = 0.5 * (2.0 * xz).atan2(xx - zz);
    if phi < 0.0 {
        phi += std::f64::consts::PI;
    }
    let mut deg = phi.to_degrees();
    if deg >= 180.0 {
        deg -= 180.0;
    }
    (plus + rad, plus - rad, deg)
}

/// Stress records for every particle.
pub fn stress_records(
    particles: &[ParticleRecord],
    contacts: &[Contact],
    scale: &Scale,
) -> Vec<StressRecord> {
    let d: Vec<f64> = particles.iter().map(|p| p.d).collect();
    let sig = sigma(&d, contacts);
    let unit = scale.l / (scale.mass * scale.g);
    particles
        .iter()
        .zip(sig)
        .map(|(p, s)| {
            let (v, h, q) = (s[1] * unit, s[0] * unit, s[2] * unit);
            let (smax, smin, phi) = principal(h, v, q);
            StressRecord {
                id: p.id,
                row: p.row,
                x_scaled: (p.x - scale.x_left) / scale.l,
                sxx: s[0],
                szz: s[1],
                sxz: s[2],
                v,
                h,
                q,
                smax,
                smin,
                phi: if smax != smin { phi } else { f64::NAN },
                s: if smax != 0.0 { smin / smax } else { f64::NAN },
            }
        })
        .collect()
}

/// Invariants every static state must satisfy, with their measured values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Invariants {
    /// Weight of the mobile particles, Σ m_i g (N).
    pub weight: f64,
    /// Vertical force the base exerts on the pile: fixed particles and the bottom wall (N).
    pub base_force: f64,
    /// |base_force − weight| / weight.
    pub base_error: f64,
    /// max over components of |Σ σ_i V_i + Σ_c l_c ⊗ f_c| / max |Σ_c l_c ⊗ f_c|
    /// (l_c the branch vector r_j − r_i, or centre to contact point for a wall).
    pub virial_error: f64,
}

pub fn invariants(particles: &[ParticleRecord], contacts: &[Contact], g: f64) -> Invariants {
    let weight: f64 = particles
        .iter()
        .filter(|p| !p.fixed)
        .map(|p| p.mass * g)
        .sum();
    let fixed: Vec<bool> = particles.iter().map(|p| p.fixed).collect();
    let mut base = 0.0;
    let mut w = [0.0f64; 4];
    for c in contacts {
        let (lx, lz) = if c.j >= 0 {
            let j = c.j as usize;
            (
                particles[j].x - particles[c.i].x,
                particles[j].z - particles[c.i].z,
            )
        } else {
            let q = 0.5 * particles[c.i].d - 0.5 * c.overlap;
            (q * c.nx, q * c.nz)
        };
        w[0] += lx * c.fx;
        w[1] += lz * c.fz;
        w[2] += lx * c.fz;
        w[3] += lz * c.fx;
        if c.j == WALL_BOTTOM {
            base += c.fz;
        } else if c.j >= 0 {
            let j = c.j as usize;
            if fixed[j] && !fixed[c.i] {
                base += c.fz;
            } else if fixed[c.i] && !fixed[j] {
                base -= c.fz;
            }
        }
    }
    let d: Vec<f64> = particles.iter().map(|p| p.d).collect();
    let sig = sigma(&d, contacts);
    let mut sv = [0.0f64; 4];
    for (s, p) in sig.iter().zip(particles) {
        let v = cell_area(p.d);
        sv[0] += s[0] * v;
        sv[1] += s[1] * v;
        sv[2] += s[2] * v;
        sv[3] += s[2] * v;
    }
    let wmax = w
        .iter()
        .map(|x| x.abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    // σ is symmetrised, so compare with the symmetrised virial.
    let wsym = [w[0], w[1], 0.5 * (w[2] + w[3]), 0.5 * (w[2] + w[3])];
    let virial_error = (0..4).map(|k| (sv[k] + wsym[k]).abs()).fold(0.0, f64::max) / wmax;
    Invariants {
        weight,
        base_force: base,
        base_error: (base - weight).abs() / weight,
        virial_error,
    }
}

/// Effective radius of a contact (a wall's partner is the particle alone), for laws that
/// depend on it.
pub fn contact_reff(radius: &[f64], c: &Contact) -> f64 {
    if c.j >= 0 {
        crate::model::law::reff(radius[c.i], radius[c.j as usize])
    } else {
        crate::model::law::reff_wall(radius[c.i])
    }
}

/// Contact key for network comparison: (min, max) for pairs, (i, wall code) for walls.
pub fn contact_key(c: &Contact) -> (i64, i64) {
    if c.j >= 0 {
        let (a, b) = (c.i as i64, c.j);
        (a.min(b), a.max(b))
    } else {
        (c.i as i64, c.j)
    }
}

/// Contact of a particle with the flat bottom wall from its position and velocity, exactly
/// as the native force loop computes it (the native observables, and peers whose dumps do not
/// list wall contacts).
pub fn bottom_wall_contact(
    i: usize,
    z: f64,
    vz: f64,
    radius: f64,
    z_wall: f64,
    law: &ContactLaw,
) -> Option<Contact> {
    let pen = radius - (z - z_wall);
    if pen > 0.0 {
        let f = law.normal_force(pen, vz, crate::model::law::reff_wall(radius));
        Some(Contact {
            i,
            j: crate::model::WALL_BOTTOM,
            nx: 0.0,
            nz: -1.0,
            overlap: pen,
            fn_: f,
            fx: 0.0,
            fz: f,
            ft: 0.0,
            sliding: false,
        })
    } else {
        None
    }
}
