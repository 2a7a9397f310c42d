//! The files other tools open (`particles.xyz`, `particles.vtp`, `contacts.vtp`,
//! `src/io/formats.rs`), read back by the real clients: ParaView's `pvpython`
//! (`paraview.simple.XMLPolyDataReader` + `servermanager.Fetch`, no display needed) and the
//! OVITO Python module (`ovito.io.import_file`). A missing client is a skip note, a failure
//! when `PILESTRESS_REQUIRE_PEERS` names it (`paraview`, `ovito`).

use crate::common;

use pilestress::io::ResultSet;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// A labelled result and the directory it was written to.
type Written = (String, ResultSet, PathBuf);

/// The native small-g 60° pile (particle contacts only) and LAMMPS's pinned flat 30° pile
/// (bottom and side wall contacts), computed once and written as result directories into a
/// temporary folder of the caller's, removed when it is dropped (a folder held by a static
/// is never removed: every test run left one in /tmp).
fn results() -> (tempfile::TempDir, Vec<Written>) {
    static R: OnceLock<Vec<(String, ResultSet)>> = OnceLock::new();
    let sets = R.get_or_init(|| {
        let native = common::run("bumpy60_L1_20_smallg", &[]);
        let pinned = ResultSet::read(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/lammps/fig2b_flat30_L0_22"),
        )
        .unwrap();
        vec![
            ("native smallg".to_string(), native),
            ("lammps pinned flat30".to_string(), pinned),
        ]
    });
    let tmp = tempfile::tempdir().unwrap();
    let written = sets
        .iter()
        .map(|(name, r)| {
            let dir = tmp.path().join(name.replace(' ', "_"));
            r.write(&dir).unwrap();
            (name.clone(), r.clone(), dir)
        })
        .collect();
    (tmp, written)
}

use crate::common::required;

