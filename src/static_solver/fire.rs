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
        sys.team_up();
        let r = self.run_with(sys, g, tol, max_iter);
        sys.team_down();
        r
    }

    fn run_with(&mut self, sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
        let mut grad = Vec::with_capacity(sys.ndof);
        let mut step = vec![0.0; sys.ndof];
        let mut residual = sys.gradient_into(g, &mut grad);
        for it in 0..max_iter {
            if residual < tol {
                return FireResult {
                    iterations: it,
                    residual,
                    converged: true,
                };
            }
            self.step(&grad, &mut step);
            sys.displace(&step, 1.0);
            residual = sys.gradient_into(g, &mut grad);
        }
        FireResult {
            iterations: max_iter,
            residual,
            converged: false,
        }
    }

    /// One FIRE step with the gradient `grad` of the current positions: the displacement
    /// into `step`. Sums run in index order (the bits do not depend on the buffers).
    fn step(&mut self, grad: &[f64], step: &mut [f64]) {
        let v = &mut self.v;
        // P = F·v and |F|² in one pass: two sequential sums interleaved, each in index
        // order as before (the latency of one chain hides the other's).
        let (mut p, mut f2) = (-0.0f64, -0.0f64);
        for (a, b) in grad.iter().zip(v.iter()) {
            p += -a * b;
            f2 += a * a;
        }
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
        let mut v2 = -0.0f64;
        for ((vi, gi), mi) in v.iter_mut().zip(grad).zip(&self.m) {
            *vi += dt * -gi / mi;
            v2 += *vi * *vi;
        }
        let (vn, fnorm) = (v2.sqrt(), f2.sqrt());
        if fnorm > 0.0 {
            let a = self.alpha;
            for (vi, gi) in v.iter_mut().zip(grad) {
                *vi = (1.0 - a) * *vi + a * vn * -gi / fnorm;
            }
        }
        for (s, vi) in step.iter_mut().zip(v.iter()) {
            *s = vi * dt;
        }
    }
}

/// Relax at gravity g from the current positions until the residual (in m_i g) is below
/// `tol`, or `max_iter` force evaluations.
pub fn relax(sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
    Fire::new(sys).run(sys, g, tol, max_iter)
}
