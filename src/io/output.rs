//! Output locations: the one contract every command that writes follows, so that pilestress
//! never destroys what it did not write.
//!
//! Every directory pilestress writes holds a marker file, `.pilestress`, that names the kind
//! of output (result, report, figures, bench, deck, work) and lists the top-level entries
//! pilestress put there. With it:
//! - a missing or empty directory is created and written;
//! - a directory whose marker has the same kind and whose every entry is listed is
//!   pilestress's own: it is replaced atomically (results, reports, bench) or updated file by
//!   file (figures, decks, work directories);
//! - anything else is refused before the run starts, naming what is in the way: an existing
//!   file, a non-empty directory without a marker, a marked directory of another kind, or a
//!   marked directory holding entries pilestress did not write. `--force` writes pilestress's
//!   files into such a directory one by one and still never touches an entry it does not
//!   replace.
//!
//! Result directories written before markers existed are recognised by their contents (the
//! five result files, the files for other tools (`RESULT_VIEWER_FILES`) and at most a peer
//! log), so they can be replaced as before.

use crate::error::{Error, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Name of the marker file.
pub const MARKER: &str = ".pilestress";

/// The files of a result directory, and the peer logs that may sit beside them.
pub const RESULT_FILES: [&str; 5] = [
    "particles.csv",
    "contacts.csv",
    "stress.csv",
    "summary.json",
    "scene.toml",
];
/// The files for other tools (`io::formats`) every result directory also holds; a result
/// whose marker was lost is still recognised with them.
pub const RESULT_VIEWER_FILES: [&str; 3] = ["particles.xyz", "particles.vtp", "contacts.vtp"];
const LEGACY_EXTRAS: [&str; 4] = ["lammps.log", "liggghts.log", "yade.log", "log.lammps"];
/// The files of the input decks `export` writes (LAMMPS-family and YADE).
const DECK_FILES: [&str; 7] = [
    "in.pile",
    "data.pile",
    "pile.py",
    "driver.py",
    "params.py",
    "initial.csv",
    "scene.toml",
];

/// What a directory holds; a marked directory is only replaced by output of its own kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A result directory (`run`, `peer`, `pin`).
    Result,
    /// A validation report (`validate --report`).
    Report,
    /// The figure set (`figures --out`).
    Figures,
    /// Bench tables and charts (`bench --out`).
    Bench,
    /// An input deck (`export`).
    Deck,
    /// A peer's working directory (`--keep`).
    Work,
    /// Coarse-grained fields (`fields --out`).
    Fields,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Result => "result",
            Kind::Report => "report",
            Kind::Figures => "figures",
            Kind::Bench => "bench",
            Kind::Deck => "deck",
            Kind::Work => "work",
            Kind::Fields => "fields",
        }
    }

    fn parse(s: &str) -> Option<Kind> {
        [
            Kind::Result,
            Kind::Report,
            Kind::Figures,
            Kind::Bench,
            Kind::Deck,
            Kind::Work,
            Kind::Fields,
        ]
        .into_iter()
        .find(|k| k.name() == s)
    }
}

/// An output location with its contract: where, what kind, and whether `--force` was given.
#[derive(Debug, Clone)]
pub struct Out {
    pub dir: PathBuf,
    pub kind: Kind,
    pub force: bool,
}

/// What is at an output location now.
#[derive(Debug)]
enum State {
    /// Nothing there, or an empty directory.
    Free,
    /// A directory pilestress wrote, of this kind, with every entry listed.
    Ours,
    /// A directory that must not be replaced; the reason, for the message.
    Foreign(String),
    /// Not a directory at all.
    File,
}

/// The marker's contents: the kind and the listed top-level entries.
fn read_marker(dir: &Path) -> Option<(Option<Kind>, BTreeSet<String>)> {
    let text = std::fs::read_to_string(dir.join(MARKER)).ok()?;
    let mut lines = text.lines();
    let kind = lines
        .next()
        .and_then(|l| l.strip_prefix("pilestress output: "))
        .and_then(|k| Kind::parse(k.trim()));
    let entries = lines
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.to_string())
        .collect();
    Some((kind, entries))
}

