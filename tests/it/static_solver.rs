//! The quasi-static solver against MD: same static state on well-posed scenes, the buckling
//! indicator, exact invariants, determinism, and (ignored) the speed-up.

use crate::common;

use pilestress::io::ResultSet;
use pilestress::observe::contact_key;
use pilestress::run::RunOptions;
use std::collections::HashMap;
use std::time::Instant;

fn run_static(name: &str) -> ResultSet {
    common::run(name, &["protocol.method=static"])
}

/// Largest per-particle stress difference over the largest stress component, and the
/// largest contact-force difference over the largest contact force; contacts whose force is
/// below `weak` × the largest may be missing on either side (returned as a count).
fn differences(a: &ResultSet, b: &ResultSet, weak: f64) -> (f64, f64, usize) {
    let scale = a
        .stress
        .iter()
        .flat_map(|s| [s.sxx, s.szz, s.sxz])
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let ds = a
        .stress
        .iter()
        .zip(&b.stress)
        .flat_map(|(s, t)| {
            assert_eq!(s.id, t.id);
            [s.sxx - t.sxx, s.szz - t.szz, s.sxz - t.sxz]
        })
        .fold(0.0f64, |m, v| m.max(v.abs()))
        / scale;
    let fmax = a.contacts.iter().fold(0.0f64, |m, c| m.max(c.fn_.abs()));
    let map = |r: &ResultSet| -> HashMap<(i64, i64), f64> {
        r.contacts.iter().map(|c| (contact_key(c), c.fn_)).collect()
    };
    let (ma, mb) = (map(a), map(b));
    let mut df: f64 = 0.0;
    let mut weak_only = 0;
    for (k, fa) in &ma {
        match mb.get(k) {
            Some(fb) => df = df.max((fa - fb).abs() / fmax),
            None => {
                assert!(
                    fa.abs() < weak * fmax,
                    "contact {k:?} ({fa} N) only in the first state"
                );
                weak_only += 1;
            }
        }
    }
    for (k, fb) in &mb {
        if !ma.contains_key(k) {
            assert!(
                fb.abs() < weak * fmax,
                "contact {k:?} ({fb} N) only in the second state"
            );
            weak_only += 1;
        }
    }
    (ds, df, weak_only)
}

fn check_invariants(r: &ResultSet, name: &str) {
    let inv = &r.summary.invariants;
    assert!(
        inv.base_error < 1e-9,
        "{name}: base force error {}",
        inv.base_error
    );
    assert!(
        inv.virial_error < 1e-12,
        "{name}: virial error {}",
        inv.virial_error
    );
}

/// Well-posed scenes: MD with and without a 1e-12 m jitter reaches the same state (measured:
/// stress differences 1.5e-9 for bumpy60 at small g, ≤ 1e-12 for the others), so the state
/// is unique and both methods must find it.
///
/// Tolerance 5e-9 of the largest stress (and contact force), contact networks identical:
/// the MD state is static to residual < 1e-9 m_i g, a force error that the pile's
/// stiffness turns into stress errors of the same relative order (measured MD vs static:
/// 1.2e-9 bumpy60 small g — where the spring-only residual of the f64 positions is itself
/// ~5e-9 m g —, 1.4e-10 fnet c = 1/15, 1.1e-9 vacancy R7, 5.5e-10 fig1b L1 = 20). 5e-9 is four
/// times the worst and still seven orders below the ±6 % that a buckled pile spreads.
#[test]
fn static_matches_md_on_well_posed_scenes() {
    for name in [
        "bumpy60_L1_20_smallg",
        "fnet_bumpy30_L1_19_c_p1_15",
        "figt_bumpy60_L1_20_vacancy_R7",
        "fig1b_bumpy30_L1_20",
    ] {
        let md = common::run(name, &[]);
        let st = run_static(name);
        check_invariants(&st, name);
        assert_eq!(
            st.contacts.len(),
            md.contacts.len(),
            "{name}: contact count"
        );
        let (ds, df, only) = differences(&md, &st, 0.0);
        assert_eq!(only, 0);
        assert!(ds < 5e-9, "{name}: stress difference {ds:e}");
        assert!(df < 5e-9, "{name}: contact force difference {df:e}");
        let rep = st.summary.static_solver.as_ref().expect("static report");
        assert!(!rep.path_indefinite, "{name}: no buckling on this path");
        assert!(!rep.near_buckling, "{name}: {rep:?}");
        assert!(
            rep.min_eigenvalue_over_k > 0.0,
            "{name}: stable final state"
        );
    }
}

