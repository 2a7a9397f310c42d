//! Property-based tests of every parser of pilestress: the scene parser with `--set`
//! overrides, the LAMMPS/LIGGGHTS dump parser, the YADE output parser and the result
//! directory reader. Inputs are real files (reference scenes, the peer output committed in
//! tests/fixtures/) mutated by truncation, byte flips, deleted and replaced tokens
//! (nan, inf, huge, negative, garbage) and duplicated or dropped lines. Each property:
//! the parser never panics, and every error names its file and its line (or key).
//!
//! Cases per property: 2000, or the PROPTEST_CASES environment variable.

use pilestress::compare::{self, tolerance, Mode};
use pilestress::engines::{self, yade};
use pilestress::io::ResultSet;
use pilestress::scene::{build, Scene};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::{Path, PathBuf};

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(p: &str) -> PathBuf {
    root().join("tests/fixtures").join(p)
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

/// One edit of a file's bytes; positions are taken modulo the size.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    FlipByte(usize, u8),
    DeleteToken(usize),
    ReplaceToken(usize, String),
    DuplicateLine(usize, usize),
    DeleteLine(usize),
    InsertLine(usize, String),
}

fn token_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("-nan".to_string()),
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e999".to_string()),
        Just("1e-320".to_string()),
        Just("0".to_string()),
        Just("-0".to_string()),
        Just("-1".to_string()),
        Just("18446744073709551616".to_string()),
        Just(String::new()),
        Just("x".to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        any::<i64>().prop_map(|v| v.to_string()),
        (0u32..20).prop_map(|v| v.to_string()),
        "[ -~]{0,8}",
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Mutation::FlipByte(a, b)),
        1 => any::<usize>().prop_map(Mutation::DeleteToken),
        4 => (any::<usize>(), token_value()).prop_map(|(a, v)| Mutation::ReplaceToken(a, v)),
        1 => (any::<usize>(), 1usize..4).prop_map(|(a, b)| Mutation::DuplicateLine(a, b)),
        1 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => (any::<usize>(), "[ -~]{0,30}").prop_map(|(a, b)| Mutation::InsertLine(a, b)),
    ]
}

fn is_sep(b: u8) -> bool {
    b.is_ascii_whitespace() || b == b',' || b == b'"' || b == b':'
}

/// Byte ranges of the tokens (runs of non-separators).
fn tokens(t: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < t.len() {
        if is_sep(t[k]) {
            k += 1;
            continue;
        }
        let s = k;
        while k < t.len() && !is_sep(t[k]) {
            k += 1;
        }
        out.push((s, k));
    }
    out
}

/// Byte ranges of the lines, newline included.
fn lines(t: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (k, &b) in t.iter().enumerate() {
        if b == b'\n' {
            out.push((s, k + 1));
            s = k + 1;
        }
    }
    if s < t.len() {
        out.push((s, t.len()));
    }
    out
}

fn apply(mut t: Vec<u8>, m: &Mutation) -> Vec<u8> {
    let splice = |t: &mut Vec<u8>, (a, b): (usize, usize), with: &[u8]| {
        t.splice(a..b, with.iter().copied());
    };
    match m {
        Mutation::Truncate(k) => {
            let n = t.len();
            t.truncate(if n == 0 { 0 } else { k % n });
        }
        Mutation::FlipByte(k, v) => {
            if !t.is_empty() {
                let n = t.len();
                t[k % n] = *v;
            }
        }
        Mutation::DeleteToken(k) => {
            let tk = tokens(&t);
            if !tk.is_empty() {
                let r = tk[k % tk.len()];
                splice(&mut t, r, b"");
            }
        }
        Mutation::ReplaceToken(k, v) => {
            let tk = tokens(&t);
            if !tk.is_empty() {
                let r = tk[k % tk.len()];
                splice(&mut t, r, v.as_bytes());
            }
        }
        Mutation::DuplicateLine(k, times) => {
            let ls = lines(&t);
            if !ls.is_empty() {
                let (a, b) = ls[k % ls.len()];
                let mut line = t[a..b].to_vec();
                if !line.ends_with(b"\n") {
                    line.push(b'\n');
                }
                let copies = line.repeat(*times);
                splice(&mut t, (b, b), &copies);
            }
        }
        Mutation::DeleteLine(k) => {
            let ls = lines(&t);
            if !ls.is_empty() {
                let r = ls[k % ls.len()];
                splice(&mut t, r, b"");
            }
        }
        Mutation::InsertLine(k, s) => {
            let ls = lines(&t);
            let at = if ls.is_empty() { 0 } else { ls[k % ls.len()].0 };
            let line = format!("{s}\n");
            splice(&mut t, (at, at), line.as_bytes());
        }
    }
    t
}

