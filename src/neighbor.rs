//! Cell list plus Verlet list with a skin, kept in memory between rebuilds.
//!
//! The list holds every pair (i < j, not both fixed) whose centres are closer than
//! r_i + r_j + skin. It stays valid until some particle has moved more than skin/2 since the
//! last build, which is what `needs_rebuild` tests. Piles barely move once settled, so
//! rebuilds are rare and the force loop reads one flat array of pairs.

use crate::model::Particles;

/// The pair arrays are private: the force kernel's unchecked SIMD loads trust them, so no
/// safe code outside this module may change them.
///
/// ```compile_fail
/// let mut nl = pilestress::neighbor::NeighborList::new(0.2);
/// nl.pi.push(1_000_000); // an index far beyond any particle: refused by the compiler
/// ```
///
/// ```compile_fail
/// let mut nl = pilestress::neighbor::NeighborList::new(0.2);
/// nl.reach.clear(); // a length the kernel would not expect
/// ```
///
/// ```
/// let nl = pilestress::neighbor::NeighborList::new(0.2);
/// assert!(nl.pi().is_empty() && nl.pj().is_empty() && nl.reach().is_empty());
/// ```
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// Pairs (pi[q], pj[q]), pi < pj, sorted by (i, j) so the order (and so the
    /// floating-point sums) does not depend on the cell grid. Two flat index arrays: the
    /// layout the vectorised force kernel reads. Private, as `reach` and the slot rows:
    /// the kernel's unchecked SIMD loads trust that every index is below the particle
    /// count the list was built for, and that `pi`, `pj`, `reach` have one length, which
    /// only `build` and `prepare` establish; safe code outside this module reads them
    /// through the accessors and cannot break that.
    pi: Vec<u32>,
    pj: Vec<u32>,
    /// Pairs by particle, for the gather of pass 2 of the pair loop, as fixed-width rows
    /// (so the per-particle loops have one trip count and predict): row i of `in_slots`
    /// (width `in_width`) holds, in list order, the pairs with i as second index, row i of
    /// `out_slots` (width `out_width`) those with i as first index; unused slots hold the
    /// pair count m, an index whose force is −0.0 by convention (see `force::kernel`).
    /// Private: the force kernel's unchecked loads rely on every slot being at most m.
    in_slots: Vec<u32>,
    out_slots: Vec<u32>,
    in_width: usize,
    out_width: usize,
    /// r_i + r_j of each pair, for the current radii (see `prepare`).
    reach: Vec<f64>,
    /// Radii at the last build, and the radii `reach` was computed with.
    r_build: Vec<f64>,
    r_reach: Vec<f64>,
    /// Largest radius growth from `r_build` to `r_reach`.
    growth: f64,
    skin: f64,
    x_ref: Vec<f64>,
    z_ref: Vec<f64>,
    // Scratch of the cell sort, kept to avoid allocation at rebuilds.
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cell_of: Vec<u32>,
    /// Counting-sort scratch shared by the cell sort and the per-particle rows.
    fill: Vec<u32>,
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
        4 * (self.pi.capacity() + self.pj.capacity())
            + 4 * (self.in_slots.capacity() + self.out_slots.capacity())
            + 8 * (self.reach.capacity() + self.r_build.capacity() + self.r_reach.capacity())
            + 8 * (self.x_ref.capacity() + self.z_ref.capacity())
            + 4 * (self.cell_start.capacity()
                + self.cell_items.capacity()
                + self.cell_of.capacity())
    }

    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// The pairs (i, j), i < j, in list order.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.pi
            .iter()
            .zip(&self.pj)
            .map(|(&i, &j)| (i as usize, j as usize))
    }

    /// First indices of the pairs, in list order.
    pub fn pi(&self) -> &[u32] {
        &self.pi
    }

    /// Second indices of the pairs, in list order.
    pub fn pj(&self) -> &[u32] {
        &self.pj
    }

    /// r_i + r_j of each pair, for the radii of the last `prepare`.
    pub fn reach(&self) -> &[f64] {
        &self.reach
    }

    /// Rows of pairs where each particle is second, and their width (see the field docs).
    pub fn in_slots(&self) -> (&[u32], usize) {
        (&self.in_slots, self.in_width)
    }

    /// Rows of pairs where each particle is first, and their width.
    pub fn out_slots(&self) -> (&[u32], usize) {
        (&self.out_slots, self.out_width)
    }

    /// True when the list was last built for a system of `n` particles, so all its indices
    /// are below `n`.
    pub fn built_for(&self, n: usize) -> bool {
        self.x_ref.len() == n
    }

    /// Makes the list valid for `p`: rebuilt if needed, else `reach` refreshed if radii
    /// changed (polydisperse growth). Called before every force evaluation.
    pub fn prepare(&mut self, p: &Particles) {
        self.prepare_moved(p, None);
    }

    /// `prepare`, given the largest squared displacement of a mobile particle from
    /// `reference` when the caller has it (the fused Verlet step computes it during the
    /// drift, as `moved_too_far` would: the same squares, and a max is exact in any order).
    pub fn prepare_moved(&mut self, p: &Particles, max2: Option<f64>) {
        // One comparison of the radii per step in the common case (unchanged since `reach`
        // was computed); the growth since the build is then the one stored with `reach`.
        let valid = self.x_ref.len() == p.len() && self.r_reach.len() == p.len();
        if valid && !same_bits(&p.radius, &self.r_reach) {
            self.refresh_reach(p);
        }
        let due = !valid
            || match max2 {
                Some(max2) => self.beyond(max2, self.growth),
                None => self.moved_too_far(p, self.growth),
            };
        if due {
            self.build(p);
        }
    }

    /// Whether `prepare_moved(p, Some(max2))` would rebuild, for a `p` of the last
    /// `prepare`'s length and radii (the fused steps then skip the call, and keep the
    /// positions off `p` until it is due).
    pub fn beyond_skin(&self, max2: f64) -> bool {
        self.beyond(max2, self.growth)
    }

    /// Positions at the last build, from which displacements are measured.
    pub fn reference(&self) -> (&[f64], &[f64]) {
        (&self.x_ref, &self.z_ref)
    }

    fn refresh_reach(&mut self, p: &Particles) {
        self.reach.clear();
        self.reach.extend(
            self.pi
                .iter()
                .zip(&self.pj)
                .map(|(&i, &j)| p.radius[i as usize] + p.radius[j as usize]),
        );
        self.r_reach.clear();
        self.r_reach.extend_from_slice(&p.radius);
        self.growth = max_growth(&p.radius, &self.r_build);
    }

    /// True when the list may miss a contact: a gap can have closed by at most twice the
    /// largest displacement plus twice the largest radius growth since the last build, and the
    /// list holds every gap below the skin.
    pub fn needs_rebuild(&self, p: &Particles) -> bool {
        if self.x_ref.len() != p.len() || self.r_build.len() != p.len() {
            return true;
        }
        self.moved_too_far(p, max_growth(&p.radius, &self.r_build))
    }

    /// `needs_rebuild`, given the largest squared displacement of a mobile particle from
    /// `reference` (FIRE's fused move computes it as `moved_too_far` would): the same answer.
    pub fn needs_rebuild_moved(&self, p: &Particles, max2: f64) -> bool {
        if self.x_ref.len() != p.len() || self.r_build.len() != p.len() {
            return true;
        }
        self.beyond(max2, max_growth(&p.radius, &self.r_build))
    }

    /// The displacement half of `needs_rebuild`, given the radius growth since the build.
    fn moved_too_far(&self, p: &Particles, growth: f64) -> bool {
        if growth.is_nan() || growth >= 0.5 * self.skin {
            return true;
        }
        // A NaN coordinate is ignored here: the list stays index-valid, and the solver's
        // blow-up check (`Pile::check_sane`) stops such a run with a diagnosis.
        let f = p.first_mobile;
        let max2 = max_displacement2(&p.x[f..], &p.z[f..], &self.x_ref[f..], &self.z_ref[f..]);
        self.beyond(max2, growth)
    }

    /// Whether a largest squared displacement `max2` (NaN ignored, as in `moved_too_far`)
    /// and a radius growth leave a gap below the skin possibly unlisted.
    fn beyond(&self, max2: f64, growth: f64) -> bool {
        if growth.is_nan() || growth >= 0.5 * self.skin {
            return true;
        }
        let half = 0.5 * self.skin - growth;
        max2 > half * half
    }

    /// Rebuild from scratch with a uniform cell grid of side 2 r_max + skin.
    pub fn build(&mut self, p: &Particles) {
        let n = p.len();
        self.builds += 1;
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&p.x);
        self.z_ref.clear();
        self.z_ref.extend_from_slice(&p.z);
        self.r_build.clear();
        self.r_build.extend_from_slice(&p.radius);
        self.pi.clear();
        self.pj.clear();
        if n == 0 {
            self.index_by_particle(0);
            self.refresh_reach(p);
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
        let mut fill = std::mem::take(&mut self.fill);
        fill.clear();
        fill.extend_from_slice(&self.cell_start[..ncell]);
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            self.cell_items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        self.fill = fill;
        // Each particle looks at its own cell and the 8 around it, keeping j > i.
        for i in 0..n {
            let start = self.pj.len();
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
                            self.pj.push(j as u32);
                        }
                    }
                }
            }
            // i ascends in the outer loop: sorting each i's partners sorts the list by (i, j).
            self.pj[start..].sort_unstable();
            let found = self.pj.len() - start;
            self.pi.extend(std::iter::repeat_n(i as u32, found));
        }
        self.index_by_particle(n);
        self.refresh_reach(p);
    }

    /// The fixed-width rows `in_slots`, `out_slots`.
    fn index_by_particle(&mut self, n: usize) {
        let m = self.pi.len() as u32;
        let mut count = std::mem::take(&mut self.fill);
        count.clear();
        count.resize(n, 0);
        for (slots, width, idx) in [
            (&mut self.in_slots, &mut self.in_width, &self.pj),
            (&mut self.out_slots, &mut self.out_width, &self.pi),
        ] {
            count.iter_mut().for_each(|c| *c = 0);
            for &i in idx.iter() {
                count[i as usize] += 1;
            }
            // At least one slot, so rows are never empty (`chunks_exact` needs a width).
            let w = count.iter().copied().max().unwrap_or(0).max(1) as usize;
            *width = w;
            slots.clear();
            slots.resize(n * w, m);
            count.iter_mut().for_each(|c| *c = 0);
            for (q, &i) in idx.iter().enumerate() {
                let i = i as usize;
                slots[i * w + count[i] as usize] = q as u32;
                count[i] += 1;
            }
        }
        self.fill = count;
    }
}