/// The flat 30° pile L0 = 22 is only well-posed to about 5e-4: MD with a 1e-12 m jitter
/// differs from MD without by 4.4e-4 of the largest stress, through one contact carrying
/// 4e-4 of the largest force that closes in one state and not the other. The static state
/// must agree with MD to that level (measured 4.8e-4) and differ only in such weak contacts.
#[test]
fn static_matches_md_on_the_flat_pile_to_its_well_posedness() {
    let name = "fig2b_flat30_L0_22";
    let md = common::run(name, &[]);
    let st = run_static(name);
    check_invariants(&st, name);
    let (ds, df, only) = differences(&md, &st, 1e-3);
    assert!(ds < 2e-3, "{name}: stress difference {ds:e}");
    assert!(df < 2e-3, "{name}: contact force difference {df:e}");
    assert!(only <= 4, "{name}: {only} weak contacts differ");
}

/// The 60° bumpy pile L1 = 20 at g = 9.81 passes a buckling point on the gravity path (the
/// stiffness of the equilibrium loses positive definiteness, measured at the stage
/// g = 7.36), while at g = 0.01 it stays positive definite all the way (final λ_min =
/// 3.8e-3 k). Past the buckling point the state depends on the path: the static state
/// differs from MD's by about 10 % of the largest stress.
#[test]
fn buckling_indicator_fires_at_g_9_81_not_at_small_g() {
    let buckled = run_static("fig1a_bumpy60_L1_20");
    check_invariants(&buckled, "fig1a");
    let rep = buckled.summary.static_solver.clone().unwrap();
    assert!(rep.path_indefinite, "{rep:?}");
    let gi = rep.first_indefinite_g.unwrap();
    assert!(gi > 1.0 && gi < 9.81, "buckling at g = {gi}");
    assert!(
        rep.min_eigenvalue_over_k > 0.0,
        "the buckled state itself is stable"
    );
    // λ_min falls to near zero on the way (measured 1.5e-4 k at g = 6.13 from 3.8e-3 k).
    assert!(rep.near_buckling, "{rep:?}");
    assert!(rep.min_eigenvalue_path_over_k < 0.1 * rep.min_eigenvalue_first_stage_over_k);
    assert!(buckled.summary.notes.iter().any(|n| n.contains("buckling")));

    let small = run_static("bumpy60_L1_20_smallg");
    let rep = small.summary.static_solver.clone().unwrap();
    assert!(!rep.path_indefinite, "{rep:?}");
    assert!(rep.negative_curvature_steps == 0);
    assert!(rep.min_eigenvalue_over_k > 1e-3, "{rep:?}");
    assert!(!rep.near_buckling, "{rep:?}");
    assert!(rep.min_eigenvalue_path_over_k > 0.9 * rep.min_eigenvalue_first_stage_over_k);
    assert!(!small.summary.notes.iter().any(|n| n.contains("buckling")));
}

/// Same scene, bit-identical result files (the wall time aside).
#[test]
fn static_solver_is_deterministic() {
    let files = |r: &ResultSet| {
        let mut r = r.clone();
        r.summary.wall_seconds = 0.0;
        r.files().unwrap()
    };
    let a = run_static("fig1a_bumpy60_L1_20");
    let b = run_static("fig1a_bumpy60_L1_20");
    assert_eq!(files(&a), files(&b));
}

