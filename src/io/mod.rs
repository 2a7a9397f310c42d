//! Result directories: the schema every engine's result is written in, and atomic writes.
//!
//! A result directory holds `particles.csv`, `contacts.csv`, `stress.csv`, `summary.json`
//! and `scene.toml` (the scene with every default filled in). It is written to a temporary
//! sibling directory and renamed into place, so a failed run never leaves a half-written
//! result behind.

use crate::error::{Error, Result};
use crate::observe::{Contact, Invariants, ParticleRecord, StressRecord};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub mod formats;
pub mod output;
pub use output::{write_file_atomic, Kind, Out};

/// One static criterion, its threshold, the value at the end and when it first held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    pub name: String,
    pub threshold: f64,
    pub value: f64,
    pub held: bool,
    /// Step at which it held at every check since (None if it did not hold at the end).
    pub held_since: Option<u64>,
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
    /// Gravity at which that first happened (m/s²).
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

fn csv_bytes<T: Serialize>(rows: impl IntoIterator<Item = T>) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        // Serialising plain structs of numbers and strings into memory cannot fail.
        w.serialize(r).expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

impl ResultSet {
    /// The files of the result directory, name and contents.
    pub fn files(&self) -> Vec<(&'static str, Vec<u8>)> {
        let summary = serde_json::to_vec_pretty(&self.summary).expect("summary is plain data");
        vec![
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
        ]
    }

    /// Write the result directory `dir` (replacing an earlier result there atomically,
    /// refusing anything else: see `output`).
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.write_out(&Out::new(dir, Kind::Result, false))
    }

    /// Write the result to `out` under the output contract.
    pub fn write_out(&self, out: &Out) -> Result<()> {
        let files = self.files();
        let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, b.as_slice())).collect();
        out.write_all(&refs)
    }

    pub fn read(dir: &Path) -> Result<ResultSet> {
        let particles: Vec<ParticleRecord> = read_csv(&dir.join("particles.csv"))?;
        let rows: Vec<ContactRow> = read_csv(&dir.join("contacts.csv"))?;
        let stress: Vec<StressRecord> = read_csv(&dir.join("stress.csv"))?;
        let sp = dir.join("summary.json");
        let text = std::fs::read_to_string(&sp).map_err(|source| Error::Read {
            path: sp.clone(),
            source,
        })?;
        let summary: Summary = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: sp.clone(),
            line: e.line(),
            message: e.to_string(),
        })?;
        let scene_toml = std::fs::read_to_string(dir.join("scene.toml")).unwrap_or_default();
        for (n, p) in particles.iter().enumerate() {
            if p.id != n {
                return Err(Error::Data {
                    path: dir.join("particles.csv"),
                    message: format!("ids must count 0, 1, 2, ...: row {} has id {}", n + 1, p.id),
                });
            }
        }
        let n = particles.len();
        for c in &rows {
            if c.i >= n || c.j >= n as i64 || c.j < -3 {
                return Err(Error::Data {
                    path: dir.join("contacts.csv"),
                    message: format!(
                        "contact ({}, {}) names a particle or wall that does not exist",
                        c.i, c.j
                    ),
                });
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
