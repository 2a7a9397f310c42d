//! How a peer's binary is named and found: the one registry entry the command line reads
//! (the `--bin` alias, the environment variable, the names on PATH) and the one lookup every
//! adapter uses, so that a new peer states these facts once, in its own file.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The facts about a peer's binary: what the command line, the lookup and the messages need.
#[derive(Debug, Clone, Copy)]
pub struct Binary {
    /// Engine name on the command line and in results ("lammps").
    pub engine: &'static str,
    /// The code's own name in prose ("LAMMPS").
    pub title: &'static str,
    /// Environment variable naming the binary ("PILESTRESS_LMP").
    pub env_var: &'static str,
    /// Names of the binary on PATH; the first names the program in messages.
    pub names: &'static [&'static str],
    /// The alias of `--bin` that names this binary ("lmp" for `--lmp`).
    pub flag: &'static str,
    /// The Debian package that installs it.
    pub package: &'static str,
}

impl Binary {
    fn err(&self, message: String) -> Error {
        Error::Engine {
            engine: self.engine.into(),
            message,
            log_tail: String::new(),
        }
    }

    /// The binary named (`explicit`, then the environment variable, then PATH), checked:
    /// Ok(None) if none was named or found, an error if the one named is not an executable.
    pub fn checked(&self, explicit: Option<&Path>) -> Result<Option<PathBuf>> {
        checked_binary(explicit, self.env_var, self.names)
            .map_err(|m| self.err(format!("the {} binary {m}", self.title)))
    }

    /// `checked`, and an error saying every way to name the binary if none was found.
    pub fn require(&self, explicit: Option<&Path>) -> Result<PathBuf> {
        self.checked(explicit)?.ok_or_else(|| {
            self.err(format!(
                "the {t} binary was not found: pass --{} PATH, set ${}, or install {t} (Debian: apt-get install {}) so that `{}` is on PATH",
                self.flag, self.env_var, self.package, self.names[0], t = self.title
            ))
        })
    }
}

/// A peer binary as found: the path to run (absolute), the path as the user typed it, and
/// where it came from ("--bin", "$PILESTRESS_LMP" or "PATH").
struct Found {
    path: PathBuf,
    given: PathBuf,
    source: String,
}

/// A binary named on PATH, if one of the folders holds it.
fn on_path(names: &[&str]) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for n in names {
            let c = dir.join(n);
            if c.is_file() {
                return Some(if c.is_absolute() { c } else { absolute(&c) });
            }
        }
    }
    None
}

/// `p` against the current folder (the child runs in its work folder and could not find
/// a relative path). A bare name (no `/`) is looked up on PATH first, as a shell would.
fn absolute(p: &Path) -> PathBuf {
    if p.is_absolute() {
        return p.to_path_buf();
    }
    if !p.as_os_str().to_string_lossy().contains('/') {
        if let Some(f) = p.to_str().and_then(|n| on_path(&[n])) {
            return f;
        }
    }
    std::env::current_dir().unwrap_or_default().join(p)
}

fn lookup(explicit: Option<&Path>, env_var: &str, names: &[&str]) -> Option<Found> {
    if let Some(p) = explicit {
        return Some(Found {
            path: absolute(p),
            given: p.to_path_buf(),
            source: "--bin".into(),
        });
    }
    if let Ok(v) = std::env::var(env_var) {
        if !v.is_empty() {
            let p = PathBuf::from(v);
            return Some(Found {
                path: absolute(&p),
                given: p,
                source: format!("${env_var}"),
            });
        }
    }
    on_path(names).map(|p| Found {
        given: p.clone(),
        path: p,
        source: "PATH".into(),
    })
}

/// Find a peer binary: explicit path, then the environment variable, then PATH. The path
/// returned is absolute: a relative one is resolved against the current folder now.
pub fn find_binary(explicit: Option<&Path>, env_var: &str, names: &[&str]) -> Option<PathBuf> {
    lookup(explicit, env_var, names).map(|f| f.path)
}

/// `find_binary`, checked: Ok(None) if no binary was named or found; an error (a sentence
/// to follow "the LAMMPS binary ") if the one named is not an executable file, naming the
/// path as given and where it came from.
pub fn checked_binary(
    explicit: Option<&Path>,
    env_var: &str,
    names: &[&str],
) -> std::result::Result<Option<PathBuf>, String> {
    use std::os::unix::fs::PermissionsExt;
    let Some(f) = lookup(explicit, env_var, names) else {
        return Ok(None);
    };
    let named = if f.given == f.path {
        format!("{} (from {})", f.given.display(), f.source)
    } else {
        format!(
            "{} (from {}, resolved to {})",
            f.given.display(),
            f.source,
            f.path.display()
        )
    };
    match std::fs::metadata(&f.path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(format!("{named} does not exist"))
        }
        Err(e) => Err(format!("{named} cannot be read: {e}")),
        Ok(m) if m.is_dir() => Err(format!("{named} is a directory, not an executable")),
        Ok(m) if m.permissions().mode() & 0o111 == 0 => Err(format!(
            "{named} is not executable (chmod +x it, or name the program itself)"
        )),
        Ok(_) => Ok(Some(f.path)),
    }
}
