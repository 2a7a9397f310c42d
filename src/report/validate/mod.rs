//! `pilestress validate`: every reference scene on every available engine, compared
//! pairwise, checked against the analytic results and the pinned peer results, in one
//! self-contained report (report.md and report.html with inline SVG).
//!
//! The rooms: this file (options, what a validation holds, the run), `analytic` (checks
//! against closed forms), `scene` (one scene on every engine, compared), `markdown` and
//! `html` (the two reports), `environment` (date, commit, machine).

mod analytic;
mod environment;
mod html;
mod markdown;
mod plan;
mod progress;
mod scene;

pub use analytic::analytic_checks;
pub use environment::{describe, utc_now};
pub use plan::FIXED_STEPS_AFTER_RAMP;

use crate::compare::Verdict;
use crate::engines;
use crate::error::Result;
use crate::io::{write_dir_atomic, Kind, Out, ResultSet};
use crate::jobs;
use crate::reference;
use crate::scene::Scene;
use serde::Serialize;
use std::path::PathBuf;

/// The reference scenes of `--quick`: small, and covering every kind the comparison
/// distinguishes (well-posed diamond, buckled, the four base spacings, flat base, vacancy,
/// the Hertz law and friction: issue 16).
pub const QUICK_SCENES: &[&str] = &[
    "bumpy60_L1_20_smallg",
    "fig1a_bumpy60_L1_20",
    "fnet_bumpy30_L1_19_c_p1_15",
    "fnet_bumpy30_L1_19_c_0",
    "fnet_bumpy30_L1_19_c_m1_750",
    "fnet_bumpy30_L1_19_c_m1_150",
    "fig2b_flat30_L0_22",
    "figt_bumpy60_L1_20_vacancy_R7",
    "hertz_bumpy60_L1_8_smallg",
    "fric_bumpy30_L1_19_mu_0_5",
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
    /// Runs at a time (`--jobs`; the cores available by default).
    pub jobs: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct EngineRun {
    pub engine: String,
    /// "live" or "pinned".
    pub source: String,
    pub integrator: String,
    /// "static state" or "fixed step N (ramp + 1000)".
    pub protocol: String,
    pub status: String,
    pub wall_seconds: f64,
    pub steps: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PairResult {
    pub a: String,
    pub b: String,
    /// What was compared: the static states, or the states at one fixed step.
    pub protocol: String,
    pub verdict: String,
    pub well_posed_compared: bool,
    pub max_stress_rel: f64,
    pub jaccard: f64,
    pub failed: Vec<String>,
    pub reason: String,
    /// max |Δσ| / max |σ| of either side (the peer tests' "of the largest stress").
    pub deviation: f64,
    /// The known model differences of the pair on this scene ("engine: name — reason").
    pub model_differences: Vec<String>,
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
    /// Where the scenes and pinned results were read from (a directory, or the copy
    /// embedded in the binary when the default one does not exist here).
    pub reference: String,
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

/// The scene files to validate (on disk, else embedded: `reference`).
fn scene_list(opts: &ValidateOptions) -> Result<Vec<PathBuf>> {
    if opts.quick {
        return Ok(QUICK_SCENES
            .iter()
            .map(|n| opts.scenes.join(format!("{n}.toml")))
            .filter(|p| reference::exists(p))
            .collect());
    }
    Ok(reference::list_dir(&opts.scenes)?
        .into_iter()
        .filter(|(p, is_dir)| !is_dir && p.extension().is_some_and(|e| e == "toml"))
        .map(|(p, _)| p)
        .collect())
}

/// The report directory, under the output contract.
fn report_out(opts: &ValidateOptions) -> Out {
    Out::new(&opts.report, Kind::Report, opts.force)
}

/// Run the validation; returns the report and whether it passed.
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
                Err(err) => skipped.push(format!("{name}: {}; compared through its pinned results only", environment::engine_message(&err))),
            },
            Err(_) => skipped.push(format!("{name}: no adapter in this version of pilestress; compared through its pinned results only, if any")),
        }
    }
    let reference = format!(
        "scenes {}; pinned results {}",
        reference::describe(&opts.scenes),
        reference::describe(&opts.pinned)
    );
    eprintln!("validate: {reference}");
    let mut analytic = analytic_checks();
    let mut scenes = Vec::new();
    let mut html_sections = Vec::new();
    let mut plans = Vec::new();
    for path in scene_list(opts)? {
        match reference::load_scene(&path, &[]) {
            Ok(s) => plans.push(plan::plan_scene(s, &peers, opts)),
            Err(e) => scenes.push(SceneResult {
                scene: path.display().to_string(),
                description: String::new(),
                particles: 0,
                well_posed: None,
                well_posed_reason: String::new(),
                runs: vec![],
                pairs: vec![],
                error: Some(e.to_string()),
            }),
        }
    }
    // Every run of every scene in one pool; each scene's outcomes come back in its jobs'
    // order, so the report is the same whatever ran alongside what.
    let per_scene: Vec<Vec<jobs::Job<plan::Outcome>>> =
        plans.iter().map(|p| plan::jobs(p, opts)).collect();
    let counts: Vec<usize> = per_scene.iter().map(Vec::len).collect();
    let all: Vec<jobs::Job<plan::Outcome>> = per_scene.into_iter().flatten().collect();
    let costs: Vec<f64> = all.iter().map(|j| j.cost).collect();
    eprintln!(
        "validate: {} scenes, {} runs, {} at a time",
        plans.len(),
        all.len(),
        opts.jobs.max(1)
    );
    let bar = progress::RunProgress::new(&costs);
    let mut outcomes = jobs::run(all, opts.jobs, &bar).into_iter();
    bar.finish();
    for (p, n) in plans.into_iter().zip(counts) {
        let mine: Vec<plan::Outcome> = outcomes.by_ref().take(n).collect();
        let (res, section) = scene::assemble(p, mine, &mut analytic);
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
        commit: environment::git_commit(),
        machine: environment::machine(),
        engines: versions,
        skipped,
        reference,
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
    let md = markdown::markdown(&v, claims.as_deref());
    let html = html::html(&v, &html_sections, claims.as_deref());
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
