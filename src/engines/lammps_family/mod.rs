//! What the LAMMPS and LIGGGHTS adapters share. LIGGGHTS is a LAMMPS fork: the two read the
//! same data file, understand most of the same input commands and write the same dumps
//! (`dump`), so the scaffolding around a run is one piece of code here and each adapter
//! file says only what differs, as a `Dialect`: its names, its deck, how its binary is
//! started, how its contact dump is read, and the notes its results carry.
//!
//! Every `Dialect` is an `Engine` through the blanket implementation at the end, so adding a
//! third peer of the family is still one file.

mod deck;
pub(crate) mod friction;
mod parse;

pub(crate) use deck::*;
pub(crate) use parse::*;

use super::dump::{self, Frame};
use super::process::{self, WorkDir};
use super::{Binary, Engine, ExtraFiles, PeerOptions, PeerState};
use crate::error::{Error, Result};
use crate::io::ResultSet;
use crate::observe::Contact;
use crate::scene::build::{self, InitialState};
use crate::scene::{IntegratorKind, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Files of the deck and of its output (the same names in every peer of the family).
pub const INPUT: &str = "in.pile";
pub const DATA: &str = "data.pile";
pub(crate) const CHECKS: &str = "checks.txt";
pub(crate) const ATOMS_DUMP: &str = "final_atoms.dump";
pub(crate) const CONTACTS_DUMP: &str = "final_contacts.dump";
/// The peer's screen output (stdout and stderr of the run).
pub(crate) const SCREEN: &str = "screen.txt";
/// Lines of the log carried in error messages.
pub(crate) const TAIL: usize = 25;

/// Names and messages of one peer of the family.
pub(crate) struct Identity {
    /// Engine name, prose name and how the binary is found (the registry's entry).
    pub bin: Binary,
    /// The integrating fix of the mobile particles.
    pub integrate_fix: &'static str,
    /// The file the peer's log is read from (kept beside the result).
    pub log: &'static str,
    /// What that file is called in messages.
    pub log_name: &'static str,
    /// How the deck's comments name the input language ("LAMMPS variables").
    pub variables: &'static str,
    /// Why the peer cannot run `material.law = "hertz"` exactly (None: it can).
    pub no_hertz: Option<&'static str>,
}

/// A LAMMPS-family peer: what differs from the other members of the family.
pub(crate) trait Dialect {
    const ID: Identity;
    /// The deck for a scene (positions after `build` and `jitter`).
    fn deck(scene: &Scene, init: &InitialState) -> Result<Deck>;
    /// Version from the binary's banner (Ok(None): no banner), the probe killed after
    /// `limit` (an error naming the probe and the limit).
    fn version_of(binary: &Path, limit: Duration) -> Result<Option<String>>;
    /// Refuse what this peer's deck cannot reproduce beyond the family's common limits.
    fn check_scene(_scene: &Scene) -> Result<()> {
        Ok(())
    }
    /// Refuse run options the peer cannot honour, before anything runs.
    fn check_options(_opts: &PeerOptions) -> Result<()> {
        Ok(())
    }
    /// The command that runs the deck in the work folder.
    fn command(binary: &Path, opts: &PeerOptions) -> Command;
    /// An error the peer reported in its log although it exited 0 (`log` names the file
    /// in the message): LAMMPS and LIGGGHTS print `ERROR: ...` or `ERROR on proc N: ...`.
    fn reported_error(log: &str, file: &str) -> Option<String> {
        process::reported_error(Self::ID.bin.title, log, file)
    }
    /// Checks of the final atoms dump beyond its layout, before the contacts are read.
    fn check_atoms(_init: &InitialState, _atoms: &Frame, _arr: &dump::AtomArrays) -> Result<()> {
        Ok(())
    }
    /// The particle-pair contacts of the final contact dump.
    fn pair_contacts(
        init: &InitialState,
        arr: &dump::AtomArrays,
        contacts: &Frame,
    ) -> Result<Vec<Contact>>;
    /// Checks and notes on the parsed final state (the final atoms dump at hand).
    fn finish(st: &mut PeerState, atoms: &Frame, opts: &PeerOptions) -> Result<()>;
}

/// The deck: input script and data file.
#[derive(Debug, Clone)]
pub struct Deck {
    pub input: String,
    pub data: String,
}

pub(crate) fn engine_err(engine: &str, message: String, log_tail: String) -> Error {
    Error::Engine {
        engine: engine.into(),
        message,
        log_tail,
    }
}

/// Refuse what the deck cannot reproduce, before anything runs.
pub(crate) fn check_supported(id: &Identity, scene: &Scene) -> Result<()> {
    let e = |message: String| engine_err(id.bin.engine, message, String::new());
    if scene.protocol.integrator != IntegratorKind::Verlet {
        return Err(e(format!(
            "engine {} supports only protocol.integrator = verlet (fix {}), got {}",
            id.bin.engine,
            id.integrate_fix,
            scene.protocol.integrator.name()
        )));
    }
    if let (crate::scene::LawKind::Hertz, Some(why)) = (scene.material.law, id.no_hertz) {
        return Err(e(format!(
            "engine {} does not support material.law = \"hertz\": {why}",
            id.bin.engine
        )));
    }
    if scene.pile.polydispersity.is_some() {
        return Err(e(format!(
            "engine {} does not support pile.polydispersity (diameter growth) yet",
            id.bin.engine
        )));
    }
    Ok(())
}

/// Write the deck of `scene` into `dir`.
fn export_init<D: Dialect>(scene: &Scene, init: &InitialState, dir: &Path) -> Result<Vec<PathBuf>> {
    let d = D::deck(scene, init)?;
    let mut out = Vec::new();
    for (name, text) in [(INPUT, d.input), (DATA, d.data)] {
        let p = dir.join(name);
        crate::io::write_file_atomic(&p, text.as_bytes())?;
        out.push(p);
    }
    Ok(out)
}

/// Run a scene in the peer and return the result with the peer's log.
fn run_with_log<D: Dialect>(scene: &Scene, opts: &PeerOptions) -> Result<(ResultSet, Vec<u8>)> {
    let id = &D::ID;
    let err = |message: String, log_tail: String| engine_err(id.bin.engine, message, log_tail);
    check_supported(id, scene)?;
    D::check_options(opts)?;
    let init = build::initial_state(scene)?;
    let binary = id.bin.require(opts.binary.as_deref())?;
    let work = WorkDir::new(opts.work_dir.as_deref(), id.bin.engine)?;
    let dir = &work.dir;
    for f in [id.log, CHECKS, ATOMS_DUMP, CONTACTS_DUMP] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    export_init::<D>(scene, &init, dir)
        .map_err(|e| err(work.scrub(e.to_string()), String::new()))?;
    let tail = || log_tail_of(dir, &[id.log]);
    let cmd = D::command(&binary, opts);
    let run = (opts.time_limit, SCREEN, id.bin.names[0]);
    let outcome = work.run(cmd, run, id.bin.engine, tail)?;
    let log = std::fs::read(dir.join(id.log)).unwrap_or_default();
    if !outcome.status.success() {
        return Err(err(
            format!(
                "{} exited with {} ({})",
                id.bin.names[0],
                outcome.status,
                work.place(id.log_name)
            ),
            tail(),
        ));
    }
    for (file, text) in [
        (id.log, log.clone()),
        (SCREEN, std::fs::read(dir.join(SCREEN)).unwrap_or_default()),
    ] {
        if let Some(message) = D::reported_error(&String::from_utf8_lossy(&text), file) {
            return Err(err(format!("{message} ({})", work.place(file)), tail()));
        }
    }
    let wrap = |e: Error| {
        let m = work.scrub(format!("cannot read the {} output: {e}", id.bin.title));
        err(work.hint(m), tail())
    };
    let (mut st, atoms) = parse_state::<D>(scene, &init, dir).map_err(wrap)?;
    let checks = read_checks(&dir.join(CHECKS)).map_err(wrap)?;
    apply_checks(scene, &checks, &mut st);
    st.wall_seconds = outcome.wall_seconds;
    st.engine_version = D::version_of(&binary, opts.time_limit)
        .ok()
        .flatten()
        .unwrap_or_else(|| format!("{} (unknown version)", id.bin.title));
    D::finish(&mut st, &atoms, opts).map_err(wrap)?;
    let res = super::assemble(id.bin.engine, scene, &init, st, &opts.scene_file);
    Ok((res, log))
}

/// Every peer of the family is an engine: the same deck export and run, its own dialect.
impl<D: Dialect> Engine for D {
    fn supports(&self, scene: &Scene) -> Result<()> {
        check_supported(&D::ID, scene)?;
        D::check_scene(scene)
    }
    fn name(&self) -> &'static str {
        D::ID.bin.engine
    }
    fn binary(&self) -> Option<Binary> {
        Some(D::ID.bin)
    }
    fn probe_version(&self, binary: Option<&Path>, limit: Duration) -> Result<Option<String>> {
        match D::ID.bin.checked(binary)? {
            Some(b) => D::version_of(&b, limit),
            None => Ok(None),
        }
    }
    fn parse_output(&self, scene: &Scene, init: &InitialState, dir: &Path) -> Result<PeerState> {
        parse_dir::<D>(scene, init, dir)
    }
    fn export(&self, scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>> {
        check_supported(&D::ID, scene)?;
        let init = build::initial_state(scene)?;
        export_init::<D>(scene, &init, dir)
    }
    fn run(&self, scene: &Scene, opts: &PeerOptions) -> Result<ResultSet> {
        run_with_log::<D>(scene, opts).map(|(r, _)| r)
    }
    /// The peer's log is kept beside the result as `<engine>.log`.
    fn run_keep(&self, scene: &Scene, opts: &PeerOptions) -> Result<(ResultSet, ExtraFiles)> {
        let (r, log) = run_with_log::<D>(scene, opts)?;
        Ok((r, vec![(format!("{}.log", D::ID.bin.engine), log)]))
    }
}

/// The 6-particle 60° pile the unit tests of the LAMMPS-family adapters write decks for.
#[cfg(test)]
pub(crate) fn tiny_scene() -> Scene {
    Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n[protocol]\nramp_steps = 1500\nmax_steps = 10000\n",
        "t",
        &[],
    )
    .unwrap()
}

#[cfg(test)]
mod tests {
    use super::tiny_scene as scene;
    use super::*;

    #[test]
    fn criteria_replay_the_native_bookkeeping() {
        let sc = scene();
        let ch = |step, a, b, c| Check {
            step,
            values: [a, b, c],
        };
        // The check at 1000 is inside the ramp and ignored; KE/PE holds from 2000, the
        // residual fails at 3000 and holds again from 4000.
        let checks = [
            ch(1000, 1e-20, 1e-12, 1e-12),
            ch(2000, 1e-20, 1e-12, 1e300),
            ch(3000, 1e-20, 1e-6, 1e-12),
            ch(4000, 1e-20, 1e-12, 1e-12),
        ];
        let (done, c) = criteria(&sc, &checks, 4000);
        assert!(done);
        assert_eq!(c[0].held_since, Some(2000));
        assert_eq!(c[1].held_since, Some(4000));
        assert_eq!(c[2].held_since, Some(3000));
        let (done, c) = criteria(&sc, &checks, 2000);
        assert!(!done);
        assert_eq!(c[2].value, f64::INFINITY);
        assert_eq!(first_check(&sc), 2000);
    }
}
