//! `pilestress compare` and the well-posedness check, asserted on numbers.
//!
//! The scenes are the 60° bumpy pile L1 = 20 (231 particles) at g = 0.01 (well-posed: the
//! equal-load diamond network) and at g = 9.81 (buckled: the pattern flips under a
//! 1e-12 m jitter for some seeds). Each native run takes ~1.5–2.5 s; runs shared by
//! several tests are cached.

use pilestress::compare::{self, sensitivity, tolerance, Mode, Verdict};
use pilestress::error::Error;
use pilestress::io::ResultSet;
use pilestress::scene::Scene;
use pilestress::solver::{self, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const SMALLG: &str = "bumpy60_L1_20_smallg";
const FIG1A: &str = "fig1a_bumpy60_L1_20";

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference/scenes")
        .join(format!("{name}.toml"))
}

fn scene(name: &str, overrides: &[&str]) -> Scene {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::load(&scene_path(name), &o).expect("reference scene loads")
}

fn run(name: &str, overrides: &[&str]) -> ResultSet {
    let r = solver::run(&scene(name, overrides), &RunOptions::default()).expect("native run");
    assert!(r.summary.converged, "{name} {overrides:?} did not converge");
    r
}

fn smallg() -> &'static ResultSet {
    static R: OnceLock<ResultSet> = OnceLock::new();
    R.get_or_init(|| run(SMALLG, &[]))
}

fn fig1a() -> &'static ResultSet {
    static R: OnceLock<ResultSet> = OnceLock::new();
    R.get_or_init(|| run(FIG1A, &[]))
}

fn full(a: &ResultSet, b: &ResultSet, tol: &tolerance::ToleranceSet) -> compare::Comparison {
    compare::compare(a, b, tol, Mode::Full).expect("comparable results")
}

/// A contact between two mobile particles well inside the pile (rows ≥ 5), so that
/// dropping it touches neither the base force nor the row-1 load.
fn inner_contact(r: &ResultSet) -> usize {
    r.contacts
        .iter()
        .position(|c| c.j >= 0 && r.particles[c.i].row >= 5 && r.particles[c.j as usize].row >= 5)
        .expect("an inner contact")
}

#[test]
fn a_result_agrees_exactly_with_itself() {
    let r = smallg();
    let c = full(r, r, &tolerance::identical_protocol());
    assert_eq!(c.verdict, Verdict::Agree, "{:?}", c.failed);
    assert!(c.failed.is_empty());
    assert_eq!(c.network.jaccard, 1.0);
    assert_eq!(c.network.in_both, r.contacts.len());
    // The 231-particle pile has 420 contacts, none of them below the threshold.
    assert_eq!(c.network.counted_a, 420);
    assert_eq!(c.network.ignored_a, 0);
    assert!(c.network.only_in_a.is_empty() && c.network.only_in_b.is_empty());
    for e in &c.stress {
        assert_eq!((e.max_abs, e.max_rel), (0.0, 0.0), "{}", e.component);
        assert!(e.worst_abs.is_none());
    }
    for row in &c.rows {
        assert_eq!((row.max_dv, row.max_dh, row.max_dq), (0.0, 0.0, 0.0));
        assert_eq!(row.mean_v_a, row.mean_v_b);
    }
    assert_eq!(c.forces.max_abs, 0.0);
    // The threshold is stated: 1e-6 m0 g, and the overlap of a spring carrying it.
    let m0g = r.summary.m0 * r.summary.g;
    assert!((c.network.threshold.force - 1e-6 * m0g).abs() < 1e-20);
    let k = 6.67e6 * r.summary.m0;
    assert!((c.network.threshold.overlap - 1e-6 * m0g / k).abs() < 1e-25);
    // Row-1 load: 210 mobile particles on 20 → 10.5 m0 g, exact to the stop rule.
    assert_eq!(c.a.row1, 1);
    assert!((c.a.row1_expected_load - 10.5).abs() < 1e-12);
    assert!((c.a.row1_mean_load - 10.5).abs() < 1e-7);
    assert_eq!(c.a.stress_consistency, 0.0);
}

