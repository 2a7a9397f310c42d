//! `pilestress figures`: every figure of Luding (1997) regenerated from the native solver as
//! SVG plus the CSV behind it, and the claims table (`reference/paper_claims.toml` evaluated
//! against metrics measured here).
//!
//! Scenes are the reference scenes, embedded at compile time so that the command works from
//! any directory. `--quick` shrinks pile sizes and ensembles through scene overrides; every
//! metric records the size it was measured at, so a claim measured on a small pile says so.
//! The method (MD or the quasi-static solver) is an override too: `protocol.method` is tried
//! as "static" and falls back to MD where the scene schema does not accept it yet.

pub mod claims;
pub mod ensemble;
pub mod ffric;
pub mod fig1;
pub mod fig2;
pub mod fig3;
pub mod figt;
pub mod fnet;
pub mod members;
pub mod panels;
pub mod plan;
pub mod stats;
pub mod structure;

use crate::error::{Error, Result};
use crate::io::{Kind, Out, ResultSet};
use crate::observe::{Contact, StressRecord};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

/// How the static states are reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MethodChoice {
    /// The quasi-static solver where the scene schema accepts it, else MD.
    Auto,
    Md,
    Static,
}

impl std::str::FromStr for MethodChoice {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(MethodChoice::Auto),
            "md" => Ok(MethodChoice::Md),
            "static" => Ok(MethodChoice::Static),
            _ => Err(format!("--method: expected md, static or auto, got `{s}`")),
        }
    }
}

#[derive(Debug, Clone)]
pub struct FigureOptions {
    pub quick: bool,
    pub only: Option<String>,
    pub method: MethodChoice,
    /// "native", or a peer (lammps, liggghts, yade) that runs the scenes by MD.
    pub engine: String,
    /// Write into a directory that is not a pilestress figures directory (`--force`).
    pub force: bool,
}

/// Figure families, in the order of the paper.
pub const FAMILIES: &[&str] = &[
    "fig1", "fnet", "fphi", "figt", "fig2", "fig3", "fdis", "fdis2", "fdis3", "ffric", "consts",
];

/// Embedded reference scenes (name → TOML text).
pub fn scene_text(name: &str) -> Option<&'static str> {
    crate::reference::scene_text(name)
}

/// One measured quantity for the claims table, with the size it was measured at.
#[derive(Debug, Clone)]
pub struct Metric {
    pub value: f64,
    pub note: String,
    /// Measured on a shrunken pile or ensemble (`--quick`): claims that need the paper's
    /// size report "not measured at this size" while still showing the value.
    pub reduced: bool,
}

/// A run request: a reference scene plus overrides, under a cache key.
#[derive(Debug, Clone)]
pub struct Job {
    pub key: String,
    pub scene: String,
    pub overrides: Vec<String>,
    /// Under `--method auto`, go straight to MD: the static solver is known (measured) not
    /// to reach a stable state here, and auto would fall back to this very MD run after a
    /// failed attempt. The result is the same; the attempt's time is saved.
    pub md_under_auto: bool,
}

impl Job {
    pub fn new(scene: &str, overrides: &[String]) -> Job {
        let mut key = scene.to_string();
        for o in overrides {
            key.push('|');
            key.push_str(o);
        }
        Job {
            key,
            scene: scene.into(),
            overrides: overrides.to_vec(),
            md_under_auto: false,
        }
    }

    /// The job run by MD under `--method auto` (see `md_under_auto`).
    pub fn md_under_auto(self) -> Job {
        Job {
            md_under_auto: true,
            ..self
        }
    }
}

/// A cached run: filled once, by whichever thread asks first; others asking meanwhile wait
/// for it instead of running it again.
type Cell = Arc<OnceLock<std::result::Result<Arc<ResultSet>, String>>>;

/// Shared state of one `figures` invocation: output directory, run cache, metrics, timings.
pub struct Ctx {
    pub opts: FigureOptions,
    pub out: PathBuf,
    cache: Mutex<BTreeMap<String, Cell>>,
    /// Ensemble members run ahead by the plan (ensemble name, seed), taken by the first
    /// family that reads them (`members::members`).
    pub members: members::Planned,
    pub metrics: Mutex<BTreeMap<String, Metric>>,
    pub timings: Mutex<Vec<(String, f64)>>,
    /// Which method the runs actually used ("md" or "static").
    pub method_used: Mutex<BTreeMap<String, usize>>,
    /// Runs a peer engine could not do (job key → why).
    pub skipped: Mutex<BTreeMap<String, String>>,
}

