//! The pile as an energy minimisation problem: degrees of freedom, energy, gradient and
//! the stiffness (Hessian) as a sparse symmetric matrix.
//!
//! E = Σ_contacts e(δ) (δ > 0 only) + Σ_mobile m_i g (z_i − z_i⁰), e the contact law's
//! energy (½ k δ² for the linear law). In a static state the dashpot carries nothing
//! (v = 0), so the force balance of the MD model is exactly ∇E = 0, and a state MD can
//! settle into is a local minimum of E.
//!
//! The stiffness of a contact between i and j with unit normal n (i → j), centre distance r,
//! force f(δ) and normal stiffness k = ∂f/∂δ (the law's) is, on the relative displacement,
//! K_c = k n nᵀ − (f/r)(I − n nᵀ): the
//! second term is the geometric (prestress) stiffness. It is negative for compressed
//! contacts, which is what lets a frictionless pile buckle as g/k grows.

use super::forces::PairForces;
use super::sparse::{Factor, SymMatrix};
use crate::force::team::Team;
use crate::model::{ContactLaw, ParticleInfo, Particles, Walls};
use crate::neighbor::NeighborList;

pub(super) const NONE: usize = usize::MAX;
/// The flag of a negated term of `System::terms`.
const NEGATE: u32 = 1 << 31;
/// The order in which a 2×2 block's entries are added.
const BLOCK_ORDER: [(usize, usize); 4] = [(0, 0), (0, 1), (1, 0), (1, 1)];

/// Energy, gradient and residual of one state.
#[derive(Debug, Clone)]
pub struct Eval {
    /// E relative to the reference heights (J).
    pub energy: f64,
    /// Rounding error of E from the positions' last bits: Σ |force| · |position| · ε (J).
    /// Below it, two energies cannot be told apart.
    pub energy_scale: f64,
    /// ∇E per degree of freedom (N), i.e. minus the net force.
    pub grad: Vec<f64>,
    /// Largest |net force| on a mobile particle over its weight m_i g.
    pub residual: f64,
    /// Contacts with positive overlap (pairs and bottom wall).
    pub active: usize,
}

pub struct System {
    pub p: Particles,
    pub info: Vec<ParticleInfo>,
    pub walls: Walls,
    pub law: ContactLaw,
    /// Include the geometric stiffness (true for the physics; false for the Gauss–Newton
    /// stiffness, which is positive semidefinite).
    pub geometric: bool,
    /// Open pairs (and wall contacts) within `weak_gap` (m) of touching get a spring of
    /// `weak_weight`·k in the stiffness (0 = none): the regularisation of the Gauss–Newton
    /// stiffness. A global shift would damp every soft mode of the pile; these springs only
    /// hold the particles that a just-opened contact leaves without support.
    pub weak_gap: f64,
    pub weak_weight: f64,
    pub nl: NeighborList,
    pub(super) dof_x: Vec<usize>,
    pub(super) dof_z: Vec<usize>,
    pub ndof: usize,
    z_ref: Vec<f64>,
    /// Assembled stiffness and its factor (the factor keeps the symbolic factorisation of
    /// the pattern).
    pub a: SymMatrix,
    /// Per `vals` position, its terms in list order (`rebuild_pattern`): term `4 q + 2 a + b`
    /// is entry (a, b) of listed pair q's 2×2 block, negated where NEGATE is set (the i–j
    /// block), and `terms[terms_at[k]..terms_at[k + 1]]` those of position k.
    terms_at: Vec<u32>,
    terms: Vec<u32>,
    /// Each listed pair's 2×2 block of the last assembly, by row (−0.0 if not in it).
    blocks: Vec<[f64; 4]>,
    pub l: Factor,
    pub evaluations: u64,
    /// Shift that made the last indefinite stiffness positive definite (N/m).
    pub last_shift: f64,
    /// Threads of FIRE's gradient (`gradient_into`; 1: serial). The bits do not depend on it.
    pub threads: usize,
    /// The second thread of `gradient_into`, between `team_up` and `team_down`.
    pub(super) team: Option<Team>,
    /// Other jobs' CPU time since the last FIRE run.
    pub(super) meter: crate::force::Meter,
    /// Assemblies of `a` so far, and the assembly `l` holds the unshifted factor of (so
    /// that the same stiffness is never factored twice).
    pub a_version: u64,
    pub l_version: u64,
    /// FIRE's pair-force buffers (`gradient_into`).
    pub(super) forces: PairForces,
    /// (assembly, shift) of the last shifted factorisation that `l` holds.
    l_shifted: Option<(u64, f64)>,
    /// Largest shift known not to make assembly `.0` positive definite (0 = unshifted), so
    /// that no failed factorisation is ever repeated.
    pub failed: Option<(u64, f64)>,
    /// The values of the last assembly that was factored, and its number: an assembly with
    /// the same bits (the next stage starts with the stiffness the last one ended with, as
    /// it does not depend on g) takes that number back, so that its factorisations, shifted
    /// or failed, are not done again: 121 → 114 on the 30° L0 = 400 pile, 164 → 144 on the
    /// L1 = 97 pile at g = 9.81, the same result files.
    memo: Option<(u64, Vec<f64>)>,
    /// The next fresh assembly number (numbers are never reused).
    next_version: u64,
    /// The list build (`NeighborList::builds`) the pattern was made from: FIRE's loop
    /// rebuilds the list without it (`fire_move`), the next evaluation catches up
    /// (`refresh_neighbors`).
    pattern_for: u64,
}