fn marker_text(kind: Kind, entries: &BTreeSet<String>) -> String {
    let mut s = format!(
        "pilestress output: {}\n# Written by pilestress {}. pilestress replaces this directory only while every\n# entry in it is listed below; anything else in it is never touched.\n",
        kind.name(),
        env!("CARGO_PKG_VERSION")
    );
    for e in entries {
        s.push_str(e);
        s.push('\n');
    }
    s
}

/// Top-level entries of a directory other than the marker, sorted.
fn entries(dir: &Path) -> Result<Vec<String>> {
    let rd = std::fs::read_dir(dir).map_err(|source| Error::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut v: Vec<String> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        // The marker, the lock of a work directory and temporaries of a killed run are
        // pilestress's own bookkeeping.
        .filter(|n| !n.starts_with(MARKER))
        .collect();
    v.sort();
    Ok(v)
}

fn list(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(5).map(|s| s.as_str()).collect();
    let more = names.len().saturating_sub(5);
    if more > 0 {
        format!("{} and {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

impl Out {
    pub fn new(dir: impl Into<PathBuf>, kind: Kind, force: bool) -> Out {
        Out {
            dir: dir.into(),
            kind,
            force,
        }
    }

    fn state(&self) -> Result<State> {
        let dir = &self.dir;
        let meta = match std::fs::symlink_metadata(dir) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(State::Free),
            Err(source) => {
                return Err(Error::Read {
                    path: dir.clone(),
                    source,
                })
            }
        };
        if !meta.is_dir() {
            // A symlink to a directory is followed (a user's own layout); anything else is a file.
            if !(meta.file_type().is_symlink() && dir.is_dir()) {
                return Ok(State::File);
            }
        }
        let names = entries(dir)?;
        match read_marker(dir) {
            Some((Some(kind), listed)) => {
                if kind != self.kind {
                    return Ok(State::Foreign(format!(
                        "it is a pilestress {} directory, not a {} directory",
                        kind.name(),
                        self.kind.name()
                    )));
                }
                let foreign: Vec<String> =
                    names.into_iter().filter(|n| !listed.contains(n)).collect();
                if foreign.is_empty() {
                    Ok(State::Ours)
                } else {
                    Ok(State::Foreign(format!(
                        "it holds entries pilestress did not write: {}",
                        list(&foreign)
                    )))
                }
            }
            Some((None, _)) => Ok(State::Foreign(format!(
                "its {MARKER} marker is not one pilestress wrote"
            ))),
            None if names.is_empty() => Ok(State::Free),
            None if self.kind == Kind::Result && is_legacy_result(&names) => Ok(State::Ours),
            None if is_legacy_collection(self.kind, &names) => Ok(State::Ours),
            None if self.kind == Kind::Deck
                && names.iter().all(|n| DECK_FILES.contains(&n.as_str())) =>
            {
                Ok(State::Ours)
            }
            None => Ok(State::Foreign(format!(
                "it is not empty ({}) and is not a pilestress {} directory (no {MARKER} marker)",
                list(&names),
                self.kind.name()
            ))),
        }
    }

    /// Checks, before a long run, that this location can be written under the contract:
    /// nothing of the user's is in the way, and the place is writable.
    pub fn check(&self) -> Result<()> {
        match self.state()? {
            State::File => Err(Error::Output {
                path: self.dir.clone(),
                message: "exists and is a file, not a directory; pilestress does not replace files it did not write: choose another location".into(),
            }),
            State::Foreign(why) if !self.force => Err(Error::Output {
                path: self.dir.clone(),
                message: format!(
                    "refusing to write here: {why}. Nothing was changed. Choose a new or empty directory, or pass --force to write pilestress's {} files into it (other entries are left untouched)",
                    self.kind.name()
                ),
            }),
            _ => self.check_writable(),
        }
    }

    /// Can a directory be made where the output goes? Tried with a temporary directory in
    /// the nearest existing ancestor (or in the directory itself when it exists).
    fn check_writable(&self) -> Result<()> {
        let mut at = if self.dir.is_dir() {
            self.dir.clone()
        } else {
            parent_of(&self.dir)
        };
        while !at.exists() {
            let up = parent_of(&at);
            if up == at {
                break;
            }
            at = up;
        }
        if !at.is_dir() {
            return Err(Error::Output {
                path: self.dir.clone(),
                message: format!("{} is not a directory", at.display()),
            });
        }
        tempfile::Builder::new()
            .prefix(".pilestress-probe-")
            .tempdir_in(&at)
            .map(drop)
            .map_err(|source| Error::Write {
                path: self.dir.clone(),
                source,
            })
    }

    /// Writes exactly `files` (names relative to the directory), replacing a previous
    /// output of this kind atomically: the directory has either its old content or all
    /// the new files. Under `--force` into a directory that is not pilestress's, each file
    /// is written atomically in place and nothing else in the directory is touched.
    pub fn write_all(&self, files: &[(&str, &[u8])]) -> Result<()> {
        self.check()?;
        let mut listed = BTreeSet::new();
        for (name, _) in files {
            check_relative(name, &self.dir)?;
            listed.insert(top_level(name));
        }
        match self.state()? {
            State::Free | State::Ours => {
                let parent = parent_of(&self.dir);
                std::fs::create_dir_all(&parent).map_err(|source| Error::Write {
                    path: parent.clone(),
                    source,
                })?;
                let tmp = tempfile::Builder::new()
                    .prefix(".pilestress-tmp-")
                    .tempdir_in(&parent)
                    .map_err(|source| Error::Write {
                        path: parent.clone(),
                        source,
                    })?;
                let _guard = crate::interrupt::register_temp(tmp.path());
                for (name, bytes) in files {
                    write_into(tmp.path(), &self.dir, name, bytes)?;
                }
                let marker = marker_text(self.kind, &listed);
                write_into(tmp.path(), &self.dir, MARKER, marker.as_bytes())?;
                replace_dir(tmp, &self.dir)
            }
            State::Foreign(_) => {
                // --force: file by file, never removing anything.
                for (name, bytes) in files {
                    write_file_atomic(&self.dir.join(name), bytes)?;
                }
                Ok(())
            }
            State::File => unreachable!("check() refuses a file"),
        }
    }

    /// Prepares a directory that is filled file by file (figures, decks, work directories):
    /// checks it, creates it and writes its marker. Call before the run.
    pub fn claim(&self) -> Result<()> {
        self.check()?;
        if let State::Foreign(_) = self.state()? {
            // --force into a foreign directory: no marker, so it is never taken for ours.
            return std::fs::create_dir_all(&self.dir).map_err(|source| Error::Write {
                path: self.dir.clone(),
                source,
            });
        }
        std::fs::create_dir_all(&self.dir).map_err(|source| Error::Write {
            path: self.dir.clone(),
            source,
        })?;
        if read_marker(&self.dir).is_none() {
            let listed: BTreeSet<String> = entries(&self.dir)?.into_iter().collect();
            write_file_atomic(
                &self.dir.join(MARKER),
                marker_text(self.kind, &listed).as_bytes(),
            )?;
        }
        Ok(())
    }

    /// Writes one file (name relative to the directory, subfolders allowed) atomically into
    /// a claimed directory and lists its top-level entry in the marker.
    pub fn write_file(&self, name: &str, bytes: &[u8]) -> Result<()> {
        check_relative(name, &self.dir)?;
        write_file_atomic(&self.dir.join(name), bytes)?;
        self.record(&[top_level(name)])
    }

    /// Lists entries (written by pilestress or a peer it ran) in the marker of a claimed
    /// directory; a directory without a marker (--force into a foreign one) stays unmarked.
    pub fn record(&self, names: &[String]) -> Result<()> {
        static LOCK: Mutex<()> = Mutex::new(());
        let _l = LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let Some((Some(kind), mut listed)) = read_marker(&self.dir) else {
            return Ok(());
        };
        let before = listed.len();
        listed.extend(names.iter().cloned());
        if listed.len() == before {
            return Ok(());
        }
        write_file_atomic(
            &self.dir.join(MARKER),
            marker_text(kind, &listed).as_bytes(),
        )
    }

    /// Lists every entry now in a claimed directory (after a peer wrote into it).
    pub fn record_all(&self) -> Result<()> {
        let names = entries(&self.dir)?;
        self.record(&names)
    }

    /// Empties a claimed work directory of this kind that pilestress wrote (every entry
    /// listed), so that a peer never reads a stale dump of an earlier run.
    pub fn clear_ours(&self) -> Result<()> {
        if let State::Ours = self.state()? {
            for n in entries(&self.dir)? {
                let p = self.dir.join(&n);
                let r = if p.is_dir() && !p.is_symlink() {
                    std::fs::remove_dir_all(&p)
                } else {
                    std::fs::remove_file(&p)
                };
                r.map_err(|source| Error::Write { path: p, source })?;
            }
            write_file_atomic(
                &self.dir.join(MARKER),
                marker_text(self.kind, &BTreeSet::new()).as_bytes(),
            )?;
        }
        Ok(())
    }
}

/// A work directory held by one run: a second run given the same `--keep` is refused
/// while the first is alive (a lock file naming its pid; a stale lock is taken over).
pub struct WorkLock {
    path: PathBuf,
}

impl WorkLock {
    pub fn take(dir: &Path) -> Result<WorkLock> {
        use std::io::Write;
        let path = dir.join(format!("{MARKER}.lock"));
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    let _ = writeln!(f, "{}", std::process::id());
                    return Ok(WorkLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let pid: Option<u32> = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| t.trim().parse().ok());
                    let alive = pid.is_some_and(|p| Path::new(&format!("/proc/{p}")).exists());
                    if alive {
                        return Err(Error::Output {
                            path: dir.to_path_buf(),
                            message: format!(
                                "is the --keep directory of another pilestress run (pid {}) that is still running; give each run its own --keep",
                                pid.unwrap_or(0)
                            ),
                        });
                    }
                    let _ = std::fs::remove_file(&path);
                }
                Err(source) => return Err(Error::Write { path, source }),
            }
        }
        Err(Error::Output {
            path: dir.to_path_buf(),
            message: "cannot take the lock of this --keep directory".into(),
        })
    }
}

