//! Impossible or non-finite data never passes, no result file holds a non-finite number,
//! pilestress reads what it writes, and `compare` refuses results of different piles.
//! Inputs are real peer output (tests/fixtures/, see its README) mutated one way each;
//! every case here was accepted by pilestress before these checks existed.

use pilestress::compare::{self, tolerance, Mode};
use pilestress::engines::dump::{self, DumpKind};
use pilestress::engines::{lammps, liggghts, yade, Engine, PeerOptions};
use pilestress::error::Error;
use pilestress::io::ResultSet;
use pilestress::scene::{build, Scene};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn fixture(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(p)
}

fn read(p: &str) -> String {
    std::fs::read_to_string(fixture(p)).unwrap()
}

fn tiny(leapfrog: bool) -> Scene {
    let f = if leapfrog {
        "tiny_leapfrog.toml"
    } else {
        "tiny.toml"
    };
    Scene::load(&fixture(f), &[]).unwrap()
}

/// Replace the `col`-th token (from 0) of line `line` (from 1) of `text`.
fn set_token(text: &str, line: usize, col: usize, value: &str) -> String {
    let mut out: Vec<String> = text.lines().map(String::from).collect();
    let mut toks: Vec<String> = out[line - 1].split_whitespace().map(String::from).collect();
    toks[col] = value.into();
    out[line - 1] = toks.join(" ");
    out.join("\n") + "\n"
}

/// Index of a column of the ATOMS fixture dump.
fn atoms_column(name: &str) -> usize {
    let t = read("lammps/final_atoms.dump");
    let header = t.lines().nth(8).unwrap();
    header
        .split_whitespace()
        .skip(2)
        .position(|c| c == name)
        .unwrap()
}

fn atom_arrays_of(text: &str) -> Result<dump::AtomArrays, Error> {
    let frames = dump::parse_frames(text, Path::new("final_atoms.dump"), DumpKind::Atoms)?;
    dump::atom_arrays(frames.last().unwrap(), 10)
}

fn assert_names_line(e: &dyn std::fmt::Display, file: &str, line: usize, needle: &str) {
    let s = e.to_string();
    assert!(
        s.contains(file) && s.contains(&format!("line {line}")) && s.contains(needle),
        "expected {file}, line {line} and {needle:?} in: {s}"
    );
}

// ---- 1. impossible data in the LAMMPS-family dumps ----

#[test]
fn the_real_dumps_parse() {
    atom_arrays_of(&read("lammps/final_atoms.dump")).unwrap();
    atom_arrays_of(&read("liggghts/final_atoms.dump")).unwrap();
}

#[test]
fn zero_or_negative_mass_or_radius_is_refused() {
    let t = read("lammps/final_atoms.dump");
    // Line 10 is the first atom row.
    for (col, v, what) in [
        ("mass", "0", "mass"),
        ("mass", "-1e-05", "mass"),
        ("radius", "0", "radius"),
        ("radius", "-0.00075", "radius"),
    ] {
        let e = atom_arrays_of(&set_token(&t, 11, atoms_column(col), v)).unwrap_err();
        assert_names_line(&e, "final_atoms.dump", 11, what);
    }
}

#[test]
fn coincident_particles_are_refused() {
    let t = read("lammps/final_atoms.dump");
    let (cx, cy) = (atoms_column("x"), atoms_column("y"));
    let row2: Vec<&str> = t.lines().nth(10).unwrap().split_whitespace().collect();
    // Atom of line 12 moved onto the atom of line 11 (1e-6 d0 away).
    let moved = set_token(&t, 12, cx, row2[cx]);
    let moved = set_token(
        &moved,
        12,
        cy,
        &format!("{:e}", row2[cy].parse::<f64>().unwrap() + 1.5e-9),
    );
    let e = atom_arrays_of(&moved).unwrap_err();
    assert!(e.to_string().contains("coincident"), "{e}");
    assert!(e.to_string().contains("line 1"), "{e}");
}

#[test]
fn nan_or_inf_anywhere_in_a_dump_is_refused() {
    let t = read("lammps/final_atoms.dump");
    // A box bound (line 6).
    let e = atom_arrays_of(&set_token(&t, 6, 1, "inf")).unwrap_err();
    assert_names_line(&e, "final_atoms.dump", 6, "finite");
    let e = atom_arrays_of(&set_token(&t, 7, 0, "nan")).unwrap_err();
    assert_names_line(&e, "final_atoms.dump", 7, "finite");
}

