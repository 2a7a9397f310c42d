//! Cell list plus Verlet list with a skin, kept in memory between rebuilds.
//!
//! The list holds every pair (i < j, not both fixed) whose centres are closer than
//! r_i + r_j + skin. It stays valid until some particle has moved more than skin/2 since the
//! last build, which is what `needs_rebuild` tests. Piles barely move once settled, so
//! rebuilds are rare and the force loop reads one flat array of pairs.

use crate::model::Particles;

#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// Pairs (i, j), i < j, in a deterministic order.
    pub pairs: Vec<(u32, u32)>,
    skin: f64,
    x_ref: Vec<f64>,
    z_ref: Vec<f64>,
    // Scratch of the cell sort, kept to avoid allocation at rebuilds.
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cell_of: Vec<u32>,
    /// Number of builds so far (diagnostics).
    pub builds: u64,
}

impl NeighborList {
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Bytes held by the list and its scratch.
    pub fn memory_bytes(&self) -> usize {
        8 * self.pairs.capacity()
            + 8 * (self.x_ref.capacity() + self.z_ref.capacity())
            + 4 * (self.cell_start.capacity()
                + self.cell_items.capacity()
                + self.cell_of.capacity())
    }

    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// True when a particle has moved more than half the skin since the last build.
    pub fn needs_rebuild(&self, p: &Particles) -> bool {
        if self.x_ref.len() != p.len() {
            return true;
        }
        let lim2 = 0.25 * self.skin * self.skin;
        // A branch-free maximum vectorises; the early exit of `any` would not.
        let f = p.first_mobile;
        let max2 = p.x[f..]
            .iter()
            .zip(&p.z[f..])
            .zip(self.x_ref[f..].iter().zip(&self.z_ref[f..]))
            .map(|((x, z), (x0, z0))| (x - x0) * (x - x0) + (z - z0) * (z - z0))
            .fold(0.0, f64::max);
        max2.is_nan() || max2 > lim2
    }

    /// Rebuild from scratch with a uniform cell grid of side 2 r_max + skin.
    pub fn build(&mut self, p: &Particles) {
        let n = p.len();
        self.builds += 1;
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&p.x);
        self.z_ref.clear();
        self.z_ref.extend_from_slice(&p.z);
        self.pairs.clear();
        if n == 0 {
            return;
        }
        let rmax = p.radius.iter().cloned().fold(0.0, f64::max);
        let mut cell = 2.0 * rmax + self.skin;
        let (mut xmin, mut xmax, mut zmin, mut zmax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for i in 0..n {
            xmin = xmin.min(p.x[i]);
            xmax = xmax.max(p.x[i]);
            zmin = zmin.min(p.z[i]);
            zmax = zmax.max(p.z[i]);
        }
        // A blown-up state can spread particles over kilometres: never allocate more than a
        // few cells per particle (larger cells keep the list correct, only slower).
        let max_cells = (4 * n).max(64) as f64;
        let area = ((xmax - xmin) / cell + 1.0) * ((zmax - zmin) / cell + 1.0);
        if area.is_nan() || area > max_cells {
            let grow = (area / max_cells).sqrt();
            cell *= if grow.is_finite() { grow } else { 1.0 };
        }
        let nx = (((xmax - xmin) / cell).floor() as usize + 1).clamp(1, 1 << 14);
        let nz = (((zmax - zmin) / cell).floor() as usize + 1).clamp(1, 1 << 14);
        let ncell = nx * nz;
        let cell_index = |x: f64, z: f64| -> usize {
            let cx = (((x - xmin) / cell) as usize).min(nx - 1);
            let cz = (((z - zmin) / cell) as usize).min(nz - 1);
            cz * nx + cx
        };
        // Counting sort of particles into cells.
        self.cell_of.clear();
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for i in 0..n {
            let c = cell_index(p.x[i], p.z[i]);
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        let mut fill: Vec<u32> = self.cell_start[..ncell].to_vec();
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            self.cell_items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        // Each particle looks at its own cell and the 8 around it, keeping j > i.
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            let (cx, cz) = ((c % nx) as isize, (c / nx) as isize);
            for dz in -1..=1isize {
                let zz = cz + dz;
                if zz < 0 || zz >= nz as isize {
                    continue;
                }
                for dx in -1..=1isize {
                    let xx = cx + dx;
                    if xx < 0 || xx >= nx as isize {
                        continue;
                    }
                    let cc = zz as usize * nx + xx as usize;
                    for k in self.cell_start[cc]..self.cell_start[cc + 1] {
                        let j = self.cell_items[k as usize] as usize;
                        if j <= i || (i < p.first_mobile && j < p.first_mobile) {
                            continue;
                        }
                        let reach = p.radius[i] + p.radius[j] + self.skin;
                        let ddx = p.x[j] - p.x[i];
                        let ddz = p.z[j] - p.z[i];
                        if ddx * ddx + ddz * ddz < reach * reach {
                            self.pairs.push((i as u32, j as u32));
                        }
                    }
                }
            }
        }
        // Sorting makes the order (and so the floating-point sums) independent of the grid.
        self.pairs.sort_unstable();
    }
}
