//! Statistics of the polydisperse ensembles: ratios to the monodisperse pile, quantile fits
//! of P(T), histograms, Kolmogorov–Smirnov distances, means and standard errors.

use super::members::Rec;
use std::collections::BTreeMap;

/// V^(r)/V^(0) over the given (row, index range), one vector per member (run).
pub(super) fn ratios(
    ms: &[Vec<Rec>],
    v0: &BTreeMap<(usize, usize), f64>,
    sel: (usize, usize, usize),
) -> Vec<Vec<f64>> {
    let (rw, lo, hi) = sel;
    ms.iter()
        .map(|m| {
            m.iter()
                .filter(|r| r.row == rw && (lo..=hi).contains(&r.index))
                .filter_map(|r| v0.get(&(r.row, r.index)).map(|m| r.v / m))
                .filter(|t| t.is_finite())
                .collect()
        })
        .collect()
}

/// Sorted T = ratio − `min` of the runs `which` (all runs: `None`).
pub(super) fn t_of(runs: &[Vec<f64>], which: Option<&[usize]>, min: f64) -> Vec<f64> {
    let mut t: Vec<f64> = match which {
        None => runs.iter().flatten().map(|x| x - min).collect(),
        Some(w) => w
            .iter()
            .flat_map(|&k| runs[k].iter())
            .map(|x| x - min)
            .collect(),
    };
    t.sort_by(f64::total_cmp);
    t
}

/// Do the intervals `x` and `y` (ratios per run, the same runs) give the same P(T)
/// "besides fluctuations"? T values within one pile are correlated (stress chains span
/// several particles), so a textbook KS critical value assumes too many independent values.
/// The test is on the width of T (the offset min T is common, and the means agree to 0.01
/// and better): ln(std_x/std_y), with its standard error from a bootstrap over runs (500
/// resamples of whole runs, fixed seed), which is valid whatever the correlation within a
/// pile. Returns (std_x/std_y, SE of the log ratio, |ln ratio|/(2.58 SE)): ≤ 1, no difference
/// at the 1 % level.
pub(super) fn same_width(x: &[Vec<f64>], y: &[Vec<f64>]) -> (f64, f64, f64) {
    let sd = |runs: &[&Vec<f64>]| {
        let (mut s, mut s2, mut n) = (0.0, 0.0, 0.0);
        for v in runs.iter().flat_map(|r| r.iter()) {
            s += v;
            s2 += v * v;
            n += 1.0;
        }
        let m = s / n;
        (s2 / n - m * m).max(0.0).sqrt()
    };
    let all_x: Vec<&Vec<f64>> = x.iter().collect();
    let all_y: Vec<&Vec<f64>> = y.iter().collect();
    let ratio = sd(&all_x) / sd(&all_y);
    let n = x.len();
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let logs: Vec<f64> = (0..500)
        .map(|_| {
            let pick: Vec<usize> = (0..n).map(|_| (next() % n as u64) as usize).collect();
            let bx: Vec<&Vec<f64>> = pick.iter().map(|&k| &x[k]).collect();
            let by: Vec<&Vec<f64>> = pick.iter().map(|&k| &y[k]).collect();
            (sd(&bx) / sd(&by)).ln()
        })
        .collect();
    let m = logs.iter().sum::<f64>() / logs.len() as f64;
    let se = (logs.iter().map(|l| (l - m).powi(2)).sum::<f64>() / (logs.len() - 1) as f64).sqrt();
    (ratio, se, ratio.ln().abs() / (2.58 * se))
}

/// The paper's intervals at L1 = 97 scaled to the row lengths present (row, lo, hi).
pub(super) fn interval(
    v0: &BTreeMap<(usize, usize), f64>,
    rw: usize,
    lo: usize,
    hi: usize,
) -> (usize, usize, usize) {
    let full = if rw == 1 { 97.0 } else { 94.0 };
    let n = v0.keys().filter(|k| k.0 == rw).count() as f64;
    let s = |k: usize| ((k as f64 * n / full).round() as usize).max(1);
    (rw, s(lo), s(hi))
}

/// Exponent a of P(T) ∝ T^a from the empirical CDF F ∝ T^(a+1) between the quantiles
/// `q1` and `q2` (no binning).
pub(super) fn power_exponent(t: &[f64], q1: f64, q2: f64) -> f64 {
    let n = t.len();
    let q = |a: f64| ((a * n as f64) as usize).min(n - 1);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for (i, &ti) in t.iter().enumerate().take(q(q2) + 1).skip(q(q1)) {
        if ti > 0.0 {
            xs.push(ti.ln());
            ys.push(((i + 1) as f64 / n as f64).ln());
        }
    }
    slope(&xs, &ys) - 1.0
}

/// The exponent at small T (2–25 % quantiles), the exponential rate λ of the tail from
/// ln S(T) between the 50 % and 98 % quantiles, and how exponential that tail is: R² of
/// ln S linear in T minus R² of ln S linear in (T − mean)² (a Gaussian tail); > 0: the
/// tail is closer to exponential than to Gaussian.
pub(super) fn fits(t: &[f64]) -> (f64, f64, f64) {
    let n = t.len();
    if n < 20 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let a = power_exponent(t, 0.02, 0.25);
    let q = |a: f64| ((a * n as f64) as usize).min(n - 1);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for (i, &ti) in t.iter().enumerate().take(q(0.98)).skip(q(0.5)) {
        xs.push(ti);
        ys.push(((n - i) as f64 / n as f64).ln());
    }
    let mu = t.iter().sum::<f64>() / n as f64;
    let x2: Vec<f64> = xs.iter().map(|x| (x - mu).powi(2)).collect();
    (a, -slope(&xs, &ys), r2(&xs, &ys) - r2(&x2, &ys))
}

/// R² of the least-squares line y(x).
fn r2(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let b = slope(x, y);
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let ss: f64 = x
        .iter()
        .zip(y)
        .map(|(a, c)| (c - my - b * (a - mx)).powi(2))
        .sum();
    let tot: f64 = y.iter().map(|c| (c - my).powi(2)).sum();
    1.0 - ss / tot
}

pub(super) fn mean_of(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Mean and standard error of the mean.
pub(super) fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, (var / n).sqrt())
}

fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    if x.len() < 3 {
        return f64::NAN;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

/// Two-sample Kolmogorov–Smirnov distance of two sorted samples.
pub(super) fn ks(a: &[f64], b: &[f64]) -> f64 {
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

/// Density histogram of T with `log` (geometric) or linear bins: (centre, P, count).
pub(super) fn histogram(t: &[f64], bins: usize, log: bool) -> Vec<(f64, f64, usize)> {
    let pos: Vec<f64> = t.iter().cloned().filter(|x| *x > 0.0).collect();
    let (Some(lo), Some(hi)) = (pos.first().cloned(), pos.last().cloned()) else {
        return Vec::new();
    };
    if hi <= lo {
        return Vec::new();
    }
    let edge = |k: usize| {
        let u = k as f64 / bins as f64;
        if log {
            lo * (hi / lo).powf(u)
        } else {
            lo + (hi - lo) * u
        }
    };
    let n = t.len() as f64;
    (0..bins)
        .map(|k| {
            let (a, b) = (edge(k), edge(k + 1));
            let c = pos
                .iter()
                .filter(|x| **x >= a && (**x < b || (k + 1 == bins && **x <= b)))
                .count();
            let centre = if log { (a * b).sqrt() } else { 0.5 * (a + b) };
            (centre, c as f64 / n / (b - a), c)
        })
        .collect()
}
