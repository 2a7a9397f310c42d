//! Nested dissection by position: the fill ordering of a split's halves.
//!
//! Why: AMD orders by local degree and cannot see the pile's geometry; cutting a part of a
//! planar lattice in two across its longer extent, ordering the layer that separates the
//! two sides after both, and doing so again inside each side, gives the fill of a planar
//! grid's best orderings (George 1973). Measured on the 30° L0 = 400 stiffness (52 934
//! degrees of freedom), split (its halves ordered so, their interfaces last) against the
//! split of session 17 (AMD halves), runs interleaved: 4.57 M entries against 5.00 M; a
//! factorisation 24.7 against 29.7 ms on two threads (fastest of 15; medians 34.5 and
//! 40.1), 42.3 against 48.2 ms on one; a solve 5.0 against 5.7 ms. The whole matrix so
//! ordered: 4.44 M entries against AMD's 4.80 M. Parts of at most LEAF degrees of freedom
//! are left to AMD (leaves of 32 to 256 were within 2 % of each other, 1 024 and 4 096
//! worse). On regular lattices AMD keeps up below ~20 000 (the test's lattice is larger).

use super::{amd_order, SymMatrix};

/// Parts up to this order are ordered by AMD.
const LEAF: usize = 64;

/// Fill ordering (forward: position → index) of `a`, whose index i sits at `at[i]` (m).
/// The same bits for the same input: every sort breaks ties by index.
pub(super) fn order(a: &SymMatrix, at: &[[f64; 2]]) -> Vec<usize> {
    let mut adj = vec![Vec::new(); a.n];
    for j in 0..a.n {
        for &i in &a.row_idx[a.col_ptr[j] + 1..a.col_ptr[j + 1]] {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    let mut d = Dissection {
        adj,
        at,
        side: vec![0; a.n],
        local: vec![usize::MAX; a.n],
        out: Vec::with_capacity(a.n),
    };
    d.part((0..a.n).collect());
    d.out
}

struct Dissection<'a> {
    adj: Vec<Vec<usize>>,
    at: &'a [[f64; 2]],
    /// Per index, while a part is cut: 1 left, 2 right, 3 separator, 0 elsewhere.
    side: Vec<u8>,
    /// Per index, its number within the leaf being ordered (usize::MAX elsewhere).
    local: Vec<usize>,
    out: Vec<usize>,
}

impl Dissection<'_> {
    /// Order the part `ids`: its two sides, then the layer between them.
    fn part(&mut self, mut ids: Vec<usize>) {
        if ids.len() <= LEAF {
            return self.leaf(&ids);
        }
        let at = self.at;
        let extent = |c: usize| {
            let (lo, hi) = ids
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &i| {
                    (lo.min(at[i][c]), hi.max(at[i][c]))
                });
            hi - lo
        };
        let c = usize::from(extent(1) > extent(0));
        ids.sort_by(|&p, &q| at[p][c].total_cmp(&at[q][c]).then(p.cmp(&q)));
        // Cut at the median, moved to where the coordinate changes: a particle's two
        // degrees of freedom stay on one side.
        let same = |k: usize| at[ids[k]][c] == at[ids[k - 1]][c];
        let mut cut = ids.len() / 2;
        while cut < ids.len() && same(cut) {
            cut += 1;
        }
        if cut == ids.len() {
            cut = ids.len() / 2;
            while cut > 0 && same(cut) {
                cut -= 1;
            }
        }
        if cut == 0 {
            return self.leaf(&ids);
        }
        let (left, right) = ids.split_at(cut);
        left.iter().for_each(|&i| self.side[i] = 1);
        right.iter().for_each(|&i| self.side[i] = 2);
        // The indices of one side coupled to the other: the thinner of the two layers.
        let layer = |s: &[usize], other: u8, side: &[u8]| -> Vec<usize> {
            let adj = &self.adj;
            s.iter()
                .copied()
                .filter(|&i| adj[i].iter().any(|&j| side[j] == other))
                .collect()
        };
        let (sl, sr) = (layer(left, 2, &self.side), layer(right, 1, &self.side));
        let sep = if sl.len() <= sr.len() { sl } else { sr };
        sep.iter().for_each(|&i| self.side[i] = 3);
        let rest = |s: &[usize], side: &[u8]| -> Vec<usize> {
            s.iter().copied().filter(|&i| side[i] != 3).collect()
        };
        let (l, r) = (rest(left, &self.side), rest(right, &self.side));
        ids.iter().for_each(|&i| self.side[i] = 0);
        self.part(l);
        self.part(r);
        self.out.extend(sep);
    }

    /// A small part, ordered by AMD on its own couplings.
    fn leaf(&mut self, ids: &[usize]) {
        for (l, &i) in ids.iter().enumerate() {
            self.local[i] = l;
        }
        let local = &self.local;
        let edges = ids.iter().enumerate().flat_map(|(l, &i)| {
            self.adj[i]
                .iter()
                .map(|&j| local[j])
                .filter(move |&m| m != usize::MAX && m < l)
                .map(move |m| (l, m))
        });
        let sub = SymMatrix::new(ids.len(), edges);
        let o = amd_order(&sub);
        self.out.extend(o.iter().map(|&l| ids[l]));
        ids.iter().for_each(|&i| self.local[i] = usize::MAX);
    }
}