/// FIRE on the same energy, at full g from the built pile (no continuation), to a residual
/// of 1e-9 m g: a state and its cost.
fn fire_state(
    name: &str,
) -> (
    Vec<[f64; 3]>,
    pilestress::static_solver::fire::FireResult,
    f64,
) {
    use pilestress::observe;
    use pilestress::static_solver::{fire, system_of};
    let scene = common::load(name, &["protocol.method=static"]);
    let mut sys = system_of(&scene).unwrap();
    let t = Instant::now();
    let r = fire::relax(&mut sys, scene.protocol.g, 1e-9, 200_000);
    let secs = t.elapsed().as_secs_f64();
    let c = observe::contacts(&sys.p, &sys.nl, &sys.law, &sys.walls, &sys.info);
    let d: Vec<f64> = sys.p.radius.iter().map(|r| 2.0 * r).collect();
    (observe::sigma(&d, &c), r, secs)
}

fn stress_difference(r: &ResultSet, sig: &[[f64; 3]]) -> f64 {
    let sn: Vec<[f64; 3]> = r.stress.iter().map(|s| [s.sxx, s.szz, s.sxz]).collect();
    let scale = sn.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    sn.iter()
        .zip(sig)
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
        .fold(0.0f64, f64::max)
        / scale
}

/// FIRE is the measured alternative: on well-posed scenes it finds the same state as Newton
/// (measured 3.4e-10 fig1b L1 = 20, 7.4e-10 fnet c = 1/15) in a few hundred force
/// evaluations; the timings are printed (`--nocapture`).
#[test]
fn fire_finds_the_same_state_on_well_posed_scenes() {
    for name in ["fig1b_bumpy30_L1_20", "fnet_bumpy30_L1_19_c_p1_15"] {
        let t = Instant::now();
        let st = run_static(name);
        let t_newton = t.elapsed().as_secs_f64();
        let (sig, r, t_fire) = fire_state(name);
        let d = stress_difference(&st, &sig);
        println!(
            "{name}: Newton {} iterations {t_newton:.4} s; FIRE {} evaluations {t_fire:.4} s, residual {:.2e}; stress difference {d:.2e}",
            st.summary.steps, r.iterations, r.residual
        );
        assert!(r.converged);
        assert!(d < 5e-9, "{name}: FIRE vs Newton {d:e}");
    }
}

/// Time to static of the 1717-particle pile, static solver against MD, in one run:
/// `cargo test --release --test it static_solver:: -- --ignored --nocapture`.
#[test]
#[ignore]
fn speed_up_on_the_1717_particle_pile() {
    let name = "fig1b_bumpy30_L1_97";
    let t = Instant::now();
    let st = run_static(name);
    let t_static = t.elapsed().as_secs_f64();
    let (sig, fr, t_fire) = fire_state(name);
    let t = Instant::now();
    let md = common::run(name, &[]);
    let t_md = t.elapsed().as_secs_f64();
    let (ds, df, only) = differences(&md, &st, 1.0);
    println!(
        "{name}: FIRE (one stage at full g) {t_fire:.3} s, {} evaluations, residual {:.2e}, converged {}; stress difference FIRE vs Newton {:.2e}, FIRE vs MD {:.2e}",
        fr.iterations,
        fr.residual,
        fr.converged,
        stress_difference(&st, &sig),
        stress_difference(&md, &sig)
    );
    println!(
        "{name}: static {t_static:.3} s ({} Newton iterations), MD {t_md:.3} s ({} steps): speed-up {:.0}x; stress difference {ds:.2e}, force difference {df:.2e}, {only} contacts differ; static notes: {:?}",
        st.summary.steps,
        md.summary.steps,
        t_md / t_static,
        st.summary.notes
    );
}

