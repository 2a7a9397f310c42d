//! Symmetric matrix in skyline (variable-band, lower profile) storage and its in-place
//! Cholesky factorisation.
//!
//! Why not a general sparse Cholesky: a pile ordered by x (then z) has every contact within
//! about one column-strip of particles, so the profile is narrow (about twice the local pile
//! height in degrees of freedom) and a profile Cholesky costs Σ b_i² — milliseconds for the
//! 1717-particle pile — with contiguous dot products that vectorise, and no dependency.

/// Lower profile of a symmetric n×n matrix: row i holds columns `first[i]..=i`.
#[derive(Debug, Clone)]
pub struct Skyline {
    n: usize,
    first: Vec<usize>,
    start: Vec<usize>,
    pub vals: Vec<f64>,
}

impl Skyline {
    /// Profile from `first[i]` ≤ i, the first column of row i with a (potential) entry.
    pub fn new(first: Vec<usize>) -> Skyline {
        let n = first.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut s = 0;
        for (i, &f) in first.iter().enumerate() {
            debug_assert!(f <= i);
            start.push(s);
            s += i + 1 - f;
        }
        start.push(s);
        Skyline {
            n,
            first,
            start,
            vals: vec![0.0; s],
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Stored entries (for cost diagnostics).
    pub fn stored(&self) -> usize {
        self.vals.len()
    }

    pub fn clear(&mut self) {
        self.vals.fill(0.0);
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        debug_assert!(j <= i && j >= self.first[i]);
        self.start[i] + j - self.first[i]
    }

    /// Add v to entry (a, b) of the symmetric matrix (stored once, in the lower triangle).
    #[inline]
    pub fn add(&mut self, a: usize, b: usize, v: f64) {
        let (i, j) = if a >= b { (a, b) } else { (b, a) };
        let k = self.idx(i, j);
        self.vals[k] += v;
    }

    pub fn diag(&self, i: usize) -> f64 {
        self.vals[self.idx(i, i)]
    }

    /// y = A x for the symmetric matrix.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for i in 0..self.n {
            let f = self.first[i];
            let row = &self.vals[self.start[i]..self.start[i + 1]];
            let mut s = 0.0;
            for (k, &a) in row[..row.len() - 1].iter().enumerate() {
                s += a * x[f + k];
                y[f + k] += a * x[i];
            }
            y[i] += s + row[row.len() - 1] * x[i];
        }
    }

    /// Cholesky factor of A + shift·I into `self` (which must have A's profile), from the
    /// assembled `a`. Fails with the row whose pivot is not positive (relative to the
    /// diagonal), i.e. A + shift·I is not (numerically) positive definite.
    pub fn factor_from(&mut self, a: &Skyline, shift: f64) -> Result<(), usize> {
        self.vals.copy_from_slice(&a.vals);
        for i in 0..self.n {
            let k = self.idx(i, i);
            self.vals[k] += shift;
        }
        for i in 0..self.n {
            let fi = self.first[i];
            let si = self.start[i];
            for j in fi..i {
                let fj = self.first[j];
                let k0 = fi.max(fj);
                let sj = self.start[j];
                let ri = &self.vals[si + k0 - fi..si + j - fi];
                let rj = &self.vals[sj + k0 - fj..sj + j - fj];
                let d = dot(ri, rj);
                let ljj = self.vals[sj + j - fj];
                let v = (self.vals[si + j - fi] - d) / ljj;
                self.vals[si + j - fi] = v;
            }
            let row = &self.vals[si..si + i - fi];
            let d = dot(row, row);
            let aii = a.vals[a.idx(i, i)] + shift;
            let s = aii - d;
            if !(s.is_finite() && s > 1e-13 * aii.abs().max(f64::MIN_POSITIVE)) {
                return Err(i);
            }
            self.vals[si + i - fi] = s.sqrt();
        }
        Ok(())
    }

    /// Solve L Lᵀ x = b in place (self holds the factor).
    pub fn solve(&self, b: &mut [f64]) {
        for i in 0..self.n {
            let fi = self.first[i];
            let row = &self.vals[self.start[i]..self.start[i + 1]];
            let s = dot(&row[..row.len() - 1], &b[fi..i]);
            b[i] = (b[i] - s) / row[row.len() - 1];
        }
        for i in (0..self.n).rev() {
            let fi = self.first[i];
            let row = &self.vals[self.start[i]..self.start[i + 1]];
            let xi = b[i] / row[row.len() - 1];
            b[i] = xi;
            for (bj, &l) in b[fi..i].iter_mut().zip(&row[..row.len() - 1]) {
                *bj -= l * xi;
            }
        }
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

    #[test]
    fn factor_and_solve_a_banded_spd_matrix() {
        let n = 7;
        let first: Vec<usize> = (0..n).map(|i: usize| i.saturating_sub(2)).collect();
        let mut a = Skyline::new(first);
        for i in 0..n {
            a.add(i, i, 4.0 + i as f64);
            if i >= 1 {
                a.add(i, i - 1, -1.0);
            }
            if i >= 2 {
                a.add(i, i - 2, 0.5);
            }
        }
        let x: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut b = vec![0.0; n];
        a.matvec(&x, &mut b);
        let mut l = a.clone();
        l.factor_from(&a, 0.0).unwrap();
        l.solve(&mut b);
        for (u, v) in b.iter().zip(&x) {
            assert!((u - v).abs() < 1e-12);
        }
        assert!(l.factor_from(&a, -20.0).is_err());
    }
}