#[test]
fn a_changed_contact_force_is_caught_and_named() {
    let a = smallg();
    let mut b = a.clone();
    let k = inner_contact(a);
    let (i, j) = (a.contacts[k].i, a.contacts[k].j as usize);
    b.contacts[k].fn_ *= 1.0 + 1e-3;
    let c = full(a, &b, &tolerance::identical_protocol());
    assert_eq!(c.verdict, Verdict::Disagree);
    // Only the force checks fail: fx, fz (and so stresses and invariants) are unchanged.
    assert_eq!(
        c.failed,
        vec!["contact force |dfn|", "contact force |dfn| / fn"],
        "{:?}",
        c.failed
    );
    let worst = c.forces.worst_abs.as_ref().expect("a worst contact");
    assert_eq!(
        (worst.i.id, worst.j.map(|p| p.id)),
        (i.min(j), Some(i.max(j)))
    );
    assert_eq!(worst.i.row, a.particles[i.min(j)].row);
    let expect = 1e-3 * a.contacts[k].fn_ / (a.summary.m0 * a.summary.g);
    assert!((c.forces.max_abs - expect).abs() < 1e-9 * expect);
    assert!((c.forces.max_rel - 1e-3 / (1.0 + 1e-3)).abs() < 1e-9);
    assert_eq!(c.network.jaccard, 1.0);
}

#[test]
fn a_dropped_contact_is_caught_and_named() {
    let a = smallg();
    let mut b = a.clone();
    let k = inner_contact(a);
    let dropped = b.contacts.remove(k);
    let c = full(a, &b, &tolerance::identical_protocol());
    assert_eq!(c.verdict, Verdict::Disagree);
    assert_eq!(c.network.only_in_a.len(), 1);
    assert!(c.network.only_in_b.is_empty());
    let named = &c.network.only_in_a[0];
    let (lo, hi) = (
        dropped.i.min(dropped.j as usize),
        dropped.i.max(dropped.j as usize),
    );
    assert_eq!((named.i.id, named.j.map(|p| p.id)), (lo, Some(hi)));
    assert_eq!(c.network.in_both, 419);
    assert!((c.network.jaccard - 419.0 / 420.0).abs() < 1e-15);
    assert!(c.failed.contains(&"contacts only in A".to_string()));
    // B's stress.csv no longer follows from its contacts.csv: caught too.
    assert!(c
        .failed
        .contains(&"B: stress.csv follows from contacts.csv".to_string()));
    assert!(!c.failed.contains(&"B: base force = weight".to_string()));
}

#[test]
fn a_moved_particle_stress_is_caught_and_named() {
    let a = smallg();
    let mut b = a.clone();
    let id = 100;
    let unit = a.summary.m0 * a.summary.g / a.summary.d0;
    b.stress[id].szz += 1e-3 * unit;
    let c = full(a, &b, &tolerance::identical_protocol());
    assert_eq!(c.verdict, Verdict::Disagree);
    let szz = c.stress.iter().find(|e| e.component == "szz").unwrap();
    let p = szz.worst_abs.expect("a worst particle");
    assert_eq!(
        (p.id, p.row, p.index),
        (id, a.particles[id].row, a.particles[id].index)
    );
    assert!((szz.max_abs - 1e-3).abs() < 1e-9);
    for e in c.stress.iter().filter(|e| e.component != "szz") {
        assert_eq!(e.max_abs, 0.0);
    }
    assert!(c.failed.contains(&"szz per particle".to_string()));
    assert!(c
        .failed
        .contains(&"B: stress.csv follows from contacts.csv".to_string()));
    assert!(!c
        .failed
        .contains(&"A: stress.csv follows from contacts.csv".to_string()));
}

#[test]
fn verlet_leapfrog_and_gear5_agree_on_a_well_posed_pile() {
    let verlet = smallg();
    let leapfrog = run(SMALLG, &["protocol.integrator=leapfrog"]);
    let gear5 = run(SMALLG, &["protocol.integrator=gear5"]);
    let tol = tolerance::cross_integrator();
    for (name, a, b) in [
        ("verlet/leapfrog", verlet, &leapfrog),
        ("verlet/gear5", verlet, &gear5),
        ("leapfrog/gear5", &leapfrog, &gear5),
    ] {
        let c = full(a, b, &tol);
        assert_eq!(c.verdict, Verdict::Agree, "{name}: {:?}", c.failed);
        assert_eq!(c.network.jaccard, 1.0, "{name}");
        // Measured 3.6e-8 m0 g/d0 and 4.1e-8 m0 g (the stop rule's noise); the set
        // allows 1e-6. Asserting 1e-7 here documents the measurement.
        let worst = c.stress.iter().map(|e| e.max_abs).fold(0.0, f64::max);
        assert!(worst < 1e-7, "{name}: {worst:e} m0 g/d0");
        assert!(
            c.forces.max_abs < 1e-7,
            "{name}: {:e} m0 g",
            c.forces.max_abs
        );
    }
}