/// A fake peer binary that copies `files` (name, contents) into its work folder and writes
/// `log` to `log_file`, then exits 0.
fn fake_family_peer(
    dir: &Path,
    banner: &str,
    files: &[(&str, String)],
    log_file: &str,
    log: &str,
) -> PathBuf {
    let mut body = format!("#!/bin/sh\nif [ \"$1\" = \"-h\" ] || [ \"$1\" = \"-help\" ]; then echo '{banner}'; exit 0; fi\n");
    for (name, text) in files {
        let p = dir.join(format!("src-{name}"));
        std::fs::write(&p, text).unwrap();
        body.push_str(&format!("cp '{}' '{name}'\n", p.display()));
    }
    let lp = dir.join("src-log");
    std::fs::write(&lp, log).unwrap();
    body.push_str(&format!("cp '{}' '{log_file}'\nexit 0\n", lp.display()));
    let bin = dir.join("fake-peer");
    std::fs::write(&bin, body).unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

fn opts(bin: PathBuf) -> PeerOptions {
    PeerOptions {
        binary: Some(bin),
        time_limit: Duration::from_secs(60),
        ..PeerOptions::default()
    }
}

fn run_lammps(contacts: String, log: &str) -> Result<ResultSet, Error> {
    let t = tempfile::tempdir().unwrap();
    let bin = fake_family_peer(
        t.path(),
        "Large-scale Atomic/Molecular Massively Parallel Simulator - fake",
        &[
            ("final_atoms.dump", read("lammps/final_atoms.dump")),
            ("final_contacts.dump", contacts),
            ("checks.txt", read("lammps/checks.txt")),
        ],
        lammps::LOG,
        log,
    );
    lammps::Lammps.run(&tiny(false), &opts(bin))
}

fn run_liggghts(contacts: String, log: &str) -> Result<ResultSet, Error> {
    let t = tempfile::tempdir().unwrap();
    let bin = fake_family_peer(
        t.path(),
        "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, fake)",
        &[
            ("final_atoms.dump", read("liggghts/final_atoms.dump")),
            ("final_contacts.dump", contacts),
            ("checks.txt", read("liggghts/checks.txt")),
        ],
        "screen.txt",
        log,
    );
    liggghts::Liggghts.run(&tiny(false), &opts(bin))
}

#[test]
fn the_fake_peers_replaying_real_dumps_pass() {
    run_lammps(read("lammps/final_contacts.dump"), "LAMMPS (fake)\n").unwrap();
    run_liggghts(read("liggghts/final_contacts.dump"), "LIGGGHTS (fake)\n").unwrap();
}

/// The contact dump with its row at `line` appended again, optionally changed.
fn duplicated(text: &str, line: usize, change: impl Fn(&str) -> String) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let count: usize = lines[3].trim().parse().unwrap();
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[3] = (count + 1).to_string();
    out.push(change(lines[line - 1]));
    out.join("\n") + "\n"
}

#[test]
fn duplicate_contacts_are_refused() {
    let c = read("lammps/final_contacts.dump");
    // The same pair twice with equal forces, then swapped ids with another force.
    let e = run_lammps(duplicated(&c, 10, |l| l.to_string()), "ok\n").unwrap_err();
    assert!(e.to_string().contains("listed twice"), "{e}");
    assert!(
        e.to_string().contains("final_contacts.dump: line 22"),
        "{e}"
    );
    let swapped = duplicated(&c, 10, |l| {
        let mut t: Vec<String> = l.split_whitespace().map(String::from).collect();
        t.swap(0, 1);
        t[3] = "1e-3".into();
        t.join(" ")
    });
    let e = run_lammps(swapped, "ok\n").unwrap_err();
    assert!(e.to_string().contains("listed twice"), "{e}");
    let g = read("liggghts/final_contacts.dump");
    let e = run_liggghts(duplicated(&g, 10, |l| l.to_string()), "ok\n").unwrap_err();
    assert!(e.to_string().contains("listed twice"), "{e}");
}

#[test]
fn a_contact_dump_of_another_step_is_refused() {
    let c = read("lammps/final_contacts.dump").replacen("15000", "14000", 1);
    let e = run_lammps(c, "ok\n").unwrap_err();
    assert!(e.to_string().contains("final_contacts.dump: line 2"), "{e}");
    assert!(e.to_string().contains("step 14000"), "{e}");
}

#[test]
fn an_error_in_the_log_with_exit_0_is_refused() {
    let log = "LAMMPS (fake)\nERROR: Lost atoms: original 10 current 9 (src/thermo.cpp:481)\n";
    let e = run_lammps(read("lammps/final_contacts.dump"), log).unwrap_err();
    assert!(e.to_string().contains("Lost atoms"), "{e}");
    assert!(e.to_string().contains("line 2"), "{e}");
    let e = run_liggghts(read("liggghts/final_contacts.dump"), log).unwrap_err();
    assert!(e.to_string().contains("Lost atoms"), "{e}");
}