/// Runs `program args... script files...`; None (with a note) when the client is missing.
fn client(
    client: &str,
    program: &str,
    args: &[&str],
    script: &str,
    files: &[&Path],
) -> Option<Value> {
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("read.py");
    std::fs::write(&sp, script).unwrap();
    let out = Command::new(program)
        .args(args)
        .arg(&sp)
        .args(files)
        .env_remove("DISPLAY")
        .output();
    let out = match out {
        Ok(o) if o.status.success() => o,
        other => {
            let why = match other {
                Ok(o) => format!(
                    "exit {:?}: {}",
                    o.status.code(),
                    String::from_utf8_lossy(&o.stderr)
                        .lines()
                        .rev()
                        .take(5)
                        .collect::<Vec<_>>()
                        .join(" | ")
                ),
                Err(e) => e.to_string(),
            };
            if required(client) {
                panic!("PILESTRESS_REQUIRE_PEERS names {client}, but `{program}` could not read the files: {why}");
            }
            println!("{client} not usable ({program}: {why}): skipping (set PILESTRESS_REQUIRE_PEERS={client} to make this a failure)");
            return None;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let json = text
        .lines()
        .find_map(|l| l.strip_prefix("JSON"))
        .unwrap_or_else(|| panic!("{program} printed no JSON line: {text}"));
    Some(serde_json::from_str(json).unwrap())
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-15 * a.abs().max(b.abs())
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

const PARAVIEW: &str = r#"
import sys, json
from paraview.simple import XMLPolyDataReader, Tube
from paraview import servermanager
out = {}
for name in sys.argv[1:]:
    r = XMLPolyDataReader(FileName=[name])
    r.UpdatePipeline()
    d = servermanager.Fetch(r)
    e = {"points": d.GetNumberOfPoints(), "cells": d.GetNumberOfCells(),
         "lines": d.GetNumberOfLines(), "verts": d.GetNumberOfVerts()}
    for k, data in (("point", d.GetPointData()), ("cell", d.GetCellData())):
        for a in range(data.GetNumberOfArrays()):
            arr = data.GetArray(a)
            e[k + ":" + arr.GetName()] = [arr.GetValue(t) for t in range(arr.GetNumberOfTuples())]
    e["xyz"] = [list(d.GetPoint(t)) for t in range(d.GetNumberOfPoints())]
    if d.GetNumberOfLines():
        e["conn"] = [[d.GetCell(c).GetPointIds().GetId(0), d.GetCell(c).GetPointIds().GetId(1)]
                     for c in range(d.GetNumberOfCells())]
        t = Tube(Input=r)
        t.Radius = 1e-4
        t.UpdatePipeline()
        e["tube_polys"] = servermanager.Fetch(t).GetNumberOfCells()
    out[name] = e
print("JSON" + json.dumps(out))
"#;

/// ParaView reads both .vtp files: counts, positions and values against the CSV files.
#[test]
fn paraview_reads_particles_and_contacts_vtp() {
    let (_tmp, written) = results();
    for (name, r, dir) in &written {
        let (pv, cv) = (dir.join("particles.vtp"), dir.join("contacts.vtp"));
        let Some(v) = client("paraview", "pvpython", &[], PARAVIEW, &[&pv, &cv]) else {
            return;
        };
        let p = &v[pv.to_str().unwrap()];
        let c = &v[cv.to_str().unwrap()];
        let n = r.particles.len();
        assert_eq!(p["points"].as_u64().unwrap() as usize, n, "{name}");
        assert_eq!(p["verts"].as_u64().unwrap() as usize, n, "{name}");
        let xyz = p["xyz"].as_array().unwrap();
        for (k, part) in r.particles.iter().enumerate() {
            let q = floats(&xyz[k]);
            assert!(
                close(q[0], part.x) && close(q[1], part.z) && q[2] == 0.0,
                "{name} point {k}: {q:?}"
            );
        }
        for (key, want) in [
            (
                "point:radius",
                r.particles.iter().map(|p| 0.5 * p.d).collect::<Vec<_>>(),
            ),
            ("point:mass", r.particles.iter().map(|p| p.mass).collect()),
            (
                "point:id",
                r.particles.iter().map(|p| p.id as f64).collect(),
            ),
            ("point:sxx", r.stress.iter().map(|s| s.sxx).collect()),
            ("point:szz", r.stress.iter().map(|s| s.szz).collect()),
            ("point:sxz", r.stress.iter().map(|s| s.sxz).collect()),
            ("point:V", r.stress.iter().map(|s| s.v).collect()),
            ("point:H", r.stress.iter().map(|s| s.h).collect()),
            ("point:Q", r.stress.iter().map(|s| s.q).collect()),
        ] {
            let got = floats(&p[key]);
            assert_eq!(got.len(), want.len(), "{name} {key}");
            for (k, (a, b)) in got.iter().zip(&want).enumerate() {
                assert!(close(*a, *b), "{name} {key}[{k}]: {a} vs {b}");
            }
        }
        let nc = r.contacts.len();
        let walls = r.contacts.iter().filter(|c| c.j < 0).count();
        assert_eq!(c["lines"].as_u64().unwrap() as usize, nc, "{name}");
        assert_eq!(c["cells"].as_u64().unwrap() as usize, nc, "{name}");
        assert_eq!(c["points"].as_u64().unwrap() as usize, n + walls, "{name}");
        let (fnv, ov, kind) = (
            floats(&c["cell:fn"]),
            floats(&c["cell:overlap"]),
            floats(&c["cell:kind"]),
        );
        let conn = c["conn"].as_array().unwrap();
        let cxyz = c["xyz"].as_array().unwrap();
        for (k, ct) in r.contacts.iter().enumerate() {
            assert!(
                close(fnv[k], ct.fn_) && close(ov[k], ct.overlap),
                "{name} contact {k}"
            );
            assert_eq!(
                kind[k],
                if ct.j >= 0 { 0.0 } else { 1.0 },
                "{name} contact {k}"
            );
            let ends: Vec<usize> = conn[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(ends[0], ct.i);
            if ct.j >= 0 {
                assert_eq!(ends[1], ct.j as usize);
            } else {
                // The wall contact is drawn to the contact point, centre + (r − δ/2) n.
                let pi = &r.particles[ct.i];
                let q = 0.5 * pi.d - 0.5 * ct.overlap;
                let e = floats(&cxyz[ends[1]]);
                assert!(
                    (e[0] - (pi.x + q * ct.nx)).abs() < 1e-15
                        && (e[1] - (pi.z + q * ct.nz)).abs() < 1e-15,
                    "{name} wall contact {k}: {e:?}"
                );
            }
        }
        let tubes = c["tube_polys"].as_u64().unwrap();
        println!(
            "paraview, {name}: particles.vtp {n} points/verts, contacts.vtp {nc} lines ({walls} wall contacts, {} points), values equal to particles.csv/stress.csv/contacts.csv; Tube filter: {tubes} cells",
            n + walls
        );
        assert!(tubes > 0);
    }
}

const OVITO: &str = r#"
import sys, json
from ovito.io import import_file
d = import_file(sys.argv[1]).compute()
ps = d.particles
out = {"count": ps.count, "properties": list(ps.keys()),
       "cell": [[float(v) for v in row] for row in d.cell[...]],
       "Comment": str(d.attributes.get("Comment", ""))}
for k in ps.keys():
    out[k] = ps[k][...].tolist()
print("JSON" + json.dumps(out))
"#;

/// OVITO reads particles.xyz: count, positions, radius, a stress column, the box.
#[test]
fn ovito_reads_particles_xyz() {
    let (_tmp, written) = results();
    for (name, r, dir) in &written {
        let f = dir.join("particles.xyz");
        let Some(v) = client("ovito", "python3", &[], OVITO, &[&f]) else {
            return;
        };
        let n = r.particles.len();
        assert_eq!(v["count"].as_u64().unwrap() as usize, n, "{name}");
        let pos = v["Position"].as_array().unwrap();
        let (rad, szz, sxz) = (floats(&v["Radius"]), floats(&v["szz"]), floats(&v["sxz"]));
        let ids = floats(&v["Particle Identifier"]);
        for (k, p) in r.particles.iter().enumerate() {
            let q = floats(&pos[k]);
            assert!(
                close(q[0], p.x) && close(q[1], p.z) && q[2] == 0.0,
                "{name} {k}: {q:?}"
            );
            // OVITO keeps Radius in single precision (its standard property's type).
            assert!(
                (rad[k] - 0.5 * p.d).abs() <= 1e-7 * 0.5 * p.d,
                "{name} radius {k}: {} vs {}",
                rad[k],
                0.5 * p.d
            );
            assert!(
                close(szz[k], r.stress[k].szz) && close(sxz[k], r.stress[k].sxz),
                "{name} stress {k}"
            );
            assert_eq!(ids[k] as usize, p.id);
        }
        let props: Vec<&str> = v["properties"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        for want in ["Mass", "Velocity", "Force", "sxx", "szz", "sxz"] {
            assert!(props.contains(&want), "{name}: {props:?}");
        }
        // Third dimension one d0 thick.
        let cell = v["cell"].as_array().unwrap();
        let c3 = floats(&cell[2]);
        assert!(close(c3[2], r.summary.d0), "{name}: {cell:?}");
        assert!(v["Comment"].as_str().unwrap().contains("mapped to x-y"));
        println!("ovito, {name}: {n} particles, positions, radius, szz, sxz equal to the CSV files (Radius to float32, the rest exactly); properties {props:?}");
    }
}

/// Same result, same bytes: the formats depend only on what the CSV files hold, so a
/// result read back from its directory writes them again byte for byte.
#[test]
fn formats_are_deterministic() {
    let (_tmp, written) = results();
    for (name, r, dir) in &written {
        let back = ResultSet::read(dir).unwrap();
        for f in ["particles.xyz", "particles.vtp", "contacts.vtp"] {
            let on_disk = std::fs::read(dir.join(f)).unwrap();
            let again = back
                .files()
                .unwrap()
                .into_iter()
                .find(|(n, _)| *n == f)
                .unwrap()
                .1;
            assert!(on_disk == again, "{name}: {f} differs after a read-back");
            let direct = r
                .files()
                .unwrap()
                .into_iter()
                .find(|(n, _)| *n == f)
                .unwrap()
                .1;
            assert!(on_disk == direct, "{name}: {f}");
        }
    }
}