#[test]
fn a_flipped_buckled_pile_disagrees_per_particle_but_agrees_on_invariants() {
    let a = fig1a();
    // Seed 3 flips the buckled pattern (measured; seeds 1 and 2 do not).
    let b = run(FIG1A, &["protocol.jitter=1e-12", "protocol.seed=3"]);
    let c = full(a, &b, &tolerance::identical_protocol());
    assert_eq!(c.verdict, Verdict::Disagree);
    let worst = c.stress.iter().map(|e| e.max_abs).fold(0.0, f64::max);
    assert!(worst > 0.5, "the pattern should have flipped: {worst:e}");
    assert!(c.network.only_in_a.len() >= 10 && c.network.only_in_b.len() >= 10);
    let reason = "measured: not well-posed".to_string();
    let c = compare::compare(
        a,
        &b,
        &tolerance::identical_protocol(),
        Mode::InvariantsOnly {
            reason: reason.clone(),
        },
    )
    .unwrap();
    assert_eq!(c.verdict, Verdict::AgreeOnInvariantsOnly, "{:?}", c.failed);
    assert_eq!(c.tolerance.name, "invariants-only");
    assert_eq!(c.tolerance_requested, "identical-protocol");
    assert!(c.verdict_reason.contains(&reason));
    // The row-1 load is exact in both: 10.5 m0 g.
    assert!((c.a.row1_mean_load - 10.5).abs() < 1e-7);
    assert!((c.b.row1_mean_load - 10.5).abs() < 1e-7);
}

#[test]
fn sensitivity_flags_the_buckled_pile_at_g_9_81() {
    let sc = scene(FIG1A, &[]);
    // The cached unjittered run is the baseline (measure_from saves one run; `measure`
    // itself is exercised on the small-g pile below).
    let s = sensitivity::measure_from(fig1a(), &sc, 1e-12, &sensitivity::DEFAULT_SEEDS).unwrap();
    assert!(!s.well_posed, "{}", s.reason);
    assert_eq!(s.source, "measured");
    assert_eq!(s.movements.len(), 3);
    // Seeds 1 and 2 keep the pattern (noise ~1e-8), seed 3 flips it (~1 m0 g/d0).
    for m in &s.movements[..2] {
        assert!(
            m.within && m.stress_abs < 1e-7,
            "seed {}: {:e}",
            m.seed,
            m.stress_abs
        );
    }
    let flip = &s.movements[2];
    assert!(!flip.within);
    assert!(flip.stress_abs > 0.5, "{:e}", flip.stress_abs);
    assert!(flip.contacts_only_jittered >= 10);
    assert!(s.reason.contains("seed 3"), "{}", s.reason);
    assert!(matches!(s.mode(), Mode::InvariantsOnly { .. }));
}

#[test]
fn sensitivity_accepts_the_pile_at_small_g() {
    let sc = scene(SMALLG, &[]);
    let s = sensitivity::measure(&sc, 1e-12, &sensitivity::DEFAULT_SEEDS).unwrap();
    assert!(s.well_posed, "{}", s.reason);
    for m in &s.movements {
        assert!(m.within && m.stress_abs < 1e-7 && m.jaccard == 1.0, "{m:?}");
    }
    assert_eq!(s.mode(), Mode::Full);
}

#[test]
fn a_baseline_of_another_protocol_is_refused() {
    let sc = scene(SMALLG, &["protocol.integrator=gear5"]);
    let e = sensitivity::measure_from(smallg(), &sc, 1e-12, &[1]).unwrap_err();
    assert!(e.to_string().contains("baseline"), "{e}");
}

