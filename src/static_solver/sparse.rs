//! The stiffness as a sparse symmetric matrix and its Cholesky factor (faer's supernodal /
//! simplicial LLᵀ after an approximate-minimum-degree ordering; from `SPLIT_FROM` degrees
//! of freedom, two halves factored side by side and their separator, `split`).
//!
//! Why a general sparse Cholesky: the profile (skyline) Cholesky this replaces costs N·b²
//! with a bandwidth b ∝ √N, i.e. ∝ N², and did not finish a 27 000-particle pile in 300 s;
//! a fill-reducing ordering of the planar contact graph costs about N^1.5 and factors it in
//! a fraction of a second. The pattern (every pair of the Verlet list, so contacts opening
//! and closing never change it) is fixed between neighbour-list rebuilds, so the ordering
//! and symbolic factorisation are computed once per pattern and reused by every Newton
//! iterate, shift and Lanczos solve on it. Sequential (`Par::Seq`) and a fixed ordering:
//! the same matrix gives the same bits.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side, Spec};
use std::sync::Arc;

mod dissect;
mod split;
use split::{Split, SPLIT_FROM};

/// From this order on the factorisation is supernodal (dense blocks, SIMD) whatever faer's
/// flop-per-entry rule would pick. Measured on the polydisperse 30° L1 = 97 pile (3434
/// degrees of freedom, 138 factorisations): simplicial 1.08–1.20 s, supernodal 0.65–0.69 s
/// for the whole static run, the same result files; from about 27 000 particles faer picks
/// supernodal itself. Below it the simplicial factor stays: those factorisations take under
/// a millisecond, and the static states of the small marginal piles follow the last bits of
/// the path (the flat 30° L0 = 22 pile with c = −1/15 reaches another state, MD's no more).
pub const SUPERNODAL_FROM: usize = 2000;

/// Lower triangle of a symmetric n×n matrix in compressed columns; every column starts
/// with its diagonal, rows sorted.
#[derive(Debug, Clone)]
pub struct SymMatrix {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    pub vals: Vec<f64>,
}

impl SymMatrix {
    /// Pattern from the diagonal plus the (row, column) pairs `entries` (either order,
    /// repeats allowed).
    pub fn new(n: usize, entries: impl IntoIterator<Item = (usize, usize)>) -> SymMatrix {
        let mut cols: Vec<Vec<usize>> = (0..n).map(|j| vec![j]).collect();
        for (a, b) in entries {
            let (i, j) = (a.max(b), a.min(b));
            cols[j].push(i);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for c in &mut cols {
            c.sort_unstable();
            c.dedup();
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        let vals = vec![0.0; row_idx.len()];
        SymMatrix {
            n,
            col_ptr,
            row_idx,
            vals,
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Add v to entry (a, b) of the symmetric matrix (stored once, in the lower triangle).
    /// The entry must be in the pattern.
    #[inline]
    pub fn add(&mut self, a: usize, b: usize, v: f64) {
        let k = self.slot(a, b);
        self.vals[k] += v;
    }

    /// Where entry (a, b) is stored in `vals` (it must be in the pattern).
    pub fn slot(&self, a: usize, b: usize) -> usize {
        let (i, j) = if a >= b { (a, b) } else { (b, a) };
        let (s, e) = (self.col_ptr[j], self.col_ptr[j + 1]);
        match self.row_idx[s..e].binary_search(&i) {
            Ok(k) => s + k,
            Err(_) => unreachable!("entry ({i}, {j}) outside the stiffness pattern"),
        }
    }

    pub fn diag(&self, i: usize) -> f64 {
        self.vals[self.col_ptr[i]]
    }

    /// y = A x for the symmetric matrix.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for j in 0..self.n {
            let (s, e) = (self.col_ptr[j], self.col_ptr[j + 1]);
            y[j] += self.vals[s] * x[j];
            let mut acc = 0.0;
            for k in s + 1..e {
                let (i, a) = (self.row_idx[k], self.vals[k]);
                y[i] += a * x[j];
                acc += a * x[i];
            }
            y[j] += acc;
        }
    }

    fn symbolic(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx)
    }
}

/// Cholesky factor of A + shift·I for matrices of one pattern: the fill-reducing ordering
/// and symbolic factorisation are kept until `reset` (a new pattern). From SPLIT_FROM on,
/// two halves and their separator (`split`).
#[derive(Default, Clone)]
pub struct Factor {
    /// Shared with the snapshots (`snapshot`): it never changes once computed.
    symbolic: Option<Arc<SymbolicCholesky<usize>>>,
    l_vals: Vec<f64>,
    shifted: Vec<f64>,
    /// Factorisations (numeric; `failed` of them not positive definite) and orderings
    /// (symbolic) done, for the cost notes.
    pub numeric: u64,
    pub failed: u64,
    pub symbolic_count: u64,
    /// A fill ordering (forward, inverse) given instead of AMD: a half of a split.
    ordering: Option<Arc<[Vec<usize>; 2]>>,
    /// The matrix as two halves and their separator, from SPLIT_FROM on.
    split: Option<Box<Split>>,
    /// Where each degree of freedom sits (`place`): the halves of a split are then ordered
    /// by nested dissection instead of AMD.
    at: Option<Arc<[[f64; 2]]>>,
    /// Threads a split factorisation and its solves may use (the bits do not depend on it).
    pub threads: usize,
}

impl Factor {
    /// A copy of the last factorisation that can solve on another thread (the symbolic part
    /// shared, the numeric one copied): λ_min of a stage's equilibrium is computed beside
    /// the next stage's Newton iterates. The counters start at zero.
    pub fn snapshot(&self) -> Factor {
        Factor {
            symbolic: self.symbolic.clone(),
            l_vals: self.l_vals.clone(),
            ordering: self.ordering.clone(),
            split: self.split.clone(),
            ..Factor::default()
        }
    }

