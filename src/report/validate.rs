//! `pilestress validate`: every reference scene on every available engine, compared
//! pairwise, checked against the analytic results and the pinned peer results, in one
//! self-contained report (report.md and report.html with inline SVG).

use super::network::{self, escape, NetworkStyle};
use super::plot::{Chart, Series};
use crate::analytic;
use crate::compare::{self, sensitivity, Comparison, Mode, Verdict};
use crate::engines::{self, PeerOptions};
use crate::error::{Error, Result};
use crate::io::{write_dir_atomic, Kind, Out, ResultSet};
use crate::model::ContactLaw;
use crate::observe::profile;
use crate::scene::{IntegratorKind, Material, Scene};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The reference scenes of `--quick`: small, and covering every kind the comparison
/// distinguishes (well-posed diamond, buckled, the four base spacings, flat base, vacancy).
pub const QUICK_SCENES: &[&str] = &[
    "bumpy60_L1_20_smallg",
    "fig1a_bumpy60_L1_20",
    "fnet_bumpy30_L1_19_c_p1_15",
    "fnet_bumpy30_L1_19_c_0",
    "fnet_bumpy30_L1_19_c_m1_750",
    "fnet_bumpy30_L1_19_c_m1_150",
    "fig2b_flat30_L0_22",
    "figt_bumpy60_L1_20_vacancy_R7",
];

#[derive(Debug, Clone)]
pub struct ValidateOptions {
    pub engines: Vec<String>,
    pub scenes: PathBuf,
    /// Where pinned peer results live (`<dir>/<engine>/<scene>/`).
    pub pinned: PathBuf,
    pub quick: bool,
    pub report: PathBuf,
    /// A `claims.csv` written by `pilestress figures`, to include.
    pub claims: Option<PathBuf>,
    /// Write into a directory that is not a pilestress report directory (`--force`).
    pub force: bool,
    /// Kill a peer run, and a peer's version probe, after this long (`--timeout`).
    pub time_limit: std::time::Duration,
}

