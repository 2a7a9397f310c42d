//! Helpers of the LAMMPS-family peer tests (tests/it/lammps*.rs, tests/it/liggghts*.rs): the two
//! peers are checked the same way, so the checks are written once, named by engine.

use super::{
    assert_invariants, contact_deviation, native, native_at_step, row_mean_deviation,
    stress_deviation,
};
use pilestress::engines::{find_binary, Engine, PeerOptions};
use pilestress::io::ResultSet;
use pilestress::scene::Scene;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// A scene compared per particle at the same step, and its tolerances (stress, contact
/// force), relative to the largest stress component / contact force.
pub struct Case {
    pub name: &'static str,
    pub stress_tol: f64,
    pub force_tol: f64,
}

pub fn scene_file(name: &str) -> String {
    format!("reference/scenes/{name}.toml")
}

/// The peer binary, or None (with a message) when it is absent and not required by
/// `PILESTRESS_REQUIRE_PEERS`.
pub fn peer_binary(engine: &str, title: &str, env_var: &str, program: &str) -> Option<PathBuf> {
    let required = super::required(engine);
    match find_binary(None, env_var, &[program]) {
        Some(b) if b.is_file() => Some(b),
        _ => {
            assert!(
                !required,
                "PILESTRESS_REQUIRE_PEERS names {engine} but no {program} was found (PATH or ${env_var})"
            );
            println!("{program} not found: skipping the live {title} comparison (set PILESTRESS_REQUIRE_PEERS={engine} to make this a failure)");
            None
        }
    }
}

/// Run a reference scene in the peer.
pub fn run_peer(engine: &dyn Engine, title: &str, bin: &Path, name: &str) -> ResultSet {
    let f = scene_file(name);
    let sc = Scene::load(Path::new(&f), &[]).expect("scene");
    let opts = PeerOptions {
        binary: Some(bin.to_path_buf()),
        scene_file: f.clone(),
        ..PeerOptions::default()
    };
    engine
        .run(&sc, &opts)
        .unwrap_or_else(|e| panic!("{title} run: {e}"))
}

/// Per-particle and per-contact agreement of a peer result with native at the same step.
pub fn check_same_step(case: &Case, peer: &ResultSet, engine: &str, title: &str, what: &str) {
    assert!(peer.summary.converged, "{what}: {title} did not converge");
    assert_eq!(peer.summary.engine, engine);
    let nat = native_at_step(&scene_file(case.name), peer.summary.steps);
    let (ds, at) = stress_deviation(&nat, peer);
    let (only_n, only_l, df) = contact_deviation(&nat, peer);
    println!(
        "{what} {}: step {}: stress {ds:.3e} (particle {at}), contact force {df:.3e}, network only native {only_n}, only {title} {only_l}",
        case.name, peer.summary.steps
    );
    assert!(ds < case.stress_tol, "{what} {}: per-particle stress differs by {ds:.3e} of the largest component at particle {at} (tolerance {:.1e})", case.name, case.stress_tol);
    assert_eq!(
        (only_n, only_l),
        (0, 0),
        "{what} {}: contact networks differ",
        case.name
    );
    assert!(
        df < case.force_tol,
        "{what} {}: contact forces differ by {df:.3e} (tolerance {:.1e})",
        case.name,
        case.force_tol
    );
    assert_invariants(peer, what);
}

/// Live runs of every case: agreement at the same step, and within `own_stop_tol` with
/// each engine's own stopping rule.
pub fn live_cases_agree(
    engine: &dyn Engine,
    title: &str,
    bin: &Path,
    cases: &[Case],
    own_stop_tol: f64,
) {
    for case in cases {
        let l = run_peer(engine, title, bin, case.name);
        check_same_step(case, &l, engine.name(), title, "live");
        // With each engine's own stopping rule.
        let nat = native(&scene_file(case.name));
        assert!(nat.summary.converged);
        let (ds, at) = stress_deviation(&nat, &l);
        println!(
            "live {}: own stopping rules (steps native {}, {title} {}): stress {ds:.3e}",
            case.name, nat.summary.steps, l.summary.steps
        );
        assert!(
            ds < own_stop_tol,
            "{}: own-stop stress difference {ds:.3e} at particle {at}",
            case.name
        );
    }
}

/// A buckled pile (pattern not unique): invariants of both results and row means within
/// `tol` of native. `what` says which result `peer` is ("live LAMMPS").
pub fn buckled_agrees(peer: &ResultSet, name: &str, what: &str, tol: f64) {
    assert_invariants(peer, what);
    let nat = native(&scene_file(name));
    assert_invariants(&nat, "native");
    let dv = row_mean_deviation(&nat, peer);
    println!("{what} {name}: row-mean V differs by at most {dv:.3e}");
    assert!(dv < tol, "row means differ by {dv:.3e}");
}

/// A pinned peer result (`reference/<engine>/<scene>/`), checked to belong to the current
/// version of the scene.
pub fn pinned(engine: &str, name: &str) -> ResultSet {
    let dir = format!("reference/{engine}/{name}");
    let r = ResultSet::read(Path::new(&dir)).expect("pinned result");
    assert_eq!(r.summary.engine, engine);
    let sc = Scene::load(Path::new(&scene_file(name)), &[]).expect("scene");
    // Compared as parsed scenes (defaults filled in), so that a key added later with a
    // default that does not change the run does not invalidate the pins.
    let pinned_scene = Scene::from_toml_str(&r.scene_toml, &dir, &[]).expect("pinned scene.toml");
    assert_eq!(
        pinned_scene,
        sc,
        "{dir} was pinned for another version of the scene: re-pin with `pilestress pin {engine} {} --out reference/{engine}`",
        scene_file(name)
    );
    r
}

