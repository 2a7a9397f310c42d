//! Smallest eigenvalue of the stiffness matrix: Lanczos on (K + σI)⁻¹ with full
//! reorthogonalisation, using the sparse Cholesky factor the Newton solver already has.
//!
//! Why shift-invert Lanczos: the buckling indicator is the bottom of the spectrum, which is
//! the top of the inverse's spectrum, where Lanczos converges in a few tens of solves even
//! when the lowest eigenvalues are close (inverse iteration would crawl there).

use super::sparse::{dot, Factor};
use nalgebra::DMatrix;

/// The tridiagonal matrix of the Lanczos coefficients.
fn tridiagonal(alpha: &[f64], beta: &[f64]) -> DMatrix<f64> {
    let k = alpha.len();
    let mut t = DMatrix::<f64>::zeros(k, k);
    for i in 0..k {
        t[(i, i)] = alpha[i];
        if i + 1 < k {
            t[(i, i + 1)] = beta[i];
            t[(i + 1, i)] = beta[i];
        }
    }
    t
}

/// The largest Ritz value and its eigenvector's index in `eig`.
fn top(eig: &nalgebra::SymmetricEigen<f64, nalgebra::Dyn>) -> (usize, f64) {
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
        )
}

/// Whether the top Ritz pair of the steps so far (next coefficient `b`) has converged to
/// `tol` (see `smallest_to`); never with tol = 0.
fn converged(alpha: &[f64], beta: &[f64], b: f64, tol: f64) -> bool {
    if tol <= 0.0 || alpha.len() < 4 {
        return false;
    }
    let eig = tridiagonal(alpha, beta).symmetric_eigen();
    let (imax, theta) = top(&eig);
    let last = eig.eigenvectors[(alpha.len() - 1, imax)];
    theta > 0.0 && b * last.abs() <= tol * theta
}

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

/// Smallest eigenvalue of K and its eigenvector, given the factor of K + shift·I: at most
/// `steps` Lanczos steps (capped at n), stopping early once the top Ritz pair's residual
/// bound β |s_last| is below `tol` times its Ritz value (0: all `steps`). The eigenvalue's error is then of order
/// tol² (a symmetric problem): on the 30° L0 = 400 pile's final state the bound falls below
/// 1e-10 at the 18th of 40 steps, the value then the same to twelve digits, 22 solves of
/// ~11 ms saved.
pub fn smallest_to(factor: &Factor, shift: f64, steps: usize, tol: f64) -> (f64, Vec<f64>) {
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
        if j + 1 == m || b.is_nan() || b <= 1e-14 * a.abs() || converged(&alpha, &beta, b, tol) {
            break;
        }
        beta.push(b);
        w.iter_mut().for_each(|x| *x /= b);
        q.push(w);
    }
    let k = alpha.len();
    let eig = tridiagonal(&alpha, &beta).symmetric_eigen();
    let (imax, theta) = top(&eig);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::static_solver::sparse::SymMatrix;

    /// The 1D Laplacian tridiag(−1, 2, −1) of order n has λ_min = 2 − 2 cos(π/(n + 1)).
    /// Stopped at a Ritz residual of 1e-10, Lanczos gives it as all its steps do: to
    /// rounding (the error is of order the bound squared), and with fewer solves.
    #[test]
    fn early_stop_gives_the_laplacians_smallest_eigenvalue() {
        let n = 400;
        let mut a = SymMatrix::new(n, (1..n).map(|i| (i, i - 1)));
        for i in 0..n {
            a.add(i, i, 2.0);
            if i >= 1 {
                a.add(i, i - 1, -1.0);
            }
        }
        let mut f = Factor::default();
        assert!(f.factor(&a, 0.0));
        let exact = 2.0 - 2.0 * (std::f64::consts::PI / (n + 1) as f64).cos();
        let (full, _) = smallest_to(&f, 0.0, 60, 0.0);
        let (early, v) = smallest_to(&f, 0.0, 60, 1e-10);
        // Backward-stable solves give λ_min to about ε ‖A‖ = 1e-16 · 4 absolute, 7e-12 of
        // λ_min ≈ 6e-5: 1e-11 relative bounds both values.
        assert!(
            ((full - exact) / exact).abs() < 1e-11,
            "{full} against {exact}"
        );
        assert!(
            ((early - exact) / exact).abs() < 1e-11,
            "{early} against {exact}"
        );
        // Its vector is the sine mode (to sign): the early stop saved steps, not accuracy.
        let s: Vec<f64> = (1..=n)
            .map(|i| (std::f64::consts::PI * i as f64 / (n + 1) as f64).sin())
            .collect();
        let c = dot(&s, &v) / (dot(&s, &s).sqrt() * dot(&v, &v).sqrt());
        assert!(c.abs() > 1.0 - 1e-9, "cosine {c}");
    }
}
