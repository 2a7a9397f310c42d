//! Failure modes of the LAMMPS adapter, with fake `lmp` shell scripts (no LAMMPS needed):
//! each must give a clear engine error carrying the log tail, never a panic or a hang, and
//! must leave no result directory behind.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const SCENE: &str = r#"
[scene]
name = "tiny"
[pile]
slope = 60
l0 = 3
base = "bumpy"
[protocol]
ramp_steps = 10
max_steps = 100
"#;

/// A fake `lmp`: `-h` prints a banner; otherwise runs `body` in the work folder.
fn fake_lmp(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    let script = format!(
        "#!/bin/sh\nif [ \"$1\" = \"-h\" ]; then echo 'Large-scale Atomic/Molecular Massively Parallel Simulator - fake'; exit 0; fi\n{body}\n"
    );
    std::fs::write(&p, script).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// An atoms dump of the tiny pile (6 atoms) with a header and rows as given.
fn atoms_dump(header: &str, rows: &[String], declared: usize) -> String {
    let mut s = format!(
        "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n{declared}\nITEM: BOX BOUNDS ff ff pp\n0 1\n0 1\n-1 1\nITEM: ATOMS {header}\n"
    );
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

fn rows(nan: bool) -> Vec<String> {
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

const HEADER: &str = "id type x y vx vy fx fy radius mass c_S[1] c_S[2] c_S[4]";

/// Body of a fake lmp that writes a log line and the given atoms dump, then exits 0.
fn writes_dump(dump: &str) -> String {
    format!(
        "echo 'LAMMPS (fake) wrote its dumps' > log.lammps\ncat > final_atoms.dump <<'EOF'\n{dump}EOF\nprintf 'ITEM: TIMESTEP\\n100\\nITEM: NUMBER OF ENTRIES\\n0\\nITEM: BOX BOUNDS ff ff pp\\n0 1\\n0 1\\n-1 1\\nITEM: ENTRIES c_pp[1] c_pp[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4]\\n' > final_contacts.dump\necho '100 1e-20 1e-10 1e-12' > checks.txt\nexit 0"
    )
}

struct Outcome {
    code: i32,
    stderr: String,
    out_exists: bool,
    seconds: f64,
}

fn run_peer(tmp: &Path, lmp: &Path, extra: &[&str]) -> Outcome {
    let scene = tmp.join("tiny.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = tmp.join("result");
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_pilestress"))
        .args(["peer", "lammps"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .arg("--lmp")
        .arg(lmp)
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

fn assert_clean_failure(o: &Outcome, needle: &str) {
    assert_eq!(o.code, 1, "exit status: {}", o.stderr);
    assert!(o.stderr.contains("engine lammps"), "{}", o.stderr);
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

#[test]
fn missing_binary() {
    let t = tempfile::tempdir().unwrap();
    let o = run_peer(t.path(), &t.path().join("no-such-lmp"), &[]);
    assert_clean_failure(&o, "does not exist");
}

#[test]
fn nonzero_exit_carries_log_tail() {
    let t = tempfile::tempdir().unwrap();
    let lmp = fake_lmp(
        t.path(),
        "lmp",
        "echo 'LAMMPS (fake)' > log.lammps\necho 'ERROR: Lost atoms: original 6 current 5 (src/thermo.cpp:481)' >> log.lammps\nexit 1",
    );
    let o = run_peer(t.path(), &lmp, &[]);
    assert_clean_failure(&o, "exited with");
    assert!(
        o.stderr.contains("Lost atoms"),
        "log tail missing:\n{}",
        o.stderr
    );
}

#[test]
fn time_limit_kills_the_process() {
    let t = tempfile::tempdir().unwrap();
    let lmp = fake_lmp(
        t.path(),
        "lmp",
        "echo 'LAMMPS (fake) thinking' > log.lammps\nsleep 30\nsleep 30",
    );
    let o = run_peer(t.path(), &lmp, &["--timeout", "1"]);
    assert_clean_failure(&o, "time limit");
    assert!(o.stderr.contains("thinking"), "{}", o.stderr);
    assert!(
        o.seconds < 15.0,
        "took {} s: the process was not killed",
        o.seconds
    );
}

#[test]
fn truncated_dump() {
    let t = tempfile::tempdir().unwrap();
    let dump = atoms_dump(HEADER, &rows(false)[..3], 6);
    let lmp = fake_lmp(t.path(), "lmp", &writes_dump(&dump));
    let o = run_peer(t.path(), &lmp, &[]);
    assert_clean_failure(&o, "truncated");
    assert!(o.stderr.contains("wrote its dumps"), "{}", o.stderr);
}

#[test]
fn wrong_columns() {
    let t = tempfile::tempdir().unwrap();
    let dump = atoms_dump(
        "id type x y vx vy fx fy mass c_S[1] c_S[2] c_S[4]",
        &rows(false)
            .iter()
            .map(|r| {
                let mut v: Vec<&str> = r.split(' ').collect();
                v.remove(8);
                v.join(" ")
            })
            .collect::<Vec<_>>(),
        6,
    );
    let lmp = fake_lmp(t.path(), "lmp", &writes_dump(&dump));
    let o = run_peer(t.path(), &lmp, &[]);
    assert_clean_failure(&o, "column `radius` missing");
}

#[test]
fn nan_in_dump() {
    let t = tempfile::tempdir().unwrap();
    let dump = atoms_dump(HEADER, &rows(true), 6);
    let lmp = fake_lmp(t.path(), "lmp", &writes_dump(&dump));
    let o = run_peer(t.path(), &lmp, &[]);
    assert_clean_failure(&o, "blew up");
}

#[test]
fn unsupported_integrator_is_refused_before_running() {
    let t = tempfile::tempdir().unwrap();
    let lmp = fake_lmp(t.path(), "lmp", "touch ran\nexit 0");
    let o = run_peer(t.path(), &lmp, &["--set", "protocol.integrator=gear5"]);
    assert_clean_failure(&o, "supports only protocol.integrator = verlet");
}
