//! Peer binaries named as users type them: a relative `--bin` or `PILESTRESS_LMP` /
//! `PILESTRESS_YADE` is resolved against the caller's current folder (the peer runs in its
//! work folder), and a path that is a directory, missing, or not executable is refused
//! with a message naming it and where it came from. Fake peers are shell scripts.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};

const SCENE: &str = "[scene]\nname = \"tiny\"\n[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n[protocol]\nramp_steps = 1500\nmax_steps = 100000\n";

/// `cwd/bin/fake`: a peer that says it ran and fails (so the run ends with its log).
fn setup() -> (tempfile::TempDir, std::path::PathBuf) {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path().join("caller");
    std::fs::create_dir_all(cwd.join("bin")).unwrap();
    std::fs::write(cwd.join("tiny.toml"), SCENE).unwrap();
    let fake = cwd.join("bin/fake");
    std::fs::write(
        &fake,
        "#!/bin/sh\necho \"fake peer ran with $*\" > log.lammps\necho 'fake peer ran'\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    (t, cwd)
}

/// `pilestress peer ENGINE tiny.toml --out res ARGS` in `cwd`: exit code and stderr.
fn peer(cwd: &Path, engine: &str, args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pilestress"));
    c.args(["peer", engine, "tiny.toml", "--out", "res"])
        .args(args)
        .current_dir(cwd)
        .env_remove("PILESTRESS_LMP")
        .env_remove("PILESTRESS_YADE")
        .stdin(Stdio::null());
    if engine == "yade" {
        c.args(["--set", "protocol.integrator=\"leapfrog\""]);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_relative_bin_runs_from_the_callers_folder() {
    let (_t, cwd) = setup();
    for engine in ["lammps", "yade"] {
        let (code, err) = peer(&cwd, engine, &["--bin", "./bin/fake"], &[]);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains("exited with"),
            "{engine}: the fake did not run:\n{err}"
        );
        assert!(err.contains("fake peer ran"), "{engine}: {err}");
    }
}

#[test]
fn a_relative_environment_variable_runs_from_the_callers_folder() {
    let (_t, cwd) = setup();
    for (engine, var) in [("lammps", "PILESTRESS_LMP"), ("yade", "PILESTRESS_YADE")] {
        let (code, err) = peer(&cwd, engine, &[], &[(var, "bin/fake")]);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains("exited with"),
            "{engine}: the fake did not run:\n{err}"
        );
        assert!(err.contains("fake peer ran"), "{engine}: {err}");
    }
}

#[test]
fn a_bin_that_is_no_executable_is_named_with_its_origin() {
    let (_t, cwd) = setup();
    std::fs::write(cwd.join("bin/plain"), "#!/bin/sh\nexit 0\n").unwrap();
    std::fs::set_permissions(
        cwd.join("bin/plain"),
        std::fs::Permissions::from_mode(0o644),
    )
    .unwrap();
    let cases = [
        ("./bin", "is a directory, not an executable"),
        ("./bin/missing", "does not exist"),
        ("./bin/plain", "is not executable"),
    ];
    for engine in ["lammps", "yade"] {
        for (path, says) in cases {
            let (code, err) = peer(&cwd, engine, &["--bin", path], &[]);
            assert_eq!(code, 1, "{err}");
            assert!(
                err.contains(&format!("{path} (from --bin")) && err.contains(says),
                "{engine} --bin {path}: expected `{says}`:\n{err}"
            );
            assert!(!cwd.join("res").exists());
        }
        let var = if engine == "yade" {
            "PILESTRESS_YADE"
        } else {
            "PILESTRESS_LMP"
        };
        let (code, err) = peer(&cwd, engine, &[], &[(var, "bin")]);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains(&format!("bin (from ${var}"))
                && err.contains("is a directory, not an executable"),
            "{engine} ${var}=bin:\n{err}"
        );
    }
}

/// A bare name (no `/`) is looked up on PATH, as a shell would (and as before).
#[test]
fn a_bare_bin_name_is_looked_up_on_path() {
    let (_t, cwd) = setup();
    let path = format!(
        "{}:{}",
        cwd.join("bin").display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let (code, err) = peer(&cwd, "lammps", &["--bin", "fake"], &[("PATH", &path)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("fake peer ran"), "{err}");
}
