//! Files other tools open, written beside the CSV files of every result directory:
//!
//! - `particles.xyz`: extended XYZ (OVITO, ASE, ...). The 2D plane x–z of pilestress is
//!   mapped to x, y; the third dimension is one d0 thick (the discs sit at z = 0 in a box
//!   from −d0/2 to d0/2), as the comment line of the file says. Columns:
//!   id:I:1, pos:R:3, radius:R:1, mass:R:1, velo:R:3 (zeros: a result directory holds the
//!   static state, without velocities), force:R:3 (the sum of the contact forces on the
//!   particle), sxx, szz, sxz:R:1 (N/m, compression positive, as stress.csv).
//! - `particles.vtp`: VTK XML PolyData (ParaView), one vertex per particle at (x, z, 0),
//!   point data radius, mass, id, sxx, szz, sxz, V, H, Q.
//! - `contacts.vtp`: VTK XML PolyData, one line cell per contact from the centre of i to
//!   the centre of j, or for a wall contact to the contact point (centre + (r − δ/2) n);
//!   the points are the particle centres followed by the wall contact points. Cell data fn
//!   (N), overlap (m), kind (Int32: 0 particle, 1 wall), i, j (j the wall code for walls).
//!   ParaView's Tube filter draws the force network from it.
//!
//! All three are ASCII and deterministic: numbers are written in Rust's shortest
//! round-trip form, so the same result gives the same bytes.

use super::ResultSet;
use std::fmt::Write;

/// Number in the shortest form that reads back to the same f64 (finite values only; a
/// non-finite value, which a result never holds, is written as 0).
fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:e}")
    } else {
        "0".into()
    }
}

/// `particles.xyz`.
pub fn xyz(r: &ResultSet) -> Vec<u8> {
    let d0 = r.summary.d0;
    let mut lo = (0.0f64, 0.0f64);
    let mut hi = (d0, d0);
    if let Some(p) = r.particles.first() {
        lo = (p.x, p.z);
        hi = (p.x, p.z);
    }
    for p in &r.particles {
        lo = (lo.0.min(p.x - 0.5 * p.d), lo.1.min(p.z - 0.5 * p.d));
        hi = (hi.0.max(p.x + 0.5 * p.d), hi.1.max(p.z + 0.5 * p.d));
    }
    let mut o = String::new();
    let _ = writeln!(o, "{}", r.particles.len());
    let _ = writeln!(
        o,
        "Lattice=\"{} 0 0 0 {} 0 0 0 {}\" Origin=\"{} {} {}\" pbc=\"F F F\" \
         Properties=id:I:1:pos:R:3:radius:R:1:mass:R:1:velo:R:3:force:R:3:sxx:R:1:szz:R:1:sxz:R:1 \
         scene=\"{}\" engine=\"{}\" \
         Comment=\"pilestress 2D pile: its plane x-z is mapped to x-y here; the third dimension is one d0 = {} m thick (box from -d0/2 to d0/2). SI units; stress in N/m, compression positive; velocities are zero (static state)\"",
        num(hi.0 - lo.0),
        num(hi.1 - lo.1),
        num(d0),
        num(lo.0),
        num(lo.1),
        num(-0.5 * d0),
        r.summary.scene.replace('"', "'"),
        r.summary.engine.replace('"', "'"),
        num(d0)
    );
    for (p, s) in r.particles.iter().zip(&r.stress) {
        let _ = writeln!(
            o,
            "{} {} {} 0 {} {} 0 0 0 {} {} 0 {} {} {}",
            p.id,
            num(p.x),
            num(p.z),
            num(0.5 * p.d),
            num(p.mass),
            num(p.fx),
            num(p.fz),
            num(s.sxx),
            num(s.szz),
            num(s.sxz)
        );
    }
    o.into_bytes()
}

fn array(o: &mut String, ty: &str, name: &str, values: impl Iterator<Item = String>) {
    let _ = write!(
        o,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" format=\"ascii\">\n          "
    );
    let v: Vec<String> = values.collect();
    o.push_str(&v.join(" "));
    o.push_str("\n        </DataArray>\n");
}

