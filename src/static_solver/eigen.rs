//! Smallest eigenvalue of the stiffness matrix: Lanczos on (K + σI)⁻¹ with full
//! reorthogonalisation, using the sparse Cholesky factor the Newton solver already has.
//!
//! Why shift-invert Lanczos: the buckling indicator is the bottom of the spectrum, which is
//! the top of the inverse's spectrum, where Lanczos converges in a few tens of solves even
//! when the lowest eigenvalues are close (inverse iteration would crawl there).

use super::sparse::{dot, Factor};
use nalgebra::DMatrix;

/// Deterministic start vector (a fixed xorshift sequence): no dependence on the machine.
pub fn start_vector(n: usize) -> Vec<f64> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

/// Smallest eigenvalue of K and its eigenvector, given the factor of K + shift·I.
/// `steps` Lanczos steps (capped at n).
pub fn smallest(factor: &Factor, shift: f64, steps: usize) -> (f64, Vec<f64>) {
    let n = factor.len();
    if n == 0 {
        return (f64::INFINITY, Vec::new());
    }
    let m = steps.min(n).max(1);
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(m + 1);
    let mut v = start_vector(n);
    let nv = dot(&v, &v).sqrt();
    v.iter_mut().for_each(|x| *x /= nv);
    q.push(v);
    let mut alpha = Vec::with_capacity(m);
    let mut beta: Vec<f64> = Vec::with_capacity(m);
    for j in 0..m {
        let mut w = q[j].clone();
        factor.solve(&mut w);
        let a = dot(&q[j], &w);
        alpha.push(a);
        // Full reorthogonalisation, twice ("twice is enough").
        for _ in 0..2 {
            for qk in &q {
                let c = dot(qk, &w);
                w.iter_mut().zip(qk).for_each(|(x, y)| *x -= c * y);
            }
        }
        let b = dot(&w, &w).sqrt();
        if j + 1 == m || b.is_nan() || b <= 1e-14 * a.abs() {
            break;
        }
        beta.push(b);
        w.iter_mut().for_each(|x| *x /= b);
        q.push(w);
    }
    let k = alpha.len();
    let mut t = DMatrix::<f64>::zeros(k, k);
    for i in 0..k {
        t[(i, i)] = alpha[i];
        if i + 1 < k {
            t[(i, i + 1)] = beta[i];
            t[(i + 1, i)] = beta[i];
        }
    }
    let eig = t.symmetric_eigen();
    let (imax, theta) =
        eig.eigenvalues
            .iter()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |acc, (i, &e)| {
                    if e > acc.1 {
                        (i, e)
                    } else {
                        acc
                    }
                },
            );
    let mut vec = vec![0.0; n];
    for (c, qk) in q.iter().take(k).enumerate() {
        let y = eig.eigenvectors[(c, imax)];
        vec.iter_mut().zip(qk).for_each(|(x, v)| *x += y * v);
    }
    let nv = dot(&vec, &vec).sqrt();
    if nv > 0.0 {
        vec.iter_mut().for_each(|x| *x /= nv);
    }
    (1.0 / theta - shift, vec)
}