/// A large pile (30° bumpy, L0 = 200: 6767 particles, 13 134 degrees of freedom) at g = 0.5,
/// the size the sparse Cholesky is for. No MD beside it (minutes); the exact statics of any
/// equilibrium instead: the base carries the weight, and across every row boundary the
/// contact forces carry the weight of the rows above (force balance of the part above the
/// cut, a sum of per-particle balances). Each particle's net force is below
/// `static.residual` = 1e-9 m g, or the accepted rounding floor (measured 1.6e-9 m g here),
/// so each sum is exact to a few 1e-9 of its weight; 1e-8 allows six times the floor.
/// The same at L0 = 260 (11 397 particles, 22 274 degrees of freedom): above
/// `SPLIT_FROM`, so its stiffness is factored as two halves and their separator; the force
/// balance checks that linear algebra end to end, and two threads (the halves side by
/// side) must give the bits of one.
#[test]
fn large_pile_solves_and_carries_its_weight_row_by_row() {
    for (l0, n, split) in [(200, 6767, false), (260, 11_397, true)] {
        carries_its_weight(l0, n, split);
    }
}

fn carries_its_weight(l0: usize, n: usize, split: bool) {
    let name = "fig1b_bumpy30_L1_97";
    let size = format!("pile.l0={l0}");
    let sets = ["protocol.method=static", "protocol.g=0.5", size.as_str()];
    let st = common::run(name, &sets);
    assert_eq!(st.particles.len(), n);
    check_invariants(&st, name);
    let halves = st.summary.notes.iter().any(|s| s.contains("two halves of"));
    assert_eq!(halves, split, "L0 = {l0}: {:?}", st.summary.notes);
    if split {
        let scene = common::load(name, &sets);
        let two = RunOptions {
            threads: 2,
            ..RunOptions::default()
        };
        let st2 = pilestress::solver::run(&scene, &two).expect("two threads");
        let bits = |r: &ResultSet| -> Vec<u64> {
            r.stress
                .iter()
                .flat_map(|s| [s.sxx, s.szz, s.sxz])
                .map(f64::to_bits)
                .collect()
        };
        assert!(
            bits(&st) == bits(&st2),
            "L0 = {l0}: two threads changed the stresses"
        );
    }
    let rep = st.summary.static_solver.as_ref().expect("static report");
    assert!(
        rep.min_eigenvalue_over_k > 0.0,
        "stable final state {rep:?}"
    );
    let g = 0.5;
    let p = &st.particles;
    let top = p.iter().map(|q| q.row).max().unwrap();
    let lowest = p.iter().filter(|q| !q.fixed).map(|q| q.row).min().unwrap();
    for cut in lowest..top {
        let above = |i: usize| p[i].row > cut;
        let weight: f64 = p.iter().filter(|q| q.row > cut).map(|q| q.mass * g).sum();
        let carried: f64 = st
            .contacts
            .iter()
            .filter(|c| c.j >= 0)
            .map(|c| match (above(c.i), above(c.j as usize)) {
                (true, false) => c.fz,
                (false, true) => -c.fz,
                _ => 0.0,
            })
            .sum();
        let err = (carried - weight).abs() / weight;
        assert!(
            err < 1e-8,
            "row cut {cut}: {carried} N against weight {weight} N ({err:e})"
        );
    }
}

/// Past the buckling point of the 60° L1 = 20 pile at g = 9.81 (λ_min 3.8e-3 k → 1.5e-4 k
/// at g = 6.13, a saddle at the stage g = 7.36), Newton cannot make progress and the
/// continuation relaxes with FIRE, then Newton goes on: the state it reaches must be a
/// stable static state. λ_min ≥ 0 (measured 1.3e-3 k; −1e-8 k is the solver's own
/// threshold of a negative eigenvalue, the rounding of a singular stiffness), the
/// residual below `static.residual` (the convergence criterion), and the base force equal
/// to the weight to 1e-9 (`check_invariants`, the residual's bound on it).
#[test]
fn continuation_past_buckling_reaches_a_stable_state() {
    // The continuation alone: by default the shifted-Newton path goes first and reaches a
    // stable state on this pile itself (its own escape step), so the default run would not
    // exercise the continuation.
    let sc = common::load("fig1a_bumpy60_L1_20", &["protocol.method=static"]);
    let r =
        pilestress::static_solver::run_continuation(&sc, &pilestress::run::RunOptions::default())
            .expect("continuation");
    assert!(r.summary.converged, "{}", r.summary.converged_by);
    check_invariants(&r, "fig1a");
    let rep = r.summary.static_solver.clone().unwrap();
    assert_eq!(rep.continuation, "fire", "{rep:?}");
    assert!(rep.fire_runs >= 1 && rep.fire_iterations > 0, "{rep:?}");
    let gb = rep.buckled_at_g.expect("buckled_at_g");
    assert!(gb > 6.0 && gb < 9.81, "buckled at g = {gb}");
    assert!(rep.stable && rep.min_eigenvalue_over_k >= -1e-8, "{rep:?}");
    let res = r
        .summary
        .criteria
        .iter()
        .find(|c| c.name == "residual")
        .unwrap();
    assert!(res.value < res.threshold, "residual {}", res.value);
    assert!(r
        .summary
        .notes
        .iter()
        .any(|n| n.contains("depends on the path")));
}

