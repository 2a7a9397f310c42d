//! A large stiffness factored as two halves on two threads.
//!
//! Why: faer's supernodal factorisation works through its supernodes one after the other
//! (its `Par` only splits dense blocks, which are small here: no gain measured), and on the
//! 30° L0 = 400 pile about a hundred factorisations of ~58 ms were a third of the static
//! run, on one core of two. `System` numbers the degrees of freedom by x, so the first half
//! of the indices is the left half of the pile; S, the other degrees of freedom coupled to
//! it (a layer of particles), separates it from the rest R. In the order (L, R, S)
//!
//!   A = [A_LL 0 A_LS; 0 A_RR A_RS; A_SL A_SR A_SS],
//!
//! A_LL and A_RR are factored independently, one thread each, each with its interface I
//! (the degrees of freedom coupled to S) ordered last, so that the trailing block L_II of its
//! factor gives A_SL A_LL⁻¹ A_LS = Wᵀ W, W = L_II⁻¹ A_IS. The Schur complement
//! S = A_SS − Σ Wᵀ W is dense (a few hundred) and factored last. A is positive definite
//! exactly when A_LL, A_RR and S are, each tested as `Factor` tests a pivot. Measured on
//! the L0 = 400 stiffness (52 934 degrees of freedom, a separator of 267): each half 22–26
//! ms on its thread (about half of the whole, 44–50 ms: at this size the many small
//! supernodes cost more than the top separators), the dense part ~2 ms, the factor 5.0 M
//! entries against 4.8 M; a solve 4.7 against 8.3 ms.
//!
//! The bits depend on the split, not on the threads: one thread does the halves in turn.

use super::{Factor, SymMatrix};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Llt;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::prelude::Solve;
use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::{Accum, Mat, MatRef, Par, Side};
use std::sync::Arc;

/// From this order on a matrix is split (`Factor::factor`): the 30° L0 = 400 pile has
/// 53 000; every reference scene is below 4 000 and keeps the bits of one factor, whose
/// small piles' marginal states follow the path's last bits (`SUPERNODAL_FROM`).
pub const SPLIT_FROM: usize = 20_000;

/// The pattern side of a split: which degree of freedom goes where (fixed per pattern).
#[derive(Debug)]
struct Plan {
    n: usize,
    halves: [Half; 2],
    /// S's degrees of freedom, and A_SS's entries: (A's slot, row, column in S).
    sep: Vec<usize>,
    ss: Vec<(usize, usize, usize)>,
}

/// One half: its degrees of freedom, the interior then the interface I.
#[derive(Debug)]
struct Half {
    dofs: Vec<usize>,
    n_interface: usize,
    /// Per value slot of the half's matrix (`Part::mat`, local numbering), A's slot.
    from: Vec<usize>,
    /// The fill ordering (interior by nested dissection or AMD, then I), forward and
    /// inverse.
    ordering: Arc<[Vec<usize>; 2]>,
    /// A_IS's entries: (A's slot, row in I, column in S).
    is: Vec<(usize, usize, usize)>,
}

/// The numeric side of one half.
#[derive(Clone)]
struct Part {
    mat: SymMatrix,
    factor: Factor,
    /// A_IS (dense, |I| × |S|), the trailing block L_II of the factor and W = L_II⁻¹ A_IS's
    /// Gram matrix WᵀW.
    a_is: Mat<f64>,
    l_ii: Mat<f64>,
    gram: Mat<f64>,
}

/// A factorisation of a matrix in two halves and their separator.
#[derive(Clone)]
pub(super) struct Split {
    plan: Arc<Plan>,
    sides: [Part; 2],
    /// The Schur complement's factor, if the last factorisation succeeded.
    schur: Option<Arc<Llt<f64>>>,
}

