//! Reading what the YADE driver wrote into its output folder (`particles.csv`,
//! `contacts.csv`, `body_stress.csv`, `status.json`) into a peer state, with every check
//! (errors name the file and the line) and the cross-checks against the pilestress law.

use crate::engines::{bottom_wall_contact, PeerState};
use crate::error::{Error, Result};
use crate::io::Criterion;
use crate::model::WALL_BOTTOM;
use crate::observe::{self, Contact};
use crate::scene::build::InitialState;
use crate::scene::Scene;
use serde::Deserialize;
use std::path::Path;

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
    /// Angular velocity about y (rad/s): only the frictional driver writes it.
    #[serde(default)]
    wy: Option<f64>,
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

/// The script's outputs in `out`, read and checked one by one (`at` makes an error that
/// names a file and a line).
struct Reader<'a> {
    out: &'a Path,
}

impl Reader<'_> {
    fn read(&self, name: &str) -> Result<String> {
        crate::io::read_text(&self.out.join(name))
    }
    fn at(&self, name: &str, line: usize, message: String) -> Error {
        Error::Parse {
            path: self.out.join(name),
            line,
            message,
        }
    }

    /// `particles.csv`: one finite, physical row per particle, in id order.
    fn particles(&self, n: usize) -> Result<Vec<ParticleRow>> {
        let parts: Vec<ParticleRow> = parse_csv(
            &self.out.join("particles.csv"),
            &self.read("particles.csv")?,
            |p: &ParticleRow| {
                all_finite(&[p.x, p.y, p.z, p.vx, p.vy, p.vz, p.mass, p.d])
                    && p.wy.is_none_or(f64::is_finite)
            },
        )?;
        if parts.len() != n {
            return Err(self.at(
                "particles.csv",
                parts.len() + 1,
                format!("{} particles, the scene has {n}", parts.len()),
            ));
        }
        for (k, p) in parts.iter().enumerate() {
            if p.id != k {
                return Err(self.at(
                    "particles.csv",
                    k + 2,
                    format!("id {} where {k} was expected", p.id),
                ));
            }
        }
        let x: Vec<f64> = parts.iter().map(|p| p.x).collect();
        let z: Vec<f64> = parts.iter().map(|p| p.z).collect();
        let r: Vec<f64> = parts.iter().map(|p| 0.5 * p.d).collect();
        let m: Vec<f64> = parts.iter().map(|p| p.mass).collect();
        crate::engines::dump::check_physical(&x, &z, &r, &m, |i, msg| {
            self.at("particles.csv", i + 2, format!("particle {i}: {msg}"))
        })?;
        Ok(parts)
    }

    /// `contacts.csv`: finite rows, each contact once.
    fn contact_rows(&self) -> Result<Vec<ContactRowY>> {
        let rows: Vec<ContactRowY> = parse_csv(
            &self.out.join("contacts.csv"),
            &self.read("contacts.csv")?,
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
                return Err(self.at(
                    "contacts.csv",
                    k + 2,
                    format!(
                        "contact ({}, {}) is listed twice (first at line {first}): duplicate contact",
                        c.id1, c.id2
                    ),
                ));
            }
        }
        Ok(rows)
    }

    /// The criteria of `status.json` (`text` is its content, for line numbers).
    fn criteria(&self, status: &StatusY, text: &str) -> Result<Vec<Criterion>> {
        let path = self.out.join("status.json");
        let mut criteria = Vec::new();
        for c in &status.criteria {
            criteria.push(Criterion {
                name: c.name.clone(),
                threshold: parse_f64(&path, text, "threshold", &c.threshold, false)?,
                value: parse_f64(&path, text, "value", &c.value, true)?,
                held: c.held,
                held_since: c.held_since,
            });
        }
        if criteria.len() != 3 {
            return Err(self.at(
                "status.json",
                0,
                format!("{} criteria, expected 3", criteria.len()),
            ));
        }
        Ok(criteria)
    }
}

/// The contacts of YADE's rows in the common form, and how far they are from the
/// pilestress law: the largest out-of-plane component, floor-force deviation, law
/// deviation and force.
#[derive(Default)]
struct Deviations {
    off_plane: f64,
    wall: f64,
    law: f64,
    fmax: f64,
}