impl Drop for WorkLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// `p` as an absolute path with `.` and `..` resolved, following the symlinks of the part
/// that exists (so that two spellings of one place compare equal).
pub fn absolute(p: &Path) -> PathBuf {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            std::path::Component::ParentDir => {
                out.pop();
            }
            std::path::Component::CurDir => {}
            other => out.push(other),
        }
    }
    // Canonicalise the longest existing prefix.
    let mut head = out.clone();
    let mut tail = Vec::new();
    while !head.exists() {
        match head.file_name() {
            Some(n) => tail.push(n.to_os_string()),
            None => break,
        }
        if !head.pop() {
            break;
        }
    }
    let mut r = std::fs::canonicalize(&head).unwrap_or(head);
    for n in tail.iter().rev() {
        r.push(n);
    }
    r
}

/// True when `a` and `b` are the same place or one lies inside the other.
pub fn nested(a: &Path, b: &Path) -> bool {
    let (a, b) = (absolute(a), absolute(b));
    a.starts_with(&b) || b.starts_with(&a)
}

/// A result directory from before markers: the result files and at most peer logs.
fn is_legacy_result(names: &[String]) -> bool {
    names.iter().any(|n| n == "summary.json")
        && names.iter().all(|n| {
            RESULT_FILES.contains(&n.as_str())
                || RESULT_VIEWER_FILES.contains(&n.as_str())
                || LEGACY_EXTRAS.contains(&n.as_str())
        })
}