/// Largest squared displacement (x − x0)² + (z − z0)² over the slices (0 if none; a NaN is
/// ignored), with four independent running maxima so that the loop vectorises: a max is
/// exact in any order, so the result does not depend on how the particles are split.
pub fn max_displacement2(xs: &[f64], zs: &[f64], x0s: &[f64], z0s: &[f64]) -> f64 {
    let d2 = |x: f64, z: f64, x0: f64, z0: f64| (x - x0) * (x - x0) + (z - z0) * (z - z0);
    let mut lanes = [0.0f64; 4];
    let (cx, cz) = (xs.chunks_exact(4), zs.chunks_exact(4));
    let (cx0, cz0) = (x0s.chunks_exact(4), z0s.chunks_exact(4));
    let tail = cx.remainder().len();
    for (((x, z), x0), z0) in cx.zip(cz).zip(cx0).zip(cz0) {
        for l in 0..4 {
            let d = d2(x[l], z[l], x0[l], z0[l]);
            lanes[l] = if d > lanes[l] { d } else { lanes[l] };
        }
    }
    for q in xs.len() - tail..xs.len() {
        let d = d2(xs[q], zs[q], x0s[q], z0s[q]);
        lanes[0] = if d > lanes[0] { d } else { lanes[0] };
    }
    lanes.iter().copied().fold(0.0, f64::max)
}

