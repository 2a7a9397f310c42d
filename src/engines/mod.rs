//! Engines behind one trait: the native solver and the peer codes (LAMMPS, LIGGGHTS, YADE).
//! Adding a peer is one file: implement `Engine` (a LAMMPS-family peer implements
//! `lammps_family::Dialect` instead), say how its binary is found (`Engine::binary`) and
//! register it in `all()`. The command line reads everything else from the registry: the
//! default of `--engines`, the aliases of `--bin`, the names in help texts and messages.
//!
//! A peer adapter exports a self-contained input deck that starts from the very positions
//! `scene::build` produces, runs the peer binary with a time limit, and parses its dumps
//! into positions, velocities and contacts. `assemble` then turns those into the common
//! result schema with the same observables code the native solver uses, so stresses of
//! every engine are computed identically.

pub mod binary;
pub mod dump;
pub mod lammps;
mod lammps_family;
pub mod liggghts;
pub mod native;
pub mod process;
pub mod yade;

use crate::error::{Error, Result};
use crate::io::{Criterion, ResultSet, RunEnd};
use crate::model::ParticleInfo;
use crate::observe::{self, Contact, ParticleRecord};
use crate::scene::build::InitialState;
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

pub use binary::{checked_binary, find_binary, Binary};

/// What an error of a peer run in a temporary work folder (removed when the run ends) says
/// instead of naming that folder.
pub const KEEP_HINT: &str =
    "the work folder was temporary and is removed: rerun with --keep DIR to keep the deck, log and dumps";

/// Extra files kept beside a result (name, contents), e.g. a peer's log.
pub type ExtraFiles = Vec<(String, Vec<u8>)>;

/// Options of a peer run.
#[derive(Debug, Clone)]
pub struct PeerOptions {
    /// The peer binary; None means the engine's environment variable, then PATH.
    pub binary: Option<PathBuf>,
    /// Kill the peer after this long.
    pub time_limit: Duration,
    /// Run under `mpirun -np N` (LAMMPS only).
    pub mpi: Option<usize>,
    /// Keep the peer's working directory (deck, log, dumps) here.
    pub work_dir: Option<PathBuf>,
    /// Path of the scene file, recorded in the summary.
    pub scene_file: String,
}

impl Default for PeerOptions {
    fn default() -> Self {
        PeerOptions {
            binary: None,
            time_limit: Duration::from_secs(1800),
            mpi: None,
            work_dir: None,
            scene_file: String::new(),
        }
    }
}

pub trait Engine {
    /// Name used on the command line and in result summaries ("native", "lammps", ...).
    fn name(&self) -> &'static str;
    /// How the peer's binary is named and found; None for the native engine.
    fn binary(&self) -> Option<Binary> {
        None
    }
    /// The engine's version as its binary reports it, or None if it is not installed (the
    /// probe runs with the default time limit of a run).
    fn version(&self, binary: Option<&Path>) -> Option<String> {
        self.probe_version(binary, PeerOptions::default().time_limit)
            .ok()
            .flatten()
    }
    /// The version probe (`lmp -h`, `yade --version`), killed after `limit`: Ok(None) if
    /// the binary was not found or printed no version, an error naming the probe and the
    /// limit if it could not run or did not finish.
    fn probe_version(&self, binary: Option<&Path>, limit: Duration) -> Result<Option<String>>;
    /// Write a self-contained input deck for `scene` into `dir`; returns the files written.
    fn export(&self, scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>>;
    /// Run `scene` and parse the result into the common schema.
    fn run(&self, scene: &Scene, opts: &PeerOptions) -> Result<ResultSet>;
    /// Whether this engine can run `scene` faithfully; the error says what it lacks.
    fn supports(&self, _scene: &Scene) -> Result<()> {
        Ok(())
    }
    /// The scene as this engine must run it for a like-for-like comparison (e.g. YADE
    /// integrates with leapfrog). The native engine is rerun with the same changes.
    fn adapt(&self, scene: &Scene) -> Scene {
        scene.clone()
    }
    /// Run, and also return extra files to keep beside the result (e.g. the peer's log),
    /// so that the caller writes result and log in one atomic step.
    fn run_keep(&self, scene: &Scene, opts: &PeerOptions) -> Result<(ResultSet, ExtraFiles)> {
        Ok((self.run(scene, opts)?, Vec::new()))
    }
    /// Parse the output a run of this peer left in `dir` into its final state, with every
    /// check a run makes (errors name the file and the line).
    fn parse_output(&self, _scene: &Scene, _init: &InitialState, _dir: &Path) -> Result<PeerState> {
        Err(Error::Other(format!(
            "engine {:?} leaves no output to parse",
            self.name()
        )))
    }
}

/// Every engine pilestress knows, native first.
pub fn all() -> Vec<Box<dyn Engine>> {
    vec![
        Box::new(native::Native),
        Box::new(lammps::Lammps),
        Box::new(liggghts::Liggghts),
        Box::new(yade::Yade),
    ]
}

/// The name of the native engine (always present, never a peer).
pub const NATIVE: &str = "native";

/// The names of every engine, native first.
pub fn names() -> Vec<&'static str> {
    all().iter().map(|e| e.name()).collect()
}

