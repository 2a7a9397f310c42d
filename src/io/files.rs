//! Reading and writing result directories: every number checked finite on the way out,
//! every file named with its line on the way in, the directory swapped in atomically.

use super::{
    formats, ContactRow, FrictionContactRow, FrictionParticleRow, Kind, OmegaCell, Out, ResultSet,
    Summary,
};
use crate::error::{Error, Result};
use crate::observe::{Contact, ParticleRecord, StressRecord};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
        // A frictionless result keeps the paper's columns, byte for byte.
        let contacts = if self.frictional {
            csv_bytes(self.contacts.iter().map(FrictionContactRow::from))
        } else {
            csv_bytes(self.contacts.iter().map(ContactRow::from))
        };
        // The spin column only for a frictional result that has it (a frictionless one keeps
        // the paper's columns, byte for byte).
        let particles = if self.frictional && self.omega.len() == self.particles.len() {
            csv_bytes(
                self.particles
                    .iter()
                    .zip(&self.omega)
                    .map(|(p, w)| FrictionParticleRow::new(p, *w)),
            )
        } else {
            csv_bytes(&self.particles)
        };
        let files = vec![
            ("particles.csv", particles),
            ("contacts.csv", contacts),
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
        let rows: Vec<FrictionContactRow> = read_csv(&cp)?;
        let frictional = csv_has_column(&cp, "ft")?;
        let omega = read_omega(&pp)?;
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
                .chain(omega.get(n))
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
            if ![c.nx, c.nz, c.overlap, c.fn_, c.fx, c.fz, c.ft]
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
            frictional,
            omega,
            threads: [0, 0],
        })
    }
}

/// The `omega` column of a particles.csv that has one (a frictional result), else empty.
fn read_omega(path: &Path) -> Result<Vec<f64>> {
    if !csv_has_column(path, "omega")? {
        return Ok(Vec::new());
    }
    Ok(read_csv::<OmegaCell>(path)?
        .into_iter()
        .map(|c| c.omega)
        .collect())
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

/// Whether the header of the CSV file `path` names `column`.
fn csv_has_column(path: &Path, column: &str) -> Result<bool> {
    let file = std::fs::File::open(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut r = csv::Reader::from_reader(file);
    let header = r.headers().map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: e.to_string(),
    })?;
    Ok(header.iter().any(|h| h == column))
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
