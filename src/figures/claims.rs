//! The claims table: `reference/paper_claims.toml` (embedded) evaluated against the metrics
//! measured by the figure families. A claim whose metric was not measured in this
//! invocation (e.g. `--only`) or only on a shrunken pile says so instead of passing.

use super::{lock, Ctx};
use crate::analytic::closed_form;
use crate::error::{Error, Result};
use crate::scene::Scene;
use serde::Deserialize;
use std::fmt::Write as _;

pub const CLAIMS_TOML: &str = include_str!("../../reference/paper_claims.toml");

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    pub id: String,
    pub claim: String,
    pub figure: String,
    pub metric: String,
    /// "approx" (|m − value| ≤ tol), "lt" (m < value), "gt" (m > value).
    pub op: String,
    pub value: f64,
    #[serde(default)]
    pub tol: f64,
    pub expected: String,
    #[serde(default)]
    pub note: String,
    /// The claim is about the paper's size (L1 = 97 ensembles…): a `--quick` value is shown
    /// but not judged.
    #[serde(default)]
    pub needs_full_size: bool,
}

#[derive(Debug, Deserialize)]
struct File {
    claim: Vec<Claim>,
}

pub fn claims() -> Result<Vec<Claim>> {
    let f: File = toml::from_str(CLAIMS_TOML)
        .map_err(|e| Error::Other(format!("reference/paper_claims.toml: {e}")))?;
    for c in &f.claim {
        if !matches!(c.op.as_str(), "approx" | "lt" | "gt") {
            return Err(Error::Other(format!(
                "reference/paper_claims.toml: claim {}: op must be approx, lt or gt",
                c.id
            )));
        }
    }
    Ok(f.claim)
}

/// One evaluated row of the table.
#[derive(Debug, Clone)]
pub struct Row {
    pub claim: Claim,
    pub measured: Option<f64>,
    pub holds: String,
    pub note: String,
}

pub fn evaluate(ctx: &Ctx) -> Result<Vec<Row>> {
    let m = lock(&ctx.metrics).clone();
    Ok(claims()?
        .into_iter()
        .map(|c| {
            let got = m.get(&c.metric);
            let (measured, holds, note) = match got {
                None => (None, "not measured".to_string(), c.note.clone()),
                Some(g) => {
                    let ok = match c.op.as_str() {
                        "approx" => (g.value - c.value).abs() <= c.tol,
                        "lt" => g.value < c.value,
                        _ => g.value > c.value,
                    };
                    let holds = if !g.value.is_finite() {
                        "not measured".to_string()
                    } else if g.reduced && c.needs_full_size {
                        "not measured at this size".to_string()
                    } else if ok {
                        "yes".to_string()
                    } else {
                        "no".to_string()
                    };
                    let note = if g.note.is_empty() {
                        c.note.clone()
                    } else {
                        format!("{} [{}]", c.note, g.note)
                    };
                    (Some(g.value), holds, note)
                }
            };
            Row {
                claim: c,
                measured,
                holds,
                note,
            }
        })
        .collect())
}

/// The paper's Sec. III constants: t_c and ε for k/m = 6.67e6 (our reading) and for the
/// literal k/m_ij = 6.67e6, and the collision y_max at 1 m/s.
pub fn constants(ctx: &Ctx) -> Result<()> {
    let s = Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n",
        "constants",
        &[],
    )?;
    let mat = &s.material;
    let m = mat.mass;
    let (k, mu) = (mat.k(), mat.mu());
    let ours = closed_form(k, mu, m / 2.0, 1.0);
    // Literal reading: k/m_ij = 6.67e6 with m_ij = m/2, i.e. k = 6.67e6 m/2.
    let lit = closed_form(mat.k_over_m * m / 2.0, mu, m / 2.0, 1.0);
    let wall = closed_form(k, mu, m, 1.0);
    let note = format!(
        "k/m = {:.3e} 1/s², gamma = {:.3e} 1/s, m_ij = m/2; against an immobile partner t_c = {:.4e} s, ε = {:.4}",
        mat.k_over_m, mat.gamma, wall.t_c, wall.eps
    );
    ctx.metric("tc_k_over_m", ours.t_c, &note);
    ctx.metric("eps_k_over_m", ours.eps, &note);
    ctx.metric("tc_k_over_mij", lit.t_c, "literal k/m_ij = 6.67e6 1/s²");
    ctx.metric("eps_k_over_mij", lit.eps, "literal k/m_ij = 6.67e6 1/s²");
    ctx.metric(
        "ymax_1ms_over_d0",
        ours.max_overlap / mat.d0,
        "closed form, two mobile particles, v0 = 1 m/s",
    );
    ctx.metric(
        "dt_over_tc",
        s.protocol.dt / ours.t_c,
        "paper: t_MD < t_c/40, i.e. < 0.025",
    );
    Ok(())
}

/// The linear piles rerun with the Hertz law (tag, scene).
pub const HERTZ: [(&str, &str); 2] = [
    ("60", "bumpy60_L1_20_smallg"),
    ("30", "fig1b_bumpy30_L1_20"),
];

