//! YADE against the native leapfrog: the same integrator, the same law, the same protocol.
//!
//! With `yade` installed the scenes run in YADE and natively and are compared; without it
//! the native leapfrog is compared with the pinned YADE results in `reference/yade/`.
//! Tests that need YADE fail (instead of returning early) when `PILESTRESS_REQUIRE_PEERS`
//! names `yade`.
//!
//! Tolerances. YADE's NewtonIntegrator and the native leapfrog are the same map
//! (v += dt F(x, v)/m, x += dt v) on the same force law, so the two trajectories differ
//! only by floating-point rounding (summation order of contact forces; gravity added as an
//! acceleration in YADE, as a force natively). What the comparison can resolve is set by
//! the stopping rule: a state is accepted as static with residual forces up to
//! `static.residual` = 1e-8 m_i g, so two runs accepted by the same rule may differ in S by
//! O(1e-8) relative. Measured (reference/yade/NOTES.md): native vs YADE 3e-13 (30° bumpy),
//! 1.8e-10 (60° bumpy, small g), and native vs native with a 1e-17 m jitter (a few ulps of
//! the positions) 1.9e-10 on the 60° pile, so the YADE deviation is rounding amplified by
//! the run, not a difference of physics. Tolerance: 1e-8 relative (the residual
//! threshold), far below any physical difference (another static state, a contact
//! missing: 1e-3 and up). The contact network must be identical, and the stop step may
//! differ by at most one check interval (a criterion within rounding of its threshold can
//! flip at one check).
//!
//! Exception, measured: the 30° pile on a flat base (fig2b_flat30_L0_22) is ill-conditioned.
//! Natively, a 1e-16 m jitter moves its static state by 2e-9 (relative S) and its stop
//! step by 10 checks, a 1e-17 m jitter puts it on another branch (4 contacts differ, S by
//! 4e-2). YADE lands on the native branch with 1.5e-8 and stops 32 checks earlier (the
//! slow final mode decays at rounding-dependent speed). For this scene the test asserts
//! the same branch: identical contacts and S within 1e-6 (between the measured same-branch
//! spread, ≤ 3e-8, and the branch gap, 4e-2), stop step within 50 checks.

use pilestress::engines::{yade, Engine, PeerOptions};
use pilestress::force::PileField;
use pilestress::integrate::{leapfrog::Leapfrog, Integrator};
use pilestress::io::ResultSet;
use pilestress::model::{ContactLaw, Particles, Walls};
use pilestress::scene::Scene;
use pilestress::solver::{self, RunOptions};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A pinned scene with its tolerances (argued above): relative S and contact force, and
/// the allowed difference of the stop step in checks.
struct Case {
    name: &'static str,
    tol: f64,
    step_checks: u64,
}

/// The pinned scenes, each run with the leapfrog integrator.
const PINNED: [Case; 3] = [
    Case {
        name: "fnet_bumpy30_L1_19_c_p1_15",
        tol: 1e-8,
        step_checks: 1,
    },
    // At g = 0.01 the last stress changes between checks (~1e-9 of the largest stress) are
    // as small as the rounding differences of the two codes, so the stop can move by a few
    // checks (measured: 2 with the 1e-9 residual criterion); the state itself is held to 1e-8.
    Case {
        name: "bumpy60_L1_20_smallg",
        tol: 1e-8,
        step_checks: 5,
    },
    Case {
        name: "fig2b_flat30_L0_22",
        tol: 1e-6,
        step_checks: 50,
    },
];

fn required() -> bool {
    crate::common::required("yade")
}

/// The YADE binary, or None (after a note) when it is absent and not required.
fn yade_binary() -> Option<PathBuf> {
    let found = pilestress::engines::find_binary(None, yade::ENV_VAR, &["yade"]);
    match found {
        Some(p) => Some(p),
        None if required() => panic!("PILESTRESS_REQUIRE_PEERS names yade, but no yade binary was found (set $PILESTRESS_YADE or install yade)"),
        None => {
            println!("yade not found: comparing the native leapfrog with the pinned YADE results only");
            None
        }
    }
}

fn scene(name: &str) -> (Scene, String) {
    let path = format!("{ROOT}/reference/scenes/{name}.toml");
    let sc = Scene::load(
        Path::new(&path),
        &["protocol.integrator=leapfrog".to_string()],
    )
    .unwrap();
    (sc, format!("reference/scenes/{name}.toml"))
}

fn native(sc: &Scene) -> ResultSet {
    solver::run(sc, &RunOptions::default()).unwrap()
}

