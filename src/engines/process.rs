//! Child processes of pilestress, in one place: every external program (peer runs, their
//! version probes, `mpirun`, `git`) is started here in its own process group, with a time
//! limit and its output captured in a log file; it is registered with `crate::interrupt`
//! while it runs, so that Ctrl-C / SIGTERM kills it too.
//!
//! Killing is by process group through libc (`killpg`, SIGTERM, then SIGKILL after
//! `GRACE`), plus every descendant found by walking `/proc` (PPid chains): mpirun ranks and
//! grandchildren that called `setsid` have left the group.

use std::io;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Time a killed process group gets between SIGTERM and SIGKILL.
pub const GRACE: Duration = Duration::from_millis(500);
/// How often a running child is polled.
const POLL: Duration = Duration::from_millis(20);

/// How a child ended.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    pub status: ExitStatus,
    pub wall_seconds: f64,
}

/// Why a child did not run to its end.
#[derive(Debug)]
pub enum Failure {
    /// The log file could not be created.
    Log { path: PathBuf, source: io::Error },
    /// The program could not be started.
    Start { what: String, source: io::Error },
    /// Waiting for it failed.
    Wait { what: String, source: io::Error },
    /// It ran past the time limit and was killed (with everything it started).
    TimedOut { what: String, limit: Duration },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Log { path, source } => {
                write!(f, "cannot create the log file {}: {source}", path.display())
            }
            Failure::Start { what, source } => write!(f, "cannot start {what}: {source}"),
            Failure::Wait { what, source } => write!(f, "waiting for {what} failed: {source}"),
            Failure::TimedOut { what, limit } => write!(
                f,
                "{what} did not finish within the time limit of {} s and was killed (raise it with --timeout)",
                fmt_secs(*limit)
            ),
        }
    }
}

fn fmt_secs(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s.fract() == 0.0 {
        format!("{s:.0}")
    } else {
        format!("{s:.1}")
    }
}

/// Run `cmd` (its working folder already set by the caller) in its own process group with
/// stdin closed and stdout + stderr written to `log`; kill it and everything it started
/// after `limit`. `what` names the program in messages ("lmp", "the version probe `lmp -h`").
pub fn run_with_limit(
    cmd: &mut Command,
    limit: Duration,
    log: &Path,
    what: &str,
) -> Result<Outcome, Failure> {
    use std::os::unix::process::CommandExt;
    let lerr = |source| Failure::Log {
        path: log.to_path_buf(),
        source,
    };
    let out = std::fs::File::create(log).map_err(lerr)?;
    let err = out.try_clone().map_err(lerr)?;
    cmd.stdin(Stdio::null())
        .stdout(Stdio::from(out))
        .stderr(Stdio::from(err))
        .process_group(0);
    let t0 = Instant::now();
    let (mut child, guard) = crate::interrupt::spawn(cmd).map_err(|source| Failure::Start {
        what: what.to_string(),
        source,
    })?;
    let res = wait_with_limit(&mut child, t0, limit, what);
    drop(guard);
    crate::interrupt::reap_orphans();
    res
}

fn wait_with_limit(
    child: &mut Child,
    t0: Instant,
    limit: Duration,
    what: &str,
) -> Result<Outcome, Failure> {
    loop {
        match child.try_wait() {
            Ok(Some(status)) => {
                // Killed by an interrupt: the signal thread ends pilestress; report nothing.
                crate::interrupt::park_if_interrupted();
                return Ok(Outcome {
                    status,
                    wall_seconds: t0.elapsed().as_secs_f64(),
                });
            }
            Ok(None) => {}
            Err(source) => {
                crate::interrupt::park_if_interrupted();
                return Err(Failure::Wait {
                    what: what.to_string(),
                    source,
                });
            }
        }
        if t0.elapsed() > limit {
            kill_trees(&[child.id()]);
            let _ = child.kill();
            let _ = child.wait();
            crate::interrupt::park_if_interrupted();
            return Err(Failure::TimedOut {
                what: what.to_string(),
                limit,
            });
        }
        std::thread::sleep(POLL);
    }
}

