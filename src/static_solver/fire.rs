//! FIRE minimisation (Bitzek et al. 2006, semi-implicit Euler as in FIRE 2.0) of the same
//! energy, kept as the measured alternative to Newton: `pilestress` uses Newton because
//! FIRE needs thousands of force evaluations where Newton needs tens of factorisations
//! (see `tests/it/static_solver.rs`, `speed_up_on_the_1717_particle_pile`).

use super::system::System;

/// Outcome of a FIRE relaxation.
#[derive(Debug, Clone, Copy)]
pub struct FireResult {
    pub iterations: usize,
    pub residual: f64,
    pub converged: bool,
}

/// Relax at gravity g from the current positions until the residual (in m_i g) is below
/// `tol`, or `max_iter` force evaluations.
pub fn relax(sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
    let m = sys.dof_masses();
    let m0 = m.iter().cloned().fold(f64::INFINITY, f64::min);
    let tc = (m0 / sys.k_ref()).sqrt();
    let (dt_max, mut dt) = (0.5 * tc, 0.1 * tc);
    let (n_min, f_inc, f_dec, alpha0, f_alpha) = (5, 1.1, 0.5, 0.1, 0.99);
    let mut alpha = alpha0;
    let mut v = vec![0.0; sys.ndof];
    let mut since_neg = 0;
    let mut ev = sys.eval(g, false);
    for it in 0..max_iter {
        if ev.residual < tol {
            return FireResult {
                iterations: it,
                residual: ev.residual,
                converged: true,
            };
        }
        let f: Vec<f64> = ev.grad.iter().map(|x| -x).collect();
        let p: f64 = f.iter().zip(&v).map(|(a, b)| a * b).sum();
        if p > 0.0 {
            since_neg += 1;
            if since_neg > n_min {
                dt = (dt * f_inc).min(dt_max);
                alpha *= f_alpha;
            }
        } else {
            since_neg = 0;
            dt *= f_dec;
            alpha = alpha0;
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        for ((vi, fi), mi) in v.iter_mut().zip(&f).zip(&m) {
            *vi += dt * fi / mi;
        }
        let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let fnorm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        if fnorm > 0.0 {
            for (vi, fi) in v.iter_mut().zip(&f) {
                *vi = (1.0 - alpha) * *vi + alpha * vn * fi / fnorm;
            }
        }
        let step: Vec<f64> = v.iter().map(|x| x * dt).collect();
        sys.displace(&step, 1.0);
        ev = sys.eval(g, false);
    }
    FireResult {
        iterations: max_iter,
        residual: ev.residual,
        converged: false,
    }
}