// ---- 1. impossible data in YADE's output ----

fn yade_dir(change: &str, f: impl Fn(&str) -> String) -> tempfile::TempDir {
    let t = tempfile::tempdir().unwrap();
    for name in [
        "particles.csv",
        "contacts.csv",
        "status.json",
        "body_stress.csv",
    ] {
        let text = read(&format!("yade/{name}"));
        let text = if name == change { f(&text) } else { text };
        std::fs::write(t.path().join(name), text).unwrap();
    }
    t
}

/// The YADE output parser's verdict, its error as text.
fn parse_yade(dir: &Path) -> Result<(), String> {
    let sc = tiny(true);
    let init = build::initial_state(&sc).unwrap();
    yade::parse_outputs(&sc, &init, dir)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// Replace field `col` of CSV line `line` (from 1).
fn set_field(text: &str, line: usize, col: usize, v: &str) -> String {
    let mut out: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = out[line - 1].split(',').map(String::from).collect();
    f[col] = v.into();
    out[line - 1] = f.join(",");
    out.join("\n") + "\n"
}

#[test]
fn yade_impossible_outputs_are_refused() {
    assert!(parse_yade(yade_dir("", |t| t.into()).path()).is_ok());
    // particles.csv: id,x,y,z,vx,vy,vz,mass,d
    for (col, v, needle) in [(7, "0", "mass"), (7, "-1", "mass"), (8, "0", "radius")] {
        let d = yade_dir("particles.csv", |t| set_field(t, 3, col, v));
        let e = parse_yade(d.path()).unwrap_err();
        assert_names_line(&e, "particles.csv", 3, needle);
    }
    let d = yade_dir("particles.csv", |t| {
        let l2: Vec<String> = t
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        let moved = set_field(t, 3, 1, &l2[1]);
        set_field(&moved, 3, 3, &l2[3])
    });
    let e = parse_yade(d.path()).unwrap_err();
    assert!(e.to_string().contains("coincident"), "{e}");
    // The same contact twice, reversed, with another force.
    let d = yade_dir("contacts.csv", |t| {
        let l: Vec<String> = t
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        let mut r = l.clone();
        r.swap(0, 1);
        r[6] = "1e-3".into();
        format!("{t}{}\n", r.join(","))
    });
    let e = parse_yade(d.path()).unwrap_err();
    assert!(e.to_string().contains("listed twice"), "{e}");
    // NaN in status.json.
    let d = yade_dir("status.json", |t| t.replacen("\"1e-14\"", "\"nan\"", 1));
    let e = parse_yade(d.path()).unwrap_err();
    assert!(e.to_string().contains("status.json: line"), "{e}");
}

#[test]
fn yade_error_in_the_log_with_exit_0_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let mut body = String::from("#!/bin/sh\nif [ \"$1\" = \"--version\" ]; then echo 'Yade version: 2023.02a'; exit 0; fi\nmkdir -p \"$4\"\n");
    for name in [
        "particles.csv",
        "contacts.csv",
        "status.json",
        "body_stress.csv",
    ] {
        body.push_str(&format!(
            "cp '{}' \"$4/{name}\"\n",
            fixture(&format!("yade/{name}")).display()
        ));
    }
    body.push_str(
        "echo 'ERROR /build/yade/core/Scene.cpp:123 moveToNextTimeStep: something broke'\nexit 0\n",
    );
    let bin = t.path().join("yade");
    std::fs::write(&bin, body).unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    let e = yade::Yade.run(&tiny(true), &opts(bin)).unwrap_err();
    assert!(e.to_string().contains("something broke"), "{e}");
    assert!(e.to_string().contains("yade.log: line"), "{e}");
}

// ---- 2. no result file holds a non-finite number; 3. pilestress reads what it writes ----

fn fixture_result() -> ResultSet {
    ResultSet::read(&fixture("result")).unwrap()
}

