//! The frictional pile of validate (fric_bumpy30_L1_19_mu_0_5) against its pinned peer
//! results and LAMMPS's spins: path dependence under a jitter, native against the pinned
//! LAMMPS state, the spin column at rest and in motion.

use crate::friction_peers::{peer, NATIVE_VS_LAMMPS};
use pilestress::engines::lammps::{self, Lammps};
use pilestress::engines::{Engine, PeerOptions};
use pilestress::io::ResultSet;
use std::path::Path;

/// The frictional validate scene (reference/scenes/fric_bumpy30_L1_19_mu_0_5).
const FRIC: &str = "fric_bumpy30_L1_19_mu_0_5";

/// The reference directory of an engine's pinned result of `FRIC`.
fn pinned(engine: &str) -> ResultSet {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference")
        .join(engine)
        .join(FRIC);
    ResultSet::read(&dir).unwrap_or_else(|e| panic!("{engine}: {e}"))
}

/// Well-posedness of the frictional pile per particle (the jitter test of validate): a
/// 1e-12 m jitter of the start (seed 7) moves the static state by 5.4e-6 of the largest
/// stress (measured), with the same network. A frictionless well-posed pile moves by
/// ≤ 6e-9 of its row scale (compare::tolerance), so this state is a function of the path:
/// the tangential springs keep what the jitter changed (kt × 1e-12 m against forces of
/// k × ~1e-7 m). Band ×/÷ 3: above it the state would be chaotic, below it no longer path
/// dependent; either way far from the 1.6e-10 of native against LAMMPS on the same path and
/// the 1.8e-4 of LIGGGHTS's and YADE's tangential models, which is what makes those two
/// comparisons meaningful. The measurement of validate (seeds 1, 2, 3) says the same.
#[test]
fn frictional_pile_is_path_dependent_under_a_jitter() {
    let sc = crate::common::load(FRIC, &[]);
    let jit = crate::common::load(FRIC, &["protocol.jitter=1e-12", "protocol.seed=7"]);
    let opts = pilestress::solver::RunOptions::default();
    let a = pilestress::solver::run(&sc, &opts).expect("native");
    let b = pilestress::solver::run(&jit, &opts).expect("native, jittered");
    assert!(a.summary.converged && b.summary.converged);
    let (ds, at) = crate::common::stress_deviation(&a, &b);
    let (only_a, only_b, _) = crate::common::contact_deviation(&a, &b);
    println!("{FRIC}: jitter 1e-12 m (seed 7) moves the static state by {ds:.3e} of the largest stress (particle {at}); contacts only unjittered {only_a}, only jittered {only_b}");
    assert_eq!((only_a, only_b), (0, 0), "the network changed");
    assert!(
        ds > 5.4e-6 / 3.0 && ds < 5.4e-6 * 3.0,
        "jitter moved the state by {ds:.3e}"
    );
    let s = pilestress::compare::sensitivity::measure(&sc, 1e-12, &[1, 2, 3]).expect("measure");
    assert!(!s.well_posed, "measured well-posed: {}", s.reason);
}