    /// Forget the symbolic factorisation (the pattern changed), and the positions.
    pub fn reset(&mut self) {
        self.symbolic = None;
        self.split = None;
        self.at = None;
        self.l_vals.clear();
    }

    /// The position (x, z) of each degree of freedom of the next pattern, for its fill
    /// ordering (only a split uses them: `dissect`).
    pub fn place(&mut self, at: Vec<[f64; 2]>) {
        self.at = Some(at.into());
    }

    /// Whether a matrix of order n is split (and so reads `place`'s positions).
    pub fn splits(n: usize) -> bool {
        n >= SPLIT_FROM
    }

    /// Factor A + shift·I. Fails when it is not (numerically) positive definite: a pivot
    /// not positive, or below 1e-13 of its diagonal (rounding on a singular matrix), the
    /// skyline's criterion.
    pub fn factor(&mut self, a: &SymMatrix, shift: f64) -> bool {
        if a.n == 0 {
            return true;
        }
        let unplanned = self.symbolic.is_none() && self.split.is_none();
        if unplanned && self.ordering.is_none() && Self::splits(a.n) {
            self.split = Split::plan(a, self.at.as_deref()).map(Box::new);
            self.symbolic_count += u64::from(self.split.is_some());
        }
        if let Some(s) = self.split.as_mut() {
            self.numeric += 1;
            let ok = s.factor(a, shift, self.threads);
            self.failed += u64::from(!ok);
            return ok;
        }
        if self.symbolic.is_none() {
            let perm = self
                .ordering
                .as_ref()
                .map(|o| faer::perm::PermRef::new_checked(&o[0][..], &o[1][..], a.n));
            let sym = factorize_symbolic_cholesky(
                a.symbolic(),
                Side::Lower,
                perm.map_or(SymmetricOrdering::Amd, SymmetricOrdering::Custom),
                CholeskySymbolicParams {
                    supernodal_flop_ratio_threshold: if a.n >= SUPERNODAL_FROM {
                        SupernodalThreshold::FORCE_SUPERNODAL
                    } else {
                        SupernodalThreshold::AUTO
                    },
                    ..Default::default()
                },
            );
            let Ok(sym) = sym else { return false };
            self.l_vals = vec![0.0; sym.len_val()];
            self.symbolic = Some(Arc::new(sym));
            self.symbolic_count += 1;
        }
        let Some(sym) = self.symbolic.as_ref() else {
            return false;
        };
        self.shifted.clear();
        self.shifted.extend_from_slice(&a.vals);
        for j in 0..a.n {
            self.shifted[a.col_ptr[j]] += shift;
        }
        let mat = SparseColMatRef::new(a.symbolic(), &self.shifted);
        let params = Spec::default();
        let mut mem = MemBuffer::new(sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, params));
        self.numeric += 1;
        let ok = sym
            .factorize_numeric_llt(
                &mut self.l_vals,
                mat,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                params,
            )
            .is_ok();
        let clear = ok && self.pivots_clear(&self.shifted, a);
        if !clear {
            self.failed += 1;
        }
        clear
    }