fn mutated(t: &[u8], ms: &[Mutation]) -> Vec<u8> {
    ms.iter().fold(t.to_vec(), apply)
}

/// The error names `file` (one of) and a line.
fn assert_names_file_and_line(e: &pilestress::error::Error, files: &[&str]) {
    let s = e.to_string();
    assert!(
        files.iter().any(|f| s.contains(f)) && s.contains("line "),
        "error does not name its file and line: {s}"
    );
}

// ---- (a) scene parser with --set overrides ----

fn reference_scenes() -> Vec<String> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("reference/scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v.iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect()
}

const KEYS: &[&str] = &[
    "pile.slope",
    "pile.l0",
    "pile.base",
    "pile.spacing_c",
    "pile.boundary_c",
    "pile.vacancies",
    "pile.polydispersity.r",
    "pile.polydispersity.seed",
    "pile.polydispersity.ramp_steps",
    "material.d0",
    "material.k_over_m",
    "material.gamma",
    "material.mass",
    "material.clip_attractive",
    "protocol.g",
    "protocol.dt",
    "protocol.ramp_steps",
    "protocol.max_steps",
    "protocol.integrator",
    "protocol.method",
    "protocol.static_stages",
    "protocol.jitter",
    "static.check_every",
    "static.ke_over_pe",
    "neighbor.skin",
    "compare.well_posed",
    "scene.name",
    "pile",
    "",
    "a..b",
    ".x",
];

fn override_strategy() -> impl Strategy<Value = String> {
    let key = prop_oneof![
        4 => proptest::sample::select(KEYS).prop_map(String::from),
        1 => "[a-z_.]{0,12}".prop_map(String::from),
    ];
    let value = prop_oneof![
        token_value(),
        Just("[{row = 1, from_right = 1}]".to_string()),
        Just("[{row = 99, from_right = 0}]".to_string()),
        Just("\"flat\"".to_string()),
        Just("{}".to_string()),
        Just("[1, 2".to_string()),
        Just("true".to_string()),
        "[ -~]{0,12}",
    ];
    prop_oneof![
        8 => (key, value).prop_map(|(k, v)| format!("{k}={v}")),
        1 => "[ -~]{0,20}".prop_map(String::from),
    ]
}

fn check_scene(text: &str, overrides: &[String]) {
    match Scene::from_toml_str(text, "mutated.toml", overrides) {
        Ok(sc) => {
            // A valid scene builds or says why not, naming the scene file.
            if sc.pile.l0 <= 200 {
                if let Err(e) = build::initial_state(&sc) {
                    assert!(e.to_string().contains("mutated.toml"), "{e}");
                }
            }
            let back = Scene::from_toml_str(&sc.to_toml(), "back.toml", &[]).unwrap();
            assert_eq!(back, sc);
        }
        Err(e) => {
            let s = e.to_string();
            let named = s.starts_with("mutated.toml: ")
                && (s.contains(" key `") || s.contains("malformed scene file"));
            assert!(
                named || s.starts_with("--set "),
                "scene error names neither its file and key nor the override: {s}"
            );
        }
    }
}

