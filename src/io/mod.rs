//! Result directories: the schema every engine's result is written in, and atomic writes.
//!
//! A result directory holds `particles.csv`, `contacts.csv`, `stress.csv`, `summary.json`
//! and `scene.toml` (the scene with every default filled in). It is written to a temporary
//! sibling directory and renamed into place, so a failed run never leaves a half-written
//! result behind.

use crate::error::{Error, Result};
use crate::observe::{Contact, Invariants, ParticleRecord, StressRecord};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub mod formats;
pub mod output;
pub use output::{write_file_atomic, Kind, Out};

/// One static criterion, its threshold, the value at the end and when it first held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    pub name: String,
    pub threshold: f64,
    /// The last value; not finite when undefined (no check yet, or no previous stress at
    /// the first check: infinite). summary.json omits an undefined value (README "Result
    /// directory"); it reads back as infinite, i.e. not below its threshold.
    #[serde(
        default = "undefined_criterion",
        skip_serializing_if = "not_finite",
        deserialize_with = "f64_or_null_criterion"
    )]
    pub value: f64,
    pub held: bool,
    /// Step at which it held at every check since (None if it did not hold at the end;
    /// summary.json omits it then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_since: Option<u64>,
}

fn not_finite(v: &f64) -> bool {
    !v.is_finite()
}

fn undefined_criterion() -> f64 {
    f64::INFINITY
}

fn undefined() -> f64 {
    f64::NAN
}

