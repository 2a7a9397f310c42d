//! Rotation of the discs of a frictional scene (a frictionless scene has none: no state, no
//! work). ω is a scalar (counter-clockwise in the x–z plane), integrated by the scheme that
//! integrates v, with the torque of the last force evaluation; immobile particles never
//! rotate (they are the prefix `0..first_mobile`, which no loop here touches).

use crate::model::Particles;

/// Angular velocities and torques of the particles, and their moment of inertia.
#[derive(Debug, Clone)]
pub struct Spin {
    /// ω (rad/s), counter-clockwise.
    pub omega: Vec<f64>,
    /// Torque (N m) of the last force evaluation, counter-clockwise.
    pub torque: Vec<f64>,
    /// I / (m r²): 0.5 for a disc, 0.4 for a sphere (LAMMPS `fix nve/sphere`'s `inertia`).
    pub shape: f64,
}

impl Spin {
    /// At rest; `factor` is I/(m d²) (`scene::Inertia::factor`).
    pub fn new(n: usize, factor: f64) -> Spin {
        Spin {
            omega: vec![0.0; n],
            torque: vec![0.0; n],
            shape: 4.0 * factor,
        }
    }

    /// ω += h τ / I on the mobile particles, with LAMMPS's `fix nve/sphere` operations
    /// (dtf / inertia / (r² m) · τ), so that the radius and mass of the current step count
    /// (polydisperse growth changes both).
    pub fn kick(&mut self, p: &Particles, h: f64) {
        let f = p.first_mobile;
        let w = self.omega[f..].iter_mut().zip(&self.torque[f..]);
        for ((w, t), (r, m)) in w.zip(p.radius[f..].iter().zip(&p.mass[f..])) {
            *w += h / self.shape / (r * r * m) * t;
        }
    }

    /// Moment of inertia of particle i (kg m²).
    pub fn inertia(&self, p: &Particles, i: usize) -> f64 {
        self.shape * p.mass[i] * p.radius[i] * p.radius[i]
    }

    /// Rotational kinetic energy of the mobile particles (J).
    pub fn kinetic_energy(&self, p: &Particles) -> f64 {
        (p.first_mobile..p.len())
            .map(|i| 0.5 * self.inertia(p, i) * self.omega[i] * self.omega[i])
            .sum()
    }
}

/// Constants of the frictional contact that bound the time step.
#[derive(Debug, Clone, Copy)]
pub struct ContactModes {
    /// Normal stiffness k (N/m) and dashpot eta (kg/s).
    pub k: f64,
    pub eta: f64,
    /// Tangential spring kt (N/m) and dashpot gamma_t (kg/s).
    pub kt: f64,
    pub gamma_t: f64,
    /// I / (m d²).
    pub factor: f64,
}

/// Angular frequency and a damping ratio of the stiffest mode of a close-packed triangular
/// lattice of discs of mass `m` with normal springs k, tangential springs kt and rotation:
/// the largest eigenvalue over the Brillouin zone of its 3×3 dynamical matrix in
/// (u_x, u_z, r θ) (Bloch analysis). Per pair of opposite neighbours along n (t ⊥ n) at
/// phase φ = q·R the contact adds k 2(1 − cos φ) n nᵀ to the translations and, from
/// δ_t = (u_i − u_j)·t + r θ_i + r θ_j, kt [2(1 − cos φ) t tᵀ, 2i sin φ t; ·, 2(1 + cos φ)];
/// the factor i on r θ makes the matrix real. Uniform rotation alone gives 12 kt / (I/r²),
/// for discs with kt = 2k/7 already 6.9 k/m, stiffer than the frictionless 6 k/m.
///
/// The damping matrix is (eta/k) K_n + (gamma_t/kt) K_t, so no mode has a ratio c/k above
/// max(eta/k, gamma_t/kt): the returned ζ = max(...) ω/2 bounds every mode's damping, and
/// the scheme's limit at that ζ is the conservative one (damping lowers the limit).
pub fn stiffest_mode(c: &ContactModes, m: f64) -> (f64, f64) {
    let beta = 4.0 * c.factor; // I / (m r²): the "mass" of r θ over m
    let n_grid = 48;
    let mut best: f64 = 0.0;
    for s1 in 0..n_grid {
        for s2 in 0..n_grid {
            let (q1, q2) = (s1 as f64 / n_grid as f64, s2 as f64 / n_grid as f64);
            let mut a = [[0.0f64; 3]; 3];
            // Neighbours a1, a2, a2 − a1 (and their opposites) at 0°, 60°, 120°.
            for (dir, phase) in [(0.0f64, q1), (60.0, q2), (120.0, q2 - q1)] {
                let phi = std::f64::consts::TAU * phase;
                let (n, t) = {
                    let (s, co) = dir.to_radians().sin_cos();
                    ([co, s], [-s, co])
                };
                let (cs, sn) = (phi.cos(), phi.sin());
                for r in 0..2 {
                    for col in 0..2 {
                        a[r][col] +=
                            2.0 * (1.0 - cs) * (c.k * n[r] * n[col] + c.kt * t[r] * t[col]);
                    }
                    a[r][2] -= 2.0 * sn * c.kt * t[r];
                }
                a[2][2] += 2.0 * (1.0 + cs) * c.kt;
            }
            // M^(−1/2) A M^(−1/2), masses (m, m, β m).
            for (r, row) in a.iter_mut().enumerate() {
                for (col, v) in row.iter_mut().enumerate() {
                    let sr = if r == 2 { beta.sqrt() } else { 1.0 };
                    let sc = if col == 2 { beta.sqrt() } else { 1.0 };
                    *v /= m * sr * sc;
                }
            }
            a[2][0] = a[0][2];
            a[2][1] = a[1][2];
            best = best.max(largest_eigenvalue(&a));
        }
    }
    let w = best.sqrt();
    let ratio = (c.eta / c.k).max(c.gamma_t / c.kt);
    (w, 0.5 * ratio * w)
}

/// Largest eigenvalue of a symmetric 3×3 matrix (the trigonometric closed form).
fn largest_eigenvalue(a: &[[f64; 3]; 3]) -> f64 {
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p == 0.0 {
        return q;
    }
    let b = |r: usize, c: usize| (a[r][c] - if r == c { q } else { 0.0 }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1))
        - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let phi = (0.5 * det).clamp(-1.0, 1.0).acos() / 3.0;
    q + 2.0 * p * phi.cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without tangential springs the lattice's stiffest mode is the frictionless 6 k/m
    /// (the M point, `Linear::stiffest_mode`); uniform rotation alone is 12 kt/(β m).
    #[test]
    fn lattice_limits() {
        let m = 1e-5;
        let mut c = ContactModes {
            k: 66.7,
            eta: 0.0,
            kt: 1e-12,
            gamma_t: 0.0,
            factor: 0.125,
        };
        let (w, _) = stiffest_mode(&c, m);
        // The grid (48 × 48) holds the M point (q1, q2) = (1/2, 0) exactly.
        assert!(
            (w * w / (6.0 * c.k / m) - 1.0).abs() < 1e-9,
            "{}",
            w * w * m / c.k
        );
        c.k = 1e-12;
        c.kt = 66.7;
        let (w, _) = stiffest_mode(&c, m);
        assert!((w * w / (12.0 * c.kt / (0.5 * m)) - 1.0).abs() < 1e-9);
    }
}