/// Run a short probe of `program` (e.g. `lmp -h`) with a time limit, in a temporary folder
/// (some programs write a log into their working folder); returns its exit status and its
/// output (stdout and stderr together).
pub fn probe(
    program: &Path,
    args: &[&str],
    limit: Duration,
) -> Result<(ExitStatus, String), Failure> {
    let what = format!(
        "the version probe `{} {}`",
        program.display(),
        args.join(" ")
    );
    // Declared first, dropped last: the folder is removed before it is unregistered.
    let _guard;
    let dir = tempfile::Builder::new()
        .prefix("pilestress-probe-")
        .tempdir()
        .map_err(|source| Failure::Log {
            path: std::env::temp_dir(),
            source,
        })?;
    _guard = crate::interrupt::register_temp(dir.path());
    let log = dir.path().join("probe.log");
    let mut cmd = Command::new(program);
    cmd.args(args).current_dir(dir.path());
    let o = run_with_limit(&mut cmd, limit, &log, &what)?;
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    Ok((o.status, text))
}

/// The last `n` lines of a text (for error messages carrying a peer's log).
pub fn tail_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// The last `n` lines of the first of `files` in `dir` that is not empty, or "".
pub fn tail_of_files(dir: &Path, files: &[&str], n: usize) -> String {
    for f in files {
        if let Ok(t) = std::fs::read_to_string(dir.join(f)) {
            if !t.trim().is_empty() {
                return tail_lines(&t, n);
            }
        }
    }
    String::new()
}

/// The first line of `log` that reports an error (`ERROR...` or `<ERROR>...`, as LAMMPS,
/// LIGGGHTS and YADE's logger write them), as a message naming the peer (`title`), the file
/// and the line: peers that log an error may still exit 0.
pub fn reported_error(title: &str, log: &str, file: &str) -> Option<String> {
    log.lines()
        .enumerate()
        .find(|(_, l)| {
            let t = l.trim_start();
            t.starts_with("ERROR") || t.starts_with("<ERROR>")
        })
        .map(|(n, l)| {
            format!(
                "{title} reported an error although it exited 0 ({file}: line {}): {}",
                n + 1,
                l.trim()
            )
        })
}

/// Shortest round-trip decimal form of a float with an exponent (`1e-5`), as LAMMPS-family
/// input scripts and data files accept it.
pub fn exp_num(v: f64) -> String {
    format!("{v:e}")
}

/// Shortest text that reads back as the same f64 in Python (`1e-05`, `0.5`).
pub fn python_num(v: f64) -> String {
    format!("{v:?}")
}

/// The work folder of a peer run: the `--keep` folder (created if missing), or a temporary
/// one registered with `crate::interrupt` and removed when this is dropped. A temporary
/// folder is gone when an error is read, so messages name only its files and say how to
/// keep them (`place`, `scrub`, `hint`).
pub struct WorkDir {
    pub dir: PathBuf,
    /// Whether the folder outlives the run (`--keep`).
    pub kept: bool,
    // Fields drop in order: the folder is removed before it is unregistered.
    _tmp: Option<tempfile::TempDir>,
    _registered: Option<crate::interrupt::TempGuard>,
}

impl WorkDir {
    /// `keep`, or a fresh temporary folder named after `engine`.
    pub fn new(keep: Option<&Path>, engine: &str) -> crate::error::Result<WorkDir> {
        use crate::error::Error;
        if let Some(d) = keep {
            std::fs::create_dir_all(d).map_err(|source| Error::Write {
                path: d.to_path_buf(),
                source,
            })?;
            return Ok(WorkDir {
                dir: d.to_path_buf(),
                kept: true,
                _tmp: None,
                _registered: None,
            });
        }
        let t = tempfile::Builder::new()
            .prefix(&format!("pilestress-{engine}-"))
            .tempdir()
            .map_err(|source| Error::Write {
                path: std::env::temp_dir(),
                source,
            })?;
        let dir = t.path().to_path_buf();
        let registered = crate::interrupt::register_temp(&dir);
        Ok(WorkDir {
            dir,
            kept: false,
            _tmp: Some(t),
            _registered: Some(registered),
        })
    }