/// Largest r − r0 (0 when the radii are unchanged, the common case, checked first).
fn max_growth(r: &[f64], r0: &[f64]) -> f64 {
    if same_bits(r, r0) {
        0.0
    } else {
        r.iter().zip(r0).map(|(r, r0)| r - r0).fold(0.0, f64::max)
    }
}

/// Bitwise equality of two slices, branch-free so that it vectorises (it runs every step).
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .fold(0u64, |acc, (x, y)| acc | (x.to_bits() ^ y.to_bits()))
            == 0
}

#[cfg(test)]
mod tests {
    //! The list against brute force on random polydisperse configurations.

    use super::NeighborList;
    use crate::model::Particles;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeSet;

    /// `n` discs of diameters in [0.8, 1.2] at random in a box of about 0.8 discs per unit
    /// area (dense enough that most have neighbours), the first `fixed` immobile.
    fn random_discs(rng: &mut ChaCha8Rng, n: usize, fixed: usize) -> Particles {
        let side = (n as f64 / 0.8).sqrt();
        let mut p = Particles {
            first_mobile: fixed,
            ..Particles::default()
        };
        for _ in 0..n {
            p.x.push(rng.gen_range(0.0..side));
            p.z.push(rng.gen_range(0.0..side));
            p.radius.push(0.5 * rng.gen_range(0.8..1.2));
        }
        p
    }