#[test]
fn exactly_touching_pairs_are_below_the_threshold() {
    // LAMMPS lists the exactly touching pairs of the lattice with |F| ~ 1e-17 N; the
    // native solver does not list them. Add them to a copy (the 20 neighbour pairs of the
    // immobile base, spacing exactly d0) with the stress recomputed from the contacts, as
    // a peer adapter does: they must be ignored, and nothing else may change.
    let a = smallg();
    let mut b = a.clone();
    for k in 0..20 {
        b.contacts.push(pilestress::observe::Contact {
            i: k,
            j: (k + 1) as i64,
            nx: 1.0,
            nz: 0.0,
            overlap: 2e-19,
            fn_: 1.5e-17,
            fx: -1.5e-17,
            fz: 0.0,
            ft: 0.0,
            sliding: false,
        });
    }
    let d: Vec<f64> = b.particles.iter().map(|p| p.d).collect();
    for (s, sig) in b
        .stress
        .iter_mut()
        .zip(pilestress::observe::sigma(&d, &b.contacts))
    {
        (s.sxx, s.szz, s.sxz) = (sig[0], sig[1], sig[2]);
    }
    let c = full(a, &b, &tolerance::identical_protocol());
    assert_eq!(c.verdict, Verdict::Agree, "{:?}", c.failed);
    assert_eq!((c.network.ignored_b, c.network.counted_b), (20, 420));
    assert_eq!(c.network.jaccard, 1.0);
    // Their stress is ~1e-10 m0 g/d0 at g = 0.01 (and 1e3 times less at g = 9.81).
    let worst = c.stress.iter().map(|e| e.max_abs).fold(0.0, f64::max);
    assert!(worst > 0.0 && worst < 1e-9, "{worst:e}");
}

#[test]
fn a_declared_answer_skips_the_reruns() {
    let s = sensitivity::assess(&scene(FIG1A, &[]), 1e-12, &[1], false).unwrap();
    assert_eq!((s.source.as_str(), s.well_posed), ("declared", false));
    assert!(s.movements.is_empty());
    let s = sensitivity::assess(&scene(SMALLG, &[]), 1e-12, &[1], false).unwrap();
    assert_eq!((s.source.as_str(), s.well_posed), ("declared", true));
}

#[test]
fn mismatched_inputs_are_an_error_naming_both() {
    let a = smallg();
    let mut b = a.clone();
    b.summary.scene = "another_pile".into();
    let tol = tolerance::identical_protocol();
    match compare::compare_labeled(a, "dir_one", &b, "dir_two", &tol, Mode::Full) {
        Err(e @ Error::Mismatch { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("dir_one") && m.contains("dir_two") && m.contains("another_pile"),
                "{m}"
            );
        }
        other => panic!("expected a mismatch, got {other:?}"),
    }
    let mut b = a.clone();
    b.particles[50].row += 1;
    let e = compare::compare_labeled(a, "dir_one", &b, "dir_two", &tol, Mode::Full).unwrap_err();
    assert!(e.to_string().contains("id 50"), "{e}");
    let mut b = a.clone();
    b.stress[7].sxx = f64::NAN;
    let e = compare::compare_labeled(a, "dir_one", &b, "dir_two", &tol, Mode::Full).unwrap_err();
    assert!(
        e.to_string().contains("dir_two") && e.to_string().contains("particle 7"),
        "{e}"
    );
    assert!(tolerance::by_name("loose").is_err());
}

