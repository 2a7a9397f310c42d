//! Stopping cleanly on Ctrl-C, SIGTERM and SIGHUP.
//!
//! `install` (called first thing in `main`) makes pilestress a child subreaper (orphans of
//! its children are re-parented to it, not to init) and starts a thread that waits for
//! SIGINT, SIGTERM and SIGHUP. On a signal it kills every registered child process tree
//! (`ChildGuard`, registered by `engines::process`), then every other descendant of
//! pilestress (mpirun ranks and `setsid` grandchildren that left their group), reaps them,
//! runs every registered clean-up (`register_cleanup`: what a killed child leaves outside its
//! work folder), removes every registered temporary path (`TempGuard`), says on one stderr line what it
//! killed and removed, and exits 130 (SIGINT), 143 (SIGTERM) or 129 (SIGHUP).
//!
//! A result directory being written is never half-replaced: atomic writes rename only at
//! their end, and the temporary folder they write into is registered here.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard};

struct Registry {
    next: u64,
    /// Running children (each leads its own process group), by guard id.
    children: Vec<(u64, u32)>,
    /// Temporary paths to remove on an interrupt, by guard id.
    temps: Vec<(u64, PathBuf)>,
    /// Clean-ups of what a killed child leaves outside its work folder (YADE's own folder
    /// in /tmp), run after the children are killed and before the paths are removed (they
    /// may read what the child wrote in its work folder), by guard id.
    cleanups: Vec<(u64, Cleanup)>,
}

/// A clean-up run by the signal thread; returns the path it removed, if any.
type Cleanup = Box<dyn Fn() -> Option<PathBuf> + Send>;

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    next: 0,
    children: Vec::new(),
    temps: Vec::new(),
    cleanups: Vec::new(),
});
/// Set (under the registry lock) when a signal is being handled.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// Whether `install` ran (pilestress is a subreaper and owns its orphans).
static INSTALLED: AtomicBool = AtomicBool::new(false);

fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|p| p.into_inner())
}

/// A temporary path removed if pilestress is interrupted while the guard lives. Dropping it
/// only unregisters the path: removing it in the normal course is its owner's job.
#[must_use = "the path is unregistered when the guard is dropped"]
#[derive(Debug)]
pub struct TempGuard {
    id: u64,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        let mut r = registry();
        r.temps.retain(|(id, _)| *id != self.id);
        r.cleanups.retain(|(id, _)| *id != self.id);
    }
}

/// A running child process (leader of its own process group), killed with its whole tree
/// if pilestress is interrupted while the guard lives.
#[must_use = "the child is unregistered when the guard is dropped"]
#[derive(Debug)]
pub struct ChildGuard {
    id: u64,
    pid: u32,
}

impl ChildGuard {
    /// The registered child's pid (= its process group id).
    pub fn pid(&self) -> u32 {
        self.pid
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        registry().children.retain(|(id, _)| *id != self.id);
    }
}

/// Register a temporary file or folder to be removed if pilestress is interrupted.
pub fn register_temp(path: &Path) -> TempGuard {
    let mut r = registry();
    r.next += 1;
    let id = r.next;
    r.temps.push((id, path.to_path_buf()));
    TempGuard { id }
}

/// Register a clean-up to run if pilestress is interrupted while the guard lives: after the
/// children are killed (so it sees what they left) and before the temporary paths are
/// removed. `f` returns the path it removed, if any (named in the message). Dropping the guard
/// only unregisters it. `f` must not touch this registry.
pub fn register_cleanup(f: impl Fn() -> Option<PathBuf> + Send + 'static) -> TempGuard {
    let mut r = registry();
    r.next += 1;
    let id = r.next;
    r.cleanups.push((id, Box::new(f)));
    TempGuard { id }
}

/// Spawn `cmd` and register the child, in one step under the registry lock (so that an
/// interrupt never misses a child that is being started). The command should start its own
/// process group (`process_group(0)`): the group is what is killed. Once an interrupt is
/// being handled this never returns (the signal thread is ending pilestress).
pub fn spawn(cmd: &mut Command) -> std::io::Result<(Child, ChildGuard)> {
    let mut r = registry();
    if INTERRUPTED.load(Ordering::SeqCst) {
        drop(r);
        park_forever();
    }
    let child = cmd.spawn()?;
    r.next += 1;
    let id = r.next;
    let pid = child.id();
    r.children.push((id, pid));
    Ok((child, ChildGuard { id, pid }))
}