/// The Hertz rerun of the linear pile `scene` (result `lin`) at matched stiffness, with
/// its KN and the linear pile's mean pair overlap.
pub fn hertz_job(scene: &str, lin: &crate::io::ResultSet) -> Result<(super::Job, f64, f64)> {
    let d0 = lin.summary.d0;
    let pairs: Vec<f64> = lin
        .contacts
        .iter()
        .filter(|c| c.j >= 0 && c.overlap > 1e-9 * d0)
        .map(|c| c.overlap)
        .collect();
    let mean = pairs.iter().sum::<f64>() / pairs.len().max(1) as f64;
    let sc = Scene::from_toml_str(&lin.scene_toml, scene, &[])?;
    let kn = sc.material.k() / (1.5 * (0.25 * d0 * mean).sqrt());
    let job = super::Job::new(
        scene,
        &[
            "material.law=hertz".into(),
            format!("material.hertz_kn={kn:e}"),
        ],
    );
    // The 30° pile: the static solver stops after 600 Newton iterations without a
    // stable state (28 s, measured), and auto then runs MD; go to MD at once.
    let job = if scene == "fig1b_bumpy30_L1_20" {
        job.md_under_auto()
    } else {
        job
    };
    Ok((job, kn, mean))
}

/// "We checked for some situations that the more realistic Hertz model does not change the
/// results": each linear pile rerun with the Hertz law at matched stiffness, i.e. KN such that
/// the Hertz stiffness (3/2) KN √(R δ̄) at the linear pile's mean pair overlap δ̄ (R = d0/4)
/// equals k. Metrics: KN, the largest change of V(1) and of H(1) over the largest |V(1)| of
/// the linear pile, and the contacts (overlap above 1e-9 d0) present in only one of the two.
pub fn hertz(ctx: &Ctx) -> Result<()> {
    for (tag, scene) in HERTZ {
        let lin = ctx.run(&super::Job::new(scene, &[]))?;
        let d0 = lin.summary.d0;
        let over = |r: &crate::io::ResultSet| -> Vec<(i64, i64)> {
            let mut v: Vec<(i64, i64)> = r
                .contacts
                .iter()
                .filter(|c| c.overlap > 1e-9 * d0)
                .map(crate::observe::contact_key)
                .collect();
            v.sort();
            v
        };
        let (hz_job, kn, mean) = hertz_job(scene, &lin)?;
        let hz = ctx.run(&hz_job)?;
        let (rl, rh) = (super::row(&lin, 1), super::row(&hz, 1));
        let vmax = rl.iter().map(|s| s.v.abs()).fold(0.0, f64::max);
        let change = |f: fn(&crate::observe::StressRecord) -> f64| {
            rl.iter()
                .zip(&rh)
                .map(|(a, b)| (f(a) - f(b)).abs())
                .fold(0.0, f64::max)
                / vmax
        };
        let (nl, nh) = (over(&lin), over(&hz));
        let only = nl.iter().filter(|k| nh.binary_search(k).is_err()).count()
            + nh.iter().filter(|k| nl.binary_search(k).is_err()).count();
        let note = format!(
            "{scene}: Hertz KN = {kn:.4e} Pa matched at mean overlap {:.3e} d0 ({} contacts linear, {} Hertz)",
            mean / d0,
            nl.len(),
            nh.len()
        );
        ctx.metric(&format!("hertz_kn_{tag}"), kn, &note);
        ctx.metric(&format!("hertz_dv1_{tag}"), change(|s| s.v), &note);
        ctx.metric(&format!("hertz_dh1_{tag}"), change(|s| s.h), &note);
        ctx.metric(&format!("hertz_network_{tag}"), only as f64, &note);
    }
    Ok(())
}

fn fmt(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => {
            if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e4) {
                format!("{x:.4e}")
            } else {
                format!("{x:.4}")
            }
        }
        Some(_) => "NaN".into(),
        None => "-".into(),
    }
}

fn csv_field(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

/// Write claims.md and claims.csv; return the table as text.
pub fn table(ctx: &Ctx) -> Result<String> {
    let rows = evaluate(ctx)?;
    let mut csv = String::from("id,claim,figure,measured,expected,holds,note\n");
    let mut md =
        String::from("# Claims of Luding, PRE 55, 4720 (1997), measured by pilestress\n\n");
    let used = lock(&ctx.method_used).clone();
    let _ = writeln!(
        md,
        "Mode: {}. Runs by method: {}.\n",
        if ctx.opts.quick {
            "--quick (shrunken piles and ensembles)"
        } else {
            "full"
        },
        used.iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let skipped = lock(&ctx.skipped).len();
    let _ = writeln!(
        md,
        "Engine: {}.{}\n",
        ctx.opts.engine,
        if skipped > 0 {
            format!(" {skipped} runs skipped (the engine cannot run them; see skipped.csv): the claims they feed say \"not measured\".")
        } else {
            String::new()
        }
    );
    md.push_str("| id | claim | figure | measured | expected | holds | note |\n|---|---|---|---|---|---|---|\n");
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{:<26} {:<8} {:>12}  {:<26} holds",
        "claim", "figure", "measured", "expected"
    );
    for r in &rows {
        let c = &r.claim;
        let meas = fmt(r.measured);
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            csv_field(&c.id),
            csv_field(&c.claim),
            csv_field(&c.figure),
            meas,
            csv_field(&c.expected),
            csv_field(&r.holds),
            csv_field(&r.note)
        );
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | **{}** | {} |",
            c.id,
            c.claim.replace('|', "/"),
            c.figure,
            meas,
            c.expected.replace('|', "/"),
            r.holds,
            r.note.replace('|', "/")
        );
        let _ = writeln!(
            text,
            "{:<26} {:<8} {:>12}  {:<26} {}",
            c.id, c.figure, meas, c.expected, r.holds
        );
    }
    ctx.write("claims.csv", csv.as_bytes())?;
    ctx.write("claims.md", md.as_bytes())?;
    Ok(text)
}
