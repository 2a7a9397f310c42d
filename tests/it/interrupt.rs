//! Ctrl-C / SIGTERM while a peer runs: pilestress kills the peer and everything it started
//! (a `setsid` grandchild included), removes its temporary work folder, leaves a previous
//! result untouched and exits 130 / 143. Also: a hanging version probe is killed within the
//! time limit, and an error of a run in a temporary work folder names no removed path.
//! Fake peers are bash scripts that record their pids; no peer needs to be installed.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A small pile that converges natively in well under a second.
const SCENE: &str = "[scene]\nname = \"tiny\"\n[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n[protocol]\nramp_steps = 1500\nmax_steps = 100000\n";

/// What the fakes do when asked to run: record their pid and that of a grandchild that
/// left the process group (`setsid`), then sleep.
const HANG: &str = r#"setsid sh -c 'echo $$ > "$1"; exec sleep 1000' sh "$PIDS/gc.$$.pid" &
echo $$ > "$PIDS/peer.$$.pid"
sleep 1000 &
echo $! > "$PIDS/sleep.$$.pid"
while [ ! -s "$PIDS/gc.$$.pid" ]; do sleep 0.05; done
touch "$PIDS/ready.$$"
wait"#;

/// A test folder: `tmp` (TMPDIR of pilestress, must end empty), `pids` (the fakes'
/// records), `bin` (fakes), `work` (scenes, results).
struct Setup {
    _root: tempfile::TempDir,
    tmp: PathBuf,
    pids: PathBuf,
    bin: PathBuf,
    work: PathBuf,
}

impl Setup {
    fn new() -> Setup {
        let root = tempfile::tempdir().unwrap();
        let mk = |n: &str| {
            let p = root.path().join(n);
            std::fs::create_dir_all(&p).unwrap();
            p
        };
        let s = Setup {
            tmp: mk("tmp"),
            pids: mk("pids"),
            bin: mk("bin"),
            work: mk("work"),
            _root: root,
        };
        std::fs::write(s.work.join("tiny.toml"), SCENE).unwrap();
        s
    }

    /// A bash fake `bin/name`: `probe` answers the version probe (its first argument is
    /// `probe_arg`), anything else runs `body`.
    fn fake(&self, name: &str, probe_arg: &str, probe: &str, body: &str) -> PathBuf {
        let p = self.bin.join(name);
        std::fs::write(
            &p,
            format!(
                "#!/bin/bash\nif [ \"$1\" = \"{probe_arg}\" ]; then {probe}; exit 0; fi\n{body}\n"
            ),
        )
        .unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        p
    }

    fn fake_lmp(&self) -> PathBuf {
        self.fake(
            "lmp",
            "-h",
            "echo 'Large-scale Atomic/Molecular Massively Parallel Simulator - fake'",
            HANG,
        )
    }

    /// Like YADE in batch mode, it also makes its own folder `/tmp/yade-XXXXXX` (never
    /// removed by YADE), named in `out/yade_tmp_dir` as the driver does and in
    /// `pids/yadetmp.PID` for the test.
    fn fake_yade(&self) -> PathBuf {
        let body = format!(
            "T=$(mktemp -d /tmp/yade-XXXXXX)\nmkdir -p \"$4\"\necho \"$T\" > \"$4/yade_tmp_dir\"\necho \"$T\" > \"$PIDS/yadetmp.$$\"\n{HANG}"
        );
        self.fake("yade", "--version", "echo 'Yade version: fake'", &body)
    }