/// The 30° bumpy pile L0 = 100 (1717 particles) at g = 0.5 in 8 gravity stages: the first
/// from the unloaded lattice takes about ten iterations (its contact set is rounding noise
/// until the load sorts it), each later stage two (the problem is nearly linear there: one
/// Newton step and a check), and the final stage up to four more at the rounding floor of
/// the residual: 10 + 7·2 + 4 = 28 (measured 24, before and after the Gauss–Newton change;
/// the L0 = 400 pile took 88 with FIRE continuations, the earlier solver ~400 with 32
/// stages). 40 allows a few active-set corrections without letting a linear crawl pass.
#[test]
fn mid_size_pile_converges_in_few_newton_iterations() {
    let r = common::run(
        "fig1b_bumpy30_L1_97",
        &["protocol.method=static", "protocol.g=0.5"],
    );
    assert!(r.summary.converged, "{}", r.summary.converged_by);
    let rep = r.summary.static_solver.as_ref().unwrap();
    assert!(rep.newton_iterations <= 40, "{rep:?}");
    assert!(rep.stable, "{rep:?}");
}

/// A stage the shifted-Newton path cannot solve in its 60 iterations per stage ends it:
/// the continuation takes over at once. On the 30° L1 = 19 pile with the row-0 spacing
/// d0 (1 − 1/150) at g = 9.81 the shifted path stalls at a residual of one weight in its
/// first stage (measured); it used to halve that stage and go on to its budget of 150
/// iterations (on the 27 000-particle L0 = 400 pile: 12 s of 64 there before the hand-over).
/// The shifted run must stop within one stage's 60 iterations, unconverged, and `run` must
/// return the continuation's state: stable, converged, with the hand-over in its notes.
#[test]
fn shifted_path_hands_over_at_the_first_stage_it_cannot_solve() {
    let name = "fnet_bumpy30_L1_19_c_m1_150";
    let sc = common::load(name, &["protocol.method=static"]);
    let opts = pilestress::run::RunOptions::default();
    let shifted = pilestress::static_solver::run_shifted(&sc, &opts).expect("shifted path");
    assert!(
        !shifted.summary.converged,
        "{}",
        shifted.summary.converged_by
    );
    let rep = shifted
        .summary
        .static_solver
        .as_ref()
        .expect("static report");
    assert!(rep.newton_iterations <= 60, "{rep:?}");
    let r = pilestress::static_solver::run(&sc, &opts).expect("static");
    assert!(r.summary.converged, "{}", r.summary.converged_by);
    check_invariants(&r, name);
    let rep = r.summary.static_solver.as_ref().expect("static report");
    assert!(rep.stable && rep.continuation == "fire", "{rep:?}");
    assert!(r
        .summary
        .notes
        .iter()
        .any(|n| n.contains("did not converge within its budget")));
}

