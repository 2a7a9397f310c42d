//! A single damped harmonic oscillator run through the real integrator code, for stability
//! limits (bisection) and order-of-accuracy measurements.

use super::{make, Integrator};
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

/// f = −ω0² m x − 2 γ m v along x, for every particle.
pub struct Oscillator {
    pub omega0: f64,
    pub gamma: f64,
}

impl ForceField for Oscillator {
    fn compute_forces(&mut self, p: &mut Particles) {
        for i in 0..p.len() {
            p.fx[i] =
                -p.mass[i] * (self.omega0 * self.omega0 * p.x[i] + 2.0 * self.gamma * p.vx[i]);
            p.fz[i] = 0.0;
        }
    }
}

fn one_particle(x0: f64) -> Particles {
    Particles {
        x: vec![x0],
        z: vec![0.0],
        vx: vec![0.0],
        vz: vec![0.0],
        fx: vec![0.0],
        fz: vec![0.0],
        radius: vec![1.0],
        mass: vec![1.0],
        inv_mx: vec![1.0],
        inv_mz: vec![1.0],
        first_mobile: 0,
    }
}

/// The unit oscillator (ω0 = 1, damping ratio `zeta`) at x = 1 at rest, with `kind` set up
/// for steps of `dt`: the start every stability measurement shares.
fn start(kind: IntegratorKind, dt: f64, zeta: f64) -> (Oscillator, Particles, Box<dyn Integrator>) {
    let mut field = Oscillator {
        omega0: 1.0,
        gamma: zeta,
    };
    let mut p = one_particle(1.0);
    field.compute_forces(&mut p);
    let mut integ: Box<dyn Integrator> = make(kind, 1);
    integ.init(&p, dt);
    (field, p, integ)
}

/// Does the scheme stay bounded for `steps` steps at ω0·dt = `w_dt` with damping ratio
/// γ/ω0 = `zeta`? Energy growth beyond 1e8 × the start counts as unstable: a stable scheme
/// near its limit oscillates with a bounded but large amplitude (1/√(1 − (ω dt/2)²) for
/// Störmer), while beyond the limit the growth is exponential and passes 1e8 in a few
/// hundred steps. A damped run whose energy has fallen below `DECAYED` is stable and stops
/// there: the step map is linear, so a mode that does not decay would have kept at least
/// its share of the start (x = 1 at rest projects on every mode; `tests` checks the limits
/// against full runs), and the bisection's 20 000-step runs gave verdicts that were clear
/// after a few hundred.
pub fn is_stable(kind: IntegratorKind, w_dt: f64, zeta: f64, steps: usize) -> bool {
    stable_for(kind, w_dt, zeta, steps, DECAYED)
}

/// Energy x² + v² (the start's is 1) below which a run has decayed for good (`is_stable`).
const DECAYED: f64 = 1e-30;

/// `is_stable` with the decayed energy as a parameter (0: never stop early).
fn stable_for(kind: IntegratorKind, w_dt: f64, zeta: f64, steps: usize, decayed: f64) -> bool {
    let dt = w_dt; // ω0 = 1
    let (mut field, mut p, mut integ) = start(kind, dt, zeta);
    for _ in 0..steps {
        integ.step(&mut p, &mut field, dt);
        let e = p.x[0] * p.x[0] + p.vx[0] * p.vx[0];
        if e.is_nan() || e >= 1e8 {
            return false;
        }
        if e < decayed {
            return true;
        }
    }
    true
}

/// Largest stable ω0·dt by bisection between 0 and 4 (to 1e-6).
pub fn stable_limit(kind: IntegratorKind, zeta: f64) -> f64 {
    bisect(kind, zeta, DECAYED, |_| false).unwrap_or(0.0)
}

/// `stable_limit` if `beyond(limit)`, else None, found with only as many steps of the
/// bisection as it takes to tell: its stable bound only rises, so once `beyond` is false
/// for it, it is for the limit too. (A pile's time step is usually far below its limit:
/// the first stable point decides, where the whole bisection took ~10 ms of every set-up.)
pub fn limit_if(kind: IntegratorKind, zeta: f64, beyond: impl Fn(f64) -> bool) -> Option<f64> {
    bisect(kind, zeta, DECAYED, |lo| !beyond(lo)).filter(|&lo| beyond(lo))
}

