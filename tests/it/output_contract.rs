//! The output contract (README "What bad input gets"): pilestress replaces only what it
//! wrote, refuses files and foreign directories before a run, keeps `--keep` apart from
//! `--out`, lets no scene name steer a path, and uses exit status 2 only for "did not
//! converge / disagree".

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A 21-particle 60° pile: static in well under a second.
fn tiny_scene(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(format!("{}.toml", name.replace(['/', '.'], "_")));
    std::fs::write(
        &p,
        format!(
            "[scene]\nname = {name:?}\n[pile]\nslope = 60\nl0 = 6\nbase = \"bumpy\"\n[protocol]\ng = 0.01\n"
        ),
    )
    .unwrap();
    p
}

fn pilestress(args: &[&str], cwd: &Path) -> Output {
    Command::new(common::bin())
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every entry under `dir` with its contents, to show a directory was not touched.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
                v.push((p, Vec::new()));
            } else {
                let b = std::fs::read(&p).unwrap();
                v.push((p, b));
            }
        }
    }
    v.sort();
    v
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn run_refuses_a_foreign_directory_and_a_file_and_replaces_its_own_result() {
    let t = tempfile::tempdir().unwrap();
    let scene = tiny_scene(t.path(), "tiny");
    // A directory of the user's: refused, untouched (today it is emptied).
    let mine = t.path().join("thesis");
    std::fs::create_dir_all(mine.join("chapter1")).unwrap();
    std::fs::write(mine.join("notes.txt"), "three years of work").unwrap();
    std::fs::write(mine.join("chapter1/draft.tex"), "\\section{}").unwrap();
    let before = snapshot(&mine);
    let o = pilestress(&["run", s(&scene), "--out", s(&mine)], t.path());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("refusing to write here"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("notes.txt"), "{}", stderr(&o));
    assert_eq!(snapshot(&mine), before);
    // An existing file: refused, untouched (today it is replaced by a directory).
    let file = t.path().join("data.csv");
    std::fs::write(&file, "x,y\n1,2\n").unwrap();
    let o = pilestress(&["run", s(&scene), "--out", s(&file)], t.path());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a file"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&file).unwrap(), b"x,y\n1,2\n");
    // A result of its own is replaced, and marked as pilestress's.
    let res = t.path().join("res");
    for _ in 0..2 {
        let o = pilestress(&["run", s(&scene), "--out", s(&res)], t.path());
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let marker = std::fs::read_to_string(res.join(".pilestress")).unwrap();
    assert!(marker.starts_with("pilestress output: result"), "{marker}");
    // A file the user added to a result makes it foreign: refused, then --force writes the
    // result files and keeps the user's file.
    std::fs::write(res.join("my_plot.py"), "import matplotlib").unwrap();
    let o = pilestress(&["run", s(&scene), "--out", s(&res)], t.path());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("my_plot.py"), "{}", stderr(&o));
    std::fs::remove_file(res.join("stress.csv")).unwrap();
    let o = pilestress(&["run", s(&scene), "--out", s(&res), "--force"], t.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(res.join("stress.csv").exists());
    assert_eq!(
        std::fs::read(res.join("my_plot.py")).unwrap(),
        b"import matplotlib"
    );
    // --force into the user's folder writes the result beside, never over, their files.
    let o = pilestress(&["run", s(&scene), "--out", s(&mine), "--force"], t.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(mine.join("notes.txt")).unwrap(),
        b"three years of work"
    );
    assert!(mine.join("chapter1/draft.tex").exists());
    assert!(mine.join("summary.json").exists());
    // Nothing temporary is left beside any of them.
    let left: Vec<String> = std::fs::read_dir(t.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_result_written_before_markers_is_still_replaced() {
    let t = tempfile::tempdir().unwrap();
    let scene = tiny_scene(t.path(), "tiny");
    let res = t.path().join("old");
    let o = pilestress(&["run", s(&scene), "--out", s(&res)], t.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::remove_file(res.join(".pilestress")).unwrap();
    std::fs::write(res.join("lammps.log"), "LAMMPS (29 Sep 2021)").unwrap();
    let o = pilestress(&["run", s(&scene), "--out", s(&res)], t.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(res.join(".pilestress").exists());
}

#[test]
fn every_writing_command_refuses_a_foreign_directory_before_running() {
    let t = tempfile::tempdir().unwrap();
    let scene = tiny_scene(t.path(), "tiny");
    let mine = t.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("keep.txt"), "mine").unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let scenes = format!("{root}/reference/scenes");
    let cases: Vec<Vec<&str>> = vec![
        vec!["figures", "--only", "consts", "--quick", "--out", s(&mine)],
        vec!["bench", "--quick", "--engines", "none", "--out", s(&mine)],
        vec![
            "validate",
            "--quick",
            "--engines",
            "native",
            "--scenes",
            &scenes,
            "--report",
            s(&mine),
        ],
        vec!["export", "lammps", s(&scene), "--out", s(&mine)],
        vec!["peer", "lammps", s(&scene), "--out", s(&mine)],
    ];
    for args in cases {
        let o = pilestress(&args, t.path());
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("refusing to write here"),
            "{args:?}: {}",
            stderr(&o)
        );
        assert_eq!(
            std::fs::read_dir(&mine).unwrap().count(),
            1,
            "{args:?} wrote into the folder"
        );
        // Refused up front: nothing of the run was printed.
        assert!(o.stdout.is_empty(), "{args:?} ran before refusing");
    }
}

#[test]
fn an_unwritable_location_is_refused_before_the_run() {
    let t = tempfile::tempdir().unwrap();
    // A run that would fail by itself (an unstable dt, allowed): if the location were
    // checked only after the run, the error would be the blow-up, not the location.
    let scene = tiny_scene(t.path(), "tiny");
    // /proc does not take new directories, even for root.
    let o = pilestress(
        &[
            "run",
            s(&scene),
            "--out",
            "/proc/pilestress-test/res",
            "--set",
            "protocol.dt=1e-3",
            "--allow-unstable",
        ],
        t.path(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot write"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("blew up"), "{}", stderr(&o));
}

#[test]
fn keep_inside_or_equal_to_out_is_refused_and_a_live_keep_is_not_shared() {
    let t = tempfile::tempdir().unwrap();
    let scene = tiny_scene(t.path(), "tiny");
    let out = t.path().join("res");
    let peer_keep = |keep: &Path| {
        pilestress(
            &[
                "peer",
                "lammps",
                s(&scene),
                "--out",
                s(&out),
                "--keep",
                s(keep),
                "--bin",
                "/bin/true",
            ],
            t.path(),
        )
    };
    for keep in [out.clone(), out.join("work"), t.path().to_path_buf()] {
        let o = peer_keep(&keep);
        assert_eq!(o.status.code(), Some(1), "{keep:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("--keep must not be, contain or lie inside --out"),
            "{keep:?}: {}",
            stderr(&o)
        );
    }
    assert!(!out.exists());
    // A --keep folder in use by a live run (its lock names a live pid) is refused.
    let keep = t.path().join("work");
    std::fs::create_dir(&keep).unwrap();
    std::fs::write(
        keep.join(".pilestress"),
        "pilestress output: work\n# test\n",
    )
    .unwrap();
    std::fs::write(
        keep.join(".pilestress.lock"),
        format!("{}\n", std::process::id()),
    )
    .unwrap();
    let o = peer_keep(&keep);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("still running"), "{}", stderr(&o));
}

#[test]
fn a_scene_name_cannot_steer_a_path() {
    let t = tempfile::tempdir().unwrap();
    let work = t.path().join("work");
    std::fs::create_dir(&work).unwrap();
    // The sibling `pin` used to delete.
    let victim = t.path().join("victim");
    std::fs::create_dir(&victim).unwrap();
    std::fs::write(victim.join("data.txt"), "precious").unwrap();
    let scene = tiny_scene(&work, "../victim");
    for args in [
        vec![
            "pin",
            "lammps",
            s(&scene),
            "--out",
            "pins",
            "--bin",
            "/bin/true",
        ],
        vec!["export", "lammps", "--all", s(&work), "--out", "decks"],
    ] {
        let o = pilestress(&args, &work);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("scene.name"),
            "{args:?}: {}",
            stderr(&o)
        );
        assert_eq!(std::fs::read(victim.join("data.txt")).unwrap(), b"precious");
    }
}

#[test]
fn compare_writes_json_only_where_asked_and_never_over_a_foreign_file() {
    let t = tempfile::tempdir().unwrap();
    let scene = tiny_scene(t.path(), "tiny");
    let res = t.path().join("res");
    let o = pilestress(&["run", s(&scene), "--out", s(&res)], t.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let cwd = t.path().join("cwd");
    std::fs::create_dir(&cwd).unwrap();
    let o = pilestress(&["compare", s(&res), s(&res)], &cwd);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_dir(&cwd).unwrap().count(),
        0,
        "compare wrote into its working directory"
    );
    let json = t.path().join("c.json");
    std::fs::write(&json, "my own notes").unwrap();
    let o = pilestress(&["compare", s(&res), s(&res), "--json", s(&json)], &cwd);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&json).unwrap(), b"my own notes");
    std::fs::remove_file(&json).unwrap();
    for _ in 0..2 {
        let o = pilestress(&["compare", s(&res), s(&res), "--json", s(&json)], &cwd);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v.get("pilestress").is_some());
    assert!(
        !Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("compare.json")
            .exists(),
        "a stray compare.json sits in the repository root"
    );
}

#[test]
fn usage_errors_and_unknown_names_exit_1_never_2() {
    let t = tempfile::tempdir().unwrap();
    let scene = tiny_scene(t.path(), "tiny");
    let cases: Vec<Vec<&str>> = vec![
        vec!["run"],
        vec!["run", s(&scene), "--out", "x", "--no-such-flag"],
        vec!["frobnicate"],
        vec!["validate", "--report", "r", "--engines", "native,lamps"],
        vec![
            "bench",
            "--quick",
            "--out",
            "b",
            "--engines",
            "lammps,yadee",
        ],
        vec!["peer", "gromacs", s(&scene), "--out", "p"],
        vec!["figures", "--only", "fig9", "--out", "f"],
        vec!["compare", "a", "b", "--tolerance", "loose"],
    ];
    for args in cases {
        let o = pilestress(&args, t.path());
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
    }
    let o = pilestress(&["--help"], t.path());
    assert_eq!(o.status.code(), Some(0));
    // Nothing was created by any of them.
    let left: Vec<_> = std::fs::read_dir(t.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "{left:?}");
}

#[test]
fn a_collapse_on_a_bumpy_base_is_explained_with_the_bumpy_base() {
    // The 30° bumpy pile L0 = 300 (5100 particles) at g = 9.81 loses its edge particles
    // within the first 30 000 steps: k/m is too soft for 100 rows (H m g/k ≈ 0.1 d0).
    let t = tempfile::tempdir().unwrap();
    let scene = t.path().join("b300.toml");
    std::fs::write(
        &scene,
        "[scene]\nname = \"bumpy30_L0_300\"\n[pile]\nslope = 30\nl0 = 300\nbase = \"bumpy\"\n",
    )
    .unwrap();
    let o = pilestress(&["run", s(&scene), "--out", "res"], t.path());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("bumpy base"), "{e}");
    assert!(!e.contains("side walls"), "{e}");
    assert!(e.contains("largest overlap"), "{e}");
    assert!(e.contains("H m g / k"), "{e}");
    assert!(!t.path().join("res").exists());
}