impl Split {
    /// The split of `a`'s pattern, or None where it would not pay (a separator above an
    /// eighth of the order: not the layer of a pile cut in two).
    pub(super) fn plan(a: &SymMatrix, at: Option<&[[f64; 2]]>) -> Option<Split> {
        let n = a.n;
        let cut = n / 2;
        let edges = || {
            (0..n).flat_map(move |j| {
                (a.col_ptr[j] + 1..a.col_ptr[j + 1]).map(move |k| (a.row_idx[k], j, k))
            })
        };
        // Rows sorted, i > j below the diagonal: an edge crosses the cut when j < cut ≤ i.
        let mut in_sep = vec![false; n];
        for (i, j, _) in edges() {
            if j < cut && i >= cut {
                in_sep[i] = true;
            }
        }
        let sep: Vec<usize> = (0..n).filter(|&i| in_sep[i]).collect();
        if sep.is_empty() || sep.len() > n / 8 {
            return None;
        }
        let mut interface = vec![false; n];
        for (i, j, _) in edges() {
            if in_sep[i] != in_sep[j] {
                interface[if in_sep[i] { j } else { i }] = true;
            }
        }
        let mut pos_sep = vec![usize::MAX; n];
        for (p, &i) in sep.iter().enumerate() {
            pos_sep[i] = p;
        }
        let ss = edges()
            .filter(|&(i, j, _)| in_sep[i] && in_sep[j])
            .map(|(i, j, k)| (k, pos_sep[i], pos_sep[j]))
            .chain(sep.iter().map(|&i| (a.col_ptr[i], pos_sep[i], pos_sep[i])))
            .collect();
        let side_of = |i: usize| usize::from(i >= cut);
        let (in_sep, interface) = (&in_sep, &interface);
        let halves = [0, 1].map(|h| {
            let members = |want_interface: bool| {
                (0..n).filter(move |&i| {
                    !in_sep[i] && side_of(i) == h && interface[i] == want_interface
                })
            };
            let dofs: Vec<usize> = members(false).chain(members(true)).collect();
            let n_interface = members(true).count();
            half(a, dofs, n_interface, &pos_sep, in_sep, at)
        });
        if halves.iter().any(|(h, _)| h.dofs.is_empty()) {
            return None;
        }
        let ns = sep.len();
        let [(h0, m0), (h1, m1)] = halves;
        let sides = [Part::new(m0, &h0, ns), Part::new(m1, &h1, ns)];
        let halves = [h0, h1];
        Some(Split {
            plan: Arc::new(Plan { n, halves, sep, ss }),
            sides,
            schur: None,
        })
    }

    pub(super) fn len(&self) -> usize {
        self.plan.n
    }

    pub(super) fn sizes(&self) -> [usize; 3] {
        let [h0, h1] = &self.plan.halves;
        [h0.dofs.len(), h1.dofs.len(), self.plan.sep.len()]
    }

    /// Entries of the factors (cost diagnostics).
    pub(super) fn stored(&self) -> usize {
        let ns = self.plan.sep.len();
        self.sides.iter().map(|s| s.factor.stored()).sum::<usize>() + ns * (ns + 1) / 2
    }

    /// Factor A + shift·I (false: not positive definite, `Factor`'s pivot test).
    pub(super) fn factor(&mut self, a: &SymMatrix, shift: f64, threads: usize) -> bool {
        self.schur = None;
        let plan = &*self.plan;
        let [s0, s1] = &mut self.sides;
        let [h0, h1] = &plan.halves;
        let ns = plan.sep.len();
        let (ok0, ok1) = both(
            threads,
            || s0.factor(h0, a, shift),
            || s1.factor(h1, a, shift),
        );
        if !(ok0 && ok1) {
            return false;
        }
        let mut s = Mat::<f64>::zeros(ns, ns);
        for &(k, i, j) in &plan.ss {
            s[(i, j)] += a.vals[k];
        }
        let diag: Vec<f64> = (0..ns).map(|i| s[(i, i)] + shift).collect();
        for i in 0..ns {
            s[(i, i)] = diag[i];
        }
        for j in 0..ns {
            for i in j..ns {
                s[(i, j)] -= self.sides[0].gram[(i, j)] + self.sides[1].gram[(i, j)];
            }
        }
        let Ok(llt) = s.llt(Side::Lower) else {
            return false;
        };
        let l = llt.L();
        let clear = (0..ns).all(|i| super::pivot_clear(l[(i, i)], diag[i]));
        if clear {
            self.schur = Some(Arc::new(llt));
        }
        clear
    }

