//! Axis ticks and the labels printed on charts: 1-2-5 steps on linear axes, decades 10ⁿ on
//! log axes (1-2-5 mantissas when a log axis spans less than two decades), labels with the
//! precision the tick step needs (no `0.30000000000000004`) and a true minus sign.

/// Ticks of one axis: major (labelled) and minor positions, and the labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    pub major: Vec<f64>,
    pub minor: Vec<f64>,
    pub labels: Vec<String>,
}

impl Ticks {
    /// The label of the major tick nearest to `v` (plotters hands the tick values back).
    pub(super) fn label(&self, v: f64) -> String {
        self.major
            .iter()
            .zip(&self.labels)
            .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
            .map(|(_, l)| l.clone())
            .unwrap_or_default()
    }
}

/// `n` in superscript digits: 10⁻⁹.
pub fn superscript(n: i32) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// Decimals needed to print multiples of `step` (a 1-2-5 step) exactly.
fn decimals(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 0;
    }
    (-(step.log10() + 1e-9).floor()).max(0.0) as usize
}

/// A typographic minus, and no "−0".
fn tidy(s: String) -> String {
    let t = s.replace('-', "−");
    if t.trim_start_matches('−')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        t.trim_start_matches('−').to_string()
    } else {
        t
    }
}

/// Labels for equally spaced values (spacing `step`): fixed decimals from the step, or a
/// common power of ten (2.5×10⁻⁹) when the values are very large or very small.
pub fn linear_labels(vals: &[f64], step: f64) -> Vec<String> {
    let amax = vals.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if amax >= 1e5 || (amax > 0.0 && amax < 1e-3) {
        let e = amax.log10().floor() as i32;
        let s = 10f64.powi(e);
        let d = decimals(step / s);
        vals.iter()
            .map(|&v| {
                if v.abs() < 0.5 * step {
                    "0".to_string()
                } else {
                    tidy(format!("{:.*}×10{}", d, v / s, superscript(e)))
                }
            })
            .collect()
    } else {
        let d = decimals(step);
        vals.iter().map(|&v| tidy(format!("{v:.d$}"))).collect()
    }
}

/// One value on a log axis: 10ⁿ, or m×10ⁿ, or a plain number between 0.001 and 10⁵.
fn log_label(v: f64) -> String {
    let e = v.log10().floor() as i32;
    let m = v / 10f64.powi(e);
    let (m, e) = if m >= 9.9995 { (1.0, e + 1) } else { (m, e) };
    let mantissa_1 = (m - 1.0).abs() < 1e-6;
    if (-3..5).contains(&e) {
        let d = (-e).max(0) as usize + if (m - m.round()).abs() < 1e-6 { 0 } else { 1 };
        return format!("{v:.d$}");
    }
    if mantissa_1 {
        format!("10{}", superscript(e))
    } else if (m - m.round()).abs() < 1e-6 {
        format!("{:.0}×10{}", m, superscript(e))
    } else {
        format!("{:.1}×10{}", m, superscript(e))
    }
}

fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let b = 10f64.powf(raw.log10().floor());
    let m = raw / b;
    let n = if m <= 1.0 + 1e-9 {
        1.0
    } else if m <= 2.0 + 1e-9 {
        2.0
    } else if m <= 5.0 + 1e-9 {
        5.0
    } else {
        10.0
    };
    n * b
}

/// Ticks of a linear axis over [lo, hi], about `target` labels, at multiples of a 1-2-5 step.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Ticks {
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    let major: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
    let m = step / 10f64.powf(step.log10().floor());
    let sub = step / if (m - 2.0).abs() < 1e-6 { 4.0 } else { 5.0 };
    let (j0, j1) = ((lo / sub).ceil() as i64, (hi / sub).floor() as i64);
    let minor = if j1 - j0 < 400 {
        (j0..=j1).map(|j| j as f64 * sub).collect()
    } else {
        Vec::new()
    };
    let labels = linear_labels(&major, step);
    Ticks {
        major,
        minor,
        labels,
    }
}