/// Every peer (every engine but native).
pub fn peers() -> Vec<Box<dyn Engine>> {
    all().into_iter().filter(|e| e.binary().is_some()).collect()
}

/// Comma-separated engine names (peers only, or native first), built once: the default
/// of an `--engines` option.
pub fn name_list(with_native: bool) -> &'static str {
    static ALL: OnceLock<String> = OnceLock::new();
    static PEERS: OnceLock<String> = OnceLock::new();
    let (cell, list) = if with_native {
        (&ALL, names())
    } else {
        (&PEERS, peers().iter().map(|e| e.name()).collect())
    };
    cell.get_or_init(|| list.join(","))
}

/// The aliases of `--bin`, one per peer (`--lmp`, `--liggghts`, `--yade`).
pub fn bin_flags() -> Vec<&'static str> {
    peers()
        .iter()
        .filter_map(|e| e.binary())
        .map(|b| b.flag)
        .collect()
}

/// The help text of `--bin`: where each peer's binary is looked for.
pub fn bin_help() -> String {
    let vars: Vec<String> = peers()
        .iter()
        .filter_map(|e| e.binary())
        .map(|b| format!("${} for {}", b.env_var, b.engine))
        .collect();
    format!(
        "The peer binary (default: the engine's environment variable, {}, then PATH)",
        vars.join(", ")
    )
}

/// Look an engine up by name.
pub fn by_name(name: &str) -> Result<Box<dyn Engine>> {
    all().into_iter().find(|e| e.name() == name).ok_or_else(|| {
        Error::Other(format!(
            "unknown engine {name:?}; known engines: {}",
            names().join(", ")
        ))
    })
}

/// Every name of an `--engines` list must be an engine pilestress knows: a typo is an
/// error, never a silently skipped engine.
pub fn check_names(names: &[String], option: &str) -> Result<()> {
    for n in names {
        if let Err(e) = by_name(n) {
            return Err(Error::Other(format!("{option}: {e}")));
        }
    }
    Ok(())
}

/// A parsed final state of a peer run, before observables.
#[derive(Debug, Clone)]
pub struct PeerState {
    /// Positions (m) indexed by pilestress id.
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    /// Diameters (m) and masses (kg) as the peer used them.
    pub diameter: Vec<f64>,
    pub mass: Vec<f64>,
    /// Particle–particle and bottom-wall contacts with positive overlap (f on i). Side-wall
    /// reactions are added by `assemble`.
    pub contacts: Vec<Contact>,
    pub steps: u64,
    pub converged: bool,
    pub converged_by: String,
    pub criteria: Vec<Criterion>,
    pub ke_over_pe: f64,
    pub wall_seconds: f64,
    pub engine_version: String,
    pub notes: Vec<String>,
    /// Angular velocity per particle (rad/s, pilestress's sign), where the peer's output
    /// has it (frictional runs); empty otherwise.
    pub omega: Vec<f64>,
}