/// A number that older pilestress versions wrote as `null` when it was not finite.
fn f64_or_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn f64_or_null_criterion<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// Each criterion's last value against its threshold, for "not converged" messages.
pub fn criteria_values(criteria: &[Criterion]) -> String {
    criteria
        .iter()
        .map(|c| {
            format!(
                "{} = {:.3e} ({} {:.1e})",
                c.name,
                c.value,
                if c.held { "<" } else { "not <" },
                c.threshold
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// How a run ended, in the words every engine's summary uses: which criteria held since
/// when, or which did not when the step limit stopped the run.
pub fn converged_by(criteria: &[Criterion], converged: bool, max_steps: u64) -> String {
    if converged {
        criteria
            .iter()
            .map(|c| {
                format!(
                    "{} = {:.3e} < {:.1e} since step {}",
                    c.name,
                    c.value,
                    c.threshold,
                    c.held_since.unwrap_or(0)
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    } else {
        format!(
            "not converged: step limit protocol.max_steps = {max_steps} reached; {}",
            criteria_values(criteria)
        )
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scene: String,
    pub scene_file: String,
    pub engine: String,
    pub engine_version: String,
    pub integrator: String,
    pub dt: f64,
    pub g: f64,
    pub ramp_steps: u64,
    pub steps: u64,
    pub converged: bool,
    /// Human-readable: which criteria held and when, or why the run stopped.
    pub converged_by: String,
    pub criteria: Vec<Criterion>,
    /// KE/PE at the end; undefined (not finite, omitted from summary.json, NaN when read
    /// back) when PE = 0 or no check ran.
    #[serde(
        default = "undefined",
        skip_serializing_if = "not_finite",
        deserialize_with = "f64_or_null"
    )]
    pub ke_over_pe: f64,
    pub wall_seconds: f64,
    pub version: String,
    pub n_particles: usize,
    pub n_mobile: usize,
    pub n_contacts: usize,
    /// l (m), mobile mass (kg), d0 (m), m0 (kg).
    pub l: f64,
    pub mass: f64,
    pub d0: f64,
    pub m0: f64,
    /// Largest overlap over d0 in the static state.
    pub max_overlap_over_d0: f64,
    pub invariants: Invariants,
    #[serde(default)]
    pub neighbor_builds: u64,
    #[serde(default)]
    pub force_evaluations: u64,
    #[serde(default)]
    pub notes: Vec<String>,
    /// Quasi-static solver diagnostics (`protocol.method = "static"`); absent for MD and peers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_solver: Option<StaticReport>,
}

/// How a run ended, as its engine reports it: the summary fields that do not follow from
/// the scene and the final state (`Summary::of_run` counts those).
#[derive(Debug, Clone)]
pub struct RunEnd {
    pub engine: String,
    pub engine_version: String,
    pub steps: u64,
    pub converged: bool,
    pub converged_by: String,
    pub criteria: Vec<Criterion>,
    pub ke_over_pe: f64,
    pub wall_seconds: f64,
    pub notes: Vec<String>,
}

impl RunEnd {
    /// How a native run (MD or quasi-static) ended: the engine fields are pilestress's own.
    pub fn native(
        steps: u64,
        converged: bool,
        converged_by: String,
        criteria: Vec<Criterion>,
        ke_over_pe: f64,
        wall_seconds: f64,
        notes: Vec<String>,
    ) -> RunEnd {
        RunEnd {
            engine: "native".into(),
            engine_version: format!("pilestress {}", env!("CARGO_PKG_VERSION")),
            steps,
            converged,
            converged_by,
            criteria,
            ke_over_pe,
            wall_seconds,
            notes,
        }
    }
}

impl Summary {
    /// The summary of an MD run of `scene` that ended in `records` and `contacts`. What is
    /// counted from the final state (mobile mass, particle and contact counts, the largest
    /// overlap) is counted here, so that every engine's summary counts it the same way;
    /// runs that report more (native counters, the static solver) set those fields with
    /// struct-update syntax.
    pub fn of_run(
        scene: &crate::scene::Scene,
        scene_file: &str,
        geometry: &crate::scene::build::Geometry,
        records: &[ParticleRecord],
        contacts: &[Contact],
        invariants: Invariants,
        end: RunEnd,
    ) -> Summary {
        let pr = &scene.protocol;
        Summary {
            scene: scene.display_name(),
            scene_file: scene_file.to_string(),
            engine: end.engine,
            engine_version: end.engine_version,
            integrator: pr.integrator.name().into(),
            dt: pr.dt,
            g: pr.g,
            ramp_steps: pr.ramp_steps,
            steps: end.steps,
            converged: end.converged,
            converged_by: end.converged_by,
            criteria: end.criteria,
            ke_over_pe: end.ke_over_pe,
            wall_seconds: end.wall_seconds,
            version: env!("CARGO_PKG_VERSION").into(),
            n_particles: records.len(),
            n_mobile: records.iter().filter(|r| !r.fixed).count(),
            n_contacts: contacts.len(),
            l: geometry.l,
            mass: records.iter().filter(|r| !r.fixed).map(|r| r.mass).sum(),
            d0: geometry.d0,
            m0: geometry.m0,
            max_overlap_over_d0: contacts.iter().map(|c| c.overlap).fold(0.0, f64::max)
                / geometry.d0,
            invariants,
            neighbor_builds: 0,
            force_evaluations: 0,
            notes: end.notes,
            static_solver: None,
        }
    }
}

/// What the quasi-static solver did along the gravity path, and the buckling indicator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticReport {
    /// Gravity stages solved (after adaptive halving).
    pub stages: usize,
    pub newton_iterations: usize,
    /// Contacts lost and gained between the ends of successive stages.
    pub contacts_opened: usize,
    pub contacts_closed: usize,
    /// Smallest eigenvalue of the final stiffness matrix over k (near zero: near buckling).
    pub min_eigenvalue_over_k: f64,
    /// Smallest λ_min/k over the solved equilibria of the path (final one included), and
    /// the gravity where it occurred (m/s²).
    pub min_eigenvalue_path_over_k: f64,
    pub min_eigenvalue_path_g: f64,
    /// λ_min/k at the end of the first gravity stage (nearly the unloaded stiffness).
    pub min_eigenvalue_first_stage_over_k: f64,
    /// min_eigenvalue_path_over_k below `static_solver::NEAR_BUCKLING` × the first stage's.
    pub near_buckling: bool,
    /// The stiffness was not positive definite somewhere on the path (a buckling point
    /// was passed: the state reached depends on the path).
    pub path_indefinite: bool,
    /// Gravity at which that first happened (m/s²); omitted when it never happened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_indefinite_g: Option<f64>,
    pub negative_curvature_steps: usize,
}

/// A row of `contacts.csv`. `j` is a particle id or a wall code (−1 bottom, −2 left,
/// −3 right); f is the force on i.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactRow {
    pub i: usize,
    pub j: i64,
    pub nx: f64,
    pub nz: f64,
    pub overlap: f64,
    #[serde(rename = "fn")]
    pub fn_: f64,
    pub fx: f64,
    pub fz: f64,
    pub kind: String,
}

impl From<&Contact> for ContactRow {
    fn from(c: &Contact) -> Self {
        ContactRow {
            i: c.i,
            j: c.j,
            nx: c.nx,
            nz: c.nz,
            overlap: c.overlap,
            fn_: c.fn_,
            fx: c.fx,
            fz: c.fz,
            kind: if c.j >= 0 {
                "particle".into()
            } else {
                "wall".into()
            },
        }
    }
}

impl From<&ContactRow> for Contact {
    fn from(c: &ContactRow) -> Self {
        Contact {
            i: c.i,
            j: c.j,
            nx: c.nx,
            nz: c.nz,
            overlap: c.overlap,
            fn_: c.fn_,
            fx: c.fx,
            fz: c.fz,
        }
    }
}

/// Everything in a result directory.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultSet {
    pub particles: Vec<ParticleRecord>,
    pub contacts: Vec<Contact>,
    pub stress: Vec<StressRecord>,
    pub summary: Summary,
    pub scene_toml: String,
}

impl ResultSet {
    /// The result of a run of `scene` (any engine: MD, static, a peer) that ended in
    /// `records` and `contacts`: stress, invariants and summary from the same observables
    /// code. Engines that count more (native counters, the static solver's report) set
    /// those summary fields on the returned set.
    pub fn assemble(
        scene: &crate::scene::Scene,
        scene_file: &str,
        geometry: &crate::scene::build::Geometry,
        records: Vec<ParticleRecord>,
        contacts: Vec<Contact>,
        end: RunEnd,
    ) -> ResultSet {
        let g = scene.protocol.g;
        let mass: f64 = records.iter().filter(|r| !r.fixed).map(|r| r.mass).sum();
        let scale = crate::observe::Scale {
            l: geometry.l,
            x_left: geometry.x_left,
            mass,
            g,
        };
        let stress = crate::observe::stress_records(&records, &contacts, &scale);
        let inv = crate::observe::invariants(&records, &contacts, g);
        let summary = Summary::of_run(scene, scene_file, geometry, &records, &contacts, inv, end);
        ResultSet {
            particles: records,
            contacts,
            stress,
            summary,
            scene_toml: scene.to_toml(),
        }
    }
}

fn csv_bytes<T: Serialize>(rows: impl IntoIterator<Item = T>) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        // Serialising plain structs of numbers and strings into memory cannot fail.
        w.serialize(r).expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

/// A CSV cell holding a number that is not finite ("NaN", "inf", "-inf").
fn non_finite_cell(cell: &str) -> bool {
    cell.parse::<f64>().is_ok_and(|v| !v.is_finite())
}

/// No cell of the CSV `bytes` (file `name`) holds a non-finite number: the error names
/// the file, the row and the column.
fn check_csv_finite(name: &str, bytes: &[u8]) -> Result<()> {
    let mut r = csv::Reader::from_reader(bytes);
    let header: Vec<String> = r
        .headers()
        .map(|h| h.iter().map(String::from).collect())
        .unwrap_or_default();
    for (row, rec) in r.records().enumerate() {
        let Ok(rec) = rec else { continue };
        for (c, cell) in rec.iter().enumerate() {
            if non_finite_cell(cell) {
                return Err(Error::Data {
                    path: PathBuf::from(name),
                    message: format!(
                        "row {} (line {}), column `{}` is {cell}: a non-finite number is never written",
                        row + 1,
                        row + 2,
                        header.get(c).map(String::as_str).unwrap_or("?")
                    ),
                });
            }
        }
    }
    Ok(())
}

/// The first `null` in a JSON value (undefined values are omitted, so a null can only be
/// a non-finite number serde_json would write as null), as its key path.
fn first_null(v: &serde_json::Value, at: &str) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(at.to_string()),
        serde_json::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(k, x)| first_null(x, &format!("{at}[{k}]"))),
        serde_json::Value::Object(o) => o.iter().find_map(|(k, x)| {
            first_null(
                x,
                &if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                },
            )
        }),
        _ => None,
    }
}

