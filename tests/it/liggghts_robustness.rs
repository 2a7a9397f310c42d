//! Failure modes of the LIGGGHTS adapter, with fake `liggghts` shell scripts (no LIGGGHTS
//! needed): each must give a clear engine error carrying the tail of the peer's screen
//! output (LIGGGHTS runs with `-log none`), never a panic or a hang, and must leave no
//! result directory behind.

use crate::common::family::{self, atom_rows as rows, atoms_dump, Outcome, ATOMS_HEADER as HEADER};
use std::path::{Path, PathBuf};

/// A fake `liggghts`: `-h` prints a banner; otherwise runs `body` in the work folder.
fn fake(dir: &Path, body: &str) -> PathBuf {
    family::fake_peer(
        dir,
        "liggghts",
        "case \" $* \" in *\" -h \"*) echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC fake, compiled never)'; exit 0;; esac",
        body,
    )
}

/// Body of a fake liggghts that prints a line and writes the given dumps, then exits 0.
fn writes_dumps(atoms: &str, contacts_header: &str) -> String {
    family::writes_dumps(
        "echo 'LIGGGHTS (fake) wrote its dumps'",
        atoms,
        contacts_header,
    )
}

fn pair_header() -> String {
    (1..=13)
        .map(|c| format!("c_pg[{c}]"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn run_peer(tmp: &Path, bin: &Path, extra: &[&str]) -> Outcome {
    family::run_cli_peer(tmp, "liggghts", "--bin", bin, extra)
}

fn assert_clean_failure(o: &Outcome, needle: &str) {
    family::assert_clean_failure(o, "liggghts", needle);
}

#[test]
fn missing_binary() {
    let t = tempfile::tempdir().unwrap();
    let o = run_peer(t.path(), &t.path().join("no-such-liggghts"), &[]);
    assert_clean_failure(&o, "does not exist");
}

#[test]
fn nonzero_exit_carries_screen_tail() {
    let t = tempfile::tempdir().unwrap();
    let b = fake(
        t.path(),
        "echo 'LIGGGHTS (fake)'\necho 'ERROR: Illegal compute reduce command (./src/compute_reduce.cpp:100)'\nexit 1",
    );
    let o = run_peer(t.path(), &b, &[]);
    assert_clean_failure(&o, "exited with");
    assert!(
        o.stderr.contains("Illegal compute reduce"),
        "log tail missing:\n{}",
        o.stderr
    );
}

#[test]
fn error_with_zero_exit_is_an_error() {
    let t = tempfile::tempdir().unwrap();
    let dump = atoms_dump(HEADER, &rows(false), 6);
    let body = writes_dumps(&dump, &pair_header()).replace(
        "exit 0",
        "echo 'ERROR: Fix in variable not computed at compatible time'\nexit 0",
    );
    let b = fake(t.path(), &body);
    let o = run_peer(t.path(), &b, &[]);
    assert_clean_failure(&o, "reported an error");
}

#[test]
fn time_limit_kills_the_process() {
    let t = tempfile::tempdir().unwrap();
    let b = fake(
        t.path(),
        "echo 'LIGGGHTS (fake) thinking'\nsleep 30\nsleep 30",
    );
    let o = run_peer(t.path(), &b, &["--timeout", "1"]);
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
    let b = fake(t.path(), &writes_dumps(&dump, &pair_header()));
    let o = run_peer(t.path(), &b, &[]);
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
    let b = fake(t.path(), &writes_dumps(&dump, &pair_header()));
    let o = run_peer(t.path(), &b, &[]);
    assert_clean_failure(&o, "column `radius` missing");
}

#[test]
fn wrong_contact_columns() {
    let t = tempfile::tempdir().unwrap();
    let dump = atoms_dump(HEADER, &rows(false), 6);
    // A pair/gran/local without `delta` (12 columns).
    let short: String = (1..=12)
        .map(|c| format!("c_pg[{c}]"))
        .collect::<Vec<_>>()
        .join(" ");
    let b = fake(t.path(), &writes_dumps(&dump, &short));
    let o = run_peer(t.path(), &b, &[]);
    assert_clean_failure(&o, "column `c_pg[13]` missing");
}

#[test]
fn wrong_mass_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let r: Vec<String> = rows(false)
        .iter()
        .map(|r| r.replace(" 1e-05 ", " 1.3333e-05 "))
        .collect();
    let dump = atoms_dump(HEADER, &r, 6);
    let b = fake(t.path(), &writes_dumps(&dump, &pair_header()));
    let o = run_peer(t.path(), &b, &[]);
    assert_clean_failure(&o, "has mass");
}

#[test]
fn nan_in_dump() {
    let t = tempfile::tempdir().unwrap();
    let dump = atoms_dump(HEADER, &rows(true), 6);
    let b = fake(t.path(), &writes_dumps(&dump, &pair_header()));
    let o = run_peer(t.path(), &b, &[]);
    assert_clean_failure(&o, "blew up");
}

#[test]
fn unsupported_scenes_are_refused_before_running() {
    let t = tempfile::tempdir().unwrap();
    let b = fake(t.path(), "touch ran\nexit 0");
    let o = run_peer(t.path(), &b, &["--set", "protocol.integrator=gear5"]);
    assert_clean_failure(&o, "supports only protocol.integrator = verlet");
    let o = run_peer(t.path(), &b, &["--mpi", "2"]);
    assert_clean_failure(&o, "one process only");
}