fn points(o: &mut String, pts: &[(f64, f64)]) {
    o.push_str("      <Points>\n        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">\n          ");
    let v: Vec<String> = pts
        .iter()
        .map(|(x, z)| format!("{} {} 0", num(*x), num(*z)))
        .collect();
    o.push_str(&v.join(" "));
    o.push_str("\n        </DataArray>\n      </Points>\n");
}

const HEADER: &str = "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n";
const FOOTER: &str = "    </Piece>\n  </PolyData>\n</VTKFile>\n";

/// `particles.vtp`.
pub fn particles_vtp(r: &ResultSet) -> Vec<u8> {
    let n = r.particles.len();
    let mut o = String::from(HEADER);
    let _ = writeln!(
        o,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    o.push_str("      <PointData Scalars=\"radius\">\n");
    let ps = &r.particles;
    let st = &r.stress;
    array(
        &mut o,
        "Float64",
        "radius",
        ps.iter().map(|p| num(0.5 * p.d)),
    );
    array(&mut o, "Float64", "mass", ps.iter().map(|p| num(p.mass)));
    array(&mut o, "Int64", "id", ps.iter().map(|p| p.id.to_string()));
    array(&mut o, "Float64", "sxx", st.iter().map(|s| num(s.sxx)));
    array(&mut o, "Float64", "szz", st.iter().map(|s| num(s.szz)));
    array(&mut o, "Float64", "sxz", st.iter().map(|s| num(s.sxz)));
    array(&mut o, "Float64", "V", st.iter().map(|s| num(s.v)));
    array(&mut o, "Float64", "H", st.iter().map(|s| num(s.h)));
    array(&mut o, "Float64", "Q", st.iter().map(|s| num(s.q)));
    o.push_str("      </PointData>\n");
    let pts: Vec<(f64, f64)> = ps.iter().map(|p| (p.x, p.z)).collect();
    points(&mut o, &pts);
    o.push_str("      <Verts>\n");
    array(
        &mut o,
        "Int64",
        "connectivity",
        (0..n).map(|k| k.to_string()),
    );
    array(&mut o, "Int64", "offsets", (1..=n).map(|k| k.to_string()));
    o.push_str("      </Verts>\n");
    o.push_str(FOOTER);
    o.into_bytes()
}

/// `contacts.vtp`.
pub fn contacts_vtp(r: &ResultSet) -> Vec<u8> {
    let ps = &r.particles;
    let mut pts: Vec<(f64, f64)> = ps.iter().map(|p| (p.x, p.z)).collect();
    let mut conn = Vec::with_capacity(2 * r.contacts.len());
    for c in &r.contacts {
        let pi = &ps[c.i];
        conn.push(c.i);
        if c.j >= 0 {
            conn.push(c.j as usize);
        } else {
            let q = 0.5 * pi.d - 0.5 * c.overlap;
            conn.push(pts.len());
            pts.push((pi.x + q * c.nx, pi.z + q * c.nz));
        }
    }
    let nc = r.contacts.len();
    let mut o = String::from(HEADER);
    let _ = writeln!(
        o,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{nc}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">",
        pts.len()
    );
    o.push_str("      <CellData Scalars=\"fn\">\n");
    let cs = &r.contacts;
    array(&mut o, "Float64", "fn", cs.iter().map(|c| num(c.fn_)));
    array(
        &mut o,
        "Float64",
        "overlap",
        cs.iter().map(|c| num(c.overlap)),
    );
    array(
        &mut o,
        "Int32",
        "kind",
        cs.iter()
            .map(|c| if c.j >= 0 { "0" } else { "1" }.to_string()),
    );
    array(&mut o, "Int64", "i", cs.iter().map(|c| c.i.to_string()));
    array(&mut o, "Int64", "j", cs.iter().map(|c| c.j.to_string()));
    o.push_str("      </CellData>\n");
    points(&mut o, &pts);
    o.push_str("      <Lines>\n");
    array(
        &mut o,
        "Int64",
        "connectivity",
        conn.iter().map(|k| k.to_string()),
    );
    array(
        &mut o,
        "Int64",
        "offsets",
        (1..=nc).map(|k| (2 * k).to_string()),
    );
    o.push_str("      </Lines>\n");
    o.push_str(FOOTER);
    o.into_bytes()
}
