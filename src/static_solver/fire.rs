//! FIRE minimisation (Bitzek et al. 2006, semi-implicit Euler as in FIRE 2.0) of the same
//! energy. Newton is the solver (FIRE needs thousands of force evaluations where Newton
//! needs tens of factorisations, see `tests/it/static_solver.rs`,
//! `speed_up_on_the_1717_particle_pile`); FIRE is its continuation past an unstable point,
//! where damped dynamics carries the pile off the unstable branch as MD would.

use super::system::System;

/// Outcome of a FIRE relaxation.
#[derive(Debug, Clone, Copy)]
pub struct FireResult {
    pub iterations: usize,
    pub residual: f64,
    pub converged: bool,
}

/// The dynamical state of a FIRE run, so that a relaxation can be resumed after a look at
/// the stiffness without losing its velocities and time step.
pub struct Fire {
    v: Vec<f64>,
    m: Vec<f64>,
    dt: f64,
    dt_max: f64,
    alpha: f64,
    since_neg: usize,
}

const N_MIN: usize = 5;
const F_INC: f64 = 1.1;
const F_DEC: f64 = 0.5;
const ALPHA0: f64 = 0.1;
const F_ALPHA: f64 = 0.99;

impl Fire {
    /// At rest, with the time steps of the stiffest contact of the lightest particle.
    pub fn new(sys: &System) -> Fire {
        let m = sys.dof_masses();
        let m0 = m.iter().cloned().fold(f64::INFINITY, f64::min);
        let tc = (m0 / sys.k_ref()).sqrt();
        Fire {
            v: vec![0.0; sys.ndof],
            m,
            dt: 0.1 * tc,
            dt_max: 0.5 * tc,
            alpha: ALPHA0,
            since_neg: 0,
        }
    }

    /// Relax at gravity g from the current positions until the residual (in m_i g) is
    /// below `tol`, or `max_iter` force evaluations.
    pub fn run(&mut self, sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
        let mut ev = sys.eval(g, false);
        for it in 0..max_iter {
            if ev.residual < tol {
                return FireResult {
                    iterations: it,
                    residual: ev.residual,
                    converged: true,
                };
            }
            self.step(sys, &ev.grad);
            ev = sys.eval(g, false);
        }
        FireResult {
            iterations: max_iter,
            residual: ev.residual,
            converged: false,
        }
    }

    /// One FIRE step with the gradient `grad` of the current positions.
    fn step(&mut self, sys: &mut System, grad: &[f64]) {
        let v = &mut self.v;
        let f: Vec<f64> = grad.iter().map(|x| -x).collect();
        let p: f64 = f.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
        if p > 0.0 {
            self.since_neg += 1;
            if self.since_neg > N_MIN {
                self.dt = (self.dt * F_INC).min(self.dt_max);
                self.alpha *= F_ALPHA;
            }
        } else {
            self.since_neg = 0;
            self.dt *= F_DEC;
            self.alpha = ALPHA0;
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        let dt = self.dt;
        for ((vi, fi), mi) in v.iter_mut().zip(&f).zip(&self.m) {
            *vi += dt * fi / mi;
        }
        let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let fnorm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        if fnorm > 0.0 {
            let a = self.alpha;
            for (vi, fi) in v.iter_mut().zip(&f) {
                *vi = (1.0 - a) * *vi + a * vn * fi / fnorm;
            }
        }
        let step: Vec<f64> = v.iter().map(|x| x * dt).collect();
        sys.displace(&step, 1.0);
    }
}

/// Relax at gravity g from the current positions until the residual (in m_i g) is below
/// `tol`, or `max_iter` force evaluations.
pub fn relax(sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
    Fire::new(sys).run(sys, g, tol, max_iter)
}
