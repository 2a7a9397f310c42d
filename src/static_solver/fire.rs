//! FIRE minimisation (Bitzek et al. 2006, semi-implicit Euler as in FIRE 2.0) of the same
//! energy. Newton is the solver (FIRE needs thousands of force evaluations where Newton
//! needs tens of factorisations, see `tests/it/static_solver.rs`,
//! `speed_up_on_the_1717_particle_pile`); FIRE is its continuation past an unstable point,
//! where damped dynamics carries the pile off the unstable branch as MD would.

use super::sparse;
use super::system::System;
use crate::force::team::Team;

/// Outcome of a FIRE relaxation.
#[derive(Debug, Clone, Copy)]
pub struct FireResult {
    pub iterations: usize,
    pub residual: f64,
    pub converged: bool,
    /// Whether the run had its second thread (`System::team_up`).
    pub two_threads: bool,
}

/// The dynamical state of a FIRE run, so that a relaxation can be resumed after a look at
/// the stiffness without losing its velocities and time step.
pub struct Fire {
    v: Vec<f64>,
    /// 1/m of each slot (`System::gradient_into`'s layout; 0 for a fixed x): a product per
    /// step where a quotient cost as much as the rest of the update.
    inv_m: Vec<f64>,
    /// Per-block partial sums of a step (`step`).
    part: Vec<[f64; 2]>,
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
        let inv_m = sys.slot_inverse_masses();
        let tc = (sys.lightest() / sys.k_ref()).sqrt();
        Fire {
            v: vec![0.0; inv_m.len()],
            inv_m,
            part: Vec::new(),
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
        let two_threads = sys.team().is_some();
        let r = self.run_with(sys, g, tol, max_iter);
        sys.team_down();
        FireResult { two_threads, ..r }
    }

    /// The loop of steps: per step a kick (`kick`), the move with the records of the next
    /// pair pass (`System::fire_move`), and the pair forces with the gather and the next
    /// step's power sums (`System::fire_gradient`): three hand-offs between the threads where
    /// there were seven (power, kick, steer, move, records, pairs, gather).
    fn run_with(&mut self, sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
        let mut grad = vec![0.0; self.v.len()];
        self.part.clear();
        self.part.resize(grad.len().div_ceil(BLOCK), [0.0; 2]);
        let mut residual = sys.fire_start(g, &mut grad, &self.v, &mut self.part);
        for it in 0..max_iter {
            if residual < tol {
                return FireResult {
                    iterations: it,
                    residual,
                    converged: true,
                    two_threads: false,
                };
            }
            let (keep, mix, dt) = self.kick(&grad, sys.team());
            sys.fire_move(&mut self.v, &grad, keep, mix, dt);
            residual = sys.fire_gradient(g, &mut grad, Some((&self.v, &mut self.part)));
        }
        FireResult {
            iterations: max_iter,
            residual,
            converged: false,
            two_threads: false,
        }
    }

    /// FIRE's step up to the move, given the gradient `grad` of the current positions and
    /// its power sums in `part` (`power`): the time step and mixing from F·v, the kick
    /// v ← v − dt ∇E/m (from rest after an uphill step) on the two threads of `team` if
    /// there is one, and the (keep, mix, dt) of the steering. Every sum is one of partial
    /// sums over fixed blocks of BLOCK degrees of freedom (eight interleaved chains each,
    /// `sparse::dot`), added in block order: it vectorises, and the bits depend neither on
    /// the buffers nor on the threads. (Summed in index order, one dependent add per degree
    /// of freedom, and with a division per degree of freedom, the update was a third of a
    /// FIRE step on the 30° L0 = 400 pile, and all of it on one thread.)
    fn kick(&mut self, grad: &[f64], team: Option<&Team>) -> (f64, f64, f64) {
        let cut = half_cut(grad.len());
        let (ga, gb) = grad.split_at(cut);
        let (mut p, mut f2) = (0.0, 0.0);
        for [a, b] in &self.part {
            p -= a;
            f2 += b;
        }
        let reset = p <= 0.0;
        if reset {
            self.since_neg = 0;
            self.dt *= F_DEC;
            self.alpha = ALPHA0;
        } else {
            self.since_neg += 1;
            if self.since_neg > N_MIN {
                self.dt = (self.dt * F_INC).min(self.dt_max);
                self.alpha *= F_ALPHA;
            }
        }
        let dt = self.dt;
        let (wa, wb) = self.inv_m.split_at(cut);
        let (pa, pb) = self.part.split_at_mut(cut / BLOCK);
        let (va, vb) = self.v.split_at_mut(cut);
        Team::both_or_in_turn(
            team,
            || kick(ga, wa, va, pa, dt, reset),
            || kick(gb, wb, vb, pb, dt, reset),
        );
        let v2: f64 = self.part.iter().map(|p| p[0]).fold(0.0, |a, b| a + b);
        let (vn, fnorm) = (v2.sqrt(), f2.sqrt());
        let (keep, mix) = if fnorm > 0.0 {
            (1.0 - self.alpha, self.alpha * vn / fnorm)
        } else {
            (1.0, 0.0)
        };
        (keep, mix, dt)
    }
}

/// Degrees of freedom per block of the FIRE sums.
pub(super) const BLOCK: usize = 2048;

/// Where FIRE's `slots` are cut in two halves for its two threads: at a block boundary, so
/// that each half sums whole blocks (`System::fire_half` gives it as a particle).
pub(super) fn half_cut(slots: usize) -> usize {
    ((slots.div_ceil(BLOCK) / 2) * BLOCK).min(slots)
}

/// Per block: [F·v with the sign of ∇E (−P), |F|²].
pub(super) fn power(g: &[f64], v: &[f64], part: &mut [[f64; 2]]) {
    for ((gb, vb), out) in g.chunks(BLOCK).zip(v.chunks(BLOCK)).zip(part) {
        *out = [sparse::dot(gb, vb), sparse::dot(gb, gb)];
    }
}

/// Per block: v ← v − dt ∇E/m (from rest when `reset`), and |v|² of the block.
fn kick(g: &[f64], w: &[f64], v: &mut [f64], part: &mut [[f64; 2]], dt: f64, reset: bool) {
    for (((gb, wb), vb), out) in g
        .chunks(BLOCK)
        .zip(w.chunks(BLOCK))
        .zip(v.chunks_mut(BLOCK))
        .zip(part)
    {
        if reset {
            vb.fill(0.0);
        }
        for ((vi, gi), wi) in vb.iter_mut().zip(gb).zip(wb) {
            *vi -= gi * (dt * wi);
        }
        *out = [sparse::dot(vb, vb), 0.0];
    }
}

/// Relax at gravity g from the current positions until the residual (in m_i g) is below
/// `tol`, or `max_iter` force evaluations.
pub fn relax(sys: &mut System, g: f64, tol: f64, max_iter: usize) -> FireResult {
    Fire::new(sys).run(sys, g, tol, max_iter)
}