fn contacts_of(
    scene: &Scene,
    init: &InitialState,
    parts: &[ParticleRow],
    rows: &[ContactRowY],
    r: &Reader,
) -> Result<(Vec<Contact>, Deviations)> {
    let n = init.len();
    // Clipped scenes are refused before the run, so this is the unclipped law YADE ran.
    let law = crate::scene::build::contact_law(scene);
    let mut contacts = Vec::with_capacity(rows.len());
    let mut dev = Deviations::default();
    for (k, c) in rows.iter().enumerate() {
        let line = k + 2;
        if c.id1 >= n || c.id2 >= n as i64 || c.id2 < -1 || c.id2 == c.id1 as i64 {
            return Err(r.at(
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
        dev.off_plane = dev
            .off_plane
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
                    dev.wall = dev
                        .wall
                        .max((w.fz - c.fz).abs() / w.fz.abs().max(f64::MIN_POSITIVE))
                }
                None => dev.wall = f64::INFINITY,
            }
            dev.fmax = dev.fmax.max(c.fz.abs());
            contacts.push(Contact {
                i,
                j: WALL_BOTTOM,
                nx: 0.0,
                nz: -1.0,
                overlap: c.pen,
                fn_: c.fz,
                fx: 0.0,
                fz: c.fz,
                ft: 0.0,
                sliding: false,
            });
        } else {
            let (i, j) = (c.id1, c.id2 as usize);
            // f on i is −F n: the normal force (positive repels) is −f·n.
            let fn_ = -(c.fx * c.nx + c.fz * c.nz);
            let vn = (parts[j].vx - parts[i].vx) * c.nx + (parts[j].vz - parts[i].vz) * c.nz;
            let reff = crate::model::law::reff(0.5 * parts[i].d, 0.5 * parts[j].d);
            dev.law = dev.law.max((law.normal_force(c.pen, vn, reff) - fn_).abs());
            dev.fmax = dev.fmax.max(fn_.abs());
            let mut contact = Contact {
                i,
                j: j as i64,
                nx: c.nx,
                nz: c.nz,
                overlap: c.pen,
                fn_,
                fx: c.fx,
                fz: c.fz,
                ft: 0.0,
                sliding: false,
            };
            if !scene.friction.is_off() {
                crate::engines::lammps_family::friction::set_tangential(
                    &mut contact,
                    scene.friction.mu,
                );
            }
            contacts.push(contact);
        }
    }
    Ok((contacts, dev))
}

/// The notes of a YADE result: the mapping, the script's notes and the cross-checks.
fn notes_of(
    scene: &Scene,
    init: &InitialState,
    status: &StatusY,
    dev: &Deviations,
    body_stress: Option<std::result::Result<f64, String>>,
) -> Vec<String> {
    let mut notes = vec![format!(
        "YADE NewtonIntegrator (leapfrog, damping 0); LudingMat + Law2_ScGeom_LudingPhys_Basic \
         (k1 = k, G0 = mu, kp = k(1+1e-6), kc = 0, {}){}",
        if scene.friction.is_off() {
            "frictionAngle = 0".to_string()
        } else {
            format!(
                "frictionAngle = atan({}), ks = kt, spheres rotating about y with I = {} m d^2",
                scene.friction.mu,
                scene.friction.inertia.factor()
            )
        },
        if init.walls.bottom.is_some() {
            "; flat floor as a script force"
        } else {
            ""
        }
    )];
    notes.extend(status.notes.iter().cloned());
    notes.push(format!(
        "cross-check: YADE contact force vs the pilestress law at YADE's overlap and velocities: max |dF| / max |F| = {:.3e}",
        dev.law / dev.fmax.max(f64::MIN_POSITIVE)
    ));
    if init.walls.bottom.is_some() {
        notes.push(format!(
            "cross-check: floor force vs engines::bottom_wall_contact at the same penetration: max relative deviation {:.3e}",
            dev.wall
        ));
    }
    notes.push(format!(
        "cross-check: largest out-of-plane normal/force component {:.3e}",
        dev.off_plane
    ));
    match body_stress {
        Some(Ok(d)) => notes.push(format!(
            "cross-check: YADE bodyStressTensors() x (4/3) pi r^3 vs pilestress's sum of q (x) f over particle contacts \
             (mobile particles): max |difference| / max |entry| = {d:.3e}"
        )),
        Some(Err(e)) => notes.push(format!("cross-check: bodyStressTensors not compared: {e}")),
        None => {}
    }
    notes
}

/// Read the script's outputs in `out` into a `PeerState` (notes include the cross-checks).
pub fn parse_outputs(scene: &Scene, init: &InitialState, out: &Path) -> Result<Outputs> {
    let r = Reader { out };
    // status.json is written last: without it the others may be stale or partial.
    let status_text = r.read("status.json")?;
    let status: StatusY = serde_json::from_str(&status_text)
        .map_err(|e| r.at("status.json", e.line(), e.to_string()))?;
    let parts = r.particles(init.len())?;
    let rows = r.contact_rows()?;
    let (contacts, dev) = contacts_of(scene, init, &parts, &rows, &r)?;
    let criteria = r.criteria(&status, &status_text)?;
    let wall_seconds = parse_f64(
        &out.join("status.json"),
        &status_text,
        "wall_seconds",
        &status.wall_seconds,
        false,
    )?;
    let body_stress = r
        .read("body_stress.csv")
        .ok()
        .map(|text| body_stress_deviation(init, &parts, &contacts, &text));
    let notes = notes_of(scene, init, &status, &dev, body_stress);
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
        // YADE's x–z plane turns about y: the slip at the floor is v_x − r ω_y, pilestress's
        // v_x + r ω, so ω = −ω_y (0 − ω_y: a body at rest reads 0, not −0).
        omega: parts.iter().filter_map(|p| p.wy.map(|w| 0.0 - w)).collect(),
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