#[cfg(test)]
mod tests {
    use super::super::Factor;
    use super::*;

    /// On a 300 × 100 triangular lattice (60 000 degrees of freedom, two a node, each
    /// coupled to its six neighbours' two, as a pile's stiffness couples touching
    /// particles) the order is a permutation, the same twice, and its factor holds fewer
    /// entries than AMD's: 4.89 M against 5.16 M. (On regular lattices AMD keeps up to
    /// ~20 000 degrees of freedom: 1.52 M against 1.49 M on 100 × 100; the pile's halves,
    /// of 26 000 and irregular, gain 9 %, see the module's doc.)
    #[test]
    fn dissection_orders_a_lattice_with_less_fill_than_amd() {
        let (nx, nz) = (300usize, 100usize);
        let node = |ix: usize, iz: usize| 2 * (ix * nz + iz);
        let mut at = vec![[0.0; 2]; 2 * nx * nz];
        let mut entries = Vec::new();
        for ix in 0..nx {
            for iz in 0..nz {
                let p = node(ix, iz);
                at[p] = [ix as f64 - 0.5 * iz as f64, iz as f64 * 0.866];
                at[p + 1] = at[p];
                entries.push((p + 1, p));
                for (dx, dz) in [(1, 0), (0, 1), (1, 1)] {
                    if ix + dx < nx && iz + dz < nz {
                        let q = node(ix + dx, iz + dz);
                        entries.extend((0..2).flat_map(|a| (0..2).map(move |b| (p + a, q + b))));
                    }
                }
            }
        }
        let a = SymMatrix::new(2 * nx * nz, entries);
        let nd = order(&a, &at);
        let mut seen = vec![false; a.n];
        nd.iter().for_each(|&i| seen[i] = true);
        assert!(nd.len() == a.n && seen.iter().all(|&s| s));
        let fill = |fwd: Vec<usize>| {
            let mut inv = vec![0; fwd.len()];
            fwd.iter().enumerate().for_each(|(p, &i)| inv[i] = p);
            let mut f = Factor {
                ordering: Some(std::sync::Arc::new([fwd, inv])),
                ..Factor::default()
            };
            // The count depends on the pattern only: the identity on it factors.
            let mut one = a.clone();
            (0..a.n).for_each(|i| one.add(i, i, 1.0));
            assert!(f.factor(&one, 0.0));
            f.stored()
        };
        let (f_nd, f_amd) = (fill(nd), fill(amd_order(&a)));
        assert!(
            f_nd < f_amd * 24 / 25,
            "nested dissection {f_nd} entries, AMD {f_amd}"
        );
        assert_eq!(order(&a, &at), order(&a, &at));
    }
}
