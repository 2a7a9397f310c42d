//! Head-on collisions against the paper's closed forms (Sec. III A), for every integrator.
//!
//! Tolerances: the contact force jumps from zero to k·δ at contact onset and back at the
//! end, so every scheme that samples the force at step points makes an O(dt) error per
//! contact whatever its formal order (measured: |Δε/ε| ≈ 0.38 dt/t_c for verlet/leapfrog,
//! 0.30 dt/t_c for gear5). We allow 0.6 dt/t_c for ε and y_max and one step for t_c
//! (contact times are interpolated between steps), and check that the error falls by
//! about 10 from dt = t_c/100 to t_c/1000 (first order). A wrong constant — e.g. reading
//! the paper's k/m_ij literally — moves ε by tens of percent and fails by orders of
//! magnitude.

use pilestress::analytic::{closed_form, simulate};
use pilestress::model::ContactLaw;
use pilestress::scene::{IntegratorKind, Material};

const KINDS: [IntegratorKind; 3] = [
    IntegratorKind::Verlet,
    IntegratorKind::Leapfrog,
    IntegratorKind::Gear5,
];

fn setup() -> (Material, ContactLaw) {
    let m = Material::default();
    let law = ContactLaw::linear(m.k(), m.mu(), false);
    (m, law)
}

#[test]
fn paper_constants_give_paper_tc_and_eps() {
    // The paper quotes t_c = 0.97e-3 s and ε = 0.2 for k/m = 6.67e6, γ = 1.67e3 with two
    // mobile particles (m_ij = m/2): only the k/m reading gives these (peers.md).
    let (m, _) = setup();
    let c = closed_form(m.k(), m.mu(), 0.5 * m.mass, 0.1);
    assert!((c.t_c - 0.96717e-3).abs() < 1e-8, "t_c = {}", c.t_c);
    assert!((c.eps - 0.19886).abs() < 1e-5, "eps = {}", c.eps);
    let fixed = closed_form(m.k(), m.mu(), m.mass, 0.1);
    assert!((fixed.t_c - 1.2855e-3).abs() < 1e-7, "t_c = {}", fixed.t_c);
    assert!((fixed.eps - 0.3419).abs() < 1e-4, "eps = {}", fixed.eps);
}

fn check(partner_fixed: bool) {
    let (m, law) = setup();
    let v0 = 0.1;
    let m_ij = if partner_fixed { m.mass } else { 0.5 * m.mass };
    let cf = closed_form(m.k(), m.mu(), m_ij, v0);
    for kind in KINDS {
        let mut errs = Vec::new();
        for div in [100.0, 1000.0] {
            let dt = cf.t_c / div;
            let c = simulate(kind, dt, law, m.mass, m.d0, v0, partner_fixed);
            let e_eps = (c.eps - cf.eps).abs() / cf.eps;
            let e_y = (c.max_overlap - cf.max_overlap).abs() / cf.max_overlap;
            let e_t = (c.t_c - cf.t_c).abs();
            assert!(
                e_t < dt,
                "{kind:?} fixed={partner_fixed} dt=t_c/{div}: t_c error {e_t:e} s > dt"
            );
            assert!(
                e_eps < 0.6 / div,
                "{kind:?} fixed={partner_fixed} dt=t_c/{div}: eps {} vs {} (rel {e_eps:e})",
                c.eps,
                cf.eps
            );
            assert!(
                e_y < 0.6 / div + 0.3 / div,
                "{kind:?} fixed={partner_fixed} dt=t_c/{div}: y_max rel error {e_y:e}"
            );
            errs.push(e_eps);
        }
        let ratio = errs[0] / errs[1];
        assert!(
            (5.0..20.0).contains(&ratio),
            "{kind:?}: eps error ratio {ratio} is not first order"
        );
    }
}

#[test]
fn two_mobile_particles() {
    check(false);
}

#[test]
fn mobile_against_immobile() {
    check(true);
}

#[test]
fn verlet_at_paper_dt_matches_lammps_and_yade() {
    // peers.md: LAMMPS (velocity Verlet) and YADE (leapfrog) give e = 0.19620 and
    // t_c = 0.9611e-3 s at dt = 1e-5 (the 5th digit is their rounding).
    let (m, law) = setup();
    for kind in [IntegratorKind::Verlet, IntegratorKind::Leapfrog] {
        let c = simulate(kind, 1e-5, law, m.mass, m.d0, 0.1, false);
        assert!((c.eps - 0.19620).abs() < 2e-5, "{kind:?}: e = {}", c.eps);
        assert!(
            (c.t_c - 0.9611e-3).abs() < 1e-7,
            "{kind:?}: t_c = {}",
            c.t_c
        );
    }
}
