//! YADE adapter: the pile as spheres in the x–z plane, run with `yade -n -x pile.py OUT`.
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

use super::process::{self, Failure};
use super::{
    assemble, bottom_wall_contact, checked_binary, tail_lines, Engine, PeerOptions, PeerState,
    KEEP_HINT,
};
use crate::error::{Error, Result};
use crate::io::{write_file_atomic, Criterion, ResultSet};
use crate::model::WALL_BOTTOM;
use crate::observe::{self, Contact};
use crate::scene::build::{self, InitialState};
use crate::scene::{IntegratorKind, Scene};
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Environment variable naming the YADE binary.
pub const ENV_VAR: &str = "PILESTRESS_YADE";

/// The scene-independent part of the script.
const DRIVER: &str = include_str!("yade_driver.py");

/// Lines of YADE's start-up banner, dropped from logs shown to the user.
const BANNER: [&str; 5] = [
    "Welcome to Yade",
    "Using python version",
    "TCP python prompt on",
    "XMLRPC info provider on",
    "Running script",
];

pub struct Yade;

fn engine_err(message: impl Into<String>, log: &str) -> Error {
    Error::Engine {
        engine: "yade".into(),
        message: message.into(),
        log_tail: tail_lines(&filter_banner(log), 25),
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

/// Shortest text that reads back as the same f64 in Python.
fn num(v: f64) -> String {
    format!("{v:?}")
}

/// The deck: `pile.py` (parameters + driver), `initial.csv` (the pile), `scene.toml`.
pub fn deck(scene: &Scene) -> Result<Vec<(&'static str, String)>> {
    let origin: &str = &scene.origin;
    check_exportable(scene)?;
    let init = build::initial_state(scene)?;
    let pr = &scene.protocol;
    let st = &scene.stop;
    let mat = &scene.material;
    let mut py = String::new();
    let _ = writeln!(
        py,
        "# pilestress deck for YADE: scene {:?}",
        scene.display_name()
    );
    let _ = writeln!(
        py,
        "# Generated by `pilestress export yade {origin}`; do not edit (regenerate instead)."
    );
    let _ = writeln!(py, "#");
    let _ = writeln!(py, "# Run by hand:  yade -n -x pile.py OUTDIR");
    let _ = writeln!(
        py,
        "# It reads initial.csv beside it and writes particles.csv, contacts.csv,"
    );
    let _ = writeln!(
        py,
        "# body_stress.csv and status.json into OUTDIR (default ./yade_out)."
    );
    let _ = writeln!(
        py,
        "# `pilestress peer yade SCENE --out DIR` runs it and computes the stresses."
    );
    if pr.integrator != IntegratorKind::Leapfrog {
        let _ = writeln!(py, "#");
        let _ = writeln!(
            py,
            "# NOTE: the scene asks for protocol.integrator = {:?}; YADE integrates with leapfrog",
            pr.integrator.name()
        );
        let _ = writeln!(
            py,
            "# only, so this deck is the scene under --set protocol.integrator=leapfrog."
        );
    }
    let _ = writeln!(py, "\n# --- parameters (SI units) ---");
    let _ = writeln!(py, "SCENE = {:?}", scene.display_name());
    for (name, v, what) in build::contact_law(mat).deck().yade {
        let _ = writeln!(py, "{name} = {}  # {what}", num(v));
    }
    let _ = writeln!(py, "D0 = {}  # reference diameter (m)", num(mat.d0));
    let _ = writeln!(
        py,
        "M0 = {}  # mass of a particle of diameter d0 (kg)",
        num(mat.mass)
    );
    let _ = writeln!(py, "G = {}  # final gravity (m/s^2)", num(pr.g));
    let _ = writeln!(
        py,
        "RAMP = {}  # gravity g min(n/RAMP, 1) at step n",
        pr.ramp_steps
    );
    let _ = writeln!(py, "DT = {}  # time step (s)", num(pr.dt));
    let _ = writeln!(
        py,
        "MAX_STEPS = {}  # give up (not converged) here",
        pr.max_steps
    );
    let _ = writeln!(
        py,
        "CHECK_EVERY = {}  # steps between static checks",
        st.check_every
    );
    let _ = writeln!(
        py,
        "KE_OVER_PE = {}  # static: kinetic / elastic energy below",
        num(st.ke_over_pe)
    );
    let _ = writeln!(
        py,
        "RESIDUAL = {}  # static: max |net force| / (m_i g) below",
        num(st.residual)
    );
    let _ = writeln!(
        py,
        "STRESS_CHANGE = {}  # static: max stress change between checks / max stress below",
        num(st.stress_change)
    );
    match init.walls.bottom {
        Some(z) => {
            let _ = writeln!(py, "FLOOR_Z = {}  # flat bottom wall height (m)", num(z));
        }
        None => {
            let _ = writeln!(py, "FLOOR_Z = None  # bumpy base: row 0 fixed, no wall");
        }
    }
    let grow = scene
        .pile
        .polydispersity
        .as_ref()
        .map(|p| p.ramp_steps)
        .unwrap_or(0);
    let _ = writeln!(
        py,
        "GROW_STEPS = {grow}  # polydisperse growth after the first relaxation (0: none)"
    );
    py.push('\n');
    py.push_str(DRIVER);

    let mut csv = String::from("id,row,index,fixed,x_fixed,x,z,d,mass,target_d\n");
    for (i, p) in init.info.iter().enumerate() {
        let target = init
            .target_diameter
            .as_ref()
            .map(|t| num(t[i]))
            .unwrap_or_default();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{}",
            p.id,
            p.row,
            p.index,
            p.fixed as u8,
            p.x_fixed as u8,
            num(init.x[i]),
            num(init.z[i]),
            num(init.diameter[i]),
            num(init.mass[i]),
            target
        );
    }
    Ok(vec![
        ("pile.py", py),
        ("initial.csv", csv),
        ("scene.toml", scene.to_toml()),
    ])
}

/// Run a child with a time limit (`process::run_with_limit`); stdout and stderr go to
/// `log`. Returns the exit code (None: killed by a signal) and the log.
fn run_with_limit(mut cmd: Command, log: &Path, limit: Duration) -> Result<(Option<i32>, String)> {
    let program = cmd.get_program().to_string_lossy().into_owned();
    match process::run_with_limit(&mut cmd, limit, log, &program) {
        Ok(o) => Ok((
            o.status.code(),
            std::fs::read_to_string(log).unwrap_or_default(),
        )),
        Err(f @ Failure::TimedOut { .. }) => Err(engine_err(
            f.to_string(),
            &std::fs::read_to_string(log).unwrap_or_default(),
        )),
        Err(f) => Err(engine_err(f.to_string(), "")),
    }
}

#[derive(Debug, Deserialize)]
struct ParticleRow {
    id: usize,
    x: f64,
    y: f64,
    z: f64,
    vx: f64,
    vy: f64,
    vz: f64,
    mass: f64,
    d: f64,
}

#[derive(Debug, Deserialize)]
struct ContactRowY {
    id1: usize,
    id2: i64,
    nx: f64,
    ny: f64,
    nz: f64,
    pen: f64,
    fx: f64,
    fy: f64,
    fz: f64,
}

#[derive(Debug, Deserialize)]
struct BodyStressRow {
    id: usize,
    r: f64,
    xx: f64,
    xz: f64,
    zx: f64,
    zz: f64,
}

#[derive(Debug, Deserialize)]
struct CriterionY {
    name: String,
    threshold: String,
    value: String,
    held: bool,
    held_since: Option<u64>,
}

#[derive(Debug, Deserialize)]
struct StatusY {
    yade_version: String,
    steps: u64,
    converged: bool,
    criteria: Vec<CriterionY>,
    wall_seconds: String,
    #[serde(default)]
    notes: Vec<String>,
}

/// Parse a CSV of the script (`path` names it in errors); every value must be finite.
fn parse_csv<T: for<'de> Deserialize<'de>>(
    path: &Path,
    text: &str,
    finite: impl Fn(&T) -> bool,
) -> Result<Vec<T>> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let mut out = Vec::new();
    for rec in r.deserialize::<T>() {
        let rec = rec.map_err(|e| Error::Parse {
            path: path.to_path_buf(),
            line: e.position().map(|p| p.line() as usize).unwrap_or(0),
            message: e.to_string(),
        })?;
        // Rows are one line each (the script writes no quoted newlines).
        let line = out.len() + 2;
        if !finite(&rec) {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line,
                message: "a value is not finite (NaN or infinite)".into(),
            });
        }
        out.push(rec);
    }
    Ok(out)
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// A number of status.json given as a string (Python writes "inf" and "nan" that way).
/// Thresholds and times must be finite; a criterion value may be `inf` (the driver's
/// "no previous stress yet"), never NaN.
fn parse_f64(path: &Path, text: &str, name: &str, s: &str, inf_ok: bool) -> Result<f64> {
    let line = text
        .lines()
        .position(|l| l.contains(&format!("{s:?}")))
        .map(|k| k + 1)
        .unwrap_or(0);
    let bad = |message: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let v = s
        .trim()
        .parse::<f64>()
        .map_err(|_| bad(format!("{name}: not a number: {s:?}")))?;
    if v.is_nan() || (v.is_infinite() && !(inf_ok && v > 0.0)) {
        return Err(bad(format!("{name}: {s:?} is not a finite number")));
    }
    Ok(v)
}