    /// Solve (A + shift·I) x = b in place with the last successful factorisation. With
    /// u_h = L_h⁻¹ b_h (forward): A_Sh A_hh⁻¹ b_h = A_SI L_IIᵀ⁻¹ u_I, as the last block of
    /// the backward solve needs only L_II; S x_S = b_S − Σ of those; and
    /// x_h = A_hh⁻¹ (b_h − A_hS x_S) = L_h⁻ᵀ (u_h − L_h⁻¹ A_hS x_S), where L_h⁻¹ A_hS x_S is
    /// L_II⁻¹ (A_IS x_S) on I and zero elsewhere. So each half is one forward and one
    /// backward pass, as in the whole factor, on its own thread.
    pub(super) fn solve(&self, b: &mut [f64], threads: usize) {
        let Some(schur) = &self.schur else { return };
        let plan = &*self.plan;
        let [h0, h1] = &plan.halves;
        let [s0, s1] = &self.sides;
        let ((mut u0, c0), (mut u1, c1)) =
            both(threads, || s0.forward(h0, b), || s1.forward(h1, b));
        let mut xs = Mat::<f64>::from_fn(plan.sep.len(), 1, |p, _| {
            b[plan.sep[p]] - c0[(p, 0)] - c1[(p, 0)]
        });
        schur.solve_in_place(xs.as_mut());
        both(
            threads,
            || s0.backward(&mut u0, &xs),
            || s1.backward(&mut u1, &xs),
        );
        for (h, u) in [(h0, &u0), (h1, &u1)] {
            for (&l, &v) in h.ordering[0].iter().zip(u) {
                b[h.dofs[l]] = v;
            }
        }
        for (p, &i) in plan.sep.iter().enumerate() {
            b[i] = xs[(p, 0)];
        }
    }
}

impl Part {
    /// A half's numeric side, before its first factorisation.
    fn new(mat: SymMatrix, h: &Half, ns: usize) -> Part {
        Part {
            mat,
            factor: Factor {
                ordering: Some(h.ordering.clone()),
                ..Factor::default()
            },
            a_is: Mat::zeros(h.n_interface, ns),
            l_ii: Mat::zeros(0, 0),
            gram: Mat::zeros(ns, ns),
        }
    }

    /// Factor this half of A + shift·I and, if it is positive definite, WᵀW.
    fn factor(&mut self, h: &Half, a: &SymMatrix, shift: f64) -> bool {
        for (v, &k) in self.mat.vals.iter_mut().zip(&h.from) {
            *v = a.vals[k];
        }
        if !self.factor.factor(&self.mat, shift) {
            return false;
        }
        let ni = h.n_interface;
        self.a_is.fill(0.0);
        for &(k, p, s) in &h.is {
            self.a_is[(p, s)] += a.vals[k];
        }
        let mut w = self.a_is.clone();
        self.l_ii = trailing(&self.factor, ni);
        solve_lower_triangular_in_place(self.l_ii.as_ref(), w.as_mut(), Par::Seq);
        matmul(
            self.gram.as_mut(),
            Accum::Replace,
            w.transpose(),
            w.as_ref(),
            1.0,
            Par::Seq,
        );
        true
    }

    /// u = L⁻¹ b_h in the factor's order, and A_Sh A_hh⁻¹ b_h = A_SI L_IIᵀ⁻¹ u_I.
    fn forward(&self, h: &Half, b: &[f64]) -> (Vec<f64>, Mat<f64>) {
        let fwd = &h.ordering[0];
        let mut u: Vec<f64> = fwd.iter().map(|&l| b[h.dofs[l]]).collect();
        lower_solve(&self.factor, &mut u);
        let n_o = u.len() - h.n_interface;
        let mut y = Mat::<f64>::from_fn(h.n_interface, 1, |p, _| u[n_o + p]);
        solve_upper_triangular_in_place(self.l_ii.transpose(), y.as_mut(), Par::Seq);
        (u, product(self.a_is.transpose(), y.as_ref()))
    }

    /// u ← L⁻ᵀ (u − L⁻¹ A_hS x_S): x_h in the factor's order.
    fn backward(&self, u: &mut [f64], xs: &Mat<f64>) {
        let mut r = product(self.a_is.as_ref(), xs.as_ref());
        solve_lower_triangular_in_place(self.l_ii.as_ref(), r.as_mut(), Par::Seq);
        let n_o = u.len() - r.nrows();
        for (p, v) in u[n_o..].iter_mut().enumerate() {
            *v -= r[(p, 0)];
        }
        upper_solve(&self.factor, u);
    }
}

/// a·b on this thread (a half's thread: the two halves are the parallelism).
fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::zeros(a.nrows(), b.ncols());
    matmul(c.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    c
}

/// One column of L below its diagonal: a run of consecutive rows from `run`, then rows
/// anywhere below (a supernode's column: its diagonal block, then its pattern).
struct Col<'a> {
    j: usize,
    diag: f64,
    run: usize,
    run_vals: &'a [f64],
    rows: &'a [usize],
    vals: &'a [f64],
}

