//! Row profiles V(X), H(X), Q(X) and row statistics, the quantities that stay meaningful
//! when the per-particle state is not unique.

use super::StressRecord;
use serde::{Deserialize, Serialize};

/// Statistics of one row of stresses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowStats {
    pub row: usize,
    pub count: usize,
    pub mean_v: f64,
    pub mean_h: f64,
    pub mean_q: f64,
    pub std_v: f64,
    pub min_v: f64,
    pub max_v: f64,
}

/// Particles of row `row`, sorted by X.
pub fn row(stress: &[StressRecord], row: usize) -> Vec<&StressRecord> {
    let mut v: Vec<&StressRecord> = stress.iter().filter(|s| s.row == row).collect();
    v.sort_by(|a, b| a.x_scaled.total_cmp(&b.x_scaled));
    v
}

pub fn row_stats(stress: &[StressRecord]) -> Vec<RowStats> {
    let max_row = stress.iter().map(|s| s.row).max().unwrap_or(0);
    (0..=max_row)
        .filter_map(|m| {
            let r = row(stress, m);
            if r.is_empty() {
                return None;
            }
            let n = r.len() as f64;
            let mean = |f: &dyn Fn(&StressRecord) -> f64| r.iter().map(|s| f(s)).sum::<f64>() / n;
            let mean_v = mean(&|s| s.v);
            let var = r.iter().map(|s| (s.v - mean_v).powi(2)).sum::<f64>() / n;
            Some(RowStats {
                row: m,
                count: r.len(),
                mean_v,
                mean_h: mean(&|s| s.h),
                mean_q: mean(&|s| s.q),
                std_v: var.sqrt(),
                min_v: r.iter().map(|s| s.v).fold(f64::INFINITY, f64::min),
                max_v: r.iter().map(|s| s.v).fold(f64::NEG_INFINITY, f64::max),
            })
        })
        .collect()
}