/// Everything the script wrote, parsed and checked against the initial state.
pub struct Outputs {
    pub state: PeerState,
    /// Particle velocities (for the wall and law cross-checks).
    pub vx: Vec<f64>,
    pub vz: Vec<f64>,
}

/// Read the script's outputs in `out` into a `PeerState` (notes include the cross-checks).
pub fn parse_outputs(scene: &Scene, init: &InitialState, out: &Path) -> Result<Outputs> {
    let read = |name: &str| crate::io::read_text(&out.join(name));
    let at = |name: &str, line: usize, message: String| Error::Parse {
        path: out.join(name),
        line,
        message,
    };
    // status.json is written last: without it the others may be stale or partial.
    let status_path = out.join("status.json");
    let status_text = read("status.json")?;
    let status: StatusY = serde_json::from_str(&status_text)
        .map_err(|e| at("status.json", e.line(), e.to_string()))?;
    let n = init.len();
    let parts_path = out.join("particles.csv");
    let parts: Vec<ParticleRow> =
        parse_csv(&parts_path, &read("particles.csv")?, |p: &ParticleRow| {
            all_finite(&[p.x, p.y, p.z, p.vx, p.vy, p.vz, p.mass, p.d])
        })?;
    if parts.len() != n {
        return Err(at(
            "particles.csv",
            parts.len() + 1,
            format!("{} particles, the scene has {n}", parts.len()),
        ));
    }
    for (k, p) in parts.iter().enumerate() {
        if p.id != k {
            return Err(at(
                "particles.csv",
                k + 2,
                format!("id {} where {k} was expected", p.id),
            ));
        }
    }
    {
        let x: Vec<f64> = parts.iter().map(|p| p.x).collect();
        let z: Vec<f64> = parts.iter().map(|p| p.z).collect();
        let r: Vec<f64> = parts.iter().map(|p| 0.5 * p.d).collect();
        let m: Vec<f64> = parts.iter().map(|p| p.mass).collect();
        super::dump::check_physical(&x, &z, &r, &m, |i, msg| {
            at("particles.csv", i + 2, format!("particle {i}: {msg}"))
        })?;
    }
    let rows: Vec<ContactRowY> = parse_csv(
        &out.join("contacts.csv"),
        &read("contacts.csv")?,
        |c: &ContactRowY| all_finite(&[c.nx, c.ny, c.nz, c.pen, c.fx, c.fy, c.fz]),
    )?;
    let mut seen = std::collections::HashMap::new();
    for (k, c) in rows.iter().enumerate() {
        let key = if c.id2 >= 0 {
            ((c.id1 as i64).min(c.id2), (c.id1 as i64).max(c.id2))
        } else {
            (c.id1 as i64, c.id2)
        };
        if let Some(first) = seen.insert(key, k + 2) {
            return Err(at(
                "contacts.csv",
                k + 2,
                format!(
                    "contact ({}, {}) is listed twice (first at line {first}): duplicate contact",
                    c.id1, c.id2
                ),
            ));
        }
    }
    // Clipped scenes are refused above, so this is the unclipped law YADE ran.
    let law = crate::scene::build::contact_law(&scene.material);
    let mut contacts = Vec::with_capacity(rows.len());
    let (mut off_plane, mut wall_dev, mut law_dev, mut fmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (k, c) in rows.iter().enumerate() {
        let line = k + 2;
        if c.id1 >= n || c.id2 >= n as i64 || c.id2 < -1 || c.id2 == c.id1 as i64 {
            return Err(at(
                "contacts.csv",
                line,
                format!(
                    "contact ({}, {}) names a particle that does not exist",
                    c.id1, c.id2
                ),
            ));
        }
        // Immobile neighbours touching within rounding are no contact natively (pen is
        // finite here, checked by parse_csv).
        if c.pen <= 0.0 || (c.id2 >= 0 && init.info[c.id1].fixed && init.info[c.id2 as usize].fixed)
        {
            continue;
        }
        off_plane = off_plane
            .max(c.ny.abs())
            .max(c.fy.abs() / (c.fx.hypot(c.fz)).max(f64::MIN_POSITIVE));
        if c.id2 == -1 {
            let i = c.id1;
            let native = bottom_wall_contact(
                i,
                parts[i].z,
                parts[i].vz,
                0.5 * parts[i].d,
                init.walls.bottom.unwrap_or(0.0),
                &law,
            );
            match native {
                Some(w) => {
                    wall_dev = wall_dev.max((w.fz - c.fz).abs() / w.fz.abs().max(f64::MIN_POSITIVE))
                }
                None => wall_dev = f64::INFINITY,
            }
            fmax = fmax.max(c.fz.abs());
            contacts.push(Contact {
                i,
                j: WALL_BOTTOM,
                nx: 0.0,
                nz: -1.0,
                overlap: c.pen,
                fn_: c.fz,
                fx: 0.0,
                fz: c.fz,
            });
        } else {
            let (i, j) = (c.id1, c.id2 as usize);
            // f on i is −F n: the normal force (positive repels) is −f·n.
            let fn_ = -(c.fx * c.nx + c.fz * c.nz);
            let vn = (parts[j].vx - parts[i].vx) * c.nx + (parts[j].vz - parts[i].vz) * c.nz;
            law_dev = law_dev.max((law.normal_force(c.pen, vn) - fn_).abs());
            fmax = fmax.max(fn_.abs());
            contacts.push(Contact {
                i,
                j: j as i64,
                nx: c.nx,
                nz: c.nz,
                overlap: c.pen,
                fn_,
                fx: c.fx,
                fz: c.fz,
            });
        }
    }
    let mut criteria = Vec::new();
    for c in &status.criteria {
        criteria.push(Criterion {
            name: c.name.clone(),
            threshold: parse_f64(&status_path, &status_text, "threshold", &c.threshold, false)?,
            value: parse_f64(&status_path, &status_text, "value", &c.value, true)?,
            held: c.held,
            held_since: c.held_since,
        });
    }
    if criteria.len() != 3 {
        return Err(at(
            "status.json",
            0,
            format!("{} criteria, expected 3", criteria.len()),
        ));
    }
    let wall_seconds = parse_f64(
        &status_path,
        &status_text,
        "wall_seconds",
        &status.wall_seconds,
        false,
    )?;
    let mut notes = vec![format!(
        "YADE NewtonIntegrator (leapfrog, damping 0); LudingMat + Law2_ScGeom_LudingPhys_Basic \
         (k1 = k, G0 = mu, kp = k(1+1e-6), kc = 0, frictionAngle = 0){}",
        if init.walls.bottom.is_some() {
            "; flat floor as a script force"
        } else {
            ""
        }
    )];
    notes.extend(status.notes.iter().cloned());
    notes.push(format!(
        "cross-check: YADE contact force vs the pilestress law at YADE's overlap and velocities: max |dF| / max |F| = {:.3e}",
        law_dev / fmax.max(f64::MIN_POSITIVE)
    ));
    if init.walls.bottom.is_some() {
        notes.push(format!(
            "cross-check: floor force vs engines::bottom_wall_contact at the same penetration: max relative deviation {wall_dev:.3e}"
        ));
    }
    notes.push(format!(
        "cross-check: largest out-of-plane normal/force component {off_plane:.3e}"
    ));
    if let Ok(text) = read("body_stress.csv") {
        match body_stress_deviation(init, &parts, &contacts, &text) {
            Ok(d) => notes.push(format!(
                "cross-check: YADE bodyStressTensors() x (4/3) pi r^3 vs pilestress's sum of q (x) f over particle contacts \
                 (mobile particles): max |difference| / max |entry| = {d:.3e}"
            )),
            Err(e) => notes.push(format!("cross-check: bodyStressTensors not compared: {e}")),
        }
    }
    let state = PeerState {
        x: parts.iter().map(|p| p.x).collect(),
        z: parts.iter().map(|p| p.z).collect(),
        diameter: parts.iter().map(|p| p.d).collect(),
        mass: parts.iter().map(|p| p.mass).collect(),
        contacts,
        steps: status.steps,
        converged: status.converged,
        converged_by: crate::io::converged_by(
            &criteria,
            status.converged,
            scene.protocol.max_steps,
        ),
        ke_over_pe: criteria[0].value,
        criteria,
        wall_seconds,
        engine_version: format!("yade {}", status.yade_version),
        notes,
    };
    Ok(Outputs {
        state,
        vx: parts.iter().map(|p| p.vx).collect(),
        vz: parts.iter().map(|p| p.vz).collect(),
    })
}

/// YADE's per-body stress is Σ f ⊗ l / ((4/3) π r³) with σ_ab = f_a l_b (compression
/// negative) over its interactions only (not the script's floor, not the side walls).
/// Undo the volume and compare with pilestress's Σ q ⊗ f over particle contacts.
fn body_stress_deviation(
    init: &InitialState,
    parts: &[ParticleRow],
    contacts: &[Contact],
    text: &str,
) -> std::result::Result<f64, String> {
    let rows: Vec<BodyStressRow> =
        parse_csv(Path::new("body_stress.csv"), text, |b: &BodyStressRow| {
            all_finite(&[b.r, b.xx, b.xz, b.zx, b.zz])
        })
        .map_err(|e| e.to_string())?;
    if rows.len() != init.len() {
        return Err(format!("{} rows for {} particles", rows.len(), init.len()));
    }
    let pairs: Vec<Contact> = contacts.iter().filter(|c| c.j >= 0).cloned().collect();
    let radius: Vec<f64> = parts.iter().map(|p| 0.5 * p.d).collect();
    let m = observe::moment_sums(&radius, &pairs);
    let (mut dev, mut scale) = (0.0f64, 0.0f64);
    for ((b, mi), info) in rows.iter().zip(&m).zip(&init.info) {
        // Immobile particles: YADE also counts their mutual (rounding-level) contacts.
        if info.fixed || b.id != info.id {
            continue;
        }
        let v3 = 4.0 / 3.0 * std::f64::consts::PI * b.r.powi(3);
        // ours: [q_x f_x, q_z f_z, q_x f_z, q_z f_x]; YADE: [xx, xz, zx, zz] = f_a l_b.
        let y = [b.xx * v3, b.zz * v3, b.zx * v3, b.xz * v3];
        for (a, b) in y.iter().zip(mi) {
            dev = dev.max((a - b).abs());
            scale = scale.max(b.abs());
        }
    }
    Ok(dev / scale.max(f64::MIN_POSITIVE))
}

/// The yade binary named or found (None: none), an error if the one named is not an
/// executable file.
fn find_binary_checked(opts_binary: Option<&Path>) -> Result<Option<PathBuf>> {
    checked_binary(opts_binary, ENV_VAR, &["yade"])
        .map_err(|m| engine_err(format!("the yade binary {m}"), ""))
}

impl Yade {
    fn binary(opts_binary: Option<&Path>) -> Result<PathBuf> {
        find_binary_checked(opts_binary)?.ok_or_else(|| {
            engine_err(
                format!(
                    "the yade binary was not found: pass --yade PATH, set ${ENV_VAR}, or install \
                     Debian's yade (apt-get install yade) so that `yade` is on PATH"
                ),
                "",
            )
        })
    }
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
        "yade"
    }

    fn probe_version(&self, binary: Option<&Path>, limit: Duration) -> Result<Option<String>> {
        let Some(bin) = find_binary_checked(binary)? else {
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
        let origin: &str = &scene.origin;
        check_runnable(scene)?;
        let bin = Yade::binary(opts.binary.as_deref())?;
        let t0 = Instant::now();
        let init = build::initial_state(scene)?;
        // Declared first, dropped last: the folder is removed before it is unregistered.
        let _registered;
        let _tmp;
        let work: PathBuf = match &opts.work_dir {
            Some(d) => {
                std::fs::create_dir_all(d).map_err(|source| Error::Write {
                    path: d.clone(),
                    source,
                })?;
                d.clone()
            }
            None => {
                let t = tempfile::Builder::new()
                    .prefix("pilestress-yade-")
                    .tempdir()
                    .map_err(|source| Error::Write {
                        path: std::env::temp_dir(),
                        source,
                    })?;
                let p = t.path().to_path_buf();
                _registered = crate::interrupt::register_temp(&p);
                _tmp = t;
                p
            }
        };
        self.export(scene, &work)?;
        let out = work.join("out");
        if out.exists() {
            std::fs::remove_dir_all(&out).map_err(|source| Error::Write {
                path: out.clone(),
                source,
            })?;
        }
        let mut cmd = Command::new(&bin);
        cmd.args(["-n", "-x", "pile.py", "out"]).current_dir(&work);
        // A temporary work folder is gone when the error is read: name no path in it,
        // and say how to keep it.
        let kept = opts.work_dir.is_some();
        let script = if kept {
            work.join("pile.py").display().to_string()
        } else {
            format!("pile.py ({KEEP_HINT})")
        };
        let (code, log) =
            run_with_limit(cmd, &work.join("yade.log"), opts.time_limit).map_err(|e| match e {
                Error::Engine {
                    engine,
                    message,
                    log_tail,
                } if !kept => Error::Engine {
                    engine,
                    message: format!("{message}; {KEEP_HINT}"),
                    log_tail,
                },
                e => e,
            })?;
        match code {
            Some(0) => {}
            Some(c) => {
                return Err(engine_err(
                    format!("{} exited with status {c} running {script}", bin.display()),
                    &log,
                ))
            }
            None => {
                return Err(engine_err(
                    format!("{} was killed by a signal running {script}", bin.display()),
                    &log,
                ))
            }
        }
        // YADE's logger writes `ERROR ...` (or `<ERROR> ...`); Python tracebacks of a
        // script that caught nothing end the process non-zero, but an error logged by
        // YADE itself does not.
        if let Some(message) = super::lammps_family::reported_error("YADE", &log, "yade.log") {
            return Err(engine_err(
                if kept {
                    format!("{message} (see yade.log in {})", work.display())
                } else {
                    format!("{message}; {KEEP_HINT}")
                },
                &log,
            ));
        }
        let mut parsed = parse_outputs(scene, &init, &out).map_err(|e| {
            engine_err(
                if kept {
                    format!("malformed output in {}: {e}", out.display())
                } else {
                    // The temporary folder is gone when this is read: name files only.
                    let e = e
                        .to_string()
                        .replace(&format!("{}/", out.display()), "out/");
                    format!("malformed output: {e}; {KEEP_HINT}")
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
            origin.to_string()
        } else {
            opts.scene_file.clone()
        };
        Ok(assemble("yade", scene, &init, parsed.state, &scene_file))
    }
}
