//! The command line: parses arguments into typed options and calls the library.

use crate::compare;
use crate::engines::{self, PeerOptions};
use crate::error::{Error, Result};
use crate::io::output::WorkLock;
use crate::io::{Kind, Out, ResultSet};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use clap::Parser;
use std::path::{Path, PathBuf};
use std::time::Duration;

mod args;
pub use args::{Cli, Command, PeerArgs};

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

/// Exit status: 0 success, 1 error, 2 "ran but did not converge / did not agree".
pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Run {
            scene,
            out,
            set,
            allow_unstable,
            isa,
            force,
        } => {
            let sc = Scene::load(&scene, &set)?;
            let target = Out::new(&out, Kind::Result, force);
            target.check()?;
            let opts = RunOptions {
                allow_unstable,
                progress: true,
                scene_file: scene.display().to_string(),
                isa,
            };
            let res = solver::run(&sc, &opts)?;
            res.write_out(&target)?;
            print_summary(&res, &out, false);
            Ok(if res.summary.converged { 0 } else { 2 })
        }
        Command::Bench {
            quick,
            out,
            scenes,
            engines,
            force,
        } => {
            let opts = crate::bench::BenchOptions {
                quick,
                scenes,
                engines: without_none(engines),
                force,
            };
            let r = crate::bench::run(&opts, &out)?;
            print!("{}", crate::bench::summary_text(&r));
            println!("tables and charts in {}", out.display());
            Ok(0)
        }
        Command::Figures {
            only,
            quick,
            method,
            engine,
            out,
            force,
        } => {
            let opts = crate::figures::FigureOptions {
                quick,
                only,
                method,
                engine,
                force,
            };
            let table = crate::figures::run(&opts, &out)?;
            print!("{table}");
            println!("figures, claims.md and claims.csv in {}", out.display());
            Ok(0)
        }
        Command::Validate {
            engines,
            scenes,
            pinned,
            quick,
            report,
            claims,
            force,
            timeout,
        } => {
            let opts = crate::report::validate::ValidateOptions {
                engines: without_none(engines),
                scenes,
                pinned,
                quick,
                report: report.clone(),
                claims,
                force,
                time_limit: Duration::from_secs(timeout),
            };
            let v = crate::report::validate::run(&opts)?;
            for (e, ver) in &v.engines {
                println!("engine {e}: {ver}");
            }
            for s in &v.skipped {
                println!("skipped {s}");
            }
            for a in v.analytic.iter().filter(|a| !a.passed) {
                println!(
                    "analytic check FAILED: {} = {:e} (expected {:e} ± {:e})",
                    a.name, a.value, a.expected, a.tolerance
                );
            }
            println!(
                "{} analytic checks, {} passed",
                v.analytic.len(),
                v.analytic.iter().filter(|a| a.passed).count()
            );
            for s in &v.scenes {
                let verdicts: Vec<String> = s
                    .pairs
                    .iter()
                    .map(|p| format!("{} vs {}: {}", p.a, p.b, p.verdict))
                    .collect();
                println!(
                    "{:<34} {}{}",
                    s.scene,
                    if verdicts.is_empty() {
                        "native only".to_string()
                    } else {
                        verdicts.join("; ")
                    },
                    s.error
                        .as_ref()
                        .map(|e| format!("  ERROR: {}", e.lines().next().unwrap_or_default()))
                        .unwrap_or_default()
                );
            }
            println!(
                "{}: {}",
                if v.passed { "PASSED" } else { "FAILED" },
                crate::report::validate::describe(&report)
            );
            Ok(if v.passed { 0 } else { 2 })
        }
        Command::Compare {
            a,
            b,
            tolerance,
            sensitivity,
            remeasure,
            jitter,
            seed,
            json,
        } => compare::run_cli(&compare::CompareOptions {
            a,
            b,
            tolerance,
            sensitivity,
            remeasure,
            jitter,
            seeds: seed,
            json,
        }),
        Command::Export {
            engine,
            scene,
            all,
            out,
            set,
            force,
        } => {
            let eng = engines::by_name(&engine)?;
            match (scene, all) {
                (Some(scene), None) => {
                    let sc = Scene::load(&scene, &set)?;
                    let target = Out::new(&out, Kind::Deck, force);
                    target.claim()?;
                    let files = eng.export(&sc, &out)?;
                    target.record_all()?;
                    for f in files {
                        println!("{}", f.display());
                    }
                }
                (None, Some(dir)) => {
                    let (done, skipped) = export_all(eng.as_ref(), &dir, &out, &set, force)?;
                    println!("{} decks written into {}", done.len(), out.display());
                    for (n, why) in skipped {
                        println!("  skipped {n}: {why}");
                    }
                }
                _ => {
                    return Err(Error::Other(
                        "export needs a SCENE file or --all DIR".into(),
                    ))
                }
            }
            Ok(0)
        }
        Command::Peer {
            engine,
            scene,
            out,
            peer,
        } => run_peer(&engine, &scene, &out, &peer),
        Command::Fields {
            result,
            out,
            width,
            spacing,
            kernel,
            force,
        } => {
            let o = crate::observe::fields::FieldOptions {
                kernel,
                width,
                spacing,
            };
            let f = crate::report::fields::run(&result, &out, &o, force)?;
            let g = &f.map.grid;
            println!(
                "fields of {}: {} kernel, W = {} d0 (cut-off {:.4e} m), H = {} d0, grid {} x {} from x = {:.6e} m, z = {:.6e} m",
                result.display(),
                kernel.name(),
                width,
                f.map.cutoff,
                spacing,
                g.nx,
                g.nz,
                g.x0,
                g.z0
            );
            println!(
                "  integral of sigma over the grid vs sum of sigma_i V_i: relative difference {:.2e}",
                f.integral_error
            );
            println!("  {} in {}", f.files.join(", "), out.display());
            Ok(0)
        }
        Command::Pin {
            engine,
            scenes,
            out,
            peer,
        } => {
            let eng = engines::by_name(&engine)?;
            // Every scene is attempted; a failure is reported and makes the exit status 1.
            let mut code = 0;
            for scene in scenes {
                let run = || -> Result<ResultSet> {
                    let sc = Scene::load(&scene, &peer.set)?;
                    // scene.name is checked at load to be a plain folder name.
                    let dest = out.join(sc.display_name());
                    let target = Out::new(&dest, Kind::Result, peer.force);
                    target.check()?;
                    // Each scene keeps its own work folder, so runs never share one.
                    let keep = peer.keep.as_ref().map(|k| k.join(sc.display_name()));
                    let (res, _) =
                        peer_run(eng.as_ref(), &sc, &scene, &peer, keep.as_deref(), &dest)?;
                    res.write_out(&target)?;
                    Ok(res)
                };
                match run() {
                    Ok(res) => {
                        print_summary(&res, &out.join(&res.summary.scene), true);
                        if !res.summary.converged && code == 0 {
                            code = 2;
                        }
                    }
                    Err(e) => {
                        eprintln!("error: {}: {e}", scene.display());
                        code = 1;
                    }
                }
            }
            Ok(code)
        }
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
            match e {
                Error::Other(_) => 1,
                _ => 1,
            }
        }
    }
}