/// Ticks of a log axis over [lo, hi] (both > 0): decades (every k-th when there are many),
/// or 1-2-5 (then 1…9) mantissas on a short axis, or linear ticks on a very short one.
pub fn log_ticks(lo: f64, hi: f64) -> Ticks {
    let (a, b) = (lo.log10(), hi.log10());
    let d0 = (a - 1e-9).ceil() as i32;
    let d1 = (b + 1e-9).floor() as i32;
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let ndec = d1 - d0 + 1;
    if ndec >= 2 && b - a < 2.5 {
        // Two or three decades: 1-2-5 in each, so that the axis has more than two labels.
        let mut major = Vec::new();
        for d in (d0 - 1)..=d1 {
            for m in [1.0, 2.0, 5.0] {
                let v = m * 10f64.powi(d);
                if inside(v) {
                    major.push(v);
                }
            }
        }
        let mut minor = Vec::new();
        for d in (d0 - 1)..=d1 {
            for m in [3.0, 4.0, 6.0, 7.0, 8.0, 9.0] {
                let v = m * 10f64.powi(d);
                if inside(v) {
                    minor.push(v);
                }
            }
        }
        let labels = major.iter().map(|&v| log_label(v)).collect();
        return Ticks {
            major,
            minor,
            labels,
        };
    }
    if ndec >= 2 {
        let every = ((ndec as f64) / 7.0).ceil() as i32;
        let major: Vec<f64> = (d0..=d1)
            .filter(|d| d.rem_euclid(every) == 0)
            .map(|d| 10f64.powi(d))
            .collect();
        let mut minor = Vec::new();
        for d in (d0 - 1)..=d1 {
            if every == 1 {
                for m in 2..10 {
                    let v = m as f64 * 10f64.powi(d);
                    if inside(v) {
                        minor.push(v);
                    }
                }
            } else if d >= d0 && d.rem_euclid(every) != 0 {
                minor.push(10f64.powi(d));
            }
        }
        let labels = major
            .iter()
            .map(|&v| {
                let e = v.log10().round() as i32;
                format!("10{}", superscript(e))
            })
            .collect();
        return Ticks {
            major,
            minor,
            labels,
        };
    }
    let grid = |ms: &[f64]| -> Vec<f64> {
        let mut v = Vec::new();
        for d in (a.floor() as i32 - 1)..=(b.ceil() as i32) {
            for &m in ms {
                let x = m * 10f64.powi(d);
                if inside(x) {
                    v.push(x);
                }
            }
        }
        v
    };
    if hi / lo < 10.0 {
        // Less than a decade: equally spaced labels read better than a few mantissas.
        let mut t = linear_ticks(lo, hi, 5);
        t.minor.clear();
        return t;
    }
    let all = grid(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    for ms in [
        &[1.0, 2.0, 5.0][..],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0][..],
    ] {
        let major = grid(ms);
        if major.len() >= 3 {
            let minor = all.iter().cloned().filter(|v| !major.contains(v)).collect();
            let labels = major.iter().map(|&v| log_label(v)).collect();
            return Ticks {
                major,
                minor,
                labels,
            };
        }
    }
    let mut t = linear_ticks(lo, hi, 4);
    t.minor.clear();
    t
}

/// Ticks for an axis, log or linear, with about `target` labels on a linear one.
pub fn ticks(lo: f64, hi: f64, log: bool, target: usize) -> Ticks {
    if log {
        log_ticks(lo, hi)
    } else {
        linear_ticks(lo, hi, target)
    }
}

/// Axis range of these values with a margin (`pad` of the span; on log axes at least 0.1
/// decade), (0.1, 10) or (0, 1) when there is nothing to draw.
pub(super) fn value_range(vals: &[f64], log: bool, pad: f64) -> (f64, f64) {
    let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() || !hi.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        let p = ((b - a) * pad).max(0.1);
        (10f64.powf(a - p), 10f64.powf(b + p))
    } else {
        let p = ((hi - lo) * pad)
            .max(hi.abs().max(lo.abs()) * 1e-3)
            .max(1e-300);
        (lo - p, hi + p)
    }
}

/// A value above a bar: four significant digits, no float noise.
pub fn value_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        let d = (3 - e).max(0) as usize;
        tidy(format!("{v:.d$}"))
    } else {
        let m = v / 10f64.powi(e);
        tidy(format!("{m:.2}×10{}", superscript(e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_labels_carry_the_precision_of_the_step() {
        let t = linear_ticks(0.0, 1.0, 10);
        assert_eq!(t.labels[3], "0.3");
        assert!(t.labels.iter().all(|l| l.len() <= 3), "{:?}", t.labels);
        let t = linear_ticks(-0.02, 0.03, 5);
        assert!(t.labels.contains(&"−0.01".to_string()), "{:?}", t.labels);
        assert!(t.labels.contains(&"0".to_string()) || t.labels.contains(&"0.00".to_string()));
        let t = linear_ticks(1e-9, 5e-9, 4);
        assert!(
            t.labels.iter().any(|l| l.contains("×10⁻⁹")),
            "{:?}",
            t.labels
        );
    }

    #[test]
    fn log_labels_are_powers_of_ten() {
        let t = log_ticks(1e-12, 1e-6);
        assert!(t.labels.contains(&"10⁻⁹".to_string()), "{:?}", t.labels);
        // Many decades: every other one labelled, at most eight labels.
        let t = log_ticks(1e-17, 1e-1);
        assert!(t.major.len() <= 8, "{:?}", t.labels);
        assert!(t.labels.contains(&"10⁻⁹".to_string()), "{:?}", t.labels);
        // Two to three decades: 1-2-5 labels.
        let t = log_ticks(0.3, 40.0);
        assert!(t.labels.contains(&"2".to_string()), "{:?}", t.labels);
        assert!(t.labels.contains(&"0.5".to_string()), "{:?}", t.labels);
        // Short axis: 1-2-5 mantissas or equal steps, distinct labels.
        let t = log_ticks(90.0, 700.0);
        assert!(t.major.len() >= 3, "{:?}", t.labels);
        let mut l = t.labels.clone();
        l.dedup();
        assert_eq!(l.len(), t.labels.len(), "{:?}", t.labels);
    }
}