impl Ctx {
    pub fn new(opts: FigureOptions, out: &Path) -> Ctx {
        Ctx {
            opts,
            out: out.to_path_buf(),
            cache: Mutex::new(BTreeMap::new()),
            members: Mutex::new(BTreeMap::new()),
            metrics: Mutex::new(BTreeMap::new()),
            timings: Mutex::new(Vec::new()),
            method_used: Mutex::new(BTreeMap::new()),
            skipped: Mutex::new(BTreeMap::new()),
        }
    }

    pub fn metric(&self, name: &str, value: f64, note: impl Into<String>) {
        self.metric_sized(name, value, note, false);
    }

    /// A metric that, under `--quick`, was measured on a smaller pile or ensemble.
    pub fn metric_sized(&self, name: &str, value: f64, note: impl Into<String>, reduced: bool) {
        lock(&self.metrics).insert(
            name.to_string(),
            Metric {
                value,
                note: note.into(),
                reduced,
            },
        );
    }

    /// Build the scene with the method override (falling back to MD under `Auto`).
    pub fn build_scene(&self, scene: &str, overrides: &[String]) -> Result<(Scene, String)> {
        let text = scene_text(scene)
            .ok_or_else(|| Error::Other(format!("figures: unknown reference scene `{scene}`")))?;
        let origin = format!("reference/scenes/{scene}.toml");
        let with = |m: &str| {
            let mut o = overrides.to_vec();
            o.push(format!("protocol.method=\"{m}\""));
            Scene::from_toml_str(text, &origin, &o)
        };
        let scene = match self.opts.method {
            MethodChoice::Md => with("md")?,
            MethodChoice::Static => with("static")?,
            MethodChoice::Auto => match with("static") {
                Ok(s) => s,
                Err(_) => with("md")?,
            },
        };
        Ok((scene, origin))
    }

    /// Run a job through the solver (cached for the invocation, failures too: a run is
    /// deterministic, so a second attempt would fail the same way).
    pub fn run(&self, job: &Job) -> Result<Arc<ResultSet>> {
        let cell = lock(&self.cache)
            .entry(job.key.clone())
            .or_default()
            .clone();
        cell.get_or_init(|| {
            self.run_uncached(job)
                .map(Arc::new)
                .map_err(|e| e.to_string())
        })
        .clone()
        .map_err(Error::Other)
    }

    pub fn run_uncached(&self, job: &Job) -> Result<ResultSet> {
        if self.opts.engine != "native" {
            let r = self.run_peer(job);
            if let Err(e) = &r {
                lock(&self.skipped).insert(job.key.clone(), e.to_string());
            }
            return r;
        }
        let (scene, origin) = self.build_scene(&job.scene, &job.overrides)?;
        let t0 = Instant::now();
        let opts = RunOptions {
            scene_file: origin.clone(),
            skip_path_spectrum: true,
            ..Default::default()
        };
        let mut scene = scene;
        let auto = self.opts.method == MethodChoice::Auto;
        if auto && job.md_under_auto {
            scene.protocol.method = crate::scene::Method::Md;
        }
        let mut r = solver::run(&scene, &opts);
        // Under `auto` the quasi-static solver is used where it reaches a stable static
        // state, past buckling points too (its continuation relaxes there as MD's damping
        // does; the summary says so, and that the state is one of several). MD only where
        // the static solver still fails.
        if auto && scene.protocol.method == crate::scene::Method::Static {
            let valid = matches!(&r, Ok(res) if res.summary.converged
                && res.summary.static_solver.as_ref().is_some_and(|s| s.stable));
            if !valid {
                scene.protocol.method = crate::scene::Method::Md;
                r = solver::run(&scene, &opts);
            }
        }
        lock(&self.timings).push((job.key.clone(), t0.elapsed().as_secs_f64()));
        let m = format!("{:?}", scene.protocol.method).to_lowercase();
        *lock(&self.method_used).entry(m).or_insert(0) += 1;
        r
    }