/// Without any peer: the native frictional pile against the pinned LAMMPS result (the same
/// model and protocol: 1.6e-10 of the largest stress measured, 1e-8 allowed as
/// `NATIVE_VS_LAMMPS`), and the pinned peers' spin column: LAMMPS's and YADE's dumps carry
/// the angular velocity (LIGGGHTS's does not), immobile particles do not turn, and at rest
/// the spin is tiny: |ω| r below 1e-9 of the speed √(g d0) a particle would reach falling one
/// diameter (measured 1.1e-11 in LAMMPS, 9.6e-12 in YADE).
#[test]
fn native_frictional_pile_matches_pinned_lammps_and_pinned_spins_are_at_rest() {
    let sc = crate::common::load(FRIC, &[]);
    let nat =
        pilestress::solver::run(&sc, &pilestress::solver::RunOptions::default()).expect("native");
    let l = pinned("lammps");
    let (ds, at) = crate::common::stress_deviation(&nat, &l);
    let (only_n, only_l, _) = crate::common::contact_deviation(&nat, &l);
    println!("{FRIC}: native vs pinned LAMMPS {ds:.3e} of the largest stress (particle {at})");
    assert_eq!((only_n, only_l), (0, 0), "networks differ");
    assert!(ds < NATIVE_VS_LAMMPS, "native vs pinned LAMMPS {ds:.3e}");
    let v = (sc.protocol.g * sc.material.d0).sqrt();
    for engine in ["lammps", "yade"] {
        let r = pinned(engine);
        assert_eq!(r.omega.len(), r.particles.len(), "{engine}: no spin column");
        let most = r
            .particles
            .iter()
            .zip(&r.omega)
            .map(|(p, w)| {
                if p.fixed {
                    assert_eq!(*w, 0.0, "{engine}: immobile particle {} turns", p.id);
                }
                (w * 0.5 * p.d).abs() / v
            })
            .fold(0.0, f64::max);
        println!("{engine}: largest |ω| r / √(g d0) at rest {most:.3e}");
        assert!(most < 1e-9, "{engine}: spin {most:e} at rest");
    }
    assert!(pinned("liggghts").omega.is_empty());
}

/// The native spin column against LAMMPS's `omegaz` in motion: the frictional pile stopped at
/// step 6000 (ramp + 1000, as validate --quick compares it), where the particles still turn
/// (|ω| up to 1.3e-4 rad/s). Same model, same path: measured 1.2e-7 of the largest |ω|. The
/// spin integrates the torques, whose tangential forces are history differences of ~1e-7 of
/// the normal ones, so ω carries the rounding of both codes' histories more than the stress
/// does (8.2e-11 at the same step); 1e-5 allows ×80 on that and still catches a sign, a lever
/// arm or an inertia factor (all O(1) or ≥ 1e-3 changes). At rest the native spin is as
/// small as the pinned peers'.
#[test]
fn native_spins_match_lammps_in_motion_and_are_at_rest_when_static() {
    let moving = crate::common::load(FRIC, &["protocol.max_steps=6000"]);
    let opts = pilestress::solver::RunOptions::default();
    let nat = pilestress::solver::run(&moving, &opts).expect("native");
    assert_eq!(
        nat.omega.len(),
        nat.particles.len(),
        "native: no spin column"
    );
    let rest = pilestress::solver::run(&crate::common::load(FRIC, &[]), &opts).expect("native");
    let v = (rest.summary.g * rest.particles[0].d).sqrt();
    let most = rest
        .particles
        .iter()
        .zip(&rest.omega)
        .map(|(p, w)| {
            if p.fixed {
                assert_eq!(*w, 0.0, "native: immobile particle {} turns", p.id);
            }
            (w * 0.5 * p.d).abs() / v
        })
        .fold(0.0, f64::max);
    println!("native: largest |ω| r / √(g d0) at rest {most:.3e}");
    assert!(most < 1e-9, "native: spin {most:e} at rest");
    let Some(lmp) = peer("lammps", "lmp", lammps::ENV_VAR) else {
        return;
    };
    let opts = PeerOptions {
        binary: Some(lmp),
        ..PeerOptions::default()
    };
    let l = Lammps.run(&moving, &opts).expect("lammps");
    assert_eq!(l.omega.len(), nat.omega.len(), "lammps: spin column");
    let scale = l.omega.iter().fold(0.0_f64, |s, w| s.max(w.abs()));
    let d = nat
        .omega
        .iter()
        .zip(&l.omega)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "step 6000: largest |ω| {scale:.3e} rad/s; native vs LAMMPS {:.3e} of it",
        d / scale
    );
    assert!(
        scale > 1e-6,
        "the pile does not turn at step 6000 ({scale:e})"
    );
    assert!(d / scale < 1e-5, "spins differ by {:.3e}", d / scale);
}
