//! Field-level difference of two results: both coarse-grained (`observe::fields`, Lucy
//! kernel, W = 1 d0) on one grid covering both piles (H = 0.25 d0, lines on multiples of H),
//! and the largest |σ_A − σ_B| over the grid and the three components relative to the
//! largest |σ| of either. It is reported in every mode — also where the per-particle state
//! is compared on invariants only, since a coarse-grained field is meaningful for a state
//! that is not unique particle by particle — and is not one of the judged checks.

use crate::io::ResultSet;
use crate::observe::fields::{on_grid, CoarseGrainer, FieldOptions, Grid};
use serde::{Deserialize, Serialize};
use std::fmt::Write;

/// The field-level difference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldDifference {
    pub kernel: String,
    /// W and H in units of d0.
    pub width_d0: f64,
    pub spacing_d0: f64,
    pub nx: usize,
    pub nz: usize,
    /// max |σ_A − σ_B| (m0·g/d0), its component and grid point (m).
    pub max_abs: f64,
    pub component: String,
    pub x: f64,
    pub z: f64,
    /// Largest |σ| of either field (m0·g/d0).
    pub scale: f64,
    /// max_abs / scale.
    pub max_rel: f64,
}

/// The difference of the two results' fields, with the default kernel and grid; None when
/// a grid cannot be built (no particles, or a grid too large).
pub fn field_difference(a: &ResultSet, b: &ResultSet) -> Option<FieldDifference> {
    let o = FieldOptions::default();
    let s = &a.summary;
    let d0 = s.d0;
    let unit = s.m0 * s.g / d0;
    if !(unit.is_finite() && unit > 0.0 && d0.is_finite() && d0 > 0.0) {
        return None;
    }
    let ca = CoarseGrainer::new(a, o.kernel, o.width * d0);
    let cb = CoarseGrainer::new(b, o.kernel, o.width * d0);
    let grid = Grid::covering(&[a, b], o.spacing * d0, ca.smoothing.cutoff);
    let fa = on_grid(&ca, grid, &o).ok()?;
    let fb = on_grid(&cb, grid, &o).ok()?;
    if fa.values.is_empty() || fa.values.len() != fb.values.len() {
        return None;
    }
    let names = ["sxx", "szz", "sxz"];
    let (mut diff, mut scale, mut at, mut comp) = (0.0f64, 0.0f64, 0usize, 0usize);
    for (k, (x, y)) in fa.values.iter().zip(&fb.values).enumerate() {
        for c in 0..3 {
            let d = (x.s[c] - y.s[c]).abs();
            if d > diff {
                (diff, at, comp) = (d, k, c);
            }
            scale = scale.max(x.s[c].abs()).max(y.s[c].abs());
        }
    }
    Some(FieldDifference {
        kernel: o.kernel.name().into(),
        width_d0: o.width,
        spacing_d0: o.spacing,
        nx: grid.nx,
        nz: grid.nz,
        max_abs: diff / unit,
        component: names[comp].into(),
        x: grid.x(at % grid.nx),
        z: grid.z(at / grid.nx),
        scale: scale / unit,
        max_rel: if scale > 0.0 { diff / scale } else { 0.0 },
    })
}

/// The block of `compare`'s text output.
pub fn render(f: &Option<FieldDifference>, d0: f64) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "\nCoarse-grained stress fields (reported in every mode, not judged)"
    );
    match f {
        Some(f) => {
            let _ = writeln!(
                o,
                "  {} kernel, W = {} d0, common grid H = {} d0 ({} x {} points): max|dsigma| = {:.3e} m0g/d0 ({} at x = {:.2} d0, z = {:.2} d0), max|sigma| = {:.4e} m0g/d0, relative {:.3e}",
                f.kernel,
                f.width_d0,
                f.spacing_d0,
                f.nx,
                f.nz,
                f.max_abs,
                f.component,
                f.x / d0,
                f.z / d0,
                f.scale,
                f.max_rel
            );
        }
        None => {
            let _ = writeln!(o, "  not computed (no common grid)");
        }
    }
    o
}