    /// A job in the peer engine `opts.engine` (MD, the paper's method: peers have no
    /// quasi-static solver), or why it cannot run there.
    fn run_peer(&self, job: &Job) -> Result<ResultSet> {
        let name = &self.opts.engine;
        let engine = crate::engines::by_name(name)?;
        if engine.version(None).is_none() {
            return Err(Error::Other(format!(
                "engine {name} is not installed (no binary found on PATH or in its environment variable)"
            )));
        }
        let text = scene_text(&job.scene).ok_or_else(|| {
            Error::Other(format!("figures: unknown reference scene `{}`", job.scene))
        })?;
        let origin = format!("reference/scenes/{}.toml", job.scene);
        let mut o = job.overrides.clone();
        o.push("protocol.method=\"md\"".into());
        let scene = Scene::from_toml_str(text, &origin, &o)?;
        engine
            .supports(&scene)
            .map_err(|e| Error::Other(format!("engine {name} cannot run {}: {e}", job.key)))?;
        let scene = engine.adapt(&scene);
        let t0 = Instant::now();
        let r = engine.run(
            &scene,
            &crate::engines::PeerOptions {
                scene_file: origin.clone(),
                ..Default::default()
            },
        );
        lock(&self.timings).push((job.key.clone(), t0.elapsed().as_secs_f64()));
        *lock(&self.method_used)
            .entry(format!("{name} md"))
            .or_insert(0) += 1;
        r
    }

    /// Run several jobs in parallel (rayon), each result in order.
    pub fn run_all(&self, jobs: &[Job]) -> Vec<Result<Arc<ResultSet>>> {
        jobs.par_iter().map(|j| self.run(j)).collect()
    }

    /// Write one output file (name relative to the figures directory) atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        Out::new(&self.out, Kind::Figures, self.opts.force).write_file(name, bytes)
    }

    /// Size note for a metric: the scene and overrides it came from.
    pub fn size_note(&self, job: &Job) -> String {
        if job.overrides.is_empty() {
            job.scene.clone()
        } else {
            format!("{} with {}", job.scene, job.overrides.join(", "))
        }
    }
}

pub fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// CSV with a header from rows of numbers/strings.
pub fn csv_text(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

pub fn f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.9e}")
    } else {
        String::new()
    }
}

/// Row `m` of the stress records, sorted by X.
pub fn row(r: &ResultSet, m: usize) -> Vec<&StressRecord> {
    crate::observe::profile::row(&r.stress, m)
}

/// Centre dip of a row profile: 1 − V(centre)/max V within |X − 0.5| ≤ 0.25, V(centre) the
/// mean over the particles nearest to X = 0.5 (one or two). Positive: a relative minimum.
pub fn centre_dip(rs: &[&StressRecord]) -> f64 {
    if rs.len() < 3 {
        return f64::NAN;
    }
    let mut by: Vec<&&StressRecord> = rs.iter().collect();
    by.sort_by(|a, b| {
        (a.x_scaled - 0.5)
            .abs()
            .total_cmp(&(b.x_scaled - 0.5).abs())
    });
    let d0 = (by[0].x_scaled - 0.5).abs();
    let central: Vec<f64> = by
        .iter()
        .filter(|s| (s.x_scaled - 0.5).abs() <= d0 + 1e-6)
        .map(|s| s.v)
        .collect();
    let vc = central.iter().sum::<f64>() / central.len() as f64;
    let vmax = rs
        .iter()
        .filter(|s| (s.x_scaled - 0.5).abs() <= 0.25)
        .map(|s| s.v)
        .fold(f64::NEG_INFINITY, f64::max);
    1.0 - vc / vmax
}

/// Horizontal contacts (|n_z| < 0.2) between two mobile particles: zero in a vertical
/// diamond network.
pub fn horizontal_contacts(r: &ResultSet) -> usize {
    r.contacts
        .iter()
        .filter(|c: &&Contact| {
            c.j >= 0
                && c.nz.abs() < 0.2
                && !r.particles[c.i].fixed
                && !r.particles[c.j as usize].fixed
        })
        .count()
}

