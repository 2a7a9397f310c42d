//! YADE adapter: the pile as spheres in the x–z plane, run with `yade -n -x driver.py OUT`
//! (the deck is written by `deck`, its output read by `parse`).
//!
//! Mapping of the model (each fact measured on Debian's YADE 2023.02a, see
//! ../shared/notes/peers.md and the header of the generated script):
//! - Contact law: `LudingMat` with `Law2_ScGeom_LudingPhys_Basic` gives F = k1 δ + G0 v_n
//!   (v_n the approach speed), not clipped: k1 = k, G0 = mu, kp = k (1 + 1e-6), kc = 0,
//!   PhiF = 1, ks = k, frictionAngle = 0. `ViscElMat` clips the total force and is not
//!   the paper's law. All contacts are between equal materials, so the mixing rule
//!   2 a1 a2 / (a1 + a2) returns k and mu.
//! - The flat bottom wall is a force applied by the script (F = k pen − mu v_z on every
//!   mobile particle below the wall's reach), not a YADE `Wall`: with a non-sphere partner
//!   the Luding law's plastic limit DeltPMax is zero and its spring force is lost
//!   (LudingPM.cpp divides by it). Side walls are the x constraint of the outermost row-0
//!   particles, as natively; their reactions are added by `engines::assemble`.
//! - YADE's `NewtonIntegrator` is leapfrog, so a scene must say
//!   `protocol.integrator = "leapfrog"` to be run: a result labelled "verlet" but computed
//!   with leapfrog would make `compare` mix two trajectories. `export` always works (the
//!   deck can only be leapfrog) and says so in its header.
//! - The gravity ramp, the growth phase of polydisperse scenes and the static test are the
//!   native solver's (solver.rs), re-implemented in the script; the stress of the final
//!   state is computed here from YADE's contacts by the common observables code.
//!
//! Outputs of the script (in OUT): `particles.csv`, `contacts.csv` (YADE's interactions
//! with f on id1 and the floor contacts as id2 = −1), `body_stress.csv` (YADE's
//! `bodyStressTensors()`, a cross-check) and `status.json` (written last).

mod deck;
mod friction;
mod parse;

pub use deck::{deck, initial_csv, params, DRIVER, DRIVER_FILE, PARAMS_FILE};
pub use parse::{parse_outputs, Outputs};

