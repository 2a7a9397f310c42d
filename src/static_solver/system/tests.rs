//! The gradient and the stiffness against central differences of the energy, on small
//! piles whose particles are shaken so that about half the contacts overlap.

use super::{System, NONE};
use approx::assert_abs_diff_eq;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn shaken(base: &str, seed: u64) -> System {
    let text = format!("[pile]\nslope = 60\nl0 = 8\nbase = \"{base}\"\n");
    let scene = crate::scene::Scene::from_toml_str(&text, "unit", &[]).expect("scene");
    let mut sys = crate::static_solver::system_of(&scene).expect("system");
    let d0 = scene.material.d0;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in sys.p.first_mobile..sys.p.len() {
        sys.p.x[i] += rng.gen_range(-1e-3..1e-3) * d0;
        sys.p.z[i] += rng.gen_range(-1e-3..1e-3) * d0;
    }
    sys
}

/// Set degree of freedom `d` (of particle `i`, component `c`) to `v`.
fn set(sys: &mut System, i: usize, c: usize, v: f64) {
    if c == 0 {
        sys.p.x[i] = v;
    } else {
        sys.p.z[i] = v;
    }
}

/// Every degree of freedom: (dof, particle, component).
fn dofs(sys: &System) -> Vec<(usize, usize, usize)> {
    let mut out = Vec::new();
    for i in sys.p.first_mobile..sys.p.len() {
        for (c, d) in sys.dofs(i).into_iter().enumerate() {
            if d != NONE {
                out.push((d, i, c));
            }
        }
    }
    out
}

/// Smallest |gap| (m) of particle i to any partner: a contact within h of opening makes
/// the stiffness jump inside the difference stencil.
fn closest_gap(sys: &System, i: usize) -> f64 {
    let mut gap = f64::INFINITY;
    for (a, b) in sys.nl.pairs().filter(|&(a, b)| a == i || b == i) {
        let r = (sys.p.x[b] - sys.p.x[a]).hypot(sys.p.z[b] - sys.p.z[a]);
        gap = gap.min((r - sys.p.radius[a] - sys.p.radius[b]).abs());
    }
    if let Some(zw) = sys.walls.bottom {
        gap = gap.min((sys.p.z[i] - zw - sys.p.radius[i]).abs());
    }
    gap
}

fn check(base: &str, seed: u64) {
    let g = 9.81;
    let mut sys = shaken(base, seed);
    let d0 = 2.0 * sys.p.radius[sys.p.len() - 1];
    let e0 = sys.eval(g, true);
    assert!(
        e0.active > 10,
        "{base}: only {} contacts overlap",
        e0.active
    );
    let k = sys.k_ref();
    // h = 1e-6 d0. The energy's rounding error is `energy_scale` (a few 1e-19 J here),
    // so the gradient's difference quotient is off by at most energy_scale / h
    // (≈ 1e-10 N) plus h² E''' (k h²/d0 ≈ 1e-13 N): 1e-6 of the largest gradient
    // component (≈ m g ≈ 1e-4 N) bounds both with a margin of 100. The stiffness
    // quotient of the gradient is off by ε |f| / h ≈ 1e-11 N/m plus h² f'''
    // (k h²/d0² ≈ 1e-10 k): 1e-7 k bounds it.
    let h = 1e-6 * d0;
    let gmax = e0.grad.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let n = sys.ndof;
    let mut column = vec![0.0; n];
    let mut unit = vec![0.0; n];
    let mut checked = 0;
    for (d, i, c) in dofs(&sys) {
        let v = if c == 0 { sys.p.x[i] } else { sys.p.z[i] };
        set(&mut sys, i, c, v + h);
        let plus = sys.eval(g, false);
        set(&mut sys, i, c, v - h);
        let minus = sys.eval(g, false);
        set(&mut sys, i, c, v);
        let fd = (plus.energy - minus.energy) / (2.0 * h);
        assert_abs_diff_eq!(fd, e0.grad[d], epsilon = 1e-6 * gmax);
        if closest_gap(&sys, i) < 100.0 * h {
            continue;
        }
        unit[d] = 1.0;
        sys.a.matvec(&unit, &mut column);
        unit[d] = 0.0;
        for (row, kc) in column.iter().enumerate() {
            let fd = (plus.grad[row] - minus.grad[row]) / (2.0 * h);
            assert_abs_diff_eq!(fd, *kc, epsilon = 1e-7 * k);
        }
        checked += 1;
    }
    assert!(
        checked > n / 2,
        "{base}: stiffness checked on {checked} of {n} dofs"
    );
}

/// The stiffness does not depend on g: assembled again at another g it is the same
/// assembly and is not factored again (nor found indefinite again: this shaken pile's
/// stiffness is singular, half its contacts open); moved by a little it is a new one.
#[test]
fn the_same_stiffness_is_factored_once() {
    let mut sys = shaken("bumpy", 3);
    let shift = sys.k_ref();
    sys.eval(9.81, true);
    let plain = sys.factor();
    let once = sys.l.numeric;
    sys.eval(0.5, true);
    assert_eq!(sys.factor(), plain);
    assert_eq!(sys.l.numeric, once, "same values, factored again");
    assert!(sys.factor_shift(shift));
    sys.eval(2.0, true);
    assert!(sys.factor_shift(shift));
    assert_eq!(
        sys.l.numeric,
        once + 1,
        "same values, shifted factor done again"
    );
    let i = sys.p.first_mobile;
    sys.p.x[i] += 1e-9 * sys.p.radius[i];
    sys.eval(0.5, true);
    assert!(sys.factor_shift(shift));
    assert_eq!(sys.l.numeric, once + 2, "other values, not factored");
}

#[test]
fn gradient_and_stiffness_match_differences_of_the_energy_bumpy() {
    check("bumpy", 1);
}

#[test]
fn gradient_and_stiffness_match_differences_of_the_energy_flat() {
    check("flat", 2);
}