/// Run the selected figure families into `out`, then evaluate and write the claims table.
/// Returns the claims table as text.
pub fn run(opts: &FigureOptions, out: &Path) -> Result<String> {
    // `--only` takes one family or a comma-separated list.
    let only: Option<Vec<&str>> = opts
        .only
        .as_deref()
        .map(|o| o.split(',').map(str::trim).collect());
    for o in only.iter().flatten() {
        if !FAMILIES.contains(o) {
            return Err(Error::Other(format!(
                "figures --only {o}: unknown figure; choose one of {}",
                FAMILIES.join(", ")
            )));
        }
    }
    // An unknown engine is a usage error; a known one that is not installed is reported per
    // run (skipped.csv), so that the claims table still says what was not measured.
    crate::engines::by_name(&opts.engine)
        .map_err(|e| Error::Other(format!("figures --engine: {e}")))?;
    // The output contract, checked before hours of runs: a figures directory of an
    // earlier run is updated (and its ensembles resumed), anything else is refused.
    Out::new(out, Kind::Figures, opts.force).claim()?;
    let ctx = Ctx::new(opts.clone(), out);
    let t0 = Instant::now();
    let selected: Vec<&str> = FAMILIES
        .iter()
        .copied()
        .filter(|f| only.as_ref().is_none_or(|o| o.contains(f)))
        .collect();
    // Every run the selected families need, in one pool, longest first: the families then
    // draw from the cache (a run they need that the plan missed runs when asked).
    let planned = plan::prefetch(&ctx, &selected);
    let mut family_times = vec![("runs".to_string(), planned)];
    for fam in &selected {
        let t = Instant::now();
        let r = match *fam {
            "fig1" => fig1::fig1(&ctx),
            "fnet" => fnet::fnet(&ctx),
            "fphi" => fnet::fphi(&ctx),
            "figt" => figt::figt(&ctx),
            "fig2" => fig2::fig2(&ctx),
            "fig3" => fig3::fig3(&ctx),
            "fdis" => ensemble::fdis(&ctx),
            "fdis2" => ensemble::fdis2(&ctx),
            "fdis3" => ensemble::fdis3(&ctx),
            "ffric" => ffric::ffric(&ctx),
            _ => claims::constants(&ctx)
                .and_then(|_| structure::particle_counts(&ctx))
                .and_then(|_| structure::g_over_k(&ctx))
                .and_then(|_| claims::hertz(&ctx)),
        };
        // One failing family (e.g. a scene that does not converge) must not lose the others.
        if let Err(e) = r {
            eprintln!("figures: {fam}: {e}");
            ctx.metric(&format!("{fam}_error"), f64::NAN, e.to_string());
        }
        let s = t.elapsed().as_secs_f64();
        eprintln!("figures: {fam} drawn ({s:.1} s)");
        family_times.push((fam.to_string(), s));
    }
    let total = t0.elapsed().as_secs_f64();
    let mut timing = String::from("what,wall_seconds\n");
    for (k, s) in &family_times {
        timing.push_str(&format!("family {k},{s:.3}\n"));
    }
    for (k, s) in lock(&ctx.timings).iter() {
        timing.push_str(&format!("\"run {}\",{s:.3}\n", k.replace('"', "'")));
    }
    timing.push_str(&format!("total,{total:.3}\n"));
    ctx.write("timings.csv", timing.as_bytes())?;
    // Every metric measured, claimed or not, with the note naming its scene.
    let mut mcsv = String::from("metric,value,reduced,note\n");
    for (k, m) in lock(&ctx.metrics).iter() {
        mcsv.push_str(&format!(
            "{k},{},{},\"{}\"\n",
            f(m.value),
            m.reduced,
            m.note.replace('"', "'")
        ));
    }
    ctx.write("metrics.csv", mcsv.as_bytes())?;
    let skipped = lock(&ctx.skipped).clone();
    if opts.engine != "native" {
        let mut csv = String::from("engine,run,reason\n");
        for (k, why) in &skipped {
            eprintln!("figures: {} skipped {k}: {why}", opts.engine);
            csv.push_str(&format!(
                "{},\"{}\",\"{}\"\n",
                opts.engine,
                k.replace('"', "'"),
                why.replace('"', "'")
            ));
        }
        ctx.write("skipped.csv", csv.as_bytes())?;
    }
    claims::table(&ctx)
}