/// Undefined stress quantities (s = smin/smax with smax = 0, phi of an isotropic
/// tensor) are NaN in memory and an empty cell in stress.csv.
pub mod undefined_cell {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> std::result::Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

impl ResultSet {
    /// The files of the result directory, name and contents. A non-finite number in any
    /// of them is an error naming the file, the row and the column (or the key): it is
    /// never written. Undefined quantities are written as documented in README.md
    /// ("Result directory"): an empty CSV cell or an omitted JSON key.
    pub fn files(&self) -> Result<Vec<(&'static str, Vec<u8>)>> {
        let summary = serde_json::to_vec_pretty(&self.summary).expect("summary is plain data");
        let value = serde_json::to_value(&self.summary).expect("summary is plain data");
        if let Some(key) = first_null(&value, "") {
            return Err(Error::Data {
                path: PathBuf::from("summary.json"),
                message: format!(
                    "key `{key}` is not a finite number: a non-finite number is never written"
                ),
            });
        }
        let files = vec![
            ("particles.csv", csv_bytes(&self.particles)),
            (
                "contacts.csv",
                csv_bytes(self.contacts.iter().map(ContactRow::from)),
            ),
            ("stress.csv", csv_bytes(&self.stress)),
            ("summary.json", summary),
            ("scene.toml", self.scene_toml.clone().into_bytes()),
            ("particles.xyz", formats::xyz(self)),
            ("particles.vtp", formats::particles_vtp(self)),
            ("contacts.vtp", formats::contacts_vtp(self)),
        ];
        for (name, bytes) in &files {
            if name.ends_with(".csv") {
                check_csv_finite(name, bytes)?;
            }
        }
        Ok(files)
    }

