//! One scene on every engine: native, the live peers, the pinned peer results, each
//! compared with the native run that integrates alike.

use super::{html, AnalyticCheck, EngineRun, Labeled, PairResult, SceneResult, ValidateOptions};
use crate::compare::{self, sensitivity, Comparison, Mode};
use crate::engines::{self, PeerOptions};
use crate::error::Result;
use crate::io::ResultSet;
use crate::reference;
use crate::scene::{IntegratorKind, Scene};
use std::collections::BTreeMap;
use std::time::Instant;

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

/// A run's row in the report: engine, live or pinned, integrator, static or not.
fn run_row(
    engine: String,
    source: &str,
    integrator: String,
    r: &ResultSet,
    wall: f64,
) -> EngineRun {
    EngineRun {
        engine,
        source: source.into(),
        integrator,
        status: if r.summary.converged {
            "static".into()
        } else {
            "not converged".into()
        },
        wall_seconds: wall,
        steps: r.summary.steps,
    }
}

/// One scene under way: its report row, every result so far (native first), the native
/// result of each integrator, and the pairs to compare (indices into `results`).
struct SceneRun {
    out: SceneResult,
    results: Vec<Labeled>,
    native_by_integrator: BTreeMap<String, usize>,
    pairs: Vec<(usize, usize)>,
}

impl SceneRun {
    /// The native result integrated as `scene_for` is (run once per integrator).
    fn native_for(&mut self, scene_for: &Scene) -> Option<usize> {
        let key = scene_for.protocol.integrator.name().to_string();
        if let Some(&k) = self.native_by_integrator.get(&key) {
            return Some(k);
        }
        let t = Instant::now();
        match run_native(scene_for) {
            Ok(r) => {
                let wall = t.elapsed().as_secs_f64();
                self.out.runs.push(run_row(
                    format!("native ({key})"),
                    "live",
                    key.clone(),
                    &r,
                    wall,
                ));
                self.results.push(Labeled {
                    label: format!("native ({key})"),
                    result: r,
                });
                self.native_by_integrator
                    .insert(key, self.results.len() - 1);
                Some(self.results.len() - 1)
            }
            Err(e) => {
                self.out.error = Some(format!("native ({key}): {e}"));
                None
            }
        }
    }

    /// Add `r` as `label`, to be compared with the native run integrated as `scene_for`.
    fn add_compared(&mut self, label: String, r: ResultSet, scene_for: &Scene) {
        self.results.push(Labeled { label, result: r });
        let me = self.results.len() - 1;
        if let Some(k) = self.native_for(scene_for) {
            self.pairs.push((k, me));
        }
    }

    /// Every live peer that can run the scene, as the peer must run it (`adapt`).
    fn run_peers(
        &mut self,
        scene: &Scene,
        peers: &[Box<dyn engines::Engine>],
        opts: &ValidateOptions,
    ) {
        for e in peers {
            if let Err(why) = e.supports(scene) {
                self.out.runs.push(EngineRun {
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
            let peer_opts = PeerOptions {
                scene_file: (&*scene.origin).into(),
                time_limit: opts.time_limit,
                ..Default::default()
            };
            match e.run(&adapted, &peer_opts) {
                Ok(r) => {
                    let wall = t.elapsed().as_secs_f64();
                    let integrator = r.summary.integrator.clone();
                    self.out
                        .runs
                        .push(run_row(e.name().into(), "live", integrator, &r, wall));
                    self.add_compared(e.name().into(), r, &adapted);
                }
                Err(err) => {
                    self.out.runs.push(EngineRun {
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
                    self.out.error = Some(format!("{}: {err}", e.name()));
                }
            }
        }
    }

    /// The pinned peer results of the scene (`<pinned>/<engine>/<scene>/`), each compared
    /// with the native run of its integrator.
    fn add_pinned(&mut self, scene: &Scene, name: &str, opts: &ValidateOptions) {
        let Ok(dirs) = reference::list_dir(&opts.pinned) else {
            return;
        };
        for d in dirs.into_iter().filter(|d| d.1).map(|d| d.0) {
            let eng = d
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let dir = d.join(name);
            if !reference::exists(&dir.join("summary.json")) || eng == "scenes" {
                continue;
            }
            match reference::read_result(&dir) {
                Ok(r) => {
                    let mut sc = scene.clone();
                    if let Ok(kind) = toml::Value::String(r.summary.integrator.clone())
                        .try_into::<IntegratorKind>()
                    {
                        sc.protocol.integrator = kind;
                    }
                    let (integrator, wall) = (r.summary.integrator.clone(), r.summary.wall_seconds);
                    self.out
                        .runs
                        .push(run_row(eng.clone(), "pinned", integrator, &r, wall));
                    self.add_compared(format!("{eng} (pinned)"), r, &sc);
                }
                Err(e) => self.out.error = Some(format!("pinned {eng}: {e}")),
            }
        }
    }

    /// Compare every pair (live peers also against each other); the first comparison
    /// made is kept for the scene's drawings.
    fn compare_pairs(&mut self, mode: &Mode) -> Option<(usize, usize, Comparison)> {
        let live: Vec<usize> = (1..self.results.len())
            .filter(|&i| !self.results[i].label.contains('('))
            .collect();
        for (x, &i) in live.iter().enumerate() {
            for &j in &live[x + 1..] {
                self.pairs.push((i, j));
            }
        }
        let mut first_cmp: Option<(usize, usize, Comparison)> = None;
        for &(i, j) in &self.pairs {
            match pair(&self.results[i], &self.results[j], mode) {
                Ok((p, c)) => {
                    self.out.pairs.push(p);
                    if first_cmp.is_none() {
                        first_cmp = Some((i, j, c));
                    }
                }
                Err(e) => {
                    self.out.error = Some(format!(
                        "compare {} vs {}: {e}",
                        self.results[i].label, self.results[j].label
                    ))
                }
            }
        }
        first_cmp
    }
}

/// Well-posedness: the scene's declaration, else three jittered native reruns; the mode
/// of the comparisons follows from it.
fn well_posedness(scene: &Scene, native: &ResultSet, out: &mut SceneResult) -> Mode {
    let sens = sensitivity::declared(scene).map(Ok).unwrap_or_else(|| {
        sensitivity::measure_from(
            native,
            scene,
            sensitivity::DEFAULT_JITTER,
            &sensitivity::DEFAULT_SEEDS,
        )
    });
    match &sens {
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
    }
}

/// One scene on native, the live peers and the pinned results, compared; returns its
/// report row and its HTML section.
pub(super) fn validate_scene(
    scene: &Scene,
    peers: &[Box<dyn engines::Engine>],
    opts: &ValidateOptions,
    analytic: &mut Vec<AnalyticCheck>,
) -> (SceneResult, String) {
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
        analytic.extend(super::analytic::diamond_checks(&native));
    }
    let integrator = native.summary.integrator.clone();
    out.runs.push(run_row(
        "native".into(),
        "live",
        integrator,
        &native,
        native_wall,
    ));
    let mode = well_posedness(scene, &native, &mut out);
    let mut run = SceneRun {
        out,
        native_by_integrator: BTreeMap::from([(native.summary.integrator.clone(), 0)]),
        results: vec![Labeled {
            label: "native".into(),
            result: native,
        }],
        pairs: Vec::new(),
    };
    run.run_peers(scene, peers, opts);
    run.add_pinned(scene, &name, opts);
    let first_cmp = run.compare_pairs(&mode);
    let section = html::scene_html(&run.out, &run.results, first_cmp.as_ref());
    (run.out, section)
}