/// The committed decks in `dir` (but its subfolder `skip`, another peer's decks) are what
/// `pilestress export <engine> --all reference/scenes --out <dir>` writes today.
pub fn committed_decks_are_current(engine: &dyn Engine, dir: &str, skip: Option<&str>) {
    let tmp = tempfile::tempdir().unwrap();
    let (done, _) = pilestress::cli::export_all(
        engine,
        Path::new("reference/scenes"),
        tmp.path(),
        &[],
        false,
    )
    .expect("export");
    assert!(!done.is_empty());
    let stale = || {
        format!(
            "{dir}/ is stale: regenerate with `pilestress export {} --all reference/scenes --out {dir}`",
            engine.name()
        )
    };
    let mut committed: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{dir}/: {e}"))
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| Some(n.as_str()) != skip)
        .collect();
    committed.sort();
    let mut fresh = done.clone();
    fresh.sort();
    assert_eq!(committed, fresh, "{}", stale());
    for name in &done {
        for f in ["in.pile", "data.pile"] {
            let a = std::fs::read(tmp.path().join(name).join(f)).unwrap();
            let b = std::fs::read(Path::new(dir).join(name).join(f)).unwrap_or_default();
            assert!(a == b, "{name}/{f}: {}", stale());
        }
    }
}

// ---- fake peers for the robustness tests (no peer binary needed) ----

/// The tiny scene every robustness test runs.
pub const TINY_SCENE: &str = r#"
[scene]
name = "tiny"
[pile]
slope = 60
l0 = 3
base = "bumpy"
[protocol]
ramp_steps = 10
max_steps = 100
[static]
check_every = 50
"#;

/// Columns of the final atoms dump of both peers' decks.
pub const ATOMS_HEADER: &str = "id type x y vx vy fx fy radius mass c_S[1] c_S[2] c_S[4]";

/// A fake peer `dir/name`: `banner` (a shell command list) answers `-h`; otherwise it runs
/// `body` in the work folder.
pub fn fake_peer(dir: &Path, name: &str, banner: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{banner}\n{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// An atoms dump of the tiny pile (6 atoms) with a header and rows as given.
pub fn atoms_dump(header: &str, rows: &[String], declared: usize) -> String {
    let mut s = format!(
        "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n{declared}\nITEM: BOX BOUNDS ff ff pp\n0 1\n0 1\n-1 1\nITEM: ATOMS {header}\n"
    );
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

/// Rows of the tiny pile's atoms dump (`nan`: atom 4's x is NaN).
pub fn atom_rows(nan: bool) -> Vec<String> {
    (1..=6)
        .map(|i| {
            let x = if nan && i == 4 {
                "nan".to_string()
            } else {
                format!("{}", i as f64 * 1e-3)
            };
            format!("{i} 1 {x} 0.00075 0 0 0 0 0.00075 1e-05 0 0 0")
        })
        .collect()
}

/// Body of a fake peer that runs `log_line` (which writes "wrote its dumps" to its log),
/// writes the given atoms dump, an empty contacts dump with columns `contacts_header` and
/// one check, then exits 0.
pub fn writes_dumps(log_line: &str, atoms: &str, contacts_header: &str) -> String {
    format!(
        "{log_line}\ncat > final_atoms.dump <<'EOF'\n{atoms}EOF\nprintf 'ITEM: TIMESTEP\\n100\\nITEM: NUMBER OF ENTRIES\\n0\\nITEM: BOX BOUNDS ff ff pp\\n0 1\\n0 1\\n-1 1\\nITEM: ENTRIES {contacts_header}\\n' > final_contacts.dump\necho '100 1e-20 1e-10 1e-12' > checks.txt\nexit 0"
    )
}

pub struct Outcome {
    pub code: i32,
    pub stderr: String,
    pub out_exists: bool,
    pub seconds: f64,
}

/// `pilestress peer <engine> tiny.toml --out result <bin_flag> <bin> <extra>` in `tmp`.
pub fn run_cli_peer(
    tmp: &Path,
    engine: &str,
    bin_flag: &str,
    bin: &Path,
    extra: &[&str],
) -> Outcome {
    let scene = tmp.join("tiny.toml");
    std::fs::write(&scene, TINY_SCENE).unwrap();
    let out = tmp.join("result");
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_pilestress"))
        .args(["peer", engine])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .arg(bin_flag)
        .arg(bin)
        .args(extra)
        .output()
        .unwrap();
    Outcome {
        code: o.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        out_exists: out.exists(),
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// A failure of `engine` that says `needle`, without a panic and without a result directory.
pub fn assert_clean_failure(o: &Outcome, engine: &str, needle: &str) {
    assert_eq!(o.code, 1, "exit status: {}", o.stderr);
    assert!(
        o.stderr.contains(&format!("engine {engine}")),
        "{}",
        o.stderr
    );
    assert!(
        o.stderr.contains(needle),
        "expected {needle:?} in:\n{}",
        o.stderr
    );
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert!(
        !o.out_exists,
        "a failed run must not leave a result directory"
    );
}
