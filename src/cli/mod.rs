//! The command line: parses arguments into typed options and calls the library.

use crate::engines::{self, PeerOptions};
use crate::error::{Error, Result};
use crate::io::output::WorkLock;
use crate::io::{Kind, Out, ResultSet};
use crate::scene::Scene;
use clap::Parser;
use std::path::{Path, PathBuf};
use std::time::Duration;

mod args;
mod commands;
pub use args::*;

impl PeerArgs {
    fn options(&self, scene_file: &Path, keep: Option<&Path>) -> PeerOptions {
        PeerOptions {
            binary: self.binary.clone(),
            time_limit: Duration::from_secs(self.timeout),
            mpi: self.mpi,
            work_dir: keep.map(Path::to_path_buf),
            scene_file: scene_file.display().to_string(),
        }
    }
}

/// A `--keep` work directory under the output contract, held for one run.
struct Keep {
    out: Out,
    _lock: WorkLock,
}

impl Keep {
    /// Refuses a work directory that is, holds or lies inside the result directory (the
    /// result replaces `--out` atomically, which would take the kept files with it), then
    /// claims it (refused if it holds anything of the user's), locks it against a second
    /// run and empties it of an earlier kept run, so that the peer never reads a stale dump.
    fn prepare(keep: &Path, result: &Path, force: bool) -> Result<Keep> {
        if crate::io::output::nested(keep, result) {
            return Err(Error::Output {
                path: keep.to_path_buf(),
                message: format!(
                    "--keep must not be, contain or lie inside --out {} (the result replaces --out as a whole); choose a separate folder",
                    result.display()
                ),
            });
        }
        let out = Out::new(keep, Kind::Work, force);
        out.claim()?;
        let lock = WorkLock::take(keep)?;
        out.clear_ours()?;
        Ok(Keep { out, _lock: lock })
    }

    /// Lists what the peer wrote, so that a later `--keep` of the same folder may replace it.
    fn finish(&self) {
        let _ = self.out.record_all();
    }
}

/// Run a peer on one scene with an optional kept work directory.
fn peer_run(
    eng: &dyn engines::Engine,
    sc: &Scene,
    scene: &Path,
    args: &PeerArgs,
    keep: Option<&Path>,
    result: &Path,
) -> Result<(ResultSet, engines::ExtraFiles)> {
    let keep = keep
        .map(|k| Keep::prepare(k, result, args.force))
        .transpose()?;
    let r = eng.run_keep(
        sc,
        &args.options(scene, keep.as_ref().map(|k| k.out.dir.as_path())),
    );
    if let Some(k) = &keep {
        k.finish();
    }
    r
}

/// `--engines none` (or an empty list) asks for no peers at all.
fn without_none(engines: Vec<String>) -> Vec<String> {
    engines
        .into_iter()
        .filter(|e| !e.is_empty() && e != "none")
        .collect()
}

/// Scene files of a folder, sorted by name (deterministic export order).
pub fn scene_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|source| Error::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    Ok(v)
}

/// Scenes an export skipped, with the reason.
pub type Skipped = Vec<(String, String)>;

/// Export every scene of `dir` into `out/<scene name>/`; scenes the engine cannot run are
/// skipped with a message. Returns (written, skipped) scene names.
pub fn export_all(
    engine: &dyn engines::Engine,
    dir: &Path,
    out: &Path,
    set: &[String],
    force: bool,
) -> Result<(Vec<String>, Skipped)> {
    let mut done = Vec::new();
    let mut skipped = Vec::new();
    // Every deck folder is checked before any is written: a refusal leaves all as they were.
    let mut scenes = Vec::new();
    for f in scene_files(dir)? {
        let sc = Scene::load(&f, set)?;
        let target = Out::new(out.join(sc.display_name()), Kind::Deck, force);
        target.check()?;
        scenes.push((f, sc, target));
    }
    for (_, sc, target) in scenes {
        let name = sc.display_name();
        if engine.supports(&sc).is_ok() {
            target.claim()?;
        }
        match engine.export(&sc, &target.dir) {
            Ok(_) => {
                target.record_all()?;
                done.push(name)
            }
            Err(Error::Engine { message, .. }) => skipped.push((name, message)),
            // A scene whose start is invalid has no deck in any engine.
            Err(e @ Error::InitialState { .. }) => skipped.push((name, e.to_string())),
            Err(e) => return Err(e),
        }
    }
    Ok((done, skipped))
}

