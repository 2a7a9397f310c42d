//! Static piles against analytic results and exact invariants.

use crate::common;

use pilestress::io::ResultSet;
use pilestress::observe::profile;
use std::collections::HashMap;

/// The 60° bumpy pile at small g: each row-1 particle carries (L1+1)/2 m0 g from below
/// (Liffman et al. Eq. 42, the paper's f_z), the network is the diamond one (no horizontal
/// contacts, two contacts below every mobile particle), and V(1) = L1/(L1+1).
///
/// Tolerance: the loads are exact for rigid discs; soft discs tilt each contact by about
/// overlap/d0, which changes the load sharing at that order. We allow 20 × the largest
/// overlap/d0 (≈ 1.2e-5 here, so 2.3e-4), which is still 200 times smaller than the
/// 1/(L1+1) = 4.8e-2 distinction between the two readings of "V = 1".
#[test]
fn bumpy60_small_g_is_the_rigid_diamond_solution() {
    let r = common::run("bumpy60_L1_20_smallg", &[]);
    let s = &r.summary;
    let l1 = 20.0;
    let tol = 20.0 * s.max_overlap_over_d0;
    assert!(
        s.max_overlap_over_d0 < 1e-4,
        "not small g: overlap/d0 = {}",
        s.max_overlap_over_d0
    );
    let m0g = s.m0 * s.g;
    let mut below: HashMap<usize, f64> = HashMap::new();
    let mut n_below: HashMap<usize, usize> = HashMap::new();
    let row = |id: i64| r.particles[id as usize].row;
    for c in &r.contacts {
        assert!(c.j >= 0, "a bumpy pile has no walls");
        let (ri, rj) = (row(c.i as i64), row(c.j));
        assert_ne!(
            ri, rj,
            "horizontal contact {}-{} in the diamond network",
            c.i, c.j
        );
        let (upper, f_up) = if ri > rj {
            (c.i, c.fz)
        } else {
            (c.j as usize, -c.fz)
        };
        *n_below.entry(upper).or_default() += 1;
        if r.particles[upper].row == 1 {
            *below.entry(upper).or_default() += f_up;
        }
    }
    for p in r.particles.iter().filter(|p| !p.fixed) {
        assert_eq!(
            n_below.get(&p.id),
            Some(&2),
            "particle {} (row {}) must rest on two below",
            p.id,
            p.row
        );
    }
    assert_eq!(below.len(), 20);
    for (id, f) in &below {
        let load = f / m0g;
        assert!(
            ((load - 0.5 * (l1 + 1.0)) / (0.5 * (l1 + 1.0))).abs() < tol,
            "row-1 particle {id}: load {load} m0 g"
        );
    }
    for st in profile::row(&r.stress, 1) {
        assert!(
            (st.v - l1 / (l1 + 1.0)).abs() < tol,
            "V(1) of {} = {} vs L1/(L1+1)",
            st.id,
            st.v
        );
        // The paper's "V = 1" reading counts only the force from below:
        assert!((st.v * (l1 + 1.0) / l1 - 1.0).abs() < tol);
    }
}

