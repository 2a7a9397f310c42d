//! Fifth-order Gear predictor-corrector with six values per coordinate (Allen & Tildesley,
//! App. E): scaled derivatives r_k = dt^k/k! x^(k), k = 0..5, Pascal-triangle predictor,
//! one force evaluation with the predicted position and velocity, corrector r_k += c_k Δ
//! with Δ = dt²/2 a − r_2. The coefficients are those for forces that depend on velocity
//! (c_0 = 3/16 instead of 3/20), as the dashpot does.

use super::Integrator;
use crate::force::ForceField;
use crate::model::Particles;
use crate::scene::IntegratorKind;

const C: [f64; 6] = [
    3.0 / 16.0,
    251.0 / 360.0,
    1.0,
    11.0 / 18.0,
    1.0 / 6.0,
    1.0 / 60.0,
];

pub struct Gear5 {
    /// Scaled derivatives 2..5 of x and z, interleaved per particle: [r2x r2z r3x r3z ...].
    r: Vec<[f64; 8]>,
}

impl Gear5 {
    pub fn new(n: usize) -> Self {
        Gear5 {
            r: vec![[0.0; 8]; n],
        }
    }
}

impl Integrator for Gear5 {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Gear5
    }
    fn init(&mut self, p: &Particles, dt: f64) {
        self.r.resize(p.len(), [0.0; 8]);
        let h = 0.5 * dt * dt;
        for i in p.first_mobile..p.len() {
            self.r[i] = [
                h * p.fx[i] * p.inv_mx[i],
                h * p.fz[i] * p.inv_mz[i],
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ];
        }
    }
    fn step(&mut self, p: &mut Particles, field: &mut dyn ForceField, dt: f64) {
        let inv_dt = 1.0 / dt;
        for i in p.first_mobile..p.len() {
            let r = &mut self.r[i];
            let mut r1 = [p.vx[i] * dt, p.vz[i] * dt];
            let r0 = [&mut p.x[i], &mut p.z[i]];
            for (a, r0a) in r0.into_iter().enumerate() {
                let (r2, r3, r4, r5) = (r[a], r[2 + a], r[4 + a], r[6 + a]);
                *r0a += r1[a] + r2 + r3 + r4 + r5;
                r1[a] += 2.0 * r2 + 3.0 * r3 + 4.0 * r4 + 5.0 * r5;
                r[a] = r2 + 3.0 * r3 + 6.0 * r4 + 10.0 * r5;
                r[2 + a] = r3 + 4.0 * r4 + 10.0 * r5;
                r[4 + a] = r4 + 5.0 * r5;
            }
            p.vx[i] = r1[0] * inv_dt;
            p.vz[i] = r1[1] * inv_dt;
        }
        field.compute_forces(p);
        let h = 0.5 * dt * dt;
        for i in p.first_mobile..p.len() {
            let r = &mut self.r[i];
            let acc = [p.fx[i] * p.inv_mx[i], p.fz[i] * p.inv_mz[i]];
            for a in 0..2 {
                let delta = h * acc[a] - r[a];
                if a == 0 {
                    p.x[i] += C[0] * delta;
                    p.vx[i] += C[1] * delta * inv_dt;
                } else {
                    p.z[i] += C[0] * delta;
                    p.vz[i] += C[1] * delta * inv_dt;
                }
                r[a] += C[2] * delta;
                r[2 + a] += C[3] * delta;
                r[4 + a] += C[4] * delta;
                r[6 + a] += C[5] * delta;
            }
        }
    }
}

/// The linear map of one Gear step on the oscillator a = −x − 2ζ v (ω0 = 1) at ω0·dt = h,
/// on the scaled derivatives (r0 … r5): the Pascal predictor P, then the corrector
/// r += c Δ with Δ = h²/2 a(r0ᵖ, r1ᵖ/h) − r2ᵖ = eᵀ P r, so M = (I + c eᵀ) P — exactly what
/// `Gear5::step` does to one coordinate (the force sees the predicted position and velocity).
pub fn amplification_matrix(h: f64, zeta: f64) -> nalgebra::SMatrix<f64, 6, 6> {
    let mut p = nalgebra::SMatrix::<f64, 6, 6>::zeros();
    for k in 0..6 {
        let mut binom = 1.0; // C(j, k) for j = k, k + 1, …
        for j in k..6 {
            p[(k, j)] = binom;
            binom = binom * (j + 1) as f64 / (j + 1 - k) as f64;
        }
    }
    let e = nalgebra::SVector::<f64, 6>::from([-0.5 * h * h, -zeta * h, -1.0, 0.0, 0.0, 0.0]);
    let c = nalgebra::SVector::<f64, 6>::from(C);
    (nalgebra::SMatrix::<f64, 6, 6>::identity() + c * e.transpose()) * p
}

/// Spectral radius of `amplification_matrix(h, zeta)`: the factor by which the amplitude of
/// the slowest-decaying mode changes per step (> 1: it grows without bound).
pub fn spectral_radius(h: f64, zeta: f64) -> f64 {
    amplification_matrix(h, zeta)
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

/// Largest ω0·dt with spectral radius ≤ 1 on all of (0, h]: the first crossing found by a
/// scan in steps of 0.01 from 0.01, refined by bisection to 1e-12. For ζ = 0 this is
/// 0.312972 (the radius is 1 − 1e-14 at h = 0.01, 1 − 1.5e-7 at 0.31, 1 + 4.2e-7 at 0.32).
pub fn stable_limit_theory(zeta: f64) -> f64 {
    let stable = |h: f64| spectral_radius(h, zeta) <= 1.0;
    let mut lo = 0.0;
    let mut hi = f64::NAN;
    for k in 1..=400 {
        let h = 0.01 * k as f64;
        if stable(h) {
            lo = h;
        } else {
            hi = h;
            break;
        }
    }
    if hi.is_nan() {
        return lo;
    }
    while hi - lo > 1e-12 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::oscillator;

    #[test]
    fn theory_limit_is_finite_and_the_radius_crosses_one_there() {
        let h = stable_limit_theory(0.0);
        assert!(h.is_finite() && (h - 0.312_972).abs() < 1e-6, "{h}");
        assert!(spectral_radius(h - 1e-3, 0.0) < 1.0);
        assert!(spectral_radius(h + 1e-3, 0.0) > 1.0);
        // Unstable everywhere above, up to 4 (no second stable window).
        for k in 1..400 {
            let x = h + 0.01 * k as f64;
            assert!(spectral_radius(x, 0.0) > 1.0, "stable again at {x}");
        }
    }

    #[test]
    fn measured_limit_over_a_million_steps_matches_theory() {
        let theory = stable_limit_theory(0.0);
        let measured = oscillator::stable_limit_long(IntegratorKind::Gear5, 0.0, 1_000_000);
        assert!(
            (measured - theory).abs() < 1e-5,
            "measured {measured} theory {theory}"
        );
        // Just above the limit (+1 %) the amplitude grows: ρ = 1 + 1.7e-7 per step, ×1.19
        // over 10⁶ steps, far below what a 20 000-step run notices (×1.003).
        let above = 1.01 * theory;
        assert!(oscillator::grows(
            IntegratorKind::Gear5,
            above,
            0.0,
            1_000_000
        ));
        assert!(oscillator::is_stable(
            IntegratorKind::Gear5,
            above,
            0.0,
            20_000
        ));
        assert!(!oscillator::grows(
            IntegratorKind::Gear5,
            0.99 * theory,
            0.0,
            1_000_000
        ));
    }
}