/// Largest per-particle |ΔS| (V, H, Q) over the largest |S|, and the same for contact
/// normal forces; panics when the contact networks differ.
fn deviation(a: &ResultSet, b: &ResultSet, what: &str) -> (f64, f64) {
    assert_eq!(a.stress.len(), b.stress.len(), "{what}: particle count");
    let mut scale: f64 = 0.0;
    let mut ds: f64 = 0.0;
    for (x, y) in a.stress.iter().zip(&b.stress) {
        for (p, q) in [(x.v, y.v), (x.h, y.h), (x.q, y.q)] {
            scale = scale.max(p.abs());
            ds = ds.max((p - q).abs());
        }
    }
    let key = |c: &pilestress::observe::Contact| pilestress::observe::contact_key(c);
    let ca: HashMap<(i64, i64), f64> = a.contacts.iter().map(|c| (key(c), c.fn_)).collect();
    let cb: HashMap<(i64, i64), f64> = b.contacts.iter().map(|c| (key(c), c.fn_)).collect();
    let mut only: Vec<_> = ca.keys().filter(|k| !cb.contains_key(k)).collect();
    only.extend(cb.keys().filter(|k| !ca.contains_key(k)));
    assert!(
        only.is_empty(),
        "{what}: contact networks differ at {only:?}"
    );
    let fmax = ca.values().fold(0.0f64, |m, v| m.max(v.abs()));
    // Side-wall reactions are forces of order m g: compare them on the same scale.
    let df = ca
        .iter()
        .map(|(k, v)| (v - cb[k]).abs())
        .fold(0.0, f64::max);
    (ds / scale, df / fmax)
}

fn assert_agree(a: &ResultSet, b: &ResultSet, case: &Case, what: &str) {
    let tol = case.tol;
    let (ds, df) = deviation(a, b, what);
    println!(
        "{what}: max |dS|/max|S| = {ds:.3e}, max |dfn|/max fn = {df:.3e}, steps {} vs {}",
        a.summary.steps, b.summary.steps
    );
    assert!(
        ds < tol,
        "{what}: per-particle stress differs by {ds:e} (relative), tolerance {tol:e}"
    );
    assert!(
        df < tol,
        "{what}: contact forces differ by {df:e} (relative), tolerance {tol:e}"
    );
    assert!(
        a.summary.converged && b.summary.converged,
        "{what}: both runs must be static"
    );
    let every = 1000;
    assert!(
        a.summary.steps.abs_diff(b.summary.steps) <= case.step_checks * every,
        "{what}: stopped at {} and {} steps",
        a.summary.steps,
        b.summary.steps
    );
}

#[test]
fn native_leapfrog_matches_pinned_yade_results() {
    for case in &PINNED {
        let name = case.name;
        let (sc, _) = scene(name);
        let pinned = ResultSet::read(&Path::new(ROOT).join("reference/yade").join(name)).unwrap();
        assert_eq!(pinned.summary.engine, "yade");
        assert_eq!(pinned.summary.integrator, "leapfrog");
        let nat = native(&sc);
        assert_agree(
            &nat,
            &pinned,
            case,
            &format!("{name}: native leapfrog vs pinned yade"),
        );
    }
}

/// YADE leaves a folder /tmp/yade-XXXXXX behind after every batch run; the driver removes
/// its own when it exits and names it in out/yade_tmp_dir: that folder must be gone.
fn assert_no_yade_folder_left(named_in: &Path) {
    let text = std::fs::read_to_string(named_in).unwrap();
    let dir = text.trim();
    assert!(dir.starts_with("/tmp/yade-"), "{dir}");
    assert!(
        !Path::new(dir).exists(),
        "YADE's folder {dir} was left behind"
    );
}

#[test]
fn yade_runs_agree_with_native_leapfrog() {
    let Some(bin) = yade_binary() else { return };
    // The two 92-particle scenes (10 s and ~200 s in YADE: the flat floor is a per-step
    // Python force); the 60° pile (~60-240 s in YADE) is covered by its pinned result.
    for case in PINNED.iter().filter(|c| c.name != "bumpy60_L1_20_smallg") {
        let name = case.name;
        let (sc, origin) = scene(name);
        // The work folder is kept, so that out/yade_tmp_dir says which folder YADE made.
        let work = tempfile::tempdir().unwrap();
        let opts = PeerOptions {
            binary: Some(bin.clone()),
            time_limit: Duration::from_secs(900),
            scene_file: origin.clone(),
            work_dir: Some(work.path().to_path_buf()),
            ..PeerOptions::default()
        };
        let y = yade::Yade.run(&sc, &opts).unwrap();
        assert_no_yade_folder_left(&work.path().join("out/yade_tmp_dir"));
        let nat = native(&sc);
        assert_agree(&nat, &y, case, &format!("{name}: native leapfrog vs yade"));
        // YADE's contact forces are the pilestress law at YADE's own overlaps, and its
        // bodyStressTensors() is our contact sum: both to rounding.
        for prefix in [
            "cross-check: YADE contact force",
            "cross-check: YADE bodyStressTensors",
        ] {
            let note = y
                .summary
                .notes
                .iter()
                .find(|n| n.starts_with(prefix))
                .unwrap();
            let v: f64 = note.rsplit("= ").next().unwrap().trim().parse().unwrap();
            assert!(v < 1e-12, "{note}");
        }
    }
}

