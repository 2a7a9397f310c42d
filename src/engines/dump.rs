//! Text dumps of the LAMMPS family (LAMMPS and LIGGGHTS write the same layout): per-atom
//! dumps (`ITEM: ATOMS col ...`) and local dumps (`ITEM: ENTRIES col ...`).
//!
//! A dump is a sequence of frames, each
//! `ITEM: TIMESTEP` / step, `ITEM: NUMBER OF ATOMS|ENTRIES` / count, `ITEM: BOX BOUNDS ...` /
//! three lines, then the header line naming the columns and `count` rows of numbers.
//! Parsing is strict because a peer that died mid-write leaves a truncated frame, and a
//! blown-up run leaves `nan`: both must be errors naming the file and the line, never a
//! silently short or poisoned state.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Per-atom (`ATOMS`) or local (`ENTRIES`) dump.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DumpKind {
    Atoms,
    Entries,
}

impl DumpKind {
    fn word(self) -> &'static str {
        match self {
            DumpKind::Atoms => "ATOMS",
            DumpKind::Entries => "ENTRIES",
        }
    }
}

/// One frame of a dump: the step, the column names and the rows (all finite numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub path: PathBuf,
    pub kind: DumpKind,
    pub timestep: u64,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    /// Line (from 1) of the frame's `ITEM: TIMESTEP` and of each row, for messages.
    pub start_line: usize,
    pub row_lines: Vec<usize>,
}

impl Frame {
    /// An error at row `r` of the frame, naming the file and its line.
    pub fn row_error(&self, r: usize, message: String) -> Error {
        Error::Parse {
            path: self.path.clone(),
            line: self.row_lines.get(r).copied().unwrap_or(self.start_line),
            message,
        }
    }

    /// Index of each named column; an error lists what the dump has instead.
    pub fn columns_of(&self, names: &[&str]) -> Result<Vec<usize>> {
        names
            .iter()
            .map(|n| {
                self.columns
                    .iter()
                    .position(|c| c == n)
                    .ok_or_else(|| Error::Parse {
                        path: self.path.clone(),
                        // The header line: 8 lines after `ITEM: TIMESTEP`.
                        line: self.start_line + 8,
                        message: format!(
                            "column `{n}` missing from the {} dump (it has: {})",
                            self.kind.word(),
                            self.columns.join(" ")
                        ),
                    })
            })
            .collect()
    }
}

/// Read every frame of a dump file.
pub fn read_frames(path: &Path, kind: DumpKind) -> Result<Vec<Frame>> {
    let text = crate::io::read_text(path)?;
    parse_frames(&text, path, kind)
}

/// Read the last frame of a dump file (the final state).
pub fn read_last_frame(path: &Path, kind: DumpKind) -> Result<Frame> {
    read_frames(path, kind)?.pop().ok_or_else(|| Error::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: "the dump is empty (the run ended before writing it)".into(),
    })
}

/// The lines of a dump being read, with the position of the next one.
struct Cursor<'a> {
    path: &'a Path,
    lines: Vec<&'a str>,
    k: usize,
}

impl<'a> Cursor<'a> {
    fn err(&self, line: usize, message: String) -> Error {
        Error::Parse {
            path: self.path.to_path_buf(),
            line,
            message,
        }
    }

    /// Next line (its 1-based number, trimmed) or a "truncated" error naming what was
    /// expected.
    fn next(&mut self, what: &str) -> Result<(usize, &'a str)> {
        let l = *self.lines.get(self.k).ok_or_else(|| {
            self.err(
                self.k + 1,
                format!("truncated dump: end of file where {what} was expected"),
            )
        })?;
        self.k += 1;
        Ok((self.k, l.trim()))
    }

    /// The next line, which must be `item`.
    fn item(&mut self, item: &str, hint: &str) -> Result<()> {
        let (ln, l) = self.next(item)?;
        if l != item {
            return Err(self.err(ln, format!("expected `{item}`, found {l:?}{hint}")));
        }
        Ok(())
    }

    /// The next line, a whole number (`what` names it).
    fn whole(&mut self, what: &str, name: &str) -> Result<u64> {
        let (ln, l) = self.next(what)?;
        l.parse()
            .map_err(|_| self.err(ln, format!("{name} {l:?} is not a whole number")))
    }