    /// The folders the fake YADEs made in /tmp.
    fn yade_folders(&self) -> Vec<PathBuf> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(&self.pids).unwrap().flatten() {
            if e.file_name().to_string_lossy().starts_with("yadetmp.") {
                let t = std::fs::read_to_string(e.path()).unwrap();
                v.push(PathBuf::from(t.trim()));
            }
        }
        v
    }

    /// A previous output directory of `kind` (result, report, figures) at `work/name`,
    /// marked as pilestress's, returned with its files' contents.
    fn previous(&self, name: &str, kind: &str) -> (PathBuf, Vec<(String, Vec<u8>)>) {
        let d = self.work.join(name);
        std::fs::create_dir_all(&d).unwrap();
        let files = vec![
            (
                ".pilestress".to_string(),
                format!("pilestress output: {kind}\nparticles.csv\nsummary.json\n").into_bytes(),
            ),
            (
                "summary.json".to_string(),
                b"{\"previous\": true}\n".to_vec(),
            ),
            ("particles.csv".to_string(), b"id,row\n0,0\n".to_vec()),
        ];
        for (n, c) in &files {
            std::fs::write(d.join(n), c).unwrap();
        }
        (d, files)
    }

    /// Start pilestress in `work` with TMPDIR = `tmp` and PIDS = `pids`.
    fn start(&self, args: &[&str], env: &[(&str, &Path)]) -> Child {
        let mut c = Command::new(env!("CARGO_BIN_EXE_pilestress"));
        c.args(args)
            .current_dir(&self.work)
            .env("TMPDIR", &self.tmp)
            .env("PIDS", &self.pids)
            .env_remove("PILESTRESS_LMP")
            .env_remove("PILESTRESS_YADE")
            .env_remove("PILESTRESS_LIGGGHTS")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        for (k, v) in env {
            c.env(k, v);
        }
        c.spawn().unwrap()
    }

    /// Every pid the fakes recorded.
    fn recorded(&self) -> Vec<u32> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(&self.pids).unwrap().flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.ends_with(".pid") {
                if let Ok(p) = std::fs::read_to_string(e.path()).unwrap().trim().parse() {
                    v.push(p);
                }
            }
        }
        v
    }

    /// Wait until a fake is fully started (its pids recorded).
    fn wait_ready(&self, child: &mut Child) {
        let t0 = Instant::now();
        loop {
            let ready = std::fs::read_dir(&self.pids)
                .unwrap()
                .flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with("ready."));
            if ready {
                // Every fake that started records its pids before `ready`; give a second
                // parallel job (figures) no chance to be half-way.
                std::thread::sleep(Duration::from_millis(300));
                return;
            }
            if let Some(st) = child.try_wait().unwrap() {
                let err = stderr_of(child);
                panic!("pilestress ended ({st}) before the fake peer started:\n{err}");
            }
            assert!(
                t0.elapsed() < Duration::from_secs(120),
                "the fake peer never started"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Setup {
    /// The original code leaves the fakes running: never leave them behind a failed test.
    fn drop(&mut self) {
        if let Ok(rd) = std::fs::read_dir(&self.pids) {
            for e in rd.flatten() {
                if let Ok(t) = std::fs::read_to_string(e.path()) {
                    if let Ok(p) = t.trim().parse::<i32>() {
                        // SAFETY: sending a signal.
                        unsafe {
                            libc::kill(p, libc::SIGKILL);
                        }
                    }
                }
            }
        }
    }
}

fn stderr_of(child: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// Whether a process is gone (no /proc entry, or a zombie).
fn gone(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(t) => t
            .rfind(')')
            .and_then(|i| t[i + 1..].split_whitespace().next())
            .is_some_and(|s| s == "Z" || s == "X"),
    }
}

/// Wait for pilestress to end (at most `limit`; killed and failed beyond): exit code and
/// stderr.
fn wait_exit(child: &mut Child, limit: Duration) -> (Option<i32>, String) {
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return (st.code(), stderr_of(child));
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "pilestress did not end within {limit:?}:\n{}",
                stderr_of(child)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Interrupt pilestress with `sig` once the fake runs, and check everything.
fn interrupt_and_check(
    s: &Setup,
    args: &[&str],
    env: &[(&str, &Path)],
    previous: &str,
    sig: libc::c_int,
    code: i32,
) {
    let kind = match args[0] {
        "validate" => "report",
        "figures" => "figures",
        "bench" => "bench",
        _ => "result",
    };
    let (prev_dir, prev_files) = s.previous(previous, kind);
    let mut child = s.start(args, env);
    s.wait_ready(&mut child);
    let pids = s.recorded();
    assert!(pids.len() >= 3, "recorded pids: {pids:?}");
    let yade_folders = s.yade_folders();
    assert_eq!(yade_folders.is_empty(), !args.contains(&"yade"));
    for f in &yade_folders {
        assert!(
            f.is_dir(),
            "the fake YADE's folder {} is missing",
            f.display()
        );
    }
    // SAFETY: sending a signal to the child we started.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
    let (got, err) = wait_exit(&mut child, Duration::from_secs(30));
    assert_eq!(got, Some(code), "exit code; stderr:\n{err}");
    assert!(err.contains("interrupted by"), "{err}");
    // Killing is asynchronous only up to SIGKILL delivery: allow a moment.
    let t0 = Instant::now();
    while !pids.iter().all(|&p| gone(p)) && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let alive: Vec<u32> = pids.iter().copied().filter(|&p| !gone(p)).collect();
    assert!(
        alive.is_empty(),
        "still running after the interrupt: {alive:?}\n{err}"
    );
    let left: Vec<String> = std::fs::read_dir(&s.tmp)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(left.is_empty(), "left in TMPDIR: {left:?}\n{err}");
    // YADE's own folder in /tmp, outside pilestress's work folder, is removed too.
    for f in &yade_folders {
        assert!(!f.exists(), "{} was left behind\n{err}", f.display());
        assert!(err.contains(&f.display().to_string()), "{err}");
    }
    let mut names: Vec<String> = std::fs::read_dir(&prev_dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut want: Vec<String> = prev_files.iter().map(|f| f.0.clone()).collect();
    want.sort();
    assert_eq!(names, want, "the previous result's files changed");
    for (n, c) in &prev_files {
        assert_eq!(
            &std::fs::read(prev_dir.join(n)).unwrap(),
            c,
            "{n} of the previous result changed"
        );
    }
}

#[test]
fn sigint_during_peer_lammps_kills_the_tree_and_cleans_up() {
    let s = Setup::new();
    let lmp = s.fake_lmp();
    let lmp = lmp.to_str().unwrap();
    interrupt_and_check(
        &s,
        &["peer", "lammps", "tiny.toml", "--out", "res", "--bin", lmp],
        &[],
        "res",
        libc::SIGINT,
        130,
    );
}

#[test]
fn sigterm_during_peer_yade_kills_the_tree_and_cleans_up() {
    let s = Setup::new();
    let yade = s.fake_yade();
    let yade = yade.to_str().unwrap();
    interrupt_and_check(
        &s,
        &[
            "peer",
            "yade",
            "tiny.toml",
            "--set",
            "protocol.integrator=\"leapfrog\"",
            "--out",
            "res",
            "--bin",
            yade,
        ],
        &[],
        "res",
        libc::SIGTERM,
        143,
    );
}

#[test]
fn sighup_during_peer_liggghts_kills_the_tree_and_cleans_up() {
    let s = Setup::new();
    // The run is `[stdbuf -o0 -e0] liggghts -in in.pile -log none`, the probe `-log none -h`.
    let lig = s.fake(
        "liggghts",
        "-log",
        "echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, fake)'",
        HANG,
    );
    let lig = lig.to_str().unwrap();
    interrupt_and_check(
        &s,
        &[
            "peer",
            "liggghts",
            "tiny.toml",
            "--out",
            "res",
            "--bin",
            lig,
        ],
        &[],
        "res",
        libc::SIGHUP,
        129,
    );
}

#[test]
fn sigint_during_validate_kills_the_peer_and_cleans_up() {
    let s = Setup::new();
    let lmp = s.fake_lmp();
    std::fs::create_dir_all(s.work.join("scenes")).unwrap();
    std::fs::create_dir_all(s.work.join("pinned")).unwrap();
    std::fs::write(s.work.join("scenes/tiny.toml"), SCENE).unwrap();
    interrupt_and_check(
        &s,
        &[
            "validate",
            "--engines",
            "native,lammps",
            "--scenes",
            "scenes",
            "--pinned",
            "pinned",
            "--report",
            "rep",
        ],
        &[("PILESTRESS_LMP", &lmp)],
        "rep",
        libc::SIGINT,
        130,
    );
}

#[test]
fn sigterm_during_figures_in_lammps_kills_the_peers_and_cleans_up() {
    let s = Setup::new();
    let lmp = s.fake_lmp();
    interrupt_and_check(
        &s,
        &[
            "figures", "--only", "fig1", "--quick", "--engine", "lammps", "--out", "figs",
        ],
        &[("PILESTRESS_LMP", &lmp)],
        "figs",
        libc::SIGTERM,
        143,
    );
}

#[test]
fn sigint_during_bench_kills_the_peer_and_cleans_up() {
    let s = Setup::new();
    let lmp = s.fake_lmp();
    let scenes = concat!(env!("CARGO_MANIFEST_DIR"), "/reference/scenes");
    interrupt_and_check(
        &s,
        &[
            "bench",
            "--quick",
            "--engines",
            "lammps",
            "--scenes",
            scenes,
            "--out",
            "bench",
        ],
        &[("PILESTRESS_LMP", &lmp)],
        "bench",
        libc::SIGINT,
        130,
    );
}

#[test]
fn a_hanging_version_probe_is_killed_within_the_time_limit() {
    let s = Setup::new();
    // Sleeps on every invocation, `-h` included.
    let lmp = s.fake("lmp", "never", "true", "sleep 1000");
    std::fs::create_dir_all(s.work.join("scenes")).unwrap();
    std::fs::create_dir_all(s.work.join("pinned")).unwrap();
    std::fs::write(s.work.join("scenes/tiny.toml"), SCENE).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_pilestress"))
        .args([
            "validate",
            "--engines",
            "native,lammps",
            "--scenes",
            "scenes",
            "--pinned",
            "pinned",
            "--report",
            "rep",
            "--timeout",
            "3",
        ])
        .current_dir(&s.work)
        .env("TMPDIR", &s.tmp)
        .env("PILESTRESS_LMP", &lmp)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let (_, err) = wait_exit(&mut child, Duration::from_secs(60));
    let secs = t0.elapsed().as_secs_f64();
    let mut out = String::new();
    if let Some(mut o) = child.stdout.take() {
        use std::io::Read;
        let _ = o.read_to_string(&mut out);
    }
    assert!(secs < 30.0, "took {secs:.1} s");
    let skip = out
        .lines()
        .find(|l| l.starts_with("skipped lammps"))
        .unwrap_or_else(|| panic!("no skip of lammps:\n{out}\n{err}"));
    assert!(
        skip.contains("version probe") && skip.contains("-h") && skip.contains("time limit of 3 s"),
        "{skip}"
    );
    let left: Vec<_> = std::fs::read_dir(&s.tmp).unwrap().flatten().collect();
    assert!(left.is_empty(), "left in TMPDIR: {left:?}");
}

/// Run `pilestress peer ENGINE tiny.toml` with a fake that exits without writing output.
fn failing_peer(s: &Setup, engine: &str, bin: &Path, extra: &[&str]) -> String {
    let mut args = vec!["peer", engine, "tiny.toml", "--out", "res", "--bin"];
    args.push(bin.to_str().unwrap());
    args.extend_from_slice(extra);
    let mut child = s.start(&args, &[]);
    let (code, err) = wait_exit(&mut child, Duration::from_secs(60));
    assert_eq!(code, Some(1), "{err}");
    err
}

#[test]
fn errors_of_a_temporary_work_folder_name_no_removed_path() {
    let s = Setup::new();
    let lmp = s.fake("lmp", "-h", "true", "echo 'fake lmp ran' > log.lammps");
    let yade = s.fake(
        "yade",
        "--version",
        "echo 'Yade version: fake'",
        "echo 'fake yade ran'",
    );
    let yade_args = ["--set", "protocol.integrator=\"leapfrog\""];
    for (engine, bin, extra) in [("lammps", &lmp, &[][..]), ("yade", &yade, &yade_args[..])] {
        let err = failing_peer(&s, engine, bin, extra);
        let tmp = s.tmp.display().to_string();
        assert!(
            !err.contains(&tmp),
            "{engine}: names a removed temporary path:\n{err}"
        );
        assert!(err.contains("--keep DIR"), "{engine}: {err}");
        // With --keep the folder stays and is named.
        let mut with_keep: Vec<&str> = extra.to_vec();
        with_keep.extend(["--keep", "kept"]);
        let err = failing_peer(&s, engine, bin, &with_keep);
        let kept = s.work.join("kept");
        assert!(
            err.contains("kept/"),
            "{engine}: the kept folder is not named:\n{err}"
        );
        assert!(kept.is_dir());
        std::fs::remove_dir_all(&kept).unwrap();
    }
}
