//! Bad input: every fixture in tests/bad_scenes/ carries the fragments its error message
//! must contain on `# expect:` lines. Each must fail with exit code 1, name the key, and
//! leave no output directory behind (and an existing one untouched).

use crate::common;

use std::path::Path;
use std::process::Command;

fn expectations(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("# expect:").map(|s| s.trim().to_string()))
        .collect()
}

#[test]
fn every_bad_scene_is_rejected_with_its_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes");
    let tmp = tempfile::tempdir().unwrap();
    let mut count = 0;
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    for f in files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "toml"))
    {
        let expect = expectations(f);
        assert!(!expect.is_empty(), "{}: no # expect: line", f.display());
        let out = tmp.path().join(f.file_stem().unwrap());
        let o = Command::new(common::bin())
            .args(["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(1),
            "{}: exit {:?}, stderr {err}",
            f.display(),
            o.status.code()
        );
        for e in &expect {
            assert!(
                err.contains(e.as_str()),
                "{}: message lacks {e:?}:\n{err}",
                f.display()
            );
        }
        assert!(
            err.contains(f.file_name().unwrap().to_str().unwrap()),
            "{}: message does not name the file:\n{err}",
            f.display()
        );
        assert!(!err.contains("panicked"), "{}: panic", f.display());
        assert!(
            !out.exists(),
            "{}: output directory was created",
            f.display()
        );
        count += 1;
    }
    assert!(count >= 15, "only {count} fixtures");
}

#[test]
fn failed_run_leaves_existing_output_untouched() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("res");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("marker"), "old").unwrap();
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes/dt_unstable.toml");
    let o = Command::new(common::bin())
        .args(["run", bad.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("marker")]);
    // No temporary directories are left beside it either.
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "{left:?}");
}

#[test]
fn bad_overrides_name_the_assignment() {
    let scene = common::scene_path("bumpy60_L1_20_smallg");
    for (set, expect) in [
        ("pile.slope", "expected key=value"),
        ("pile.slope=45", "key `pile.slope`"),
        ("protocol.dt=fast", "key `protocol.dt`"),
    ] {
        let o = Command::new(common::bin())
            .args([
                "run",
                scene.to_str().unwrap(),
                "--out",
                "/nonexistent/never",
                "--set",
                set,
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{set}: {err}");
        assert!(err.contains(expect), "{set}: {err}");
    }
}

#[test]
fn unstable_dt_message_gives_the_limit_and_can_be_overridden() {
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes/dt_unstable.toml");
    let scene = pilestress::scene::Scene::load(&bad, &[]).unwrap();
    let err = pilestress::solver::run(&scene, &Default::default())
        .unwrap_err()
        .to_string();
    // dt = 1e-3 s against omega_max = sqrt(6 k/m) = 6326 1/s: the verlet limit on the
    // damped stiffest mode is below 2/omega_max = 3.2e-4 s.
    assert!(err.contains("exceeds the verlet stability limit"), "{err}");
    let opts = pilestress::solver::RunOptions {
        allow_unstable: true,
        ..Default::default()
    };
    let err = pilestress::solver::run(&scene, &opts)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("blew up at step"),
        "an unstable run must stop with a diagnosis, got: {err}"
    );
}