/// A pair's geometry (`System::gap`).
struct Gap {
    dx: f64,
    dz: f64,
    reach: f64,
    r2: f64,
}

/// Force `fv` on j (f n), −fv on i, into the gradient (minus the force) of their free
/// degrees of freedom.
#[inline]
fn add_pair_force(grad: &mut [f64], di: [usize; 2], dj: [usize; 2], fv: [f64; 2]) {
    for c in 0..2 {
        if di[c] != NONE {
            grad[di[c]] += fv[c];
        }
        if dj[c] != NONE {
            grad[dj[c]] -= fv[c];
        }
    }
}

impl System {
    pub fn new(
        p: Particles,
        info: Vec<ParticleInfo>,
        walls: Walls,
        law: ContactLaw,
        skin: f64,
    ) -> System {
        let n = p.len();
        // Order the mobile particles by x, then z (the sparse factor reorders for fill; this
        // only fixes the numbering).
        let mut order: Vec<usize> = (p.first_mobile..n).collect();
        order.sort_by(|&a, &b| p.x[a].total_cmp(&p.x[b]).then(p.z[a].total_cmp(&p.z[b])));
        let (mut dof_x, mut dof_z) = (vec![NONE; n], vec![NONE; n]);
        let mut ndof = 0;
        for &i in &order {
            if !info[i].x_fixed {
                dof_x[i] = ndof;
                ndof += 1;
            }
            dof_z[i] = ndof;
            ndof += 1;
        }
        let z_ref = p.z.clone();
        let mut nl = NeighborList::new(skin);
        nl.build(&p);
        let mut s = System {
            p,
            info,
            walls,
            law,
            geometric: true,
            weak_gap: 0.0,
            weak_weight: 0.0,
            nl,
            dof_x,
            dof_z,
            ndof,
            z_ref,
            a: SymMatrix::new(0, []),
            terms_at: Vec::new(),
            terms: Vec::new(),
            blocks: Vec::new(),
            l: Factor::default(),
            evaluations: 0,
            last_shift: 0.0,
            threads: 1,
            team: None,
            meter: Default::default(),
            a_version: 0,
            l_version: u64::MAX,
            forces: PairForces::default(),
            l_shifted: None,
            failed: None,
            memo: None,
            pattern_for: 0,
            next_version: 0,
        };
        s.rebuild_pattern();
        s
    }

    /// The law's reference stiffness (N/m): the scale of eigenvalues, shifts and times.
    pub fn k_ref(&self) -> f64 {
        self.law.reference_stiffness()
    }

    fn dofs(&self, i: usize) -> [usize; 2] {
        [self.dof_x[i], self.dof_z[i]]
    }

    /// The centre offset i → j, the touching distance and the squared distance of a pair:
    /// the one place `eval_near` and `gradient_into` compute them, so both have its bits.
    #[inline]
    fn gap(&self, i: usize, j: usize) -> Gap {
        let dx = self.p.x[j] - self.p.x[i];
        let dz = self.p.z[j] - self.p.z[i];
        let reach = self.p.radius[i] + self.p.radius[j];
        Gap {
            dx,
            dz,
            reach,
            r2: dx * dx + dz * dz,
        }
    }