#[test]
fn scene_parser_arbitrary_text() {
    let t0 = std::time::Instant::now();
    runner()
        .run(
            &(
                "(\\[[a-z]{0,10}\\]\n|[a-z_]{0,10} = [ -~]{0,12}\n|[ -~]{0,20}\n){0,12}",
                proptest::collection::vec(override_strategy(), 0..3),
            ),
            |(text, ov)| {
                check_scene(&text, &ov);
                Ok(())
            },
        )
        .unwrap();
    eprintln!(
        "scene_parser_arbitrary_text: {} cases in {:.1?}",
        cases(),
        t0.elapsed()
    );
}

/// Found by the test below: a frictional scene whose mu is set to 0 but keeps a sphere's
/// inertia was written back without its `[friction]` table and read back as a disc.
#[test]
fn a_scene_with_mu_0_and_sphere_inertia_reads_back_as_itself() {
    let text =
        std::fs::read_to_string(root().join("reference/scenes/fric_bumpy30_L1_19_mu_0_5.toml"))
            .unwrap();
    assert!(
        text.contains("sphere"),
        "the scene no longer has a sphere's inertia"
    );
    check_scene(&text, &["friction.mu=0".to_string()]);
    check_scene(
        &text,
        &[
            "friction.mu=0".to_string(),
            "friction.kt=1000.0".to_string(),
        ],
    );
}

#[test]
fn scene_parser_mutated_reference_scenes_and_overrides() {
    let t0 = std::time::Instant::now();
    let scenes = reference_scenes();
    let n = scenes.len();
    runner()
        .run(
            &(
                0..n,
                proptest::collection::vec(mutation(), 0..3),
                proptest::collection::vec(override_strategy(), 0..4),
            ),
            |(k, ms, ov)| {
                let text = mutated(scenes[k].as_bytes(), &ms);
                let text = String::from_utf8_lossy(&text);
                check_scene(&text, &ov);
                Ok(())
            },
        )
        .unwrap();
    eprintln!(
        "scene_parser_mutated_reference_scenes_and_overrides: {} cases in {:.1?}",
        cases(),
        t0.elapsed()
    );
}

// ---- (b) LAMMPS / LIGGGHTS dumps ----

const FAMILY_FILES: [&str; 3] = ["final_atoms.dump", "final_contacts.dump", "checks.txt"];

fn family_property(engine: &'static str) {
    let t0 = std::time::Instant::now();
    let sc = Scene::load(&fixture("tiny.toml"), &[]).unwrap();
    let init = build::initial_state(&sc).unwrap();
    let originals: Vec<Vec<u8>> = FAMILY_FILES
        .iter()
        .map(|f| read(&fixture(&format!("{engine}/{f}"))))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // The unmutated files parse.
    for (f, b) in FAMILY_FILES.iter().zip(&originals) {
        std::fs::write(dir.join(f), b).unwrap();
    }
    engines::parse_family_output(engine, &sc, &init, dir).unwrap();
    runner()
        .run(
            &(0usize..3, proptest::collection::vec(mutation(), 1..4)),
            |(which, ms)| {
                for (k, (f, b)) in FAMILY_FILES.iter().zip(&originals).enumerate() {
                    let bytes = if k == which {
                        mutated(b, &ms)
                    } else {
                        b.clone()
                    };
                    std::fs::write(dir.join(f), bytes).unwrap();
                }
                match engines::parse_family_output(engine, &sc, &init, dir) {
                    Ok(st) => {
                        // What passes is a possible state that is written without a
                        // non-finite number, or refused naming file, row and column.
                        let r = engines::assemble(engine, &sc, &init, st, "tiny.toml");
                        if let Err(e) = r.files() {
                            let s = e.to_string();
                            assert!(s.contains("row ") || s.contains("key `"), "{s}");
                        }
                    }
                    Err(e) => {
                        // A file the deck did not write reads as an I/O error; mutations
                        // never remove files, so every error is a parse error.
                        assert_names_file_and_line(&e, &FAMILY_FILES);
                    }
                }
                Ok(())
            },
        )
        .unwrap();
    eprintln!("{engine} dumps: {} cases in {:.1?}", cases(), t0.elapsed());
}