/// What a finished run prints; `peer` adds the engine's name and the result's notes (a
/// native run prints neither, as it always has).
fn print_summary(res: &ResultSet, out: &Path, peer: bool) {
    let s = &res.summary;
    println!(
        "{}{}: {} particles, {} steps, {:.2} s wall, {}",
        s.scene,
        if peer {
            format!(" [{}]", s.engine)
        } else {
            String::new()
        },
        s.n_particles,
        s.steps,
        s.wall_seconds,
        if s.converged {
            "static"
        } else {
            "NOT CONVERGED"
        }
    );
    println!("  {}", s.converged_by);
    println!(
        "  base force / weight - 1 = {:.2e}, virial error {:.2e}, max overlap {:.2e} d0",
        (s.invariants.base_force - s.invariants.weight) / s.invariants.weight,
        s.invariants.virial_error,
        s.max_overlap_over_d0
    );
    match res.threads {
        [0, 0] => {}
        [_, 0] => println!(
            "  threads: one (two asked for; below 1024 listed pairs the step stays on one)"
        ),
        [one, two] => println!(
            "  threads: two on {:.1} % of the steps, one on the rest (the faster way, timed as it ran)",
            100.0 * two as f64 / (one + two) as f64
        ),
    }
    if peer {
        for n in &s.notes {
            println!("  note: {n}");
        }
    }
    println!("  results in {}", out.display());
}

/// `pilestress peer ENGINE SCENE --out DIR ...`: run the scene in the peer and write the
/// result with the peer's log atomically (nothing is written when the run fails). Exit
/// status 0 static, 2 not converged.
pub fn run_peer(engine: &str, scene: &Path, out: &Path, args: &PeerArgs) -> Result<i32> {
    let eng = engines::by_name(engine)?;
    let sc = Scene::load(scene, &args.set)?;
    let target = Out::new(out, Kind::Result, args.force);
    target.check()?;
    let (res, extra) = peer_run(eng.as_ref(), &sc, scene, args, args.keep.as_deref(), out)?;
    let mut files = res.files_for(out)?;
    let mut refs: Vec<(&str, &[u8])> = files.iter_mut().map(|(n, b)| (*n, b.as_slice())).collect();
    for (n, b) in &extra {
        refs.push((n.as_str(), b.as_slice()));
    }
    crate::io::write_dir_atomic(&target, &refs)?;
    print_summary(&res, out, true);
    Ok(if res.summary.converged { 0 } else { 2 })
}

/// Exit status: 0 success, 1 error, 2 "ran but did not converge / did not agree". Each
/// subcommand is one function of `commands`.
pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Run(a) => commands::run(a),
        Command::Bench(a) => commands::bench(a),
        Command::Figures(a) => commands::figures(a),
        Command::Validate(a) => commands::validate(a),
        Command::Compare(a) => commands::compare(a),
        Command::Export(a) => commands::export(a),
        Command::Peer(a) => run_peer(&a.engine, &a.scene, &a.out, &a.peer),
        Command::Fields(a) => commands::fields(a),
        Command::Pin(a) => commands::pin(a),
    }
}

/// Parses the command line and runs it. Exit status: 0 success, 1 error — usage errors
/// included (clap's own status 2 would read as "did not converge / disagree") — and 2 only
/// for a run that did not converge or a comparison that disagrees.
pub fn main_exit() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return match e.kind() {
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion => 0,
                _ => 1,
            };
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