/// Visit the columns of L in order, or in reverse.
fn each_column(f: &Factor, reverse: bool, mut op: impl FnMut(Col<'_>)) {
    let Some(sym) = f.symbolic.as_ref() else {
        return;
    };
    let l = &f.l_vals;
    match sym.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            let (cp, ri) = (s.col_ptr(), s.row_idx());
            let col = |j: usize| Col {
                j,
                diag: l[cp[j]],
                run: j + 1,
                run_vals: &[],
                rows: &ri[cp[j] + 1..cp[j + 1]],
                vals: &l[cp[j] + 1..cp[j + 1]],
            };
            each_index(sym.nrows(), reverse, |j| op(col(j)));
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let mut visit = |k: usize| {
                let (start, cols, rows, v) = node(f, s, k);
                let m = cols + rows.len();
                let col = |c: usize| Col {
                    j: start + c,
                    diag: v[c * m + c],
                    run: start + c + 1,
                    run_vals: &v[c * m + c + 1..c * m + cols],
                    rows,
                    vals: &v[c * m + cols..(c + 1) * m],
                };
                each_index(cols, reverse, |c| op(col(c)));
            };
            each_index(s.n_supernodes(), reverse, &mut visit);
        }
    }
}

/// 0..n in order, or in reverse.
fn each_index(n: usize, reverse: bool, f: impl FnMut(usize)) {
    if reverse {
        (0..n).rev().for_each(f);
    } else {
        (0..n).for_each(f);
    }
}

/// x ← L⁻¹ x (the factor's order). A supernode's rows below its diagonal block are
/// summed into a buffer column by column (contiguous, so it vectorises) and scattered once.
fn lower_solve(f: &Factor, x: &mut [f64]) {
    if let Some(s) = supernodal(f) {
        let mut tmp = Vec::new();
        for k in 0..s.n_supernodes() {
            let (start, cols, rows, v) = node(f, s, k);
            let m = cols + rows.len();
            tmp.clear();
            tmp.resize(rows.len(), 0.0);
            for c in 0..cols {
                let col = &v[c * m..(c + 1) * m];
                let xc = x[start + c] / col[c];
                x[start + c] = xc;
                for (xr, l) in x[start + c + 1..start + cols]
                    .iter_mut()
                    .zip(&col[c + 1..cols])
                {
                    *xr -= l * xc;
                }
                for (t, l) in tmp.iter_mut().zip(&col[cols..]) {
                    *t += l * xc;
                }
            }
            for (&r, t) in rows.iter().zip(&tmp) {
                x[r] -= t;
            }
        }
        return;
    }
    each_column(f, false, |c| {
        let v = x[c.j] / c.diag;
        x[c.j] = v;
        for (t, l) in c.run_vals.iter().enumerate() {
            x[c.run + t] -= l * v;
        }
        for (&r, l) in c.rows.iter().zip(c.vals) {
            x[r] -= l * v;
        }
    });
}

/// x ← L⁻ᵀ x (the factor's order): a supernode's rows below its block gathered once, and
/// its columns' products with them taken first, in memory order.
fn upper_solve(f: &Factor, x: &mut [f64]) {
    if let Some(s) = supernodal(f) {
        let mut tmp = Vec::new();
        for k in (0..s.n_supernodes()).rev() {
            let (start, cols, rows, v) = node(f, s, k);
            let m = cols + rows.len();
            tmp.clear();
            tmp.extend(rows.iter().map(|&r| x[r]));
            // One pass over each column, last first: its rows below the block (against the
            // gathered values), then its part of the block (against the values solved).
            for c in (0..cols).rev() {
                let col = &v[c * m..(c + 1) * m];
                let below = x[start + c] - super::dot(&col[cols..], &tmp);
                let acc = below - super::dot(&col[c + 1..cols], &x[start + c + 1..start + cols]);
                x[start + c] = acc / col[c];
            }
        }
        return;
    }
    each_column(f, true, |c| {
        let mut acc = x[c.j];
        for (t, l) in c.run_vals.iter().enumerate() {
            acc -= l * x[c.run + t];
        }
        for (&r, l) in c.rows.iter().zip(c.vals) {
            acc -= l * x[r];
        }
        x[c.j] = acc / c.diag;
    });
}

type Supernodal = faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky<usize>;