#[test]
fn cli_exit_codes_and_compare_json() {
    let bin = env!("CARGO_BIN_EXE_pilestress");
    let tmp = tempfile::tempdir().unwrap();
    let (da, db, dc) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    let a = smallg();
    a.write(&da).unwrap();
    a.write(&db).unwrap();
    let mut c = a.clone();
    let k = inner_contact(a);
    c.contacts[k].fn_ *= 1.01;
    c.write(&dc).unwrap();

    // Agreement: exit 0; the JSON only where --json says.
    let out = Command::new(bin)
        .current_dir(tmp.path())
        .args(["compare", "a", "b", "--json", "compare.json"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("Verdict: AGREE"), "{stdout}");
    assert!(
        stdout.contains("m0 g/d0") && stdout.contains("threshold"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("compare.json")).unwrap()).unwrap();
    assert_eq!(json["verdict"], "agree");
    assert_eq!(json["network"]["jaccard"], 1.0);

    // Disagreement: exit 2, --json honoured, the contact named.
    let jp = tmp.path().join("out/cmp.json");
    let out = Command::new(bin)
        .args(["compare"])
        .arg(&da)
        .arg(&dc)
        .arg("--json")
        .arg(&jp)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(2), "{stdout}");
    assert!(stdout.contains("Verdict: DISAGREE"), "{stdout}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&jp).unwrap()).unwrap();
    assert_eq!(json["verdict"], "disagree");
    let (i, j) = (a.contacts[k].i, a.contacts[k].j as usize);
    assert_eq!(json["forces"]["worst_abs"]["i"]["id"], i.min(j));
    assert_eq!(json["forces"]["worst_abs"]["j"]["id"], i.max(j));

    // A declared scene: --sensitivity does not rerun, the output says why.
    let out = Command::new(bin)
        .args(["compare"])
        .arg(&da)
        .arg(&db)
        .arg("--sensitivity")
        .arg(scene_path(SMALLG))
        .arg("--json")
        .arg(&jp)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("declares [compare] well_posed = \"yes\""),
        "{stdout}"
    );

    // Errors: exit 1 naming the directory; a scene that is not the results' scene.
    let missing = tmp.path().join("no_such_dir");
    let out = Command::new(bin)
        .arg("compare")
        .arg(&da)
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no_such_dir"), "{stderr}");
    let out = Command::new(bin)
        .arg("compare")
        .arg(&da)
        .arg(&db)
        .arg("--sensitivity")
        .arg(scene_path(FIG1A))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let out = Command::new(bin)
        .arg("compare")
        .arg(&da)
        .arg(&db)
        .args(["--tolerance", "loose"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("identical-protocol"));
}

/// The pinned result of `engine` for `scene`.
fn pinned_dir(engine: &str, scene: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference")
        .join(engine)
        .join(scene)
}

fn compare_cli(a: &Path, b: &Path) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pilestress"))
        .arg("compare")
        .arg(a)
        .arg(b)
        .output()
        .unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into())
}

/// `compare` of two engines whose models differ names the differences from the two
/// summaries' engines and the scene: on the frictional pile LAMMPS against LIGGGHTS and
/// YADE (pinned static states) is a MODEL DIFFERENCE within the band measured for the pair
/// (1.78e-4 and 1.79e-4 of the largest stress, compare::models), exit 0; on the Hertz pile
/// the dashpot difference is named as dynamics only and the static states AGREE as usual.
#[test]
fn compare_names_the_known_model_differences() {
    let fric = "fric_bumpy30_L1_19_mu_0_5";
    let l = pinned_dir("lammps", fric);
    for (peer, names) in [
        (
            "liggghts",
            &[
                "tangential history update",
                "Coulomb truncation",
                "lever arm",
            ][..],
        ),
        (
            "yade",
            &["no tangential dashpot", "incremental shear force"][..],
        ),
    ] {
        let (code, text) = compare_cli(&l, &pinned_dir(peer, fric));
        assert_eq!(code, Some(0), "{text}");
        assert!(
            text.contains(&format!("Known model differences (lammps vs {peer})")),
            "{text}"
        );
        for n in names {
            assert!(text.contains(&format!("{peer}: {n}")), "{n}: {text}");
        }
        assert!(
            text.contains("Verdict: MODEL DIFFERENCE — invariants agree")
                && text.contains("within the band"),
            "{text}"
        );
    }
    let hertz = "hertz_bumpy60_L1_8_smallg";
    let (code, text) = compare_cli(&pinned_dir("lammps", hertz), &pinned_dir("liggghts", hertz));
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("liggghts: Hertz dashpot (dynamics only)")
            && text.contains("Verdict: AGREE —"),
        "{text}"
    );
}

/// The band has teeth: LAMMPS's frictional result relabelled as LIGGGHTS's (the same
/// numbers, deviation 0) is outside the measured band of the model difference — an
/// adapter whose difference vanished has changed its model — so it DISAGREEs, exit 2.
#[test]
fn a_vanished_model_difference_disagrees() {
    let tmp = tempfile::tempdir().unwrap();
    let src = pinned_dir("lammps", "fric_bumpy30_L1_19_mu_0_5");
    let fake = tmp.path().join("fake");
    std::fs::create_dir(&fake).unwrap();
    for f in std::fs::read_dir(&src).unwrap() {
        let p = f.unwrap().path();
        std::fs::copy(&p, fake.join(p.file_name().unwrap())).unwrap();
    }
    let s = fake.join("summary.json");
    let text = std::fs::read_to_string(&s).unwrap();
    std::fs::write(
        &s,
        text.replace("\"engine\": \"lammps\"", "\"engine\": \"liggghts\""),
    )
    .unwrap();
    let (code, text) = compare_cli(&src, &fake);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("Verdict: DISAGREE") && text.contains("outside the band"),
        "{text}"
    );
}