    /// Pattern of the stiffness from every pair of the Verlet list (potential contacts), so
    /// that contacts opening and closing never change it and the symbolic factorisation is
    /// reused until the next rebuild.
    pub(super) fn rebuild_pattern(&mut self) {
        let mut entries = Vec::new();
        for i in self.p.first_mobile..self.p.len() {
            let [a, b] = self.dofs(i);
            if a != NONE {
                entries.push((b, a));
            }
        }
        for (i, j) in self.nl.pairs() {
            let (di, dj) = (self.dofs(i), self.dofs(j));
            for &a in di.iter().filter(|&&a| a != NONE) {
                for &b in dj.iter().filter(|&&b| b != NONE) {
                    entries.push((a, b));
                }
            }
        }
        self.a = SymMatrix::new(self.ndof, entries);
        // Where each listed pair's stiffness goes: the blocks i–i, j–j, i–j, each by
        // BLOCK_ORDER, without the entries of a fixed degree of freedom and the upper ones of
        // a diagonal block, as the assembly added them pair by pair. Sorted by position,
        // stably (a counting sort), so that each position's terms stay in list order and its
        // sum, position by position, is the pair-by-pair one: the same bits, written in
        // order instead of scattered (the scatter, ten additions per pair all over `vals`,
        // missed the cache at most of them: 8 ms an assembly on the 30° L0 = 400 pile).
        let pairs = self.nl.pi().len();
        assert!(
            4 * pairs < NEGATE as usize,
            "{pairs} pairs: too many for the term index"
        );
        let mut placed: Vec<(u32, u32)> = Vec::with_capacity(10 * pairs);
        for (q, (i, j)) in self.nl.pairs().enumerate() {
            let (di, dj) = (self.dofs(i), self.dofs(j));
            for (block, (da, db)) in [(di, di), (dj, dj), (di, dj)].into_iter().enumerate() {
                for (a, b) in BLOCK_ORDER {
                    let (ra, cb) = (da[a], db[b]);
                    if ra == NONE || cb == NONE || (da == db && ra < cb) {
                        continue;
                    }
                    let neg = if block == 2 { NEGATE } else { 0 };
                    let term = (4 * q + 2 * a + b) as u32 | neg;
                    placed.push((self.a.slot(ra, cb) as u32, term));
                }
            }
        }
        let nv = self.a.vals.len();
        let mut at = vec![0u32; nv + 1];
        for &(k, _) in &placed {
            at[k as usize + 1] += 1;
        }
        for k in 0..nv {
            at[k + 1] += at[k];
        }
        let mut next = at.clone();
        let mut terms = vec![0u32; placed.len()];
        for &(k, t) in &placed {
            terms[next[k as usize] as usize] = t;
            next[k as usize] += 1;
        }
        self.terms_at = at;
        self.terms = terms;
        self.l.reset();
        if Factor::splits(self.ndof) {
            // Where the particles were when the list was built (FIRE may have moved them
            // since, `pattern_for`): the order is that of the list, whenever it is made.
            let (xb, zb) = self.nl.reference();
            let mut at = vec![[0.0; 2]; self.ndof];
            for (i, d) in (0..self.p.len()).flat_map(|i| self.dofs(i).map(|d| (i, d))) {
                if d != NONE {
                    at[d] = [xb[i], zb[i]];
                }
            }
            self.l.place(at);
        }
        self.memo = None;
        self.fresh_version();
        self.pattern_for = self.nl.builds;
    }

    /// Keep the Verlet list valid; a rebuild changes the pattern.
    pub(super) fn refresh_neighbors(&mut self) {
        if self.nl.needs_rebuild(&self.p) {
            self.nl.build(&self.p);
        }
        if self.pattern_for != self.nl.builds {
            self.rebuild_pattern();
        }
    }

    /// Every stiffness position from its pairs' blocks (`terms`): 0.0 plus its terms in
    /// list order, as the pair-by-pair assembly added them (a term ±1.0 × h there, ±h here:
    /// the same bits).
    fn sum_terms(&mut self) {
        let flat = self.blocks.as_flattened();
        let (at, terms) = (&self.terms_at, &self.terms);
        assert!(at.len() == self.a.vals.len() + 1);
        for (k, v) in self.a.vals.iter_mut().enumerate() {
            let mut sum = 0.0;
            for &t in &terms[at[k] as usize..at[k + 1] as usize] {
                let h = flat[(t & !NEGATE) as usize];
                sum += if t & NEGATE != 0 { -h } else { h };
            }
            *v = sum;
        }
    }

    /// A new assembly number.
    fn fresh_version(&mut self) {
        self.next_version += 1;
        self.a_version = self.next_version;
    }

