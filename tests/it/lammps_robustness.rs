//! Failure modes of the LAMMPS adapter, with fake `lmp` shell scripts (no LAMMPS needed):
//! each must give a clear engine error carrying the log tail, never a panic or a hang, and
//! must leave no result directory behind.

use crate::common::family::{
    self, atom_rows as rows, atoms_dump, writes_dumps, Outcome, ATOMS_HEADER as HEADER,
};
use std::path::{Path, PathBuf};

/// A fake `lmp`: `-h` prints a banner; otherwise runs `body` in the work folder.
fn fake_lmp(dir: &Path, name: &str, body: &str) -> PathBuf {
    family::fake_peer(
        dir,
        name,
        "if [ \"$1\" = \"-h\" ]; then echo 'Large-scale Atomic/Molecular Massively Parallel Simulator - fake'; exit 0; fi",
        body,
    )
}

/// Body of a fake lmp that writes a log line and the given atoms dump, then exits 0.
fn writes_dump(dump: &str) -> String {
    writes_dumps(
        "echo 'LAMMPS (fake) wrote its dumps' > log.lammps",
        dump,
        "c_pp[1] c_pp[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4]",
    )
}

fn run_peer(tmp: &Path, lmp: &Path, extra: &[&str]) -> Outcome {
    family::run_cli_peer(tmp, "lammps", "--lmp", lmp, extra)
}

fn assert_clean_failure(o: &Outcome, needle: &str) {
    family::assert_clean_failure(o, "lammps", needle);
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