    /// Pairs i < j, not both fixed, with centres closer than r_i + r_j + extra.
    fn brute(p: &Particles, extra: f64) -> BTreeSet<(usize, usize)> {
        let mut out = BTreeSet::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                if j < p.first_mobile {
                    continue;
                }
                let (dx, dz) = (p.x[j] - p.x[i], p.z[j] - p.z[i]);
                let reach = p.radius[i] + p.radius[j] + extra;
                if dx * dx + dz * dz < reach * reach {
                    out.insert((i, j));
                }
            }
        }
        out
    }

    fn listed(nl: &NeighborList) -> BTreeSet<(usize, usize)> {
        nl.pairs().collect()
    }

    /// Move every mobile particle by a random displacement of length below `amp`.
    fn shake(rng: &mut ChaCha8Rng, p: &mut Particles, amp: f64) {
        for i in p.first_mobile..p.len() {
            let (a, r) = (
                rng.gen_range(0.0..std::f64::consts::TAU),
                rng.gen_range(0.0..amp),
            );
            p.x[i] += r * a.cos();
            p.z[i] += r * a.sin();
        }
    }

    #[test]
    fn build_lists_exactly_the_pairs_within_reach_plus_skin() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for (n, fixed) in [(2, 0), (50, 5), (400, 40), (1500, 0)] {
            let p = random_discs(&mut rng, n, fixed);
            let skin = 0.2;
            let mut nl = NeighborList::new(skin);
            nl.build(&p);
            assert_eq!(listed(&nl), brute(&p, skin), "n = {n}");
            // The pair arrays agree with `pairs` and carry r_i + r_j.
            for (q, (i, j)) in nl.pairs().enumerate() {
                assert_eq!(nl.reach()[q], p.radius[i] + p.radius[j]);
            }
        }
    }

    #[test]
    fn contacts_are_listed_until_a_rebuild_is_due_and_after_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        let skin = 0.2;
        let mut p = random_discs(&mut rng, 600, 30);
        let mut nl = NeighborList::new(skin);
        nl.prepare(&p);
        let (mut kept, mut rebuilt) = (0, 0);
        for round in 0..40 {
            // Small moves (below skin/2 in total between builds, mostly) keep the list; a
            // large one every tenth round forces a rebuild.
            let amp = if round % 10 == 9 { 0.5 } else { 0.03 };
            shake(&mut rng, &mut p, amp);
            let builds = nl.builds;
            let due = nl.needs_rebuild(&p);
            nl.prepare(&p);
            assert_eq!(nl.builds > builds, due, "round {round}");
            if due {
                rebuilt += 1;
                assert_eq!(listed(&nl), brute(&p, skin), "round {round}");
            } else {
                kept += 1;
                // Every contact (and every gap that is still below the skin minus the
                // moves) is in the kept list; nothing in it is farther than it could be.
                let have = listed(&nl);
                let contacts = brute(&p, 0.0);
                assert!(contacts.is_subset(&have), "round {round}: contact missing");
                assert!(
                    have.is_subset(&brute(&p, 2.0 * skin)),
                    "round {round}: extra"
                );
            }
        }
        assert!(kept > 10 && rebuilt >= 4, "kept {kept}, rebuilt {rebuilt}");
    }
}