fn supernodal(f: &Factor) -> Option<&Supernodal> {
    match f.symbolic.as_ref()?.raw() {
        SymbolicCholeskyRaw::Supernodal(s) => Some(s),
        SymbolicCholeskyRaw::Simplicial(_) => None,
    }
}

/// Supernode k: its first column, its number of columns, the rows below its diagonal
/// block, and its values (column-major, the block's rows then those).
fn node<'a>(f: &'a Factor, s: &'a Supernodal, k: usize) -> (usize, usize, &'a [usize], &'a [f64]) {
    let start = s.supernode_begin()[k];
    let cpv = s.col_ptr_for_val();
    (
        start,
        s.supernode_end()[k] - start,
        s.supernode(k).pattern(),
        &f.l_vals[cpv[k]..cpv[k + 1]],
    )
}

/// The last `t` rows and columns of L (in the factor's order), dense lower triangle.
fn trailing(f: &Factor, t: usize) -> Mat<f64> {
    let mut out = Mat::zeros(t, t);
    let t0 = f.len() - t;
    each_column(f, false, |c| {
        if c.j < t0 {
            return;
        }
        out[(c.j - t0, c.j - t0)] = c.diag;
        for (k, &l) in c.run_vals.iter().enumerate() {
            out[(c.run + k - t0, c.j - t0)] = l;
        }
        for (&r, &l) in c.rows.iter().zip(c.vals) {
            out[(r - t0, c.j - t0)] = l;
        }
    });
    out
}

/// The plan of one half (the map of its values, its ordering and A_IS) and its pattern.
fn half(
    a: &SymMatrix,
    dofs: Vec<usize>,
    n_interface: usize,
    pos_sep: &[usize],
    in_sep: &[bool],
    at: Option<&[[f64; 2]]>,
) -> (Half, SymMatrix) {
    let n = a.n;
    let mut local = vec![usize::MAX; n];
    for (l, &i) in dofs.iter().enumerate() {
        local[i] = l;
    }
    let n_o = dofs.len() - n_interface;
    let mut entries = Vec::new();
    let mut is = Vec::new();
    for j in 0..n {
        for k in a.col_ptr[j] + 1..a.col_ptr[j + 1] {
            let i = a.row_idx[k];
            match (local[i], local[j]) {
                (li, lj) if li != usize::MAX && lj != usize::MAX => entries.push((li, lj)),
                (li, _) if li != usize::MAX && in_sep[j] => is.push((k, li - n_o, pos_sep[j])),
                (_, lj) if lj != usize::MAX && in_sep[i] => is.push((k, lj - n_o, pos_sep[i])),
                _ => {}
            }
        }
    }
    let pattern = SymMatrix::new(dofs.len(), entries.iter().copied());
    let mut from = Vec::with_capacity(pattern.vals.len());
    for lj in 0..pattern.n {
        for k in pattern.col_ptr[lj]..pattern.col_ptr[lj + 1] {
            from.push(a.slot(dofs[pattern.row_idx[k]], dofs[lj]));
        }
    }
    // The interior by nested dissection where the positions are known, else by AMD
    // (faer's, on its own pattern); then the interface.
    let interior = SymMatrix::new(
        n_o,
        entries
            .iter()
            .copied()
            .filter(|&(li, lj)| li < n_o && lj < n_o),
    );
    let mut fwd = match at {
        Some(at) => {
            let at: Vec<[f64; 2]> = dofs[..n_o].iter().map(|&i| at[i]).collect();
            super::dissect::order(&interior, &at)
        }
        None => super::amd_order(&interior),
    };
    fwd.extend(n_o..dofs.len());
    let mut inv = vec![0; fwd.len()];
    for (p, &i) in fwd.iter().enumerate() {
        inv[i] = p;
    }
    let h = Half {
        dofs,
        n_interface,
        from,
        ordering: Arc::new([fwd, inv]),
        is,
    };
    (h, pattern)
}