    /// The header of a frame up to its column names: (time step, row count, columns).
    fn header(&mut self, kind: DumpKind) -> Result<(u64, usize, Vec<String>)> {
        self.item("ITEM: TIMESTEP", "")?;
        let timestep = self.whole("the time step", "time step")?;
        let count_item = format!("ITEM: NUMBER OF {}", kind.word());
        self.item(&count_item, " (wrong kind of dump?)")?;
        let count = self.whole("the number of rows", "row count")? as usize;
        let (ln, l) = self.next("ITEM: BOX BOUNDS")?;
        if !l.starts_with("ITEM: BOX BOUNDS") {
            return Err(self.err(ln, format!("expected `ITEM: BOX BOUNDS`, found {l:?}")));
        }
        for _ in 0..3 {
            let (ln, l) = self.next("a box bound")?;
            // `lo hi` or `lo hi tilt`: finite numbers (a blown-up box is `nan` or `inf`).
            let toks: Vec<&str> = l.split_whitespace().collect();
            if !(2..=3).contains(&toks.len())
                || toks
                    .iter()
                    .any(|t| t.parse::<f64>().map_or(true, |v| !v.is_finite()))
            {
                return Err(self.err(
                    ln,
                    format!("box bound {l:?} is not two or three finite numbers"),
                ));
            }
        }
        let header = format!("ITEM: {}", kind.word());
        let (ln, l) = self.next(&header)?;
        let cols = l
            .strip_prefix(&header)
            .ok_or_else(|| self.err(ln, format!("expected `{header} ...`, found {l:?}")))?;
        let columns: Vec<String> = cols.split_whitespace().map(String::from).collect();
        if columns.is_empty() {
            return Err(self.err(ln, "the dump names no columns".into()));
        }
        Ok((timestep, count, columns))
    }

    /// Row `r` of `count`: one finite number per column; returns it with its line.
    fn row(&mut self, columns: &[String], r: usize, count: usize) -> Result<(Vec<f64>, usize)> {
        let (ln, l) = self.next(&format!("row {} of {count} (the dump is truncated)", r + 1))?;
        let name = |c: usize| columns.get(c).map(String::as_str).unwrap_or("extra");
        let mut row = Vec::with_capacity(columns.len());
        for (c, tok) in l.split_whitespace().enumerate() {
            let v: f64 = tok.parse().map_err(|_| {
                self.err(
                    ln,
                    format!("column {} ({}) is not a number: {tok:?}", c + 1, name(c)),
                )
            })?;
            if !v.is_finite() {
                return Err(self.err(
                    ln,
                    format!("column {} ({}) is {tok}: the run blew up", c + 1, name(c)),
                ));
            }
            row.push(v);
        }
        if row.len() != columns.len() {
            return Err(self.err(
                ln,
                format!(
                    "{} values where the header names {} columns ({}): truncated or wrong columns",
                    row.len(),
                    columns.len(),
                    columns.join(" ")
                ),
            ));
        }
        Ok((row, ln))
    }
}

/// Parse dump text; `path` names the file in messages.
pub fn parse_frames(text: &str, path: &Path, kind: DumpKind) -> Result<Vec<Frame>> {
    let mut cur = Cursor {
        path,
        lines: text.lines().collect(),
        k: 0,
    };
    let mut frames = Vec::new();
    while cur.k < cur.lines.len() {
        if cur.lines[cur.k].trim().is_empty() {
            cur.k += 1;
            continue;
        }
        let start_line = cur.k + 1;
        let (timestep, count, columns) = cur.header(kind)?;
        // Never trust the count for an allocation: a corrupted count must fail as
        // "truncated", not abort.
        let cap = count.min(cur.lines.len());
        let mut rows = Vec::with_capacity(cap);
        let mut row_lines = Vec::with_capacity(cap);
        for r in 0..count {
            let (row, ln) = cur.row(&columns, r, count)?;
            rows.push(row);
            row_lines.push(ln);
        }
        frames.push(Frame {
            path: path.to_path_buf(),
            kind,
            timestep,
            columns,
            rows,
            start_line,
            row_lines,
        });
    }
    Ok(frames)
}

/// A value of row `r` that must be a non-negative whole number (ids, types).
pub fn as_index(v: f64, frame: &Frame, r: usize, what: &str) -> Result<usize> {
    if v >= 0.0 && v.fract() == 0.0 && v < 1e15 {
        Ok(v as usize)
    } else {
        Err(frame.row_error(r, format!("{what} {v} is not a non-negative whole number")))
    }
}

/// Per-atom arrays of a final state, indexed by pilestress id (atom id − 1).
#[derive(Debug, Clone)]
pub struct AtomArrays {
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub vz: Vec<f64>,
    pub diameter: Vec<f64>,
    pub mass: Vec<f64>,
}

