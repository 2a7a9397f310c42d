//! `pilestress fields RESULT --out DIR`: the coarse-grained fields of a result directory of
//! any engine (`observe::fields`) as `fields.csv` and two SVG charts: `sigma_zz.svg` (a
//! colour map of σ_zz with the principal axes of σ as crosses) and `v_row.svg` (the paper's
//! V(X) along the lowest mobile row, from the field and per particle from stress.csv).

use crate::error::{Error, Result};
use crate::io::{Kind, Out, ResultSet};
use crate::observe::fields::{self, FieldMap, FieldOptions};
use std::path::Path;

/// The renderers live with the other drawings; named here for the command's callers.
pub use crate::draw::fields::{sigma_zz_svg, v_row_svg};

/// What `fields` computed, for the command's output.
#[derive(Debug, Clone)]
pub struct FieldsRun {
    pub map: FieldMap,
    /// max component |Σ σ(r) H² − Σ σ_i V_i| / max |Σ σ_i V_i|.
    pub integral_error: f64,
    pub files: Vec<String>,
}

/// Compute the fields of the result in `result` and write them to `out`.
pub fn run(result: &Path, out: &Path, o: &FieldOptions, force: bool) -> Result<FieldsRun> {
    fields::check_options(o)?;
    if crate::io::output::nested(result, out) {
        return Err(Error::Output {
            path: out.to_path_buf(),
            message: format!(
                "--out must not be, contain or lie inside the result directory {} (a result directory holds only its result files); choose a separate folder",
                result.display()
            ),
        });
    }
    if !result.is_dir() {
        return Err(Error::Read {
            path: result.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such result directory"),
        });
    }
    let target = Out::new(out, Kind::Fields, force);
    target.check()?;
    let r = ResultSet::read(result)?;
    let map = fields::compute(&r, o)?;
    let grid = map.integral();
    let part = fields::particle_integral(&r);
    let scale = part.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let integral_error = if scale > 0.0 {
        (0..3)
            .map(|k| (grid[k] - part[k]).abs())
            .fold(0.0, f64::max)
            / scale
    } else {
        0.0
    };
    let csv = map.csv();
    let map_svg = sigma_zz_svg(&r, &map);
    let row_svg = v_row_svg(&r, o);
    let files: Vec<(&str, &[u8])> = vec![
        ("fields.csv", csv.as_bytes()),
        ("sigma_zz.svg", map_svg.as_bytes()),
        ("v_row.svg", row_svg.as_bytes()),
    ];
    target.write_all(&files)?;
    Ok(FieldsRun {
        map,
        integral_error,
        files: files.iter().map(|(n, _)| n.to_string()).collect(),
    })
}