    /// Keep the values of the assembly about to be factored (`memo`).
    fn remember(&mut self) {
        if self.memo.as_ref().is_some_and(|m| m.0 == self.a_version) {
            return;
        }
        let mut vals = self.memo.take().map(|m| m.1).unwrap_or_default();
        vals.clear();
        vals.extend_from_slice(&self.a.vals);
        self.memo = Some((self.a_version, vals));
    }

    /// After an assembly: if its values are those of the remembered one, bit for bit (the
    /// pattern is the same: a rebuild forgets the memo), it is that assembly again.
    fn recall(&mut self) {
        if let Some((v, vals)) = &self.memo {
            let same = vals.len() == self.a.vals.len()
                && vals
                    .iter()
                    .zip(&self.a.vals)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
            if same {
                self.a_version = *v;
            }
        }
    }

    /// Factor the assembled stiffness without shift, unless `l` already holds that factor.
    pub fn factor(&mut self) -> bool {
        if self.l_version == self.a_version {
            return true;
        }
        if self.known_to_fail(0.0) {
            return false;
        }
        self.remember();
        if self.l.factor(&self.a, 0.0) {
            self.l_version = self.a_version;
            self.l_shifted = None;
            true
        } else {
            self.l_version = u64::MAX;
            self.l_shifted = None;
            self.failed = Some((self.a_version, 0.0));
            false
        }
    }

    /// The assembled stiffness plus `shift`·I is known not to be positive definite.
    pub fn known_to_fail(&self, shift: f64) -> bool {
        self.failed
            .is_some_and(|(v, s)| v == self.a_version && shift <= s)
    }

    /// Factor the assembled stiffness plus shift·I (the unshifted factor is lost).
    pub fn factor_shift(&mut self, shift: f64) -> bool {
        if self.l_shifted == Some((self.a_version, shift)) {
            return true;
        }
        if self.known_to_fail(shift) {
            return false;
        }
        self.l_version = u64::MAX;
        self.remember();
        let ok = self.l.factor(&self.a, shift);
        self.l_shifted = ok.then_some((self.a_version, shift));
        if !ok {
            self.failed = Some((self.a_version, shift));
        }
        ok
    }

    /// Move every degree of freedom by `alpha · d`.
    pub fn displace(&mut self, d: &[f64], alpha: f64) {
        for i in self.p.first_mobile..self.p.len() {
            if self.dof_x[i] != NONE {
                self.p.x[i] += alpha * d[self.dof_x[i]];
            }
            self.p.z[i] += alpha * d[self.dof_z[i]];
        }
    }

    pub fn positions(&self) -> (Vec<f64>, Vec<f64>) {
        (self.p.x.clone(), self.p.z.clone())
    }

    pub fn set_positions(&mut self, x: &[f64], z: &[f64]) {
        self.p.x.copy_from_slice(x);
        self.p.z.copy_from_slice(z);
    }

    /// Energy and gradient at gravity g; with `hessian`, also assemble the stiffness of
    /// the contacts with positive overlap into `self.a`.
    pub fn eval(&mut self, g: f64, hessian: bool) -> Eval {
        self.eval_near(g, hessian, 0.0)
    }