/// Fraction of the smaller radius below which two centres are "coincident".
///
/// Why one half: a static pile's overlaps are δ/d0 ≲ 1e-2 (the stiffest reference
/// scenes reach a few 1e-3), i.e. centres at least d − δ ≈ 2 r apart. Even a violently
/// compressed pair of the soft law (δ as large as one radius) keeps its centres a radius
/// apart; centres closer than half the smaller radius need an overlap of 1.5 radii, which
/// no force balance of the model produces (the spring would carry hundreds of particle
/// weights). Such a state is a corrupted dump or a peer that lost track of its atoms.
pub const COINCIDENT_FRACTION: f64 = 0.5;

/// Physical sanity of a final state: every mass and radius finite and positive, no two
/// centres closer than `COINCIDENT_FRACTION` × the smaller radius. `at(i)` makes the
/// error of particle i (naming the file and line).
pub fn check_physical(
    x: &[f64],
    z: &[f64],
    radius: &[f64],
    mass: &[f64],
    at: impl Fn(usize, String) -> Error,
) -> Result<()> {
    for i in 0..x.len() {
        if !(x[i].is_finite() && z[i].is_finite()) {
            return Err(at(
                i,
                format!("position ({}, {}) is not finite", x[i], z[i]),
            ));
        }
        if !(radius[i].is_finite() && radius[i] > 0.0) {
            return Err(at(
                i,
                format!(
                    "radius {} is not a finite positive number (impossible state)",
                    radius[i]
                ),
            ));
        }
        if !(mass[i].is_finite() && mass[i] > 0.0) {
            return Err(at(
                i,
                format!(
                    "mass {} is not a finite positive number (impossible state)",
                    mass[i]
                ),
            ));
        }
    }
    // Sort by x so that only neighbours within the largest radius are compared.
    let rmax = radius.iter().cloned().fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if x[j] - x[i] > COINCIDENT_FRACTION * rmax {
                break;
            }
            let dist = (x[j] - x[i]).hypot(z[j] - z[i]);
            if dist < COINCIDENT_FRACTION * radius[i].min(radius[j]) {
                let (a, b) = (i.min(j), i.max(j));
                return Err(at(
                    b,
                    format!(
                        "particles {a} and {b} (pilestress ids) are coincident: centres {dist:e} m apart, less than {COINCIDENT_FRACTION} of the smaller radius (impossible state)"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The final per-atom state from an `ATOMS` dump with columns `id x y vy radius mass` (y
/// is pilestress's z): exactly `n` atoms, ids 1..=n, each once, physically possible
/// (`check_physical`).
pub fn atom_arrays(atoms: &Frame, n: usize) -> Result<AtomArrays> {
    let cols = atoms.columns_of(&["id", "x", "y", "vx", "vy", "radius", "mass"])?;
    if atoms.rows.len() != n {
        return Err(Error::Parse {
            path: atoms.path.clone(),
            line: atoms.start_line,
            message: format!("{} atoms where the scene has {n}", atoms.rows.len()),
        });
    }
    let mut a = AtomArrays {
        x: vec![f64::NAN; n],
        z: vec![f64::NAN; n],
        vz: vec![0.0; n],
        diameter: vec![0.0; n],
        mass: vec![0.0; n],
    };
    let mut row_of = vec![usize::MAX; n];
    for (k, r) in atoms.rows.iter().enumerate() {
        let id = as_index(r[cols[0]], atoms, k, "atom id")?;
        if id == 0 || id > n || row_of[id - 1] != usize::MAX {
            return Err(atoms.row_error(
                k,
                format!("atom id {id} is out of range 1..{n} or repeated"),
            ));
        }
        let i = id - 1;
        row_of[i] = k;
        a.x[i] = r[cols[1]];
        a.z[i] = r[cols[2]];
        a.vz[i] = r[cols[4]];
        a.diameter[i] = 2.0 * r[cols[5]];
        a.mass[i] = r[cols[6]];
    }
    let radius: Vec<f64> = a.diameter.iter().map(|d| 0.5 * d).collect();
    check_physical(&a.x, &a.z, &radius, &a.mass, |i, m| {
        atoms.row_error(row_of[i], format!("atom {}: {m}", i + 1))
    })?;
    Ok(a)
}

/// No particle pair listed twice in a local dump (either order, equal or different
/// forces): with `newton on` (LAMMPS) and on one process (LIGGGHTS) every pair is listed
/// once, so a second listing is a corrupted dump. `ids` are the two id columns.
pub fn check_unique_pairs(frame: &Frame, ids: (usize, usize)) -> Result<()> {
    let mut seen = std::collections::HashMap::new();
    for (k, r) in frame.rows.iter().enumerate() {
        let a = as_index(r[ids.0], frame, k, "contact atom id")?;
        let b = as_index(r[ids.1], frame, k, "contact atom id")?;
        if let Some(first) = seen.insert((a.min(b), a.max(b)), k) {
            return Err(frame.row_error(
                k,
                format!(
                    "contact ({a}, {b}) is listed twice (first at line {}): duplicate contact",
                    frame.row_lines.get(first).copied().unwrap_or(0)
                ),
            ));
        }
    }
    Ok(())
}

/// The contact dump must be of the atom dump's time step (a stale dump of an earlier
/// run or step would pair positions with forces of another state).
pub fn check_same_step(atoms: &Frame, contacts: &Frame) -> Result<()> {
    if atoms.timestep != contacts.timestep {
        return Err(Error::Parse {
            path: contacts.path.clone(),
            line: contacts.start_line + 1,
            message: format!(
                "contact dump of time step {} but the atom dump {} is of step {}",
                contacts.timestep,
                atoms.path.display(),
                atoms.timestep
            ),
        });
    }
    Ok(())
}

/// A particle pair of row `r` of a local dump as a pilestress contact: atom ids `a`, `b`
/// (1-based, either order), the force on `a` from `b` (fx, fy) and the signed normal force;
/// ordered i < j with the force on i as the native list has it. None when the overlap is
/// not positive (touching-only pairs carry rounding forces).
pub fn pair_contact(
    frame: &Frame,
    r: usize,
    ids: (f64, f64),
    force_on_a: (f64, f64),
    fn_: f64,
    overlap_of: impl Fn(usize, usize) -> f64,
    atoms: &AtomArrays,
) -> Result<Option<crate::observe::Contact>> {
    let n = atoms.x.len();
    let a = as_index(ids.0, frame, r, "contact atom id")?;
    let b = as_index(ids.1, frame, r, "contact atom id")?;
    if a == 0 || b == 0 || a > n || b > n || a == b {
        return Err(frame.row_error(r, format!("contact ({a}, {b}) names atoms outside 1..{n}")));
    }
    let (i, j, sign) = if a < b {
        (a - 1, b - 1, 1.0)
    } else {
        (b - 1, a - 1, -1.0)
    };
    let overlap = overlap_of(i, j);
    if ![overlap, fn_, force_on_a.0, force_on_a.1]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(frame.row_error(
            r,
            format!("contact ({a}, {b}): overlap {overlap} or a force is not finite"),
        ));
    }
    if overlap <= 0.0 {
        return Ok(None);
    }
    let (dx, dz) = (atoms.x[j] - atoms.x[i], atoms.z[j] - atoms.z[i]);
    let rr = (dx * dx + dz * dz).sqrt();
    if rr.is_nan() || rr <= 0.0 {
        return Err(frame.row_error(r, format!("contact ({a}, {b}) joins coincident centres")));
    }
    Ok(Some(crate::observe::Contact {
        i,
        j: j as i64,
        nx: dx / rr,
        nz: dz / rr,
        overlap,
        fn_,
        fx: sign * force_on_a.0,
        fz: sign * force_on_a.1,
        ft: 0.0,
        sliding: false,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ATOMS: &str = "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff pp\n0 1\n0 1\n-0.5 0.5\nITEM: ATOMS id x y\n1 0.25 0.5\n2 0.75 0.5\n";

    #[test]
    fn parses_atoms() {
        let f = parse_frames(ATOMS, Path::new("a"), DumpKind::Atoms).unwrap();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].timestep, 10);
        assert_eq!(f[0].columns_of(&["y", "id"]).unwrap(), vec![2, 0]);
        assert_eq!(f[0].rows[1], vec![2.0, 0.75, 0.5]);
    }

    #[test]
    fn rejects_truncated_nan_and_kind() {
        let t = &ATOMS[..ATOMS.len() - 12];
        assert!(parse_frames(t, Path::new("a"), DumpKind::Atoms).is_err());
        let n = ATOMS.replace("0.75", "nan");
        let e = parse_frames(&n, Path::new("a"), DumpKind::Atoms).unwrap_err();
        assert!(e.to_string().contains("blew up"), "{e}");
        assert!(parse_frames(ATOMS, Path::new("a"), DumpKind::Entries).is_err());
    }
}