#[test]
fn yade_polydisperse_growth_agrees_with_native_leapfrog() {
    let Some(bin) = yade_binary() else { return };
    // The growth phase (diameters ramped after the first relaxation) on a 35-particle
    // 30° pile: ~10 s in YADE. Measured: 1.8e-13 (relative S), same stop step.
    let path = format!("{ROOT}/reference/scenes/fdis_bumpy30_L1_97_r_1_30.toml");
    let set: Vec<String> = [
        "protocol.integrator=leapfrog",
        "pile.l0=13",
        "scene.name=fdis_small",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let sc = Scene::load(Path::new(&path), &set).unwrap();
    let opts = PeerOptions {
        binary: Some(bin),
        time_limit: Duration::from_secs(600),
        ..PeerOptions::default()
    };
    let y = yade::Yade.run(&sc, &opts).unwrap();
    assert!(y
        .summary
        .notes
        .iter()
        .any(|n| n.contains("diameters grown")));
    let nat = native(&sc);
    let case = Case {
        name: "fdis_small",
        tol: 1e-8,
        step_checks: 1,
    };
    assert_agree(
        &nat,
        &y,
        &case,
        "polydisperse 30° pile, l0 = 13: native leapfrog vs yade",
    );
}

/// Two mobile discs head-on at 0.1 m/s, 1e-9 m apart, integrated by the native leapfrog
/// with the scene's default law: the restitution coefficient.
fn native_collision_e() -> f64 {
    let m = 1e-5;
    let d = 1.5e-3;
    let law = ContactLaw::linear(6.67e6 * m, 1.67e3 * m, false);
    let v0 = 0.1;
    let mut p = Particles {
        x: vec![0.0, d + 1e-9],
        z: vec![0.0, 0.0],
        vx: vec![0.5 * v0, -0.5 * v0],
        vz: vec![0.0; 2],
        fx: vec![0.0; 2],
        fz: vec![0.0; 2],
        radius: vec![0.5 * d; 2],
        mass: vec![m; 2],
        inv_mx: vec![1.0 / m; 2],
        inv_mz: vec![1.0 / m; 2],
        first_mobile: 0,
    };
    let mut field = PileField::new(law, Walls::default(), 0.2 * d);
    let mut lf = Leapfrog;
    lf.init(&p, 1e-5);
    for _ in 0..400 {
        lf.step(&mut p, &mut field, 1e-5);
    }
    (p.vx[1] - p.vx[0]) / v0
}

/// YADE's value, measured with the script in `collision_script` on Debian's YADE 2023.02a.
const YADE_COLLISION_E: f64 = 0.19619883973485053;

fn collision_script() -> String {
    crate::common::YADE_CLEANUP.to_string()
        + r#"k = 6.67e6 * 1e-5; mu = 1.67e3 * 1e-5; m = 1e-5; d = 1.5e-3; v0 = 0.1
mat = O.materials.append(LudingMat(k1=k, kp=k * (1 + 1e-6), kc=0.0, ks=k, PhiF=1.0, G0=mu, frictionAngle=0.0, density=1.0))
for x, v in ((0.0, 0.5 * v0), (d + 1e-9, -0.5 * v0)):
    b = sphere((x, 0, 0), 0.5 * d, material=mat)
    O.bodies.append(b)
    b.state.mass = m; b.state.blockedDOFs = 'yXYZ'; b.state.vel = (v, 0, 0)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_LudingMat_LudingMat_LudingPhys()], [Law2_ScGeom_LudingPhys_Basic()]),
             NewtonIntegrator(damping=0.0, gravity=(0, 0, 0))]
O.dt = 1e-5
O.run(400, True)
print("E=%r" % ((O.bodies[1].state.vel[0] - O.bodies[0].state.vel[0]) / v0))
"#
}

#[test]
fn collision_restitution_matches_yade() {
    let e = native_collision_e();
    println!("native leapfrog e = {e:.17}, YADE (pinned) e = {YADE_COLLISION_E:.17}");
    // Same map, same law, 400 steps: rounding only.
    assert!(
        (e - YADE_COLLISION_E).abs() < 1e-12,
        "native e = {e}, YADE e = {YADE_COLLISION_E}"
    );
    // The dashpot sees the half-step velocity: e differs from the continuous-time
    // exp(-gamma t_c) = 0.19886 at O(dt).
    assert!((e - 0.19886).abs() < 0.01);
    let Some(bin) = yade_binary() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("col.py"), collision_script()).unwrap();
    let out = Command::new(&bin)
        .args(["-n", "-x", "col.py"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ey: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("E="))
        .expect("E= line")
        .trim()
        .parse()
        .unwrap();
    println!("YADE e = {ey:.17}");
    assert!((ey - YADE_COLLISION_E).abs() < 1e-12, "YADE e = {ey}");
    assert!((e - ey).abs() < 1e-12);
}