    /// Where the user finds `what` after the run: in the kept folder, or how to keep it.
    pub fn place(&self, what: &str) -> String {
        if self.kept {
            format!("see {what} in {}", self.dir.display())
        } else {
            crate::engines::KEEP_HINT.to_string()
        }
    }

    /// `text` without the temporary folder's path (files are named relative to it).
    pub fn scrub(&self, text: String) -> String {
        if self.kept {
            text
        } else {
            text.replace(&format!("{}/", self.dir.display()), "")
                .replace(&self.dir.display().to_string(), "the work folder")
        }
    }

    /// `message`, with how to keep the work folder appended if it is temporary.
    pub fn hint(&self, message: String) -> String {
        if self.kept {
            message
        } else {
            format!("{message}; {}", crate::engines::KEEP_HINT)
        }
    }

    /// Run `cmd` in the work folder with `run_with_limit`, stdout and stderr into `log` (a
    /// file name in the folder); `what` names the program in messages. A failure is an
    /// engine error of `engine`: a run past its limit carries `tail()` (the log's last
    /// lines), and in a temporary folder the message says how to keep it.
    pub fn run(
        &self,
        mut cmd: Command,
        (limit, log, what): (Duration, &str, &str),
        engine: &str,
        tail: impl Fn() -> String,
    ) -> crate::error::Result<Outcome> {
        let err = |message: String, log_tail: String| crate::error::Error::Engine {
            engine: engine.to_string(),
            message: self.hint(self.scrub(message)),
            log_tail,
        };
        cmd.current_dir(&self.dir);
        match run_with_limit(&mut cmd, limit, &self.dir.join(log), what) {
            Ok(o) => Ok(o),
            Err(f @ Failure::TimedOut { .. }) => Err(err(f.to_string(), tail())),
            Err(f) => Err(err(f.to_string(), String::new())),
        }
    }
}

/// One line of the process table.
#[derive(Debug, Clone, Copy)]
struct Proc {
    pid: u32,
    ppid: u32,
    pgrp: u32,
    zombie: bool,
}

/// The process table from `/proc/PID/stat`.
fn processes() -> Vec<Proc> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in rd.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if let Some(p) = stat(pid) {
            out.push(p);
        }
    }
    out
}

fn stat(pid: u32) -> Option<Proc> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) state ppid pgrp ...": comm may hold spaces and parentheses.
    let rest = &text[text.rfind(')')? + 1..];
    let mut f = rest.split_whitespace();
    let state = f.next()?;
    let ppid = f.next()?.parse().ok()?;
    let pgrp = f.next()?.parse().ok()?;
    Some(Proc {
        pid,
        ppid,
        pgrp,
        zombie: state == "Z" || state == "X",
    })
}

/// Every live descendant of any of `roots` (PPid chains), and the members of the process
/// groups led by `roots`, roots included.
fn tree_of(table: &[Proc], roots: &[u32]) -> Vec<u32> {
    let mut found: Vec<u32> = roots.to_vec();
    for p in table {
        if roots.contains(&p.pgrp) && !found.contains(&p.pid) {
            found.push(p.pid);
        }
    }
    let mut k = 0;
    while k < found.len() {
        let parent = found[k];
        for p in table {
            if p.ppid == parent && !found.contains(&p.pid) {
                found.push(p.pid);
            }
        }
        k += 1;
    }
    found
}

fn alive(pid: u32) -> bool {
    stat(pid).is_some_and(|p| !p.zombie)
}

fn signal_all(groups: &[u32], pids: &[u32], sig: libc::c_int) {
    for &g in groups {
        // SAFETY: killpg only sends a signal; a stale group id gives ESRCH.
        unsafe {
            libc::killpg(g as libc::pid_t, sig);
        }
    }
    for &p in pids {
        // SAFETY: as above, for one process.
        unsafe {
            libc::kill(p as libc::pid_t, sig);
        }
    }
}