use super::process::{self, tail_lines, WorkDir};
use super::{assemble, Binary, Engine, PeerOptions, PeerState};
use crate::error::{Error, Result};
use crate::io::{write_file_atomic, ResultSet};
use crate::model::law::Normal;
use crate::scene::build::{self, InitialState};
use crate::scene::{IntegratorKind, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Environment variable naming the YADE binary.
pub const ENV_VAR: &str = "PILESTRESS_YADE";

/// How the yade binary is found (the registry's entry).
const BINARY: Binary = Binary {
    engine: "yade",
    title: "YADE",
    env_var: ENV_VAR,
    names: &["yade"],
    flag: "yade",
    package: "yade",
};

/// Lines of YADE's start-up banner, dropped from logs shown to the user.
const BANNER: [&str; 5] = [
    "Welcome to Yade",
    "Using python version",
    "TCP python prompt on",
    "XMLRPC info provider on",
    "Running script",
];

pub struct Yade;

/// YADE's log of a run, in the work folder.
const LOG: &str = "yade.log";
/// Lines of the log carried in error messages.
const TAIL: usize = 25;

fn engine_err(message: impl Into<String>, log: &str) -> Error {
    Error::Engine {
        engine: BINARY.engine.into(),
        message: message.into(),
        log_tail: tail_lines(&filter_banner(log), TAIL),
    }
}

/// A log without YADE's banner lines.
pub fn filter_banner(log: &str) -> String {
    log.lines()
        .filter(|l| !BANNER.iter().any(|b| l.trim_start().starts_with(b)))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Reject what the YADE mapping cannot represent, before anything runs.
pub fn check_exportable(scene: &Scene) -> Result<()> {
    let origin: &str = &scene.origin;
    if scene.material.clip_attractive {
        return Err(Error::SceneKey {
            path: origin.into(),
            key: "material.clip_attractive".into(),
            message:
                "is not supported by the YADE adapter: Law2_ScGeom_LudingPhys_Basic does not \
                      clip the dashpot pull, and YADE's clipping law (ViscElMat) is not the paper's"
                    .into(),
        });
    }
    if !scene.friction.is_off()
        && !matches!(
            crate::scene::build::contact_law(scene).normal,
            Normal::Linear(_)
        )
    {
        return Err(Error::SceneKey {
            path: origin.into(),
            key: "friction.mu".into(),
            message: "with the Hertz law is not supported by the YADE adapter: its frictional law \
                      (Law2_ScGeom_LudingPhys_Basic with frictionAngle > 0) is linear"
                .into(),
        });
    }
    friction::check(scene)?;
    Ok(())
}

/// A run needs the integrator YADE has.
pub fn check_runnable(scene: &Scene) -> Result<()> {
    let origin: &str = &scene.origin;
    check_exportable(scene)?;
    if scene.protocol.integrator != IntegratorKind::Leapfrog {
        return Err(Error::SceneKey {
            path: origin.into(),
            key: "protocol.integrator".into(),
            message: format!(
                "is {:?}, but YADE's NewtonIntegrator is leapfrog; run with --set protocol.integrator=leapfrog \
                 (and compare with the native solver under the same setting)",
                scene.protocol.integrator.name()
            ),
        });
    }
    Ok(())
}

impl Engine for Yade {
    fn supports(&self, scene: &Scene) -> Result<()> {
        check_exportable(scene)
    }
    /// YADE integrates with leapfrog: the like-for-like native run uses it too.
    fn adapt(&self, scene: &Scene) -> Scene {
        let mut s = scene.clone();
        s.protocol.integrator = IntegratorKind::Leapfrog;
        s
    }
    fn name(&self) -> &'static str {
        BINARY.engine
    }
    fn binary(&self) -> Option<Binary> {
        Some(BINARY)
    }

    fn probe_version(&self, binary: Option<&Path>, limit: Duration) -> Result<Option<String>> {
        let Some(bin) = BINARY.checked(binary)? else {
            return Ok(None);
        };
        let (status, text) = process::probe(&bin, &["--version"], limit)
            .map_err(|f| engine_err(f.to_string(), ""))?;
        if !status.success() {
            return Ok(None);
        }
        let Some(line) = text.lines().find(|l| !l.trim().is_empty()) else {
            return Ok(None);
        };
        let line = line.trim();
        Ok(Some(match line.strip_prefix("Yade version:") {
            Some(v) => format!("yade {}", v.trim()),
            None => line.to_string(),
        }))
    }

    fn export(&self, scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>> {
        let files = deck(scene)?;
        let mut written = Vec::new();
        for (name, text) in files {
            let p = dir.join(name);
            write_file_atomic(&p, text.as_bytes())?;
            written.push(p);
        }
        Ok(written)
    }

    fn run(&self, scene: &Scene, opts: &PeerOptions) -> Result<ResultSet> {
        check_runnable(scene)?;
        let bin = BINARY.require(opts.binary.as_deref())?;
        let t0 = Instant::now();
        let init = build::initial_state(scene)?;
        let work = WorkDir::new(opts.work_dir.as_deref(), BINARY.engine)?;
        let log = run_script(self, scene, &work, &bin, opts.time_limit)?;
        let out = work.dir.join("out");
        let mut parsed = parse_outputs(scene, &init, &out).map_err(|e| {
            engine_err(
                if work.kept {
                    format!("malformed output in {}: {e}", out.display())
                } else {
                    // The temporary folder is gone when this is read: name files only.
                    let e = e
                        .to_string()
                        .replace(&format!("{}/", out.display()), "out/");
                    work.hint(format!("malformed output: {e}"))
                },
                &log,
            )
        })?;
        if opts.mpi.is_some() {
            // One thread was much faster than -j2 on 2 shared cores (peers.md).
            parsed
                .state
                .notes
                .push("the MPI option does not apply to YADE: it ran on one thread".into());
        }
        parsed.state.notes.push(format!(
            "YADE process wall time {:.2} s (script {:.2} s)",
            t0.elapsed().as_secs_f64(),
            parsed.state.wall_seconds
        ));
        let scene_file = if opts.scene_file.is_empty() {
            scene.origin.to_string()
        } else {
            opts.scene_file.clone()
        };
        Ok(assemble(
            BINARY.engine,
            scene,
            &init,
            parsed.state,
            &scene_file,
        ))
    }

    fn parse_output(&self, scene: &Scene, init: &InitialState, dir: &Path) -> Result<PeerState> {
        parse_outputs(scene, init, dir).map(|o| o.state)
    }
}

/// Remove YADE's own folder of the run (`/tmp/yade-XXXXXX`, named by the driver in
/// `out/yade_tmp_dir` as it starts) if it is still there: the driver removes it at exit, but a
/// run killed at its time limit or by an interrupt never gets there. Only a folder of that name directly in
/// /tmp is ever removed. Returns it if it was removed here.
fn remove_yade_tmp(out: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(out.join("yade_tmp_dir")).ok()?;
    let dir = Path::new(text.trim());
    let named = dir
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with("yade-"));
    let ours = named && dir.parent() == Some(Path::new("/tmp")) && dir.is_dir();
    (ours && std::fs::remove_dir_all(dir).is_ok()).then(|| dir.to_path_buf())
}

/// Export the deck into the work folder and run the driver on it (`yade -n -x driver.py
/// out`), its output into `out/`; returns YADE's log once the run ended well.
fn run_script(
    yade: &Yade,
    scene: &Scene,
    work: &WorkDir,
    bin: &Path,
    limit: Duration,
) -> Result<String> {
    yade.export(scene, &work.dir)?;
    let out = work.dir.join("out");
    if out.exists() {
        std::fs::remove_dir_all(&out).map_err(|source| Error::Write {
            path: out.clone(),
            source,
        })?;
    }
    let mut cmd = Command::new(bin);
    cmd.args(["-n", "-x", DRIVER_FILE, "out"]);
    let log_path = work.dir.join(LOG);
    let read_log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    let what = bin.display().to_string();
    let tail = || tail_lines(&filter_banner(&read_log()), TAIL);
    // Killed by an interrupt, YADE never reaches the driver's clean-up either.
    let _cleanup = crate::interrupt::register_cleanup({
        let out = out.clone();
        move || remove_yade_tmp(&out)
    });
    let outcome = work.run(cmd, (limit, LOG, &what), BINARY.engine, tail);
    let _ = remove_yade_tmp(&out);
    let outcome = outcome?;
    let log = read_log();
    // A temporary work folder is gone when the error is read: name no path in it.
    let script = if work.kept {
        work.dir.join(DRIVER_FILE).display().to_string()
    } else {
        format!("{DRIVER_FILE} ({})", super::KEEP_HINT)
    };
    match outcome.status.code() {
        Some(0) => {}
        Some(c) => {
            return Err(engine_err(
                format!("{what} exited with status {c} running {script}"),
                &log,
            ))
        }
        None => {
            return Err(engine_err(
                format!("{what} was killed by a signal running {script}"),
                &log,
            ))
        }
    }
    // YADE's logger writes `ERROR ...` (or `<ERROR> ...`); Python tracebacks of a script
    // that caught nothing end the process non-zero, but an error logged by YADE itself
    // does not.
    if let Some(message) = process::reported_error("YADE", &log, LOG) {
        return Err(engine_err(
            if work.kept {
                format!("{message} (see {LOG} in {})", work.dir.display())
            } else {
                work.hint(message)
            },
            &log,
        ));
    }
    Ok(log)
}