/// Run `f` with interrupts held off: the signal thread waits for it to finish before it
/// cleans up. For the few renames that swap a finished result into place, so that an
/// interrupt sees either the old directory or the new one, never the old one moved aside.
/// `f` must be short and must not register anything (the registry is locked meanwhile).
pub fn critical<R>(f: impl FnOnce() -> R) -> R {
    let r = registry();
    if INTERRUPTED.load(Ordering::SeqCst) {
        drop(r);
        park_forever();
    }
    let out = f();
    drop(r);
    out
}

/// Whether a signal is being handled (pilestress is about to exit).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Block this thread forever if a signal is being handled: a child that died because the
/// signal thread killed it must not be reported as a peer failure (or let `main` exit with
/// another code) while that thread cleans up and exits.
pub fn park_if_interrupted() {
    if interrupted() {
        park_forever();
    }
}

fn park_forever() -> ! {
    loop {
        std::thread::park();
    }
}

/// Reap zombie orphans re-parented to pilestress (it is a subreaper) that are not running
/// children of its own. Does nothing unless `install` ran.
pub fn reap_orphans() {
    if !INSTALLED.load(Ordering::SeqCst) {
        return;
    }
    let r = registry();
    let keep: Vec<u32> = r.children.iter().map(|c| c.1).collect();
    crate::engines::process::reap_zombies_except(&keep);
    drop(r);
}

/// Become a child subreaper and start the signal thread (SIGINT, SIGTERM, SIGHUP). Call
/// once, at the start of `main`.
pub fn install() {
    #[cfg(target_os = "linux")]
    // SAFETY: prctl(PR_SET_CHILD_SUBREAPER, 1) changes only how orphans are re-parented.
    unsafe {
        libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0);
    }
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("pilestress: warning: cannot handle interrupts cleanly: {e}");
            return;
        }
    };
    INSTALLED.store(true, Ordering::SeqCst);
    let started = std::thread::Builder::new()
        .name("pilestress-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                handle(sig);
            }
        });
    if let Err(e) = started {
        eprintln!("pilestress: warning: cannot handle interrupts cleanly: {e}");
    }
}

fn handle(sig: i32) -> ! {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let (name, code) = match sig {
        SIGINT => ("SIGINT", 130),
        SIGTERM => ("SIGTERM", 143),
        SIGHUP => ("SIGHUP", 129),
        _ => ("a signal", 128 + sig),
    };
    // The lock is held to the end: nothing can start or unregister meanwhile.
    let r = registry();
    INTERRUPTED.store(true, Ordering::SeqCst);
    let leaders: Vec<u32> = r.children.iter().map(|c| c.1).collect();
    let mut killed = crate::engines::process::kill_trees(&leaders);
    for p in crate::engines::process::kill_descendants() {
        if !killed.contains(&p) {
            killed.push(p);
        }
    }
    crate::engines::process::reap_all();
    let mut removed: Vec<String> = r
        .cleanups
        .iter()
        .filter_map(|(_, f)| f())
        .map(|p| p.display().to_string())
        .collect();
    for (_, p) in &r.temps {
        let gone = if p.is_dir() {
            std::fs::remove_dir_all(p).is_ok()
        } else {
            std::fs::remove_file(p).is_ok()
        };
        if gone {
            removed.push(p.display().to_string());
        }
    }
    let what_killed = if killed.is_empty() {
        "no child process to kill".to_string()
    } else {
        let pids: Vec<String> = killed.iter().map(|p| p.to_string()).collect();
        format!(
            "killed {} child process{} (pid {})",
            killed.len(),
            if killed.len() == 1 { "" } else { "es" },
            pids.join(", ")
        )
    };
    let what_removed = if removed.is_empty() {
        "no temporary files to remove".to_string()
    } else {
        format!("removed {}", removed.join(", "))
    };
    eprintln!("pilestress: interrupted by {name}: {what_killed}; {what_removed}; exiting");
    std::process::exit(code);
}