/// SIGTERM, then after `GRACE` SIGKILL, the process groups led by `leaders` and every
/// descendant of the leaders (found before the first signal, so that orphans re-parented
/// on the way are not lost). Returns the pids signalled. Does not reap.
pub fn kill_trees(leaders: &[u32]) -> Vec<u32> {
    if leaders.is_empty() {
        return Vec::new();
    }
    let mut victims = tree_of(&processes(), leaders);
    victims.retain(|&p| stat(p).is_some());
    kill_now(leaders, &victims);
    victims
}

/// Every live descendant of pilestress (by PPid chains: with pilestress a child subreaper,
/// orphans of its children are re-parented to it and stay in its tree), SIGTERM then
/// SIGKILL. Returns the pids signalled. Does not reap.
pub fn kill_descendants() -> Vec<u32> {
    let me = std::process::id();
    let table = processes();
    let victims: Vec<u32> = tree_of(&table, &[me])
        .into_iter()
        .filter(|&p| p != me && alive(p))
        .collect();
    kill_now(&[], &victims);
    victims
}

fn kill_now(groups: &[u32], pids: &[u32]) {
    signal_all(groups, pids, libc::SIGTERM);
    let t0 = Instant::now();
    while t0.elapsed() < GRACE && pids.iter().any(|&p| alive(p)) {
        std::thread::sleep(Duration::from_millis(10));
    }
    signal_all(groups, pids, libc::SIGKILL);
}

/// Reap every exited child of pilestress (after a kill, before exiting).
pub fn reap_all() {
    let t0 = Instant::now();
    loop {
        let mut status = 0;
        // SAFETY: waitpid with a valid pointer to an int.
        let r = unsafe { libc::waitpid(-1, &mut status, libc::WNOHANG) };
        if r > 0 {
            continue;
        }
        // r == 0: children left that have not exited yet (SIGKILL is on its way).
        if r < 0 || t0.elapsed() > Duration::from_secs(2) {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Zombie children of pilestress that are not in `keep` (orphans re-parented to it), reaped.
pub(crate) fn reap_zombies_except(keep: &[u32]) {
    let me = std::process::id();
    for p in processes() {
        if p.ppid == me && p.zombie && !keep.contains(&p.pid) {
            let mut status = 0;
            // SAFETY: waitpid on one exited child of ours.
            unsafe {
                libc::waitpid(p.pid as libc::pid_t, &mut status, libc::WNOHANG);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_past_its_limit_is_killed_with_its_setsid_grandchild() {
        let d = tempfile::tempdir().unwrap();
        let pidfile = d.path().join("gc.pid");
        let mut cmd = Command::new("sh");
        cmd.arg("-c")
            .arg(format!(
                "setsid sleep 1000 & echo $! > {}; sleep 1000",
                pidfile.display()
            ))
            .current_dir(d.path());
        let t0 = Instant::now();
        let r = run_with_limit(
            &mut cmd,
            Duration::from_millis(500),
            &d.path().join("log"),
            "sh",
        );
        assert!(matches!(r, Err(Failure::TimedOut { .. })), "{r:?}");
        assert!(t0.elapsed() < Duration::from_secs(5));
        let gc: u32 = std::fs::read_to_string(&pidfile)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        let t1 = Instant::now();
        while alive(gc) && t1.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(!alive(gc), "the setsid grandchild {gc} survived");
        let msg = r.unwrap_err().to_string();
        assert!(msg.contains("time limit of 0.5 s"), "{msg}");
    }

    #[test]
    fn probe_returns_output_and_status() {
        let (st, text) = probe(
            Path::new("sh"),
            &["-c", "echo hi; echo err >&2"],
            Duration::from_secs(10),
        )
        .unwrap();
        assert!(st.success());
        assert!(text.contains("hi") && text.contains("err"), "{text}");
        assert_eq!(tail_lines("a\nb\nc", 2), "b\nc");
    }
}