#[derive(Debug, Clone, Serialize)]
pub struct EngineRun {
    pub engine: String,
    /// "live" or "pinned".
    pub source: String,
    pub integrator: String,
    pub status: String,
    pub wall_seconds: f64,
    pub steps: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PairResult {
    pub a: String,
    pub b: String,
    pub verdict: String,
    pub well_posed_compared: bool,
    pub max_stress_rel: f64,
    pub jaccard: f64,
    pub failed: Vec<String>,
    pub reason: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct SceneResult {
    pub scene: String,
    pub description: String,
    pub particles: usize,
    pub well_posed: Option<bool>,
    pub well_posed_reason: String,
    pub runs: Vec<EngineRun>,
    pub pairs: Vec<PairResult>,
    pub error: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct AnalyticCheck {
    pub name: String,
    pub value: f64,
    pub expected: f64,
    pub tolerance: f64,
    pub passed: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    pub date: String,
    pub version: String,
    pub commit: String,
    pub machine: String,
    pub engines: Vec<(String, String)>,
    pub skipped: Vec<String>,
    pub analytic: Vec<AnalyticCheck>,
    pub scenes: Vec<SceneResult>,
    pub stability: Vec<crate::bench::StabilityRow>,
    /// Collision accuracy against cost (the quick sweep of `pilestress bench`).
    pub accuracy: Vec<crate::bench::CollisionRow>,
    pub passed: bool,
}

/// Labels like "native", "lammps", "lammps (pinned)", "native (leapfrog)".
struct Labeled {
    label: String,
    result: ResultSet,
}

fn run_native(scene: &Scene) -> Result<ResultSet> {
    let origin: &str = &scene.origin;
    crate::solver::run(
        scene,
        &crate::solver::RunOptions {
            scene_file: origin.into(),
            ..Default::default()
        },
    )
}

/// Analytic checks of the native solver: collisions against the closed forms for every
/// integrator (tolerances as in tests/collision.rs: 0.6 dt/t_c for ε, one step for t_c).
pub fn analytic_checks() -> Vec<AnalyticCheck> {
    let m = Material::default();
    let law = ContactLaw::linear(m.k(), m.mu(), false);
    let mut out = Vec::new();
    for fixed in [false, true] {
        let m_ij = if fixed { m.mass } else { 0.5 * m.mass };
        let cf = analytic::closed_form(m.k(), m.mu(), m_ij, 0.1);
        for kind in [
            IntegratorKind::Gear5,
            IntegratorKind::Verlet,
            IntegratorKind::Leapfrog,
        ] {
            let dt = cf.t_c / 100.0;
            let c = analytic::simulate(kind, dt, law, m.mass, m.d0, 0.1, fixed);
            let partner = if fixed { "immobile" } else { "mobile" };
            out.push(AnalyticCheck {
                name: format!(
                    "collision with a {partner} partner, {}, dt = t_c/100: ε",
                    kind.name()
                ),
                value: c.eps,
                expected: cf.eps,
                tolerance: 0.006 * cf.eps,
                passed: (c.eps - cf.eps).abs() < 0.006 * cf.eps,
            });
            out.push(AnalyticCheck {
                name: format!(
                    "collision with a {partner} partner, {}, dt = t_c/100: t_c (s)",
                    kind.name()
                ),
                value: c.t_c,
                expected: cf.t_c,
                tolerance: dt,
                passed: (c.t_c - cf.t_c).abs() < dt,
            });
        }
    }
    out
}

/// Row-1 loads and V(1) of the 60° bumpy pile at small g against the rigid solution.
fn diamond_checks(r: &ResultSet) -> Vec<AnalyticCheck> {
    let row1 = profile::row(&r.stress, 1);
    let l1 = row1.len() as f64;
    let tol = 20.0 * r.summary.max_overlap_over_d0;
    let worst_v = row1
        .iter()
        .map(|s| (s.v - l1 / (l1 + 1.0)).abs())
        .fold(0.0, f64::max);
    let mean_load =
        row1.iter().map(|s| r.particles[s.id].fz).sum::<f64>() / l1 / (r.summary.m0 * r.summary.g);
    vec![
        AnalyticCheck {
            name: format!(
                "60° bumpy pile at small g: V(1) = L1/(L1+1) = {:.6} (largest deviation)",
                l1 / (l1 + 1.0)
            ),
            value: worst_v,
            expected: 0.0,
            tolerance: tol,
            passed: worst_v < tol,
        },
        AnalyticCheck {
            name:
                "60° bumpy pile at small g: mean contact-force sum of row 1 / m0 g = 1 (own weight)"
                    .into(),
            value: mean_load,
            expected: 1.0,
            tolerance: 1e-8,
            passed: (mean_load - 1.0).abs() < 1e-8,
        },
    ]
}

fn scene_list(opts: &ValidateOptions) -> Result<Vec<PathBuf>> {
    if opts.quick {
        return Ok(QUICK_SCENES
            .iter()
            .map(|n| opts.scenes.join(format!("{n}.toml")))
            .filter(|p| p.exists())
            .collect());
    }
    let mut v: Vec<PathBuf> = std::fs::read_dir(&opts.scenes)
        .map_err(|source| Error::Read {
            path: opts.scenes.clone(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    Ok(v)
}

fn pair(a: &Labeled, b: &Labeled, mode: &Mode) -> Result<(PairResult, Comparison)> {
    let tol = compare::choose_tolerance(None, &a.result, &b.result)?;
    let c = compare::compare_labeled(&a.result, &a.label, &b.result, &b.label, &tol, mode.clone())?;
    let max_rel = c.stress.iter().map(|e| e.max_rel).fold(0.0, f64::max);
    Ok((
        PairResult {
            a: a.label.clone(),
            b: b.label.clone(),
            verdict: c.verdict.label().into(),
            well_posed_compared: matches!(c.mode, Mode::Full),
            max_stress_rel: max_rel,
            jaccard: c.network.jaccard,
            failed: c.failed.clone(),
            reason: c.verdict_reason.clone(),
        },
        c,
    ))
}

/// Run the validation; returns the report and whether it passed.
fn report_out(opts: &ValidateOptions) -> Out {
    Out::new(&opts.report, Kind::Report, opts.force)
}

pub fn run(opts: &ValidateOptions) -> Result<Validation> {
    // Refuse a report location that cannot take the report before the runs, not after.
    report_out(opts).check()?;
    crate::engines::check_names(&opts.engines, "validate --engines")?;
    let mut skipped = Vec::new();
    let mut versions = vec![(
        "native".to_string(),
        format!("pilestress {}", env!("CARGO_PKG_VERSION")),
    )];
    let mut peers: Vec<Box<dyn engines::Engine>> = Vec::new();
    for name in &opts.engines {
        if name == "native" {
            continue;
        }
        match engines::by_name(name) {
            Ok(e) => match e.probe_version(None, opts.time_limit) {
                Ok(Some(v)) => {
                    versions.push((name.clone(), v));
                    peers.push(e);
                }
                Ok(None) => skipped.push(format!("{name}: not installed (its binary was not found); compared through its pinned results only")),
                Err(err) => skipped.push(format!("{name}: {}; compared through its pinned results only", engine_message(&err))),
            },
            Err(_) => skipped.push(format!("{name}: no adapter in this version of pilestress; compared through its pinned results only, if any")),
        }
    }
    let mut analytic = analytic_checks();
    let mut scenes = Vec::new();
    let mut html_sections = Vec::new();
    for path in scene_list(opts)? {
        let origin = path.display().to_string();
        let scene = match Scene::load(&path, &[]) {
            Ok(s) => s,
            Err(e) => {
                scenes.push(SceneResult {
                    scene: origin.clone(),
                    description: String::new(),
                    particles: 0,
                    well_posed: None,
                    well_posed_reason: String::new(),
                    runs: vec![],
                    pairs: vec![],
                    error: Some(e.to_string()),
                });
                continue;
            }
        };
        let name = scene.display_name();
        eprintln!("validate: {name}");
        let (res, section) = validate_scene(&scene, &peers, opts, &mut analytic);
        scenes.push(res);
        html_sections.push(section);
    }
    let stability = crate::bench::stability(
        &Scene::from_toml_str(
            "[pile]\nslope = 30\nl0 = 23\nbase = \"bumpy\"\n",
            "validate",
            &[],
        )?,
        true,
    );
    let (accuracy, _) = crate::bench::collisions(true);
    let passed = analytic.iter().all(|a| a.passed)
        && scenes.iter().all(|s| {
            s.error.is_none()
                && s.pairs
                    .iter()
                    .all(|p| p.verdict != Verdict::Disagree.label())
        });
    let v = Validation {
        date: utc_now(),
        version: env!("CARGO_PKG_VERSION").into(),
        commit: git_commit(),
        machine: machine(),
        engines: versions,
        skipped,
        analytic,
        scenes,
        stability,
        accuracy,
        passed,
    };
    let claims = opts
        .claims
        .as_ref()
        .and_then(|p| std::fs::read_to_string(p).ok());
    let md = markdown(&v, claims.as_deref());
    let html = html(&v, &html_sections, claims.as_deref());
    let json = serde_json::to_vec_pretty(&v).unwrap_or_default();
    write_dir_atomic(
        &report_out(opts),
        &[
            ("report.md", md.as_bytes()),
            ("report.html", html.as_bytes()),
            ("validation.json", &json),
        ],
    )?;
    Ok(v)
}

fn validate_scene(
    scene: &Scene,
    peers: &[Box<dyn engines::Engine>],
    opts: &ValidateOptions,
    analytic: &mut Vec<AnalyticCheck>,
) -> (SceneResult, String) {
    let origin: &str = &scene.origin;
    let name = scene.display_name();
    let mut out = SceneResult {
        scene: name.clone(),
        description: scene.scene.description.clone(),
        particles: 0,
        well_posed: None,
        well_posed_reason: String::new(),
        runs: vec![],
        pairs: vec![],
        error: None,
    };
    let t0 = Instant::now();
    let native = match run_native(scene) {
        Ok(r) => r,
        Err(e) => {
            out.error = Some(format!("native: {e}"));
            return (out, String::new());
        }
    };
    out.particles = native.particles.len();
    let native_wall = t0.elapsed().as_secs_f64();
    if !native.summary.converged {
        out.error = Some(format!("native: {}", native.summary.converged_by));
    }
    if name == "bumpy60_L1_20_smallg" {
        analytic.extend(diamond_checks(&native));
    }
    out.runs.push(EngineRun {
        engine: "native".into(),
        source: "live".into(),
        integrator: native.summary.integrator.clone(),
        status: if native.summary.converged {
            "static".into()
        } else {
            "not converged".into()
        },
        wall_seconds: native_wall,
        steps: native.summary.steps,
    });
    // Well-posedness: the scene's declaration, else three jittered native reruns.
    let sens = sensitivity::declared(scene).map(Ok).unwrap_or_else(|| {
        sensitivity::measure_from(
            &native,
            scene,
            sensitivity::DEFAULT_JITTER,
            &sensitivity::DEFAULT_SEEDS,
        )
    });
    let mode = match &sens {
        Ok(s) => {
            out.well_posed = Some(s.well_posed);
            out.well_posed_reason = s.reason.clone();
            s.mode()
        }
        Err(e) => {
            out.well_posed_reason = format!("could not be measured: {e}");
            Mode::InvariantsOnly {
                reason: out.well_posed_reason.clone(),
            }
        }
    };
    let mut results: Vec<Labeled> = vec![Labeled {
        label: "native".into(),
        result: native,
    }];
    let mut native_by_integrator: BTreeMap<String, usize> = BTreeMap::new();
    native_by_integrator.insert(results[0].result.summary.integrator.clone(), 0);
    let mut native_for =
        |scene_for: &Scene, results: &mut Vec<Labeled>, out: &mut SceneResult| -> Option<usize> {
            let key = scene_for.protocol.integrator.name().to_string();
            if let Some(&k) = native_by_integrator.get(&key) {
                return Some(k);
            }
            let t = Instant::now();
            match run_native(scene_for) {
                Ok(r) => {
                    out.runs.push(EngineRun {
                        engine: format!("native ({key})"),
                        source: "live".into(),
                        integrator: key.clone(),
                        status: if r.summary.converged {
                            "static".into()
                        } else {
                            "not converged".into()
                        },
                        wall_seconds: t.elapsed().as_secs_f64(),
                        steps: r.summary.steps,
                    });
                    results.push(Labeled {
                        label: format!("native ({key})"),
                        result: r,
                    });
                    native_by_integrator.insert(key, results.len() - 1);
                    Some(results.len() - 1)
                }
                Err(e) => {
                    out.error = Some(format!("native ({key}): {e}"));
                    None
                }
            }
        };
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for e in peers {
        if let Err(why) = e.supports(scene) {
            out.runs.push(EngineRun {
                engine: e.name().into(),
                source: "live".into(),
                integrator: String::new(),
                status: format!("not supported: {why}"),
                wall_seconds: 0.0,
                steps: 0,
            });
            continue;
        }
        let adapted = e.adapt(scene);
        let t = Instant::now();
        match e.run(
            &adapted,
            &PeerOptions {
                scene_file: origin.into(),
                time_limit: opts.time_limit,
                ..Default::default()
            },
        ) {
            Ok(r) => {
                out.runs.push(EngineRun {
                    engine: e.name().into(),
                    source: "live".into(),
                    integrator: r.summary.integrator.clone(),
                    status: if r.summary.converged {
                        "static".into()
                    } else {
                        "not converged".into()
                    },
                    wall_seconds: t.elapsed().as_secs_f64(),
                    steps: r.summary.steps,
                });
                results.push(Labeled {
                    label: e.name().into(),
                    result: r,
                });
                let me = results.len() - 1;
                if let Some(k) = native_for(&adapted, &mut results, &mut out) {
                    pairs.push((k, me));
                }
            }
            Err(err) => {
                out.runs.push(EngineRun {
                    engine: e.name().into(),
                    source: "live".into(),
                    integrator: adapted.protocol.integrator.name().into(),
                    status: format!(
                        "error: {}",
                        err.to_string().lines().next().unwrap_or_default()
                    ),
                    wall_seconds: t.elapsed().as_secs_f64(),
                    steps: 0,
                });
                out.error = Some(format!("{}: {err}", e.name()));
            }
        }
    }
    // Pinned peer results.
    if let Ok(dirs) = std::fs::read_dir(&opts.pinned) {
        let mut dirs: Vec<PathBuf> = dirs
            .filter_map(|d| d.ok().map(|d| d.path()))
            .filter(|p| p.is_dir())
            .collect();
        dirs.sort();
        for d in dirs {
            let eng = d
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let dir = d.join(&name);
            if !dir.join("summary.json").exists() || eng == "scenes" {
                continue;
            }
            match ResultSet::read(&dir) {
                Ok(r) => {
                    let mut sc = scene.clone();
                    if let Ok(kind) = toml::Value::String(r.summary.integrator.clone())
                        .try_into::<IntegratorKind>()
                    {
                        sc.protocol.integrator = kind;
                    }
                    out.runs.push(EngineRun {
                        engine: eng.clone(),
                        source: "pinned".into(),
                        integrator: r.summary.integrator.clone(),
                        status: if r.summary.converged {
                            "static".into()
                        } else {
                            "not converged".into()
                        },
                        wall_seconds: r.summary.wall_seconds,
                        steps: r.summary.steps,
                    });
                    results.push(Labeled {
                        label: format!("{eng} (pinned)"),
                        result: r,
                    });
                    let me = results.len() - 1;
                    if let Some(k) = native_for(&sc, &mut results, &mut out) {
                        pairs.push((k, me));
                    }
                }
                Err(e) => out.error = Some(format!("pinned {eng}: {e}")),
            }
        }
    }
    // Live peers against each other when they integrate alike.
    let live: Vec<usize> = (1..results.len())
        .filter(|&i| !results[i].label.contains('('))
        .collect();
    for (x, &i) in live.iter().enumerate() {
        for &j in &live[x + 1..] {
            pairs.push((i, j));
        }
    }
    let mut first_cmp: Option<(usize, usize, Comparison)> = None;
    for (i, j) in pairs {
        match pair(&results[i], &results[j], &mode) {
            Ok((p, c)) => {
                out.pairs.push(p);
                if first_cmp.is_none() {
                    first_cmp = Some((i, j, c));
                }
            }
            Err(e) => {
                out.error = Some(format!(
                    "compare {} vs {}: {e}",
                    results[i].label, results[j].label
                ))
            }
        }
    }
    let section = scene_html(&out, &results, first_cmp.as_ref());
    (out, section)
}

fn scene_html(
    s: &SceneResult,
    results: &[Labeled],
    cmp: Option<&(usize, usize, Comparison)>,
) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<section class=\"scene\" id=\"{0}\"><h2>{0}</h2><p>{1}</p>",
        escape(&s.scene),
        escape(&s.description)
    );
    let _ = write!(
        h,
        "<p>Well-posed: <b>{}</b> — {}</p>",
        match s.well_posed {
            Some(true) => "yes",
            Some(false) => "no",
            None => "unknown",
        },
        escape(&s.well_posed_reason)
    );
    if let Some(first) = results.first() {
        let lowest = if first.result.particles.first().is_some_and(|p| p.fixed) {
            1
        } else {
            0
        };
        for (comp, label) in [("V", "V = S_zz"), ("H", "H = S_xx"), ("Q", "Q = S_xz")] {
            let mut ch = Chart::new(
                &format!("{} of row {lowest}: {label}", s.scene),
                "X = x/l",
                comp,
            );
            ch.size = (520, 320);
            for r in results {
                let pts = profile::row(&r.result.stress, lowest)
                    .iter()
                    .map(|st| {
                        (
                            st.x_scaled,
                            match comp {
                                "V" => st.v,
                                "H" => st.h,
                                _ => st.q,
                            },
                        )
                    })
                    .collect();
                ch = ch.with(Series::new(r.label.clone(), pts));
            }
            h.push_str(&ch.svg());
        }
        h.push_str(&differences_svg(s, results));
    }
    if let Some((i, j, c)) = cmp {
        let mut style = NetworkStyle {
            title: format!(
                "contact network of {} (red: only in {}, blue: only in {})",
                results[*i].label, results[*i].label, results[*j].label
            ),
            ..Default::default()
        };
        style.red = c.network.only_in_a.iter().map(contact_ref_key).collect();
        style.blue = c.network.only_in_b.iter().map(contact_ref_key).collect();
        let _ = write!(
            h,
            "<div>{}</div>",
            network::svg(&results[*i].result, Some(&results[*j].result), &style)
        );
        let _ = write!(h, "<h3>Largest deviations ({} vs {})</h3><table><tr><th>component</th><th>max |Δσ| (m0 g/d0)</th><th>particle</th><th>relative to row</th></tr>", escape(&results[*i].label), escape(&results[*j].label));
        for e in &c.stress {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{:.3e}</td><td>{}</td><td>{:.3e}</td></tr>",
                e.component,
                e.max_abs,
                e.worst_abs
                    .as_ref()
                    .map(|p| p.to_string())
                    .unwrap_or_default(),
                e.max_rel
            );
        }
        h.push_str("</table>");
    }
    h.push_str("<h3>Invariants</h3><table><tr><th>engine</th><th>|base/W − 1|</th><th>virial error</th><th>steps</th><th>converged by</th></tr>");
    for r in results {
        let inv = r.result.summary.invariants;
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{:.2e}</td><td>{:.2e}</td><td>{}</td><td>{}</td></tr>",
            escape(&r.label),
            inv.base_error,
            inv.virial_error,
            r.result.summary.steps,
            escape(&r.result.summary.converged_by)
        );
    }
    h.push_str("</table></section>");
    h
}

/// |Δσ| per particle (largest component, over max |σ| of the first of the pair) for every
/// compared engine pair, on a log axis: agreement at 1e-9 shows as a band at 1e-9 instead
/// of curves drawn over each other. Exact zeros are drawn at 1e-17.
fn differences_svg(s: &SceneResult, results: &[Labeled]) -> String {
    let by_label = |l: &str| results.iter().find(|r| r.label == l);
    let mut ch = Chart::new(
        &format!("{}: |Δσ| between engines, per particle", s.scene),
        "particle id",
        "max |Δσ| / max |σ| (zero drawn at 10⁻¹⁷)",
    )
    .log(false, true);
    ch.size = (520, 320);
    for p in &s.pairs {
        let (Some(a), Some(b)) = (by_label(&p.a), by_label(&p.b)) else {
            continue;
        };
        let scale = a
            .result
            .stress
            .iter()
            .map(|t| t.sxx.abs().max(t.szz.abs()).max(t.sxz.abs()))
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let other: BTreeMap<usize, &crate::observe::StressRecord> =
            b.result.stress.iter().map(|t| (t.id, t)).collect();
        let pts: Vec<(f64, f64)> = a
            .result
            .stress
            .iter()
            .filter_map(|t| {
                let u = other.get(&t.id)?;
                let d = (t.sxx - u.sxx)
                    .abs()
                    .max((t.szz - u.szz).abs())
                    .max((t.sxz - u.sxz).abs());
                Some((t.id as f64, (d / scale).max(1e-17)))
            })
            .collect();
        ch = ch.with(super::plot::Series {
            line: false,
            ..Series::new(format!("{} vs {}", p.a, p.b), pts)
        });
    }
    if ch.series.is_empty() {
        return String::new();
    }
    ch.svg()
}

/// The `observe::contact_key` of a contact named in a comparison.
fn contact_ref_key(c: &compare::ContactRef) -> (i64, i64) {
    let i = c.i.id as i64;
    match &c.j {
        Some(j) => (i.min(j.id as i64), i.max(j.id as i64)),
        None => (
            i,
            match c.partner.as_str() {
                "left wall" => crate::model::WALL_LEFT,
                "right wall" => crate::model::WALL_RIGHT,
                _ => crate::model::WALL_BOTTOM,
            },
        ),
    }
}

fn verdict_cell(p: &PairResult) -> String {
    if p.verdict == Verdict::Agree.label() {
        format!("agree ({:.1e})", p.max_stress_rel)
    } else if p.verdict == Verdict::AgreeOnInvariantsOnly.label() {
        "invariants only: agree (state not unique)".into()
    } else {
        format!("DISAGREE: {}", p.failed.join(", "))
    }
}

fn markdown(v: &Validation, claims: Option<&str>) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# pilestress validation report\n");
    let _ = writeln!(
        m,
        "**Result: {}**\n",
        if v.passed {
            "PASSED — every well-posed comparison agrees"
        } else {
            "FAILED — see the disagreements below"
        }
    );
    let _ = writeln!(m, "## Engines\n\n| engine | version |\n|---|---|");
    for (e, ver) in &v.engines {
        let _ = writeln!(m, "| {e} | {ver} |");
    }
    for s in &v.skipped {
        let _ = writeln!(m, "\n- skipped {s}");
    }
    let _ = writeln!(m, "\n## Summary matrix\n\n| scene | particles | well-posed | comparisons |\n|---|---|---|---|");
    for s in &v.scenes {
        let cells: Vec<String> = s
            .pairs
            .iter()
            .map(|p| format!("{} vs {}: {}", p.a, p.b, verdict_cell(p)))
            .collect();
        let wp = match s.well_posed {
            Some(true) => "yes".to_string(),
            Some(false) => "no".to_string(),
            None => "?".to_string(),
        };
        let mut row = cells.join("<br>");
        if let Some(e) = &s.error {
            row.push_str(&format!(
                "<br>ERROR: {}",
                e.lines().next().unwrap_or_default()
            ));
        }
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} |",
            s.scene,
            s.particles,
            wp,
            if row.is_empty() {
                "native only".into()
            } else {
                row
            }
        );
    }
    let _ = writeln!(m, "\n## Analytic checks of the native solver\n\n| check | value | expected | tolerance | result |\n|---|---|---|---|---|");
    for a in &v.analytic {
        let _ = writeln!(
            m,
            "| {} | {:.6e} | {:.6e} | {:.1e} | {} |",
            a.name,
            a.value,
            a.expected,
            a.tolerance,
            if a.passed { "pass" } else { "FAIL" }
        );
    }
    let _ = writeln!(m, "\n## Engine runs\n\n| scene | engine | source | integrator | status | steps | wall s |\n|---|---|---|---|---|---|---|");
    for s in &v.scenes {
        for r in &s.runs {
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {:.2} |",
                s.scene, r.engine, r.source, r.integrator, r.status, r.steps, r.wall_seconds
            );
        }
    }
    let _ = writeln!(m, "\n## Stability limits (largest stable ω·dt)\n\nUndamped: measured as the largest ω·dt at which the oscillator's amplitude does not grow over 10⁶ steps; theory: spectral radius ρ ≤ 1 of the scheme's step map; the 20 000-step measurement (energy below 1e8 × its start) misses growth slower than ρ = 1 + 4.6e-4.\n\n| integrator | undamped (10⁶ steps) | theory | ρ − 1 there | 20 000 steps | ρ − 1 there | damped (ζ) | pile | enforced by `run` |\n|---|---|---|---|---|---|---|---|---|");
    for s in &v.stability {
        let _ = writeln!(
            m,
            "| {} | {:.6} | {:.6} | {:.1e} | {:.4} | {:.1e} | {:.4} ({:.2}) | {:.4} | {:.4} |",
            s.integrator,
            s.undamped,
            s.undamped_theory,
            s.radius_at_undamped - 1.0,
            s.undamped_20k,
            s.radius_at_undamped_20k - 1.0,
            s.damped,
            s.zeta,
            s.pile,
            s.enforced
        );
    }
    let _ = writeln!(m, "\n## Speed against accuracy (head-on collision, two mobile discs)\n\n| integrator | dt/t_c | force evaluations | abs(Δε/ε) | abs(Δt_c/t_c) |\n|---|---|---|---|---|");
    for c in v.accuracy.iter().filter(|c| c.partner == "mobile") {
        let _ = writeln!(
            m,
            "| {} | {:.2e} | {:.0} | {:.2e} | {:.2e} |",
            c.integrator, c.dt_over_tc, c.force_evaluations, c.eps_rel_error, c.tc_rel_error
        );
    }
    let _ = writeln!(
        m,
        "\nThe full sweep, the pile accuracy and the peers: `pilestress bench --out DIR`."
    );
    match claims {
        Some(c) => {
            let _ = writeln!(m, "\n## Paper claims\n\n```\n{c}\n```");
        }
        None => {
            let _ = writeln!(m, "\n## Paper claims\n\nNot included: run `pilestress figures --out DIR` and pass `--claims DIR/claims.csv`.");
        }
    }
    let _ = writeln!(m, "\n## Environment\n\n- date (UTC): {}\n- pilestress {} (commit {})\n- machine: {}\n- scene parameters: every scene file of `reference/scenes/` with its defaults is in each result's `scene.toml`; the scenes run here are listed above.", v.date, v.version, v.commit, v.machine);
    m
}