/// Parse the output a run of `engine` left in `dir` into its final state
/// (`Engine::parse_output`), with every check a run makes: errors name the file and the line.
pub fn parse_family_output(
    engine: &str,
    scene: &Scene,
    init: &InitialState,
    dir: &Path,
) -> Result<PeerState> {
    by_name(engine)?.parse_output(scene, init, dir)
}

/// Build the common result from a peer's final state: the same observables code as the
/// native engine (side-wall reactions, contact-force sums, stress, invariants).
pub fn assemble(
    engine: &str,
    scene: &Scene,
    init: &InitialState,
    st: PeerState,
    scene_file: &str,
) -> ResultSet {
    // Immobile particles never interact in the model (a squeezed bumpy base overlaps
    // itself); a peer that lists such pairs anyway must not change the observables.
    let mut contacts: Vec<Contact> = st
        .contacts
        .into_iter()
        .filter(|c| !(c.j >= 0 && init.info[c.i].fixed && init.info[c.j as usize].fixed))
        .collect();
    observe::add_side_wall_reactions(&mut contacts, &init.info, init.len(), &init.walls);
    let (fx, fz) = observe::contact_force_sums(init.len(), &contacts);
    let records: Vec<ParticleRecord> = init
        .info
        .iter()
        .enumerate()
        .map(|(i, inf): (usize, &ParticleInfo)| ParticleRecord {
            id: inf.id,
            row: inf.row,
            index: inf.index,
            x: st.x[i],
            z: st.z[i],
            d: st.diameter[i],
            mass: st.mass[i],
            fixed: inf.fixed,
            x_fixed: inf.x_fixed,
            fx: fx[i],
            fz: fz[i],
        })
        .collect();
    let omega = st.omega;
    let end = RunEnd {
        engine: engine.to_string(),
        engine_version: st.engine_version,
        steps: st.steps,
        converged: st.converged,
        converged_by: st.converged_by,
        criteria: st.criteria,
        ke_over_pe: st.ke_over_pe,
        wall_seconds: st.wall_seconds,
        notes: st.notes,
    };
    let mut res = ResultSet::assemble(scene, scene_file, &init.geometry, records, contacts, end);
    if omega.len() == init.len() {
        res.omega = omega;
    }
    res
}

pub use crate::observe::bottom_wall_contact;
pub use process::tail_lines;

#[cfg(test)]
mod tests {
    use super::*;

    /// The command line is built from the registry: every peer must say how its binary is
    /// found, and no two may share a name, a `--bin` alias or an environment variable
    /// (clap would refuse the alias, the lookup would run the wrong program).
    #[test]
    fn the_registry_names_each_peer_and_its_binary_once() {
        let all = names();
        assert_eq!(all[0], NATIVE);
        assert!(by_name(NATIVE).unwrap().binary().is_none());
        let bins: Vec<Binary> = peers().iter().map(|e| e.binary().unwrap()).collect();
        assert_eq!(bins.len() + 1, all.len());
        for (k, b) in bins.iter().enumerate() {
            assert_eq!(b.engine, peers()[k].name());
            assert!(!b.names.is_empty(), "{}", b.engine);
            for o in &bins[k + 1..] {
                assert!(b.engine != o.engine && b.flag != o.flag && b.env_var != o.env_var);
            }
        }
        assert_eq!(name_list(true), all.join(","));
        assert_eq!(name_list(false), all[1..].join(","));
        assert_eq!(bin_flags().len(), bins.len());
        let e = by_name("lamps").err().unwrap().to_string();
        assert!(e.contains(&all.join(", ")), "{e}");
    }
}
