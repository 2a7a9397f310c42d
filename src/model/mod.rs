//! The physical model: particles (structure of arrays), walls, and the contact law.
//!
//! Only what the paper's model needs: a linear normal spring k·δ plus a normal dashpot
//! mu·v_n, no tangential force, no rotation. Immobile particles and walls are partners of
//! infinite mass (their inverse mass is zero and they are never integrated).

pub mod law;

pub use law::ContactLaw;

/// Identity and role of one particle; not touched by the hot loop.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleInfo {
    /// Counts particles row by row from the lower left, row 0 first, starting at 0.
    pub id: usize,
    /// Row M (0 is the bottom row).
    pub row: usize,
    /// Position in the row counted from the left, starting at 1 (the paper counts from 1).
    pub index: usize,
    /// Immobile (bumpy base): infinite mass, never integrated.
    pub fixed: bool,
    /// Held in x by a side wall (outermost row-0 particles on a flat base).
    pub x_fixed: bool,
}

/// Walls present in a scene. Side walls are constraints on the outermost row-0 particles;
/// their positions are recorded for drawing and for the peers' decks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Walls {
    /// Height of the flat bottom wall (m), if any.
    pub bottom: Option<f64>,
    /// x of the left and right side walls (m), if any.
    pub left: Option<f64>,
    pub right: Option<f64>,
}

/// Contact partner codes for walls, as written in `contacts.csv` column `j`.
pub const WALL_BOTTOM: i64 = -1;
pub const WALL_LEFT: i64 = -2;
pub const WALL_RIGHT: i64 = -3;

/// Hot arrays of the simulation, indexed by particle id. Fixed particles form the prefix
/// `0..first_mobile` (they are row 0, which comes first), so integration loops run over
/// `first_mobile..n` only.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vz: Vec<f64>,
    pub fx: Vec<f64>,
    pub fz: Vec<f64>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    /// Inverse mass along x; zero for fixed and x-held particles.
    pub inv_mx: Vec<f64>,
    /// Inverse mass along z; zero for fixed particles.
    pub inv_mz: Vec<f64>,
    pub first_mobile: usize,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Inverse masses from the masses and roles: zero for fixed particles, and along x for
    /// particles held by a side wall.
    pub fn set_inverse_masses(&mut self, info: &[ParticleInfo]) {
        for (i, inf) in info.iter().enumerate() {
            if inf.fixed {
                self.inv_mx[i] = 0.0;
                self.inv_mz[i] = 0.0;
            } else {
                self.inv_mz[i] = 1.0 / self.mass[i];
                self.inv_mx[i] = if inf.x_fixed { 0.0 } else { 1.0 / self.mass[i] };
            }
        }
    }

    /// Kinetic energy of the mobile particles (J).
    pub fn kinetic_energy(&self) -> f64 {
        (self.first_mobile..self.len())
            .map(|i| 0.5 * self.mass[i] * (self.vx[i] * self.vx[i] + self.vz[i] * self.vz[i]))
            .sum()
    }
}