    /// As `eval`, with pairs closer than touching + `near` (m) also in the stiffness (their
    /// spring only: they carry no force). Used when the stiffness of the overlapping
    /// contacts alone is singular, as at the start, where every contact touches to within
    /// rounding and which of them overlap is noise.
    pub fn eval_near(&mut self, g: f64, hessian: bool, near: f64) -> Eval {
        self.evaluations += 1;
        self.refresh_neighbors();
        let law = self.law;
        let mut grad = vec![0.0; self.ndof];
        let (mut e, mut escale) = (0.0, 0.0);
        let mut active = 0;
        if hessian {
            // Every position is written by the sums below.
            self.fresh_version();
            self.blocks.resize(self.nl.pi().len(), [-0.0; 4]);
        }
        let first = self.p.first_mobile;
        for i in first..self.p.len() {
            let w = self.p.mass[i] * g * (self.p.z[i] - self.z_ref[i]);
            e += w;
            escale += self.p.mass[i] * g * self.p.z[i].abs();
            grad[self.dof_z[i]] += self.p.mass[i] * g;
        }
        let geometric = self.geometric;
        let (touch, reach_weak) = if hessian {
            (near, near.max(self.weak_gap))
        } else {
            (0.0, 0.0)
        };
        let k_weak = self.weak_weight * self.k_ref();
        for pi in 0..self.nl.pi().len() {
            let (i, j) = (self.nl.pi()[pi] as usize, self.nl.pj()[pi] as usize);
            let Gap { dx, dz, reach, r2 } = self.gap(i, j);
            let overlapping = r2 < reach * reach;
            let near_pair = reach_weak > 0.0 && r2 < (reach + reach_weak) * (reach + reach_weak);
            if !(overlapping || near_pair) {
                if hessian {
                    // −0.0 changes no sum: a pair not in the stiffness adds nothing.
                    self.blocks[pi] = [-0.0; 4];
                }
                continue;
            }
            let r = r2.sqrt();
            let (nx, nz) = (dx / r, dz / r);
            let delta = if overlapping { reach - r } else { 0.0 };
            if overlapping {
                active += 1;
            }
            // At rest: the dashpot carries nothing.
            let reff = crate::model::law::reff(self.p.radius[i], self.p.radius[j]);
            let f = law.normal_force(delta, 0.0, reff);
            let ei = law.energy(delta, reff);
            e += ei;
            escale +=
                f * (self.p.x[i].abs() + self.p.z[i].abs() + self.p.x[j].abs() + self.p.z[j].abs());
            let (di, dj) = (self.dofs(i), self.dofs(j));
            add_pair_force(&mut grad, di, dj, [f * nx, f * nz]);
            if hessian {
                // Touching to within `near`: the contact's own spring; farther: the weak one.
                let k = if overlapping || r2 < (reach + touch) * (reach + touch) {
                    law.stiffness(delta, reff)
                } else {
                    k_weak
                };
                let gk = if geometric { f / r } else { 0.0 };
                let nn = [nx, nz];
                let mut h = [[0.0; 2]; 2];
                for (a, row) in h.iter_mut().enumerate() {
                    for (b, v) in row.iter_mut().enumerate() {
                        let id = if a == b { 1.0 } else { 0.0 };
                        *v = k * nn[a] * nn[b] - gk * (id - nn[a] * nn[b]);
                    }
                }
                self.blocks[pi] = [h[0][0], h[0][1], h[1][0], h[1][1]];
            }
        }
        if hessian {
            self.sum_terms();
        }
        if let Some(zw) = self.walls.bottom {
            for i in first..self.p.len() {
                let pen = self.p.radius[i] - (self.p.z[i] - zw);
                if hessian && pen <= 0.0 && -pen < reach_weak {
                    self.a.add(self.dof_z[i], self.dof_z[i], k_weak);
                }
                if pen > 0.0 {
                    active += 1;
                    let reff = crate::model::law::reff_wall(self.p.radius[i]);
                    let f = law.normal_force(pen, 0.0, reff);
                    e += law.energy(pen, reff);
                    escale += f * self.p.z[i].abs();
                    let dz = self.dof_z[i];
                    grad[dz] -= f;
                    if hessian {
                        self.a.add(dz, dz, law.stiffness(pen, reff));
                    }
                }
            }
        }
        if hessian {
            self.recall();
        }
        let residual = self.residual_of(&grad, g);
        Eval {
            energy: e,
            energy_scale: 8.0 * f64::EPSILON * escale,
            grad,
            residual,
            active,
        }
    }

    /// Largest |net force| on a mobile particle over its weight, from the gradient.
    fn residual_of(&self, grad: &[f64], g: f64) -> f64 {
        let mut residual: f64 = 0.0;
        for i in self.p.first_mobile..self.p.len() {
            let w = self.p.mass[i] * g;
            let rx = if self.dof_x[i] != NONE {
                grad[self.dof_x[i]]
            } else {
                0.0
            };
            let rz = grad[self.dof_z[i]];
            residual = residual.max((rx * rx + rz * rz).sqrt() / w);
        }
        residual
    }

    /// Contacts with positive overlap as sorted keys (pairs, then wall contacts as (i, −1)).
    pub fn contact_set(&self) -> Vec<(i64, i64)> {
        let mut out = Vec::new();
        for (i, j) in self.nl.pairs() {
            let Gap { reach, r2, .. } = self.gap(i, j);
            if r2 < reach * reach {
                out.push((i as i64, j as i64));
            }
        }
        if let Some(zw) = self.walls.bottom {
            for i in self.p.first_mobile..self.p.len() {
                if self.p.radius[i] - (self.p.z[i] - zw) > 0.0 {
                    out.push((i as i64, crate::model::WALL_BOTTOM));
                }
            }
        }
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests;