/// A report, bench or figures directory from before markers: its signature file, and only
/// the kinds of files those commands write (figures also its `ensembles/` folder).
fn is_legacy_collection(kind: Kind, names: &[String]) -> bool {
    let signature = match kind {
        Kind::Report => "validation.json",
        Kind::Bench => "bench.json",
        Kind::Figures => "claims.md",
        _ => return false,
    };
    let written = |n: &String| {
        (kind == Kind::Figures && n == "ensembles")
            || [".svg", ".csv", ".md", ".html", ".json", ".png"]
                .iter()
                .any(|e| n.ends_with(e))
    };
    names.iter().any(|n| n == signature) && names.iter().all(written)
}

fn top_level(name: &str) -> String {
    name.split('/').next().unwrap_or(name).to_string()
}

/// A file name inside an output directory must stay inside it.
fn check_relative(name: &str, dir: &Path) -> Result<()> {
    let p = Path::new(name);
    let ok = !name.is_empty()
        && p.components()
            .all(|c| matches!(c, std::path::Component::Normal(_)));
    if ok {
        Ok(())
    } else {
        Err(Error::Output {
            path: dir.to_path_buf(),
            message: format!("refusing to write {name:?}: it would leave the directory"),
        })
    }
}

fn parent_of(p: &Path) -> PathBuf {
    match p.parent() {
        Some(q) if !q.as_os_str().is_empty() => q.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn write_into(tmp: &Path, dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    let p = tmp.join(name);
    if let Some(sub) = p.parent() {
        std::fs::create_dir_all(sub).map_err(|source| Error::Write {
            path: dir.join(name),
            source,
        })?;
    }
    std::fs::write(&p, bytes).map_err(|source| Error::Write {
        path: dir.join(name),
        source,
    })
}

/// Move a finished temporary directory to `dir`, replacing what was there (the caller has
/// checked that it is pilestress's own).
fn replace_dir(tmp: tempfile::TempDir, dir: &Path) -> Result<()> {
    let kept = tmp.keep();
    let fail = |source| Error::Write {
        path: dir.to_path_buf(),
        source,
    };
    if dir.exists() {
        let old = tempfile::Builder::new()
            .prefix(".pilestress-old-")
            .tempdir_in(parent_of(dir))
            .map_err(fail)?
            .keep();
        let aside = old.join("old");
        // The swap is one critical section: an interrupt waits for it, so it finds the old
        // result in place or the new one, never the old one moved aside.
        let swapped = crate::interrupt::critical(|| {
            std::fs::rename(dir, &aside)?;
            if let Err(e) = std::fs::rename(&kept, dir) {
                // Put the old content back: the contract is old or new, never neither.
                let _ = std::fs::rename(&aside, dir);
                return Err(e);
            }
            Ok(())
        });
        // What is left is pilestress's own garbage: removed, also if interrupted now.
        let _g = crate::interrupt::register_temp(&old);
        let _k = crate::interrupt::register_temp(&kept);
        let _ = std::fs::remove_dir_all(&old);
        if swapped.is_err() {
            let _ = std::fs::remove_dir_all(&kept);
        }
        swapped.map_err(fail)
    } else {
        std::fs::rename(&kept, dir).map_err(|source| {
            let _ = std::fs::remove_dir_all(&kept);
            fail(source)
        })
    }
}

/// Write one file atomically (temporary file in the same directory, then rename).
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let parent = parent_of(path);
    std::fs::create_dir_all(&parent).map_err(|source| Error::Write {
        path: parent.clone(),
        source,
    })?;
    if path.is_dir() {
        return Err(Error::Output {
            path: path.to_path_buf(),
            message: "is a directory; pilestress writes a file there".into(),
        });
    }
    let mut f = tempfile::Builder::new()
        .prefix(".pilestress-tmp-")
        .tempfile_in(&parent)
        .map_err(|source| Error::Write {
            path: path.to_path_buf(),
            source,
        })?;
    let _g = crate::interrupt::register_temp(f.path());
    f.write_all(bytes).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })?;
    f.persist(path).map_err(|e| Error::Write {
        path: path.to_path_buf(),
        source: e.error,
    })?;
    Ok(())
}

/// A single output file (`compare --json`): an existing file is replaced only if pilestress
/// wrote it (`"pilestress"` key of a JSON object), never a directory or another file.
pub fn check_json_file(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::Output {
            path: path.to_path_buf(),
            message: "is a directory; --json names a file".into(),
        });
    }
    if path.exists() {
        let ours = std::fs::read_to_string(path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v.get("pilestress").is_some());
        if !ours {
            return Err(Error::Output {
                path: path.to_path_buf(),
                message: "exists and is not a comparison pilestress wrote; refusing to replace it (choose another --json path or remove it)".into(),
            });
        }
    }
    let probe = Out::new(parent_of(path), Kind::Report, true);
    probe.check_writable()
}