/// FIRE on two threads (`--threads 2` with the static method) gives the bits of one: the
/// particles are split in two halves of whole blocks of FIRE's sums, the pairs at a lane
/// boundary where the halves meet; each particle's sum is the same, a maximum is exact, and
/// the blocks' partial sums are added in block order whatever thread computed them. 300 FIRE steps from the unloaded
/// 6767-particle pile (past the 16 384-pair threshold of the split), compared bit for bit.
#[test]
fn fire_on_two_threads_gives_the_bits_of_one() {
    let text = "[pile]\nslope = 30\nl0 = 200\nbase = \"bumpy\"\n[protocol]\ng = 0.5\n";
    let scene = pilestress::scene::Scene::from_toml_str(text, "unit", &[]).unwrap();
    let start = pilestress::static_solver::system_of(&scene).unwrap().p.z;
    let run = |threads: usize| {
        let mut sys = pilestress::static_solver::system_of(&scene).unwrap();
        sys.threads = threads;
        let r = pilestress::static_solver::fire::relax(&mut sys, 0.5, 0.0, 300);
        let mut grad = Vec::new();
        let residual = sys.gradient_into(0.5, &mut grad);
        assert!(sys.nl.pi().len() >= 16_384, "{} pairs", sys.nl.pi().len());
        assert_eq!(r.iterations, 300);
        // A fresh system's first FIRE run always gets its second thread when asked (the
        // meter starts at its end), so this compares two threads with one.
        assert_eq!(r.two_threads, threads == 2, "threads {threads}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (
            bits(&sys.p.x),
            bits(&sys.p.z),
            bits(&grad),
            residual.to_bits(),
        )
    };
    let one = run(1);
    let two = run(2);
    assert!(one == two, "two threads changed FIRE's bits");
    // The pile moved (the comparison is not of two unmoved states).
    let moved = one
        .1
        .iter()
        .zip(&start)
        .filter(|(a, b)| **a != b.to_bits())
        .count();
    assert!(moved > 6000, "only {moved} particles moved");
}

/// The flat 60° pile L0 = 40 collapses from g ≈ 0.3 (MD: the end particles are squeezed
/// out, a blow-up). The static solver must not call the heap it relaxes into afterwards a
/// static state (it did: a "converged" state spread over ten times the pile's width, whose
/// centre dip `figures` reported); it stops with an error naming the particle, like MD,
/// while the same pile at g = 0.1 (static in MD) still converges.
#[test]
fn a_collapsing_pile_has_no_static_state_in_either_solver() {
    let scene = |g: &str| {
        common::load(
            "fig2a_flat60_L0_40",
            &["protocol.method=static", &format!("protocol.g={g}")],
        )
    };
    let opts = pilestress::run::RunOptions::default();
    let err = pilestress::static_solver::run(&scene("1.0"), &opts)
        .expect_err("a collapsed pile reported as static")
        .to_string();
    assert!(
        err.contains("no static state found") && err.contains("left the pile sideways"),
        "{err}"
    );
    let mut md = scene("1.0");
    md.protocol.method = pilestress::scene::Method::Md;
    let md_err = pilestress::run::run(&md, &opts).expect_err("MD blows up too");
    assert!(
        md_err.to_string().contains("left the pile sideways"),
        "{md_err}"
    );
    let ok = pilestress::static_solver::run(&scene("0.1"), &opts).expect("static at g = 0.1");
    assert!(ok.summary.converged, "{}", ok.summary.converged_by);
}

/// A stage can leave the pile without the pile collapsing: on the small Hertz 60° pile the
/// first stage's FIRE step throws a particle through the base (the Hertz stiffness vanishes
/// at the tiny first-stage overlaps). That stage is halved from its start, as one that does
/// not converge, and the path reaches the static state; only a pile that leaves at the
/// smallest stage (the test above) has none.
#[test]
fn a_stage_that_leaves_the_pile_is_halved_not_the_end() {
    let r = run_static("hertz_bumpy60_L1_8_smallg");
    assert!(r.summary.converged, "{}", r.summary.converged_by);
    check_invariants(&r, "hertz_bumpy60_L1_8_smallg");
    let note = r
        .summary
        .notes
        .iter()
        .find(|n| n.starts_with("method static"))
        .expect("path note");
    assert!(!note.contains("(0 halvings)"), "{note}");
}