#[test]
fn a_non_finite_value_is_never_written() {
    let t = tempfile::tempdir().unwrap();
    let mut r = fixture_result();
    r.particles[3].fz = f64::NAN;
    let e = r.write(&t.path().join("out")).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("particles.csv") && s.contains("row 4") && s.contains("`fz`"),
        "{s}"
    );
    assert!(!t.path().join("out").exists());
    let mut r = fixture_result();
    r.contacts[0].fn_ = f64::INFINITY;
    let s = r.write(&t.path().join("out")).unwrap_err().to_string();
    assert!(
        s.contains("contacts.csv") && s.contains("row 1") && s.contains("`fn`"),
        "{s}"
    );
    let mut r = fixture_result();
    r.summary.max_overlap_over_d0 = f64::NAN;
    let s = r.write(&t.path().join("out")).unwrap_err().to_string();
    assert!(
        s.contains("summary.json") && s.contains("max_overlap_over_d0"),
        "{s}"
    );
}

#[test]
fn undefined_quantities_are_empty_cells_and_absent_keys_and_read_back() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let mut r = fixture_result();
    // A particle without contacts: s and phi undefined; a run stopped at its first check.
    r.stress[9].s = f64::NAN;
    r.stress[9].phi = f64::NAN;
    r.summary.ke_over_pe = f64::INFINITY;
    r.summary.criteria[2].value = f64::INFINITY;
    r.summary.criteria[2].held = false;
    r.summary.criteria[2].held_since = None;
    r.write(&out).unwrap();
    let stress = std::fs::read_to_string(out.join("stress.csv")).unwrap();
    let last = stress.lines().last().unwrap();
    assert!(last.ends_with(",,"), "{last}");
    assert!(!stress.contains("NaN"));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(!summary.contains("null"), "{summary}");
    let back = ResultSet::read(&out).unwrap();
    assert!(back.stress[9].s.is_nan() && back.stress[9].phi.is_nan());
    assert!(back.summary.ke_over_pe.is_nan());
    assert_eq!(back.summary.criteria[2].value, f64::INFINITY);
    assert_eq!(back.summary.criteria[2].held_since, None);
    // The written result compares with itself.
    let c = compare::compare_dirs(&out, &out, &tolerance::identical_protocol(), Mode::Full);
    assert!(c.is_ok(), "{:?}", c.err());
}

#[test]
fn a_not_converged_run_compares() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("nc");
    let bin = env!("CARGO_BIN_EXE_pilestress");
    let scene =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/scenes/bumpy60_L1_20_smallg.toml");
    let st = std::process::Command::new(bin)
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args([
            "--set",
            "protocol.max_steps=1500",
            "--set",
            "static.check_every=1000",
            "--set",
            "protocol.ramp_steps=1000",
        ])
        .output()
        .unwrap();
    assert_eq!(
        st.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let st = std::process::Command::new(bin)
        .arg("compare")
        .arg(&out)
        .arg(&out)
        .arg("--json")
        .arg(t.path().join("c.json"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(2), "{err}");
}

// ---- 4. compare refuses results of different piles ----

fn result_with(dir: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    for f in [
        "particles.csv",
        "contacts.csv",
        "stress.csv",
        "summary.json",
        "scene.toml",
    ] {
        let text = read(&format!("result/{f}"));
        let text = if f == "scene.toml" { edit(&text) } else { text };
        std::fs::write(dir.join(f), text).unwrap();
    }
    dir.to_path_buf()
}

#[test]
fn different_physical_parameters_cannot_be_compared() {
    let t = tempfile::tempdir().unwrap();
    let a = result_with(&t.path().join("a"), |s| s.to_string());
    let toml = read("result/scene.toml");
    for (key, from, to) in [
        (
            "material.k_over_m",
            "k_over_m = ",
            "k_over_m = 6000000.0\n#",
        ),
        ("material.gamma", "gamma = ", "gamma = 1500.0\n#"),
        (
            "material.clip_attractive",
            "clip_attractive = ",
            "clip_attractive = true\n#",
        ),
        ("pile.spacing_c", "spacing_c = ", "spacing_c = 0.001\n#"),
    ] {
        assert!(toml.contains(from), "{from} not in scene.toml");
        let b = result_with(&t.path().join(key), |s| s.replacen(from, to, 1));
        let e = compare::compare_dirs(&a, &b, &tolerance::identical_protocol(), Mode::Full)
            .unwrap_err();
        assert!(matches!(e, Error::Mismatch { .. }), "{key}: {e}");
        assert!(e.to_string().contains(key), "{key}: {e}");
    }
    // The time step and the integrator are not physical parameters.
    let b = result_with(&t.path().join("dt"), |s| {
        s.replacen("dt = ", "dt = 2e-6\n#", 1).replacen(
            "integrator = \"verlet\"",
            "integrator = \"gear5\"",
            1,
        )
    });
    compare::compare_dirs(&a, &b, &tolerance::identical_protocol(), Mode::Full).unwrap();
}