/// Run `a` and `b`, on two threads when `threads` ≥ 2.
fn both<A: Send, B: Send>(
    threads: usize,
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if threads < 2 {
        return (a(), b());
    }
    std::thread::scope(|sc| {
        let hb = sc.spawn(b);
        let ra = a();
        // A panic there is a bug here: re-raised, as if it had happened on this thread.
        let rb = hb.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
        (ra, rb)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A planar lattice numbered by x as `System` numbers a pile (node (ix, iz) has degrees
    /// of freedom 2(ix·nz + iz) and +1), each bond a positive semidefinite 2×2 spring, plus
    /// 1e-3 on the diagonal: positive definite, its smallest eigenvalue about 1e-3.
    fn lattice(nx: usize, nz: usize) -> SymMatrix {
        let node = |ix: usize, iz: usize| 2 * (ix * nz + iz);
        let mut bonds = Vec::new();
        for ix in 0..nx {
            for iz in 0..nz {
                for (dx, dz) in [(1, 0), (0, 1), (1, 1)] {
                    if ix + dx < nx && iz + dz < nz {
                        bonds.push((
                            node(ix, iz),
                            node(ix + dx, iz + dz),
                            1.0 + 0.1 * (iz % 3) as f64,
                        ));
                    }
                }
            }
        }
        let pairs = bonds
            .iter()
            .flat_map(|&(p, q, _)| (0..2).flat_map(move |a| (0..2).map(move |b| (p + a, q + b))));
        let own = (0..nx * nz).map(|k| (2 * k + 1, 2 * k));
        let mut m = SymMatrix::new(2 * nx * nz, pairs.chain(own));
        let block = [[1.0, 0.3], [0.3, 0.5]];
        for &(p, q, k) in &bonds {
            for (a, row) in block.iter().enumerate() {
                for (b, &entry) in row.iter().enumerate() {
                    let v = k * entry;
                    if p + a >= p + b {
                        m.add(p + a, p + b, v);
                        m.add(q + a, q + b, v);
                    }
                    m.add(p + a, q + b, -v);
                }
            }
        }
        for i in 0..m.n {
            m.add(i, i, 1e-3);
        }
        m
    }

    /// The split solves what the whole factor solves (to rounding of a matrix of condition
    /// ~1e4: 1e-10 relative), refuses the same indefinite shift, cuts the lattice along
    /// one column of nodes, and gives the same bits on one thread as on two: with simplicial
    /// halves (40 × 12 nodes) and supernodal ones (halves above SUPERNODAL_FROM); with the
    /// halves ordered by AMD and, given the nodes' positions, by nested dissection.
    #[test]
    fn split_solves_as_the_whole_factor() {
        for (nx, nz) in [(40, 12), (100, 24)] {
            // The lattice's bonds (1, 0), (0, 1), (1, 1) are those of a triangular lattice
            // with node (ix, iz) at (ix − iz/2, iz·√3/2).
            let at: Vec<[f64; 2]> = (0..2 * nx * nz)
                .map(|d| {
                    let (ix, iz) = (d / 2 / nz, d / 2 % nz);
                    [ix as f64 - 0.5 * iz as f64, iz as f64 * 0.75f64.sqrt()]
                })
                .collect();
            check_split(nx, nz, None);
            check_split(nx, nz, Some(&at));
        }
    }

    fn check_split(nx: usize, nz: usize, at: Option<&[[f64; 2]]>) {
        let a = lattice(nx, nz);
        let mut split = Split::plan(&a, at).expect("a lattice cut in two");
        assert_eq!(
            split.plan.sep.len(),
            2 * nz,
            "the separator is one column of nodes"
        );
        let mut whole = Factor::default();
        assert!(whole.factor(&a, 0.0));
        assert!(split.factor(&a, 0.0, 2));
        let supernodal_halves = split.sides.iter().all(|s| supernodal(&s.factor).is_some());
        assert_eq!(supernodal_halves, nx == 100);
        let b: Vec<f64> = (0..a.n)
            .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
            .collect();
        let (mut x1, mut x2) = (b.clone(), b.clone());
        whole.solve(&mut x1);
        split.solve(&mut x2, 2);
        let big = x1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (u, v) in x1.iter().zip(&x2) {
            assert!((u - v).abs() <= 1e-10 * big, "{u} against {v}");
        }
        let mut one = split.clone();
        assert!(one.factor(&a, 0.0, 1));
        let mut x3 = b.clone();
        one.solve(&mut x3, 1);
        assert!(x2.iter().zip(&x3).all(|(u, v)| u.to_bits() == v.to_bits()));
        // Shifted below its smallest eigenvalue (≥ 1e-3, < 0.1): indefinite, refused by both.
        assert!(!whole.factor(&a, -0.1));
        assert!(!split.factor(&a, -0.1, 2));
        assert!(split.factor(&a, 1e-4, 2));
    }
}