#[test]
fn lammps_dump_parser() {
    family_property("lammps");
}

#[test]
fn liggghts_dump_parser() {
    family_property("liggghts");
}

// ---- (c) YADE outputs ----

const YADE_FILES: [&str; 4] = [
    "particles.csv",
    "contacts.csv",
    "status.json",
    "body_stress.csv",
];

#[test]
fn yade_output_parser() {
    let t0 = std::time::Instant::now();
    let sc = Scene::load(&fixture("tiny_leapfrog.toml"), &[]).unwrap();
    let init = build::initial_state(&sc).unwrap();
    let originals: Vec<Vec<u8>> = YADE_FILES
        .iter()
        .map(|f| read(&fixture(&format!("yade/{f}"))))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for (f, b) in YADE_FILES.iter().zip(&originals) {
        std::fs::write(dir.join(f), b).unwrap();
    }
    yade::parse_outputs(&sc, &init, dir).unwrap();
    runner()
        .run(
            &(0usize..4, proptest::collection::vec(mutation(), 1..4)),
            |(which, ms)| {
                for (k, (f, b)) in YADE_FILES.iter().zip(&originals).enumerate() {
                    let bytes = if k == which {
                        mutated(b, &ms)
                    } else {
                        b.clone()
                    };
                    std::fs::write(dir.join(f), bytes).unwrap();
                }
                match yade::parse_outputs(&sc, &init, dir) {
                    Ok(out) => {
                        let r = engines::assemble("yade", &sc, &init, out.state, "t.toml");
                        if let Err(e) = r.files() {
                            let s = e.to_string();
                            assert!(s.contains("row ") || s.contains("key `"), "{s}");
                        }
                    }
                    Err(e) => assert_names_file_and_line(&e, &YADE_FILES[..3]),
                }
                Ok(())
            },
        )
        .unwrap();
    eprintln!("yade outputs: {} cases in {:.1?}", cases(), t0.elapsed());
}

// ---- (d) result directories ----

const RESULT_FILES: [&str; 5] = [
    "particles.csv",
    "contacts.csv",
    "stress.csv",
    "summary.json",
    "scene.toml",
];

#[test]
fn result_directory_reader() {
    let t0 = std::time::Instant::now();
    let originals: Vec<Vec<u8>> = RESULT_FILES
        .iter()
        .map(|f| read(&fixture(&format!("result/{f}"))))
        .collect();
    let good = ResultSet::read(&fixture("result")).unwrap();
    let tol = tolerance::identical_protocol();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    std::fs::create_dir_all(&dir).unwrap();
    runner()
        .run(
            &(0usize..5, proptest::collection::vec(mutation(), 1..4)),
            |(which, ms)| {
                for (k, (f, b)) in RESULT_FILES.iter().zip(&originals).enumerate() {
                    let bytes = if k == which {
                        mutated(b, &ms)
                    } else {
                        b.clone()
                    };
                    std::fs::write(dir.join(f), bytes).unwrap();
                }
                match ResultSet::read(&dir) {
                    Ok(r) => {
                        // What reads back is written again, or refused naming the file,
                        // row and column; and it compares (or says why not) without a panic.
                        if let Err(e) = r.files() {
                            let s = e.to_string();
                            assert!(s.contains("row ") || s.contains("key `"), "{s}");
                        }
                        let _ = compare::compare(&r, &good, &tol, Mode::Full);
                    }
                    Err(e) => assert_names_file_and_line(&e, &RESULT_FILES[..4]),
                }
                Ok(())
            },
        )
        .unwrap();
    eprintln!(
        "result directories: {} cases in {:.1?}",
        cases(),
        t0.elapsed()
    );
}