/// The bisection of `stable_limit` with `stable_for`'s decayed energy; None as soon as
/// `enough` holds for the stable bound (0 when 1e-3 is not stable).
fn bisect(
    kind: IntegratorKind,
    zeta: f64,
    decayed: f64,
    enough: impl Fn(f64) -> bool,
) -> Option<f64> {
    let (mut lo, mut hi) = (1e-3, 4.0);
    if !stable_for(kind, lo, zeta, 20_000, decayed) {
        return Some(0.0);
    }
    while hi - lo > 1e-6 {
        if enough(lo) {
            return None;
        }
        let mid = 0.5 * (lo + hi);
        if stable_for(kind, mid, zeta, 20_000, decayed) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (!enough(lo)).then_some(lo)
}

/// Does the amplitude grow over `steps` steps at ω0·dt = `w_dt`? The envelope of the energy
/// x² + v² (its largest value over a window of `steps`/20 steps) at the end is compared with
/// the one after the first tenth of the run (past the start-up transient of the scheme's
/// spurious modes): growth beyond 1e-6 of it, or a blow-up, counts. Over 10⁶ steps that
/// resolves a spectral radius 1 + 6e-13 per step, where `is_stable`'s 1e8 over 20 000
/// steps needs 1 + 4.6e-4.
pub fn grows(kind: IntegratorKind, w_dt: f64, zeta: f64, steps: usize) -> bool {
    let dt = w_dt;
    let (mut field, mut p, mut integ) = start(kind, dt, zeta);
    let window = (steps / 20).max(1);
    let (first_from, last_from) = (steps / 10, steps - window);
    let (mut first, mut last) = (0.0f64, 0.0f64);
    for n in 0..steps {
        integ.step(&mut p, &mut field, dt);
        let e = p.x[0] * p.x[0] + p.vx[0] * p.vx[0];
        if !e.is_finite() || e >= 1e100 {
            return true;
        }
        if (first_from..first_from + window).contains(&n) {
            first = first.max(e);
        }
        if n >= last_from {
            last = last.max(e);
        }
    }
    last > first * (1.0 + 1e-6)
}

/// Largest ω0·dt at which the amplitude does not grow over `steps` steps (`grows`), by
/// bisection between 0 and 4 to 1e-7. With 10⁶ steps this is the spectral-radius limit to
/// ~1e-7 in ω0·dt for a scheme whose radius leaves 1 linearly (Gear), and 2 − O(1e-4) for
/// Störmer's schemes (at 2 − ε the amplitude is modulated with a period of ~1/√ε steps).
pub fn stable_limit_long(kind: IntegratorKind, zeta: f64, steps: usize) -> f64 {
    let (mut lo, mut hi) = (1e-3, 4.0);
    if grows(kind, lo, zeta, steps) {
        return 0.0;
    }
    while hi - lo > 1e-7 {
        let mid = 0.5 * (lo + hi);
        if grows(kind, mid, zeta, steps) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    //! Each scheme on the undamped unit oscillator x(t) = cos t against the exact solution:
    //! the error at a fixed time falls as dt^p, p the scheme's order, so halving dt divides
    //! it by 2^p.

    use super::*;
    use approx::assert_relative_eq;

    /// Largest |x_n − cos t_n| and |E_n − E_0| / E_0 over two periods at step `dt`.
    fn errors(kind: IntegratorKind, dt: f64) -> (f64, f64) {
        let (mut field, mut p, mut integ) = start(kind, dt, 0.0);
        let steps = (4.0 * std::f64::consts::PI / dt).round() as usize;
        let (mut ex, mut ee) = (0.0f64, 0.0f64);
        for n in 1..=steps {
            integ.step(&mut p, &mut field, dt);
            let t = n as f64 * dt;
            ex = ex.max((p.x[0] - t.cos()).abs());
            // E = (x² + v²)/2, E_0 = 1/2. Leapfrog's v is at the half step: the energy of
            // (x_n, v_{n−1/2}) differs from E by O(dt), as measured below.
            ee = ee.max((p.x[0] * p.x[0] + p.vx[0] * p.vx[0] - 1.0).abs());
        }
        (ex, ee)
    }

    /// log2 of the error ratio between dt and dt/2, for positions and energy.
    fn orders(kind: IntegratorKind, dt: f64) -> (f64, f64) {
        let (x1, e1) = errors(kind, dt);
        let (x2, e2) = errors(kind, 0.5 * dt);
        ((x1 / x2).log2(), (e1 / e2).log2())
    }

    /// Stopping a decayed run early gives the limit of the full runs, bit for bit, for each
    /// scheme over damping ratios from none to overdamped (the paper's contact, γ = 1.67e3/s
    /// and k/m = 6.67e6/s², has ζ = γ √(6 m/k) / 2 = 0.79 in its stiffest mode; lighter
    /// particles of a polydisperse pile have more), and it is what makes the damped
    /// bisection cheap: each of its stable runs stops within a few hundred steps instead
    /// of running 20 000.
    #[test]
    fn a_decayed_run_stops_early_and_the_limit_is_that_of_the_full_runs() {
        for kind in [
            IntegratorKind::Verlet,
            IntegratorKind::Leapfrog,
            IntegratorKind::Gear5,
        ] {
            for zeta in [
                0.0, 1e-3, 0.01, 0.1, 0.3, 0.5, 0.7923, 0.9, 1.0, 1.5, 2.0, 3.0,
            ] {
                let full = bisect(kind, zeta, 0.0, |_| false).unwrap();
                let early = stable_limit(kind, zeta);
                // Beyond the limit by a hair, or within it by one: the same verdicts.
                assert_eq!(
                    limit_if(kind, zeta, |lo| full * 1.000_000_1 > lo),
                    Some(full)
                );
                assert_eq!(limit_if(kind, zeta, |lo| full > lo), None);
                assert_eq!(
                    early.to_bits(),
                    full.to_bits(),
                    "{kind:?} ζ = {zeta}: {early} against {full}"
                );
            }
        }
        let steps = |zeta: f64| {
            let (mut field, mut p, mut integ) = start(IntegratorKind::Verlet, 1.0, zeta);
            (1..=20_000)
                .find(|_| {
                    integ.step(&mut p, &mut field, 1.0);
                    p.x[0] * p.x[0] + p.vx[0] * p.vx[0] < DECAYED
                })
                .unwrap_or(20_001)
        };
        assert!(steps(0.1) < 1000, "{} steps at ζ = 0.1", steps(0.1));
        assert_eq!(steps(0.0), 20_001, "undamped: no early verdict");
    }

    #[test]
    fn verlet_is_second_order() {
        let (px, pe) = orders(IntegratorKind::Verlet, 0.01);
        // Phase error ω³dt²t/24 and energy error (ω dt)²/4: both dt². 5 % covers the
        // O(dt⁴) terms at dt = 0.01.
        assert_relative_eq!(px, 2.0, max_relative = 0.05);
        assert_relative_eq!(pe, 2.0, max_relative = 0.05);
    }

    #[test]
    fn leapfrog_is_first_order_from_its_start() {
        // Started as YADE is, with v(0) taken as v(−dt/2): the start is off by ω² x dt/2 in
        // velocity, which shifts the whole orbit by O(dt); the scheme itself is Störmer's.
        let (px, pe) = orders(IntegratorKind::Leapfrog, 0.01);
        assert_relative_eq!(px, 1.0, max_relative = 0.05);
        assert_relative_eq!(pe, 1.0, max_relative = 0.05);
    }

    #[test]
    fn gear5_is_fourth_order() {
        // The six-value corrector on a second-order equation: fourth order in the global
        // error (measured 4.3 for the positions and 4.0 for the energy at dt = 0.02); a
        // scheme of order 3 or less would give at most 3.
        let (px, pe) = orders(IntegratorKind::Gear5, 0.02);
        assert!((3.5..5.0).contains(&px), "position order {px}");
        assert_relative_eq!(pe, 4.0, max_relative = 0.05);
    }
}