    /// Every squared pivot L_ii² above 1e-13 of its (shifted) diagonal entry.
    fn pivots_clear(&self, shifted: &[f64], a: &SymMatrix) -> bool {
        let Some(sym) = self.symbolic.as_ref() else {
            return false;
        };
        let fwd: Vec<usize> = match sym.perm() {
            Some(p) => p.arrays().0.to_vec(),
            None => (0..a.n).collect(),
        };
        let ok = |i: usize, l: f64| pivot_clear(l, shifted[a.col_ptr[fwd[i]]]);
        match sym.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                let cp = s.col_ptr();
                (0..a.n).all(|i| ok(i, self.l_vals[cp[i]]))
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let lref = faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef::new(
                    s,
                    &self.l_vals,
                );
                (0..s.n_supernodes()).all(|k| {
                    let node = lref.supernode(k);
                    let (start, m) = (node.start(), node.val());
                    (0..m.ncols()).all(|c| ok(start + c, m[(c, c)]))
                })
            }
        }
    }

    /// Solve (A + shift·I) x = b in place with the last successful factorisation.
    pub fn solve(&self, b: &mut [f64]) {
        if let Some(s) = &self.split {
            return s.solve(b, self.threads);
        }
        let Some(sym) = self.symbolic.as_ref() else {
            return;
        };
        if b.is_empty() {
            return;
        }
        let n = b.len();
        let mut mem = MemBuffer::new(sym.solve_in_place_scratch::<f64>(1, Par::Seq));
        let l = LltRef::new(sym, &self.l_vals);
        l.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(b, n, 1),
            Par::Seq,
            MemStack::new(&mut mem),
        );
    }

    /// Order of the factored matrix (0 before the first factorisation).
    pub fn len(&self) -> usize {
        if let Some(s) = &self.split {
            return s.len();
        }
        self.symbolic.as_ref().map_or(0, |s| s.nrows())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The orders of the two halves and of the separator of a split factor.
    pub fn split_sizes(&self) -> Option<[usize; 3]> {
        self.split.as_ref().map(|s| s.sizes())
    }

    /// Entries of L (cost diagnostics).
    pub fn stored(&self) -> usize {
        self.split
            .as_ref()
            .map_or(self.l_vals.len(), |s| s.stored())
    }
}

/// The pivot test of every factorisation here (whole, a split's halves and its Schur
/// complement): the squared pivot `l`² finite and above 1e-13 of its (shifted) diagonal
/// entry `aii`, the skyline's criterion (below it the matrix is singular to rounding).
fn pivot_clear(l: f64, aii: f64) -> bool {
    let s = l * l;
    s.is_finite() && s > 1e-13 * aii.abs().max(f64::MIN_POSITIVE)
}

/// faer's AMD ordering of a pattern (forward: position → index).
fn amd_order(a: &SymMatrix) -> Vec<usize> {
    if a.n == 0 {
        return Vec::new();
    }
    let sym = factorize_symbolic_cholesky(
        a.symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams::default(),
    );
    match sym.ok().as_ref().and_then(|s| s.perm()) {
        Some(p) => p.arrays().0.to_vec(),
        None => (0..a.n).collect(),
    }
}

/// Dot product with eight independent accumulators, so that it vectorises. The summation
/// order is fixed, so results are bit-reproducible.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]));
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A banded SPD matrix: factor, solve (x recovered to rounding), and refuse a shift
    /// that makes it indefinite.
    #[test]
    fn factor_and_solve_a_banded_spd_matrix() {
        let n = 7;
        let pattern =
            (0..n).flat_map(|i: usize| (1..=2).filter(move |&o| i >= o).map(move |o| (i, i - o)));
        let mut a = SymMatrix::new(n, pattern);
        for i in 0..n {
            a.add(i, i, 4.0 + i as f64);
            if i >= 1 {
                a.add(i, i - 1, -1.0);
            }
            if i >= 2 {
                a.add(i - 2, i, 0.5);
            }
        }
        let x: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut b = vec![0.0; n];
        a.matvec(&x, &mut b);
        // Row 3 of A x by hand: 0.5·x1 − x2 + 7·x3 − x4 + 0.5·x5.
        assert!((b[3] - (0.5 * 2.0 - 3.0 + 7.0 * 4.0 - 5.0 + 0.5 * 6.0)).abs() < 1e-12);
        let mut f = Factor::default();
        assert!(f.factor(&a, 0.0));
        f.solve(&mut b);
        for (u, v) in b.iter().zip(&x) {
            assert!((u - v).abs() < 1e-12);
        }
        assert!(!f.factor(&a, -20.0));
        // Singular to rounding, pivot² = 1e-15 of the diagonal but positive: refused, as
        // the skyline did (faer alone would accept it).
        let mut s = SymMatrix::new(2, [(1, 0)]);
        s.add(0, 0, 1.0);
        s.add(1, 0, 1.0);
        s.add(1, 1, 1.0 + 1e-15);
        let mut g = Factor::default();
        assert!(!g.factor(&s, 0.0));
        assert!(g.factor(&s, 1e-6));
    }
}