    /// `files`, with errors naming the file inside `dir`.
    pub fn files_for(&self, dir: &Path) -> Result<Vec<(&'static str, Vec<u8>)>> {
        self.files().map_err(|e| match e {
            Error::Data { path, message } => Error::Data {
                path: dir.join(path),
                message,
            },
            e => e,
        })
    }

    /// Write the result directory `dir` (replacing an earlier result there atomically,
    /// refusing anything else: see `output`).
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.write_out(&Out::new(dir, Kind::Result, false))
    }

    /// Write the result to `out` under the output contract.
    pub fn write_out(&self, out: &Out) -> Result<()> {
        let files = self.files_for(&out.dir)?;
        let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, b.as_slice())).collect();
        out.write_all(&refs)
    }

    /// Read a result directory. Every number must be finite (undefined stress cells are
    /// empty), ids must count 0, 1, 2, ... in particles.csv and stress.csv alike, and
    /// contacts must name existing particles; errors name the file and the line.
    pub fn read(dir: &Path) -> Result<ResultSet> {
        let pp = dir.join("particles.csv");
        let cp = dir.join("contacts.csv");
        let spath = dir.join("stress.csv");
        let particles: Vec<ParticleRecord> = read_csv(&pp)?;
        let rows: Vec<ContactRow> = read_csv(&cp)?;
        let stress: Vec<StressRecord> = read_csv(&spath)?;
        let sp = dir.join("summary.json");
        let bytes = std::fs::read(&sp).map_err(|source| Error::Read {
            path: sp.clone(),
            source,
        })?;
        let summary: Summary = serde_json::from_slice(&bytes).map_err(|e| Error::Parse {
            path: sp.clone(),
            line: e.line(),
            message: e.to_string(),
        })?;
        let scene_toml = std::fs::read_to_string(dir.join("scene.toml")).unwrap_or_default();
        // Rows are one line each: row n (from 0) is line n + 2.
        let at = |path: &Path, n: usize, message: String| Error::Parse {
            path: path.to_path_buf(),
            line: n + 2,
            message,
        };
        for (n, p) in particles.iter().enumerate() {
            if p.id != n {
                return Err(at(
                    &pp,
                    n,
                    format!("ids must count 0, 1, 2, ...: row {} has id {}", n + 1, p.id),
                ));
            }
            if ![p.x, p.z, p.d, p.mass, p.fx, p.fz]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(at(&pp, n, format!("particle {n}: a value is not finite")));
            }
        }
        let n = particles.len();
        for (k, c) in rows.iter().enumerate() {
            if c.i >= n || c.j >= n as i64 || c.j < -3 {
                return Err(at(
                    &cp,
                    k,
                    format!(
                        "contact ({}, {}) names a particle or wall that does not exist",
                        c.i, c.j
                    ),
                ));
            }
            if ![c.nx, c.nz, c.overlap, c.fn_, c.fx, c.fz]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(at(
                    &cp,
                    k,
                    format!("contact ({}, {}): a value is not finite", c.i, c.j),
                ));
            }
        }
        if stress.len() != n {
            return Err(at(
                &spath,
                stress.len().saturating_sub(1),
                format!("{} rows where particles.csv has {n}", stress.len()),
            ));
        }
        for (k, st) in stress.iter().enumerate() {
            if st.id != k || st.row != particles[k].row {
                return Err(at(
                    &spath,
                    k,
                    format!(
                        "row {} is particle {} of row {}, particles.csv has particle {k} of row {}",
                        k + 1,
                        st.id,
                        st.row,
                        particles[k].row
                    ),
                ));
            }
            // s and phi may be undefined (empty cells, NaN in memory); the rest may not.
            let defined = [
                st.x_scaled,
                st.sxx,
                st.szz,
                st.sxz,
                st.v,
                st.h,
                st.q,
                st.smax,
                st.smin,
            ];
            if !defined.iter().all(|v| v.is_finite()) {
                return Err(at(
                    &spath,
                    k,
                    format!("particle {k}: a value is not finite"),
                ));
            }
        }
        Ok(ResultSet {
            particles,
            contacts: rows.iter().map(Contact::from).collect(),
            stress,
            summary,
            scene_toml,
        })
    }
}

/// Read a text file; text that is not UTF-8 is an error naming the file and the line.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        Error::Parse {
            path: path.to_path_buf(),
            line: bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1,
            message: format!("not UTF-8 text (byte {at} of the file)"),
        }
    })
}

/// Read a CSV file of records; errors name the file and the line.
pub fn read_csv<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>> {
    let file = std::fs::File::open(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut r = csv::Reader::from_reader(file);
    let mut out = Vec::new();
    for rec in r.deserialize() {
        let rec: T = rec.map_err(|e| Error::Parse {
            path: path.to_path_buf(),
            line: e.position().map(|p| p.line() as usize).unwrap_or(0),
            message: e.to_string(),
        })?;
        out.push(rec);
    }
    Ok(out)
}

/// Write `files` as the output `out`, under the output contract (see `output`).
pub fn write_dir_atomic(out: &Out, files: &[(&str, &[u8])]) -> Result<()> {
    out.write_all(files)
}