/// Invariants every static pile satisfies exactly in equilibrium: the base carries the
/// weight, and Σ σ_i V_i equals minus the contact virial.
///
/// Tolerances: base force − weight = Σ m a over mobile particles, bounded by the residual
/// criterion (1e-9 m g per particle, so |Σ m a| ≤ 1e-9 of the weight):
/// 1e-9 of the weight. The virial identity is algebraic (q_i + q_j = branch vector), so only
/// rounding remains: 1e-12.
#[test]
fn static_piles_satisfy_invariants() {
    let scenes = [
        "bumpy60_L1_20_smallg",
        "fig1a_bumpy60_L1_20",
        "fig1b_bumpy30_L1_20",
        "fnet_bumpy30_L1_19_c_p1_15",
        "fnet_bumpy30_L1_19_c_0",
        "fnet_bumpy30_L1_19_c_m1_750",
        "fnet_bumpy30_L1_19_c_m1_150",
        "figt_bumpy60_L1_20_vacancy_R7",
        "fig2b_flat30_L0_22",
        "fig3_flat30_L0_22_c_m2_15",
        "fig3_flat30_L0_22_c_p1_150",
        "fig2a_flat60_L0_20",
    ];
    for name in scenes {
        let r = common::run(name, &[]);
        let inv = r.summary.invariants;
        assert!(
            inv.base_error < 1e-9,
            "{name}: base force {} vs weight {} (rel {:e})",
            inv.base_force,
            inv.weight,
            inv.base_error
        );
        assert!(
            inv.virial_error < 1e-12,
            "{name}: virial error {:e}",
            inv.virial_error
        );
        // The row sums of vertical force are the weight above: mean V·(row width) falls
        // with height, so V of the lowest mobile row must be the largest row mean.
        let stats = profile::row_stats(&r.stress);
        let lowest = if r.particles[0].fixed { 1 } else { 0 };
        let top = stats
            .iter()
            .map(|s| s.mean_v)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(
            stats.iter().find(|s| s.row == lowest).map(|s| s.mean_v),
            Some(top),
            "{name}"
        );
    }
}

/// Mirror pairs (row M, index j) ↔ (row M, L_M + 1 − j).
fn mirror_error(r: &ResultSet) -> f64 {
    let mut by: HashMap<(usize, usize), usize> = HashMap::new();
    let mut len: HashMap<usize, usize> = HashMap::new();
    for p in &r.particles {
        by.insert((p.row, p.index), p.id);
        *len.entry(p.row).or_default() += 1;
    }
    let scale = r
        .stress
        .iter()
        .map(|s| s.v.abs().max(s.h.abs()))
        .fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    for p in &r.particles {
        let q = by[&(p.row, len[&p.row] + 1 - p.index)];
        let (a, b) = (&r.stress[p.id], &r.stress[q]);
        worst = worst
            .max((a.v - b.v).abs())
            .max((a.h - b.h).abs())
            .max((a.q + b.q).abs());
    }
    worst / scale
}

/// A symmetric scene below buckling has mirror-symmetric stresses: V and H equal, Q of
/// opposite sign. Tolerance 1e-7 of the largest stress: the force sums run left to right,
/// so the two halves see different rounding (1e-16 per operation), amplified by the soft
/// modes of the pile; an asymmetric state (a buckled pile) differs by percents.
#[test]
fn symmetric_scenes_below_buckling_are_mirror_symmetric() {
    for name in [
        "bumpy60_L1_20_smallg",
        "fnet_bumpy30_L1_19_c_p1_15",
        "fig2b_flat30_L0_22",
        "fig1b_bumpy30_L1_20",
    ] {
        let r = common::run(name, &[]);
        let e = mirror_error(&r);
        assert!(e < 1e-7, "{name}: mirror asymmetry {e:e}");
    }
}

/// The largest pile of the paper (30°, L0 = 100, 1717 particles) reaches its static state.
#[test]
fn largest_bumpy_pile_converges() {
    let r = common::run("fig1b_bumpy30_L1_97", &[]);
    assert_eq!(r.particles.len(), 1717);
    assert!(r.summary.invariants.base_error < 1e-9);
}

#[test]
fn paper_particle_counts() {
    // N60 = H (L+1)/2 with H = L; N30 = H (L − 3(H−1)/2) with H = int((L−1)/3) + 1.
    for (name, set, n) in [
        ("fig1b_bumpy30_L1_97", vec![], 1717usize),
        ("fig1a_bumpy60_L1_20", vec![], 21 * 22 / 2),
        ("fig2b_flat30_L0_22", vec![], 8 * (22 - 3 * 7 / 2) - 4),
    ] {
        let scene = common::load(name, &set);
        let st = pilestress::scene::build::build(&scene).unwrap();
        if name == "fig2b_flat30_L0_22" {
            // H = 8 rows: 22 + 19 + 16 + 13 + 10 + 7 + 4 + 1 = 92 = H (L − 3(H−1)/2) = 8·11.5.
            assert_eq!(st.len(), 92);
        } else {
            assert_eq!(st.len(), n, "{name}");
        }
    }
}