/// An HTML table: header cells, then rows of cells (already escaped HTML).
fn html_table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut h = String::from("<table><tr>");
    for c in head {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>");
    for r in rows {
        h.push_str("<tr>");
        for c in r {
            let _ = write!(h, "<td>{c}</td>");
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    h
}

/// Class of a matrix cell by the pair's verdict and largest per-particle deviation.
fn deviation_class(p: &PairResult) -> &'static str {
    if p.verdict == Verdict::Disagree.label() {
        "dev-bad"
    } else if p.verdict == Verdict::AgreeOnInvariantsOnly.label() {
        "dev-inv"
    } else if p.max_stress_rel <= 1e-8 {
        "dev-1"
    } else if p.max_stress_rel <= 1e-5 {
        "dev-2"
    } else {
        "dev-3"
    }
}

fn html(v: &Validation, sections: &[String], claims: Option<&str>) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>pilestress validation</title><style>\
body{font-family:sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\
h1{margin-bottom:.2em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:1.8em}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 7px;font-size:13px;vertical-align:top;text-align:left}\
th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}\
.pass{color:#070}.fail{color:#b00;font-weight:bold}.banner{font-size:1.15em;padding:.5em .8em;border-radius:4px;display:inline-block}\
.banner.pass{background:#e3f4e3}.banner.fail{background:#fbe3e3}\
nav ul{columns:2;margin:.3em 0}nav li{margin:.1em 0}\
.dev-1{background:#b9e4c0}.dev-2{background:#f3ecb0}.dev-3{background:#f6c89a}.dev-bad{background:#ef9a9a;font-weight:bold}.dev-inv{background:#e0e0e0;color:#444}\
.legend span{display:inline-block;padding:1px 8px;margin-right:6px;border:1px solid #bbb;font-size:12px}\
svg{margin:4px;vertical-align:top}section.scene{border-top:1px solid #ccc;margin-top:2em}\
</style></head><body>");
    let _ = write!(
        h,
        "<h1>pilestress validation report</h1><p class=\"banner {}\">{}</p>",
        if v.passed { "pass" } else { "fail" },
        if v.passed {
            "PASSED — every well-posed comparison agrees"
        } else {
            "FAILED — see the disagreements below"
        }
    );
    let _ = write!(
        h,
        "<p>{} (UTC), pilestress {} (commit {}), {}.</p>",
        escape(&v.date),
        escape(&v.version),
        escape(&v.commit),
        escape(&v.machine)
    );
    // Navigation.
    h.push_str("<nav><h2>Contents</h2><ul><li><a href=\"#engines\">Engines</a></li><li><a href=\"#matrix\">Engine-pair matrix</a></li><li><a href=\"#summary\">Summary</a></li><li><a href=\"#analytic\">Analytic checks</a></li><li><a href=\"#runs\">Engine runs</a></li><li><a href=\"#stability\">Stability limits</a></li><li><a href=\"#accuracy\">Speed against accuracy</a></li><li><a href=\"#claims\">Paper claims</a></li><li><a href=\"#environment\">Environment</a></li></ul><p>Scenes:</p><ul>");
    for s in &v.scenes {
        let _ = write!(
            h,
            "<li><a href=\"#{0}\">{0}</a> ({1} particles)</li>",
            escape(&s.scene),
            s.particles
        );
    }
    h.push_str("</ul></nav>");
    // Engines.
    h.push_str("<section id=\"engines\"><h2>Engines</h2>");
    let rows: Vec<Vec<String>> = v
        .engines
        .iter()
        .map(|(e, ver)| vec![escape(e), escape(ver)])
        .collect();
    h.push_str(&html_table(&["engine", "version"], &rows));
    if !v.skipped.is_empty() {
        h.push_str("<ul>");
        for s in &v.skipped {
            let _ = write!(h, "<li>skipped {}</li>", escape(s));
        }
        h.push_str("</ul>");
    }
    h.push_str("</section>");
    // Engine-pair matrix: scenes × pairs, coloured by the largest per-particle deviation.
    let mut pair_names: Vec<String> = Vec::new();
    for s in &v.scenes {
        for p in &s.pairs {
            let n = format!("{} vs {}", p.a, p.b);
            if !pair_names.contains(&n) {
                pair_names.push(n);
            }
        }
    }
    h.push_str("<section id=\"matrix\"><h2>Engine-pair matrix: largest per-particle stress deviation</h2><p>Largest |Δσ| of a particle relative to its row's scale, per scene and engine pair.</p><p class=\"legend\"><span class=\"dev-1\">≤ 1e-8</span><span class=\"dev-2\">≤ 1e-5</span><span class=\"dev-3\">&gt; 1e-5, agrees</span><span class=\"dev-inv\">state not unique: invariants compared</span><span class=\"dev-bad\">disagrees</span></p><table><tr><th>scene</th>");
    for n in &pair_names {
        let _ = write!(h, "<th>{}</th>", escape(n));
    }
    h.push_str("</tr>");
    for s in &v.scenes {
        let _ = write!(h, "<tr><td><a href=\"#{0}\">{0}</a></td>", escape(&s.scene));
        for n in &pair_names {
            match s.pairs.iter().find(|p| &format!("{} vs {}", p.a, p.b) == n) {
                Some(p) => {
                    let text = if p.verdict == Verdict::Disagree.label() {
                        format!("{:.1e} DISAGREE: {}", p.max_stress_rel, p.failed.join(", "))
                    } else if p.verdict == Verdict::AgreeOnInvariantsOnly.label() {
                        format!("invariants agree ({:.1e})", p.max_stress_rel)
                    } else {
                        format!("{:.1e}", p.max_stress_rel)
                    };
                    let _ = write!(
                        h,
                        "<td class=\"num {}\" title=\"{}\">{}</td>",
                        deviation_class(p),
                        escape(&p.reason),
                        escape(&text)
                    );
                }
                None => h.push_str("<td></td>"),
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table></section>");
    // Summary per scene.
    h.push_str("<section id=\"summary\"><h2>Summary</h2>");
    let rows: Vec<Vec<String>> = v
        .scenes
        .iter()
        .map(|s| {
            let mut cells = String::new();
            for p in &s.pairs {
                let cls = if p.verdict == Verdict::Disagree.label() {
                    "fail"
                } else {
                    "pass"
                };
                let _ = write!(
                    cells,
                    "<div class=\"{cls}\">{} vs {}: {}</div>",
                    escape(&p.a),
                    escape(&p.b),
                    escape(&verdict_cell(p))
                );
            }
            if let Some(e) = &s.error {
                let _ = write!(
                    cells,
                    "<div class=\"fail\">ERROR: {}</div>",
                    escape(e.lines().next().unwrap_or_default())
                );
            }
            vec![
                format!("<a href=\"#{0}\">{0}</a>", escape(&s.scene)),
                s.particles.to_string(),
                match s.well_posed {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "?",
                }
                .into(),
                if cells.is_empty() {
                    "native only".into()
                } else {
                    cells
                },
            ]
        })
        .collect();
    h.push_str(&html_table(
        &["scene", "particles", "well-posed", "comparisons"],
        &rows,
    ));
    h.push_str("</section>");
    // Analytic checks.
    h.push_str("<section id=\"analytic\"><h2>Analytic checks of the native solver</h2>");
    let rows: Vec<Vec<String>> = v
        .analytic
        .iter()
        .map(|a| {
            vec![
                escape(&a.name),
                format!("{:.6e}", a.value),
                format!("{:.6e}", a.expected),
                format!("{:.1e}", a.tolerance),
                if a.passed {
                    "<span class=\"pass\">pass</span>".into()
                } else {
                    "<span class=\"fail\">FAIL</span>".into()
                },
            ]
        })
        .collect();
    h.push_str(&html_table(
        &["check", "value", "expected", "tolerance", "result"],
        &rows,
    ));
    h.push_str("</section>");
    // Engine runs.
    h.push_str("<section id=\"runs\"><h2>Engine runs</h2>");
    let rows: Vec<Vec<String>> = v
        .scenes
        .iter()
        .flat_map(|s| {
            s.runs.iter().map(move |r| {
                vec![
                    escape(&s.scene),
                    escape(&r.engine),
                    escape(&r.source),
                    escape(&r.integrator),
                    escape(&r.status),
                    r.steps.to_string(),
                    format!("{:.2}", r.wall_seconds),
                ]
            })
        })
        .collect();
    h.push_str(&html_table(
        &[
            "scene",
            "engine",
            "source",
            "integrator",
            "status",
            "steps",
            "wall s",
        ],
        &rows,
    ));
    h.push_str("</section>");
    // Stability.
    h.push_str("<section id=\"stability\"><h2>Stability limits (largest stable ω·dt)</h2><p>Undamped: measured as the largest ω·dt at which the oscillator's amplitude does not grow over 10⁶ steps; theory: spectral radius ρ ≤ 1 of the scheme's step map. The 20 000-step measurement (energy below 1e8 × its start) misses growth slower than ρ = 1 + 4.6e-4 per step, which a pile relaxed for 10⁶ steps does not.</p>");
    let rows: Vec<Vec<String>> = v
        .stability
        .iter()
        .map(|s| {
            vec![
                escape(&s.integrator),
                format!("{:.6}", s.undamped),
                format!("{:.6}", s.undamped_theory),
                format!("{:.1e}", s.radius_at_undamped - 1.0),
                format!("{:.4}", s.undamped_20k),
                format!("{:.1e}", s.radius_at_undamped_20k - 1.0),
                format!("{:.4} (ζ = {:.2})", s.damped, s.zeta),
                format!("{:.4}", s.pile),
                format!("{:.4}", s.enforced),
            ]
        })
        .collect();
    h.push_str(&html_table(
        &[
            "integrator",
            "undamped (10⁶ steps)",
            "theory",
            "ρ − 1 there",
            "20 000 steps",
            "ρ − 1 there",
            "damped",
            "pile",
            "enforced by run",
        ],
        &rows,
    ));
    h.push_str("</section>");
    // Speed against accuracy.
    let mut ch = Chart::new(
        "Head-on collision, two mobile discs: error of ε against cost",
        "force evaluations per contact",
        "|Δε/ε|",
    )
    .log(true, true);
    for kind in ["gear5", "verlet", "leapfrog"] {
        let pts = v
            .accuracy
            .iter()
            .filter(|c| c.integrator == kind && c.partner == "mobile")
            .map(|c| (c.force_evaluations, c.eps_rel_error))
            .collect();
        ch = ch.with(Series::new(kind, pts));
    }
    let rows: Vec<Vec<String>> = v
        .accuracy
        .iter()
        .filter(|c| c.partner == "mobile")
        .map(|c| {
            vec![
                escape(&c.integrator),
                format!("{:.2e}", c.dt_over_tc),
                format!("{:.0}", c.force_evaluations),
                format!("{:.2e}", c.eps_rel_error),
                format!("{:.2e}", c.tc_rel_error),
            ]
        })
        .collect();
    let _ = write!(
        h,
        "<section id=\"accuracy\"><h2>Speed against accuracy</h2>{}{}<p>The full sweep, the pile accuracy and the peers: <code>pilestress bench --out DIR</code>.</p></section>",
        ch.svg(),
        html_table(
            &[
                "integrator",
                "dt/t_c",
                "force evaluations",
                "|Δε/ε|",
                "|Δt_c/t_c|"
            ],
            &rows
        )
    );
    // Claims.
    h.push_str("<section id=\"claims\"><h2>Paper claims</h2>");
    match claims {
        Some(c) => {
            let mut rd = csv::ReaderBuilder::new()
                .flexible(true)
                .from_reader(c.as_bytes());
            let head: Vec<String> = rd
                .headers()
                .map(|hd| hd.iter().map(String::from).collect())
                .unwrap_or_default();
            let rows: Vec<Vec<String>> = rd
                .records()
                .filter_map(|r| r.ok())
                .map(|r| r.iter().map(escape).collect())
                .collect();
            let head: Vec<&str> = head.iter().map(String::as_str).collect();
            h.push_str(&html_table(&head, &rows));
        }
        None => h.push_str("<p>Not included: run <code>pilestress figures --out DIR</code> and pass <code>--claims DIR/claims.csv</code>.</p>"),
    }
    h.push_str("</section>");
    let _ = write!(
        h,
        "<section id=\"environment\"><h2>Environment</h2><ul><li>date (UTC): {}</li><li>pilestress {} (commit {})</li><li>machine: {}</li><li>scene parameters: every scene file of <code>reference/scenes/</code> with its defaults is in each result's <code>scene.toml</code>; the scenes run here are listed above.</li></ul></section>",
        escape(&v.date),
        escape(&v.version),
        escape(&v.commit),
        escape(&v.machine)
    );
    for s in sections {
        h.push_str(s);
    }
    h.push_str("</body></html>");
    h
}

/// The message of an engine error without the engine prefix.
fn engine_message(e: &crate::error::Error) -> String {
    match e {
        crate::error::Error::Engine { message, .. } => message.clone(),
        e => e.to_string(),
    }
}

fn git_commit() -> String {
    let mut cmd = std::process::Command::new("git");
    cmd.args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    // Declared first, dropped last: the file is removed before it is unregistered.
    let _guard;
    let log = match tempfile::NamedTempFile::new() {
        Ok(f) => f,
        Err(_) => return "unknown".into(),
    };
    _guard = crate::interrupt::register_temp(log.path());
    match engines::process::run_with_limit(
        &mut cmd,
        std::time::Duration::from_secs(30),
        log.path(),
        "git",
    ) {
        Ok(o) if o.status.success() => std::fs::read_to_string(log.path())
            .ok()
            .and_then(|t| t.lines().next().map(|l| l.trim().to_string()))
            .filter(|l| !l.is_empty())
            .unwrap_or_else(|| "unknown".into()),
        _ => "unknown".into(),
    }
}

fn machine() -> String {
    let m = crate::bench::Machine::this();
    format!(
        "{} {}, {}, {} cores",
        std::env::consts::OS,
        std::env::consts::ARCH,
        m.cpu_model,
        m.cores
    )
}

/// The current UTC time as YYYY-MM-DD HH:MM:SS (civil-from-days, no time-zone database).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

/// Where a report directory will be written, for messages.
pub fn describe(dir: &Path) -> String {
    format!("{}/report.html and report.md", dir.display())
}
