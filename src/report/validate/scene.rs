//! One scene's report from its finished runs (`plan`): native, the live peers, the pinned
//! peer results, each compared with the native run that integrates alike and stops alike.
//! Everything here follows the plan's order, never the order in which the runs finished.

use super::plan::{Outcome, PeerPlan, Protocol, ScenePlan};
use super::{html, AnalyticCheck, EngineRun, Labeled, PairResult, SceneResult};
use crate::compare::{self, sensitivity::Sensitivity, tolerance, Comparison, Mode};
use crate::error::Result;
use crate::io::ResultSet;

fn pair(
    a: &Labeled,
    b: &Labeled,
    mode: &Mode,
    protocol: Protocol,
) -> Result<(PairResult, Comparison)> {
    let (tol, mode) = match protocol {
        Protocol::Static => (
            compare::choose_tolerance(None, &a.result, &b.result)?,
            mode.clone(),
        ),
        // At a fixed step the state is a function of the protocol, unique or not at rest.
        Protocol::FixedStep(_) => (tolerance::fixed_step(), Mode::Full),
    };
    let mode = same_path_mode(a, b, mode);
    let c = compare::compare_labeled(&a.result, &a.label, &b.result, &b.label, &tol, mode)?;
    let max_rel = c.stress.iter().map(|e| e.max_rel).fold(0.0, f64::max);
    Ok((
        PairResult {
            a: a.label.clone(),
            b: b.label.clone(),
            protocol: protocol.describe(),
            verdict: c.verdict.label().into(),
            well_posed_compared: matches!(c.mode, Mode::Full),
            max_stress_rel: max_rel,
            jaccard: c.network.jaccard,
            failed: c.failed.clone(),
            reason: c.verdict_reason.clone(),
            deviation: c.deviation,
            model_differences: c
                .model
                .differences
                .iter()
                .map(|d| format!("{}: {} — {}", d.engine, d.name, d.reason))
                .collect(),
        },
        c,
    ))
}

/// A frictional static state depends on the path, so a jitter of the start moves it far
/// beyond floating-point order (measured, `SceneResult::well_posed_reason`). Two engines of
/// the same model (native and LAMMPS, `compare::models`) with the same integrator and the
/// same unjittered start follow the same path to floating-point order (measured 1.6e-10 of
/// the largest stress at rest), so they are compared per particle all the same.
fn same_path_mode(a: &Labeled, b: &Labeled, mode: Mode) -> Mode {
    let (sa, sb) = (&a.result.summary, &b.result.summary);
    let rule = crate::scene::Scene::from_toml_str(&a.result.scene_toml, "scene.toml", &[])
        .ok()
        .filter(|sc| !sc.friction.is_off() && sc.protocol.jitter == 0.0)
        .map(|sc| compare::models::rule(&sa.engine, &sb.engine, &sc, None));
    match rule {
        Some(r) if r.differences.is_empty() && sa.integrator == sb.integrator => Mode::Full,
        _ => mode,
    }
}

/// A run's row in the report: engine, live or pinned, integrator, how it stopped.
fn run_row(
    engine: String,
    source: &str,
    protocol: Protocol,
    r: &ResultSet,
    wall: f64,
) -> EngineRun {
    let s = &r.summary;
    let status = match protocol {
        Protocol::FixedStep(n) if s.steps == n => format!("stopped at the fixed step {n}"),
        Protocol::FixedStep(n) => format!("stopped at step {} (fixed step {n} expected)", s.steps),
        Protocol::Static if s.converged => "static".into(),
        Protocol::Static => "not converged".into(),
    };
    EngineRun {
        engine,
        source: source.into(),
        integrator: s.integrator.clone(),
        protocol: protocol.describe(),
        status,
        wall_seconds: wall,
        steps: s.steps,
    }
}

fn label(integrator: &str, protocol: Protocol, first: bool) -> String {
    match protocol {
        Protocol::Static if first => "native".into(),
        Protocol::Static => format!("native ({integrator})"),
        Protocol::FixedStep(n) => format!("native ({integrator}, step {n})"),
    }
}

/// A planned native run: integrator, protocol, its outcome until listed, then its index
/// in `Assembly::results`.
type NativeSlot = (
    String,
    Protocol,
    Option<(Result<ResultSet>, f64)>,
    Option<usize>,
);

/// One scene being assembled: its report row, the results so far (native first), where
/// each native run is once listed, and the pairs (indices into `results`, protocol).
struct Assembly {
    out: SceneResult,
    results: Vec<Labeled>,
    /// Per planned native run: its outcome until listed, then its index in `results`.
    natives: Vec<NativeSlot>,
    pairs: Vec<(usize, usize, Protocol)>,
}

impl Assembly {
    /// The native run of `integrator` and `protocol`, listed on first use.
    fn native(&mut self, integrator: &str, protocol: Protocol) -> Option<usize> {
        let k = self
            .natives
            .iter()
            .position(|n| n.0 == integrator && n.1 == protocol)?;
        if let Some(i) = self.natives[k].3 {
            return Some(i);
        }
        let (r, wall) = self.natives[k].2.take()?;
        let l = label(integrator, protocol, false);
        match r {
            Ok(r) => {
                self.out
                    .runs
                    .push(run_row(l.clone(), "live", protocol, &r, wall));
                self.results.push(Labeled {
                    label: l,
                    result: r,
                });
                self.natives[k].3 = Some(self.results.len() - 1);
                self.natives[k].3
            }
            Err(e) => {
                self.out.error = Some(format!("{l}: {e}"));
                None
            }
        }
    }

    /// Add `r` as `label`, compared with the native run of its integrator and protocol.
    fn add_compared(&mut self, label: String, r: ResultSet, protocol: Protocol) {
        let integrator = r.summary.integrator.clone();
        self.results.push(Labeled { label, result: r });
        let me = self.results.len() - 1;
        if let Some(k) = self.native(&integrator, protocol) {
            self.pairs.push((k, me, protocol));
        }
    }

    fn add_peer(&mut self, peer: &PeerPlan, outcome: Option<Outcome>) {
        let (engine, protocol) = match peer {
            PeerPlan::Unsupported { engine, why } => {
                self.out.runs.push(EngineRun {
                    engine: engine.clone(),
                    source: "live".into(),
                    integrator: String::new(),
                    protocol: String::new(),
                    status: format!("not supported: {why}"),
                    wall_seconds: 0.0,
                    steps: 0,
                });
                return;
            }
            PeerPlan::Run {
                engine, protocol, ..
            } => (engine, *protocol),
        };
        let Some(Outcome::Run(r, wall)) = outcome else {
            return;
        };
        match r {
            Ok(r) => {
                self.out
                    .runs
                    .push(run_row(engine.clone(), "live", protocol, &r, wall));
                self.add_compared(engine.clone(), r, protocol);
            }
            Err(err) => {
                let integrator = match peer {
                    PeerPlan::Run { scene, .. } => scene.protocol.integrator.name().into(),
                    PeerPlan::Unsupported { .. } => String::new(),
                };
                self.out.runs.push(EngineRun {
                    engine: engine.clone(),
                    source: "live".into(),
                    integrator,
                    protocol: protocol.describe(),
                    status: format!(
                        "error: {}",
                        err.to_string().lines().next().unwrap_or_default()
                    ),
                    wall_seconds: wall,
                    steps: 0,
                });
                self.out.error = Some(format!("{engine}: {err}"));
            }
        }
    }

    fn add_pinned(&mut self, pinned: Vec<(String, Result<ResultSet>)>) {
        for (eng, r) in pinned {
            match r {
                Ok(r) => {
                    let wall = r.summary.wall_seconds;
                    self.out
                        .runs
                        .push(run_row(eng.clone(), "pinned", Protocol::Static, &r, wall));
                    self.add_compared(format!("{eng} (pinned)"), r, Protocol::Static);
                }
                Err(e) => self.out.error = Some(format!("pinned {eng}: {e}")),
            }
        }
    }

    /// Compare every pair; live peers also against each other where their runs are
    /// comparable (at rest always; at a fixed step only with the same integrator, since
    /// different schemes follow different trajectories). The first comparison made is kept
    /// for the scene's drawings.
    fn compare_pairs(
        &mut self,
        mode: &Mode,
        live: &[(usize, Protocol)],
    ) -> Option<(usize, usize, Comparison)> {
        for (x, &(i, pi)) in live.iter().enumerate() {
            for &(j, pj) in &live[x + 1..] {
                let same = self.results[i].result.summary.integrator
                    == self.results[j].result.summary.integrator;
                if pi == pj && (pi == Protocol::Static || same) {
                    self.pairs.push((i, j, pi));
                }
            }
        }
        let mut first_cmp: Option<(usize, usize, Comparison)> = None;
        for &(i, j, protocol) in &self.pairs {
            match pair(&self.results[i], &self.results[j], mode, protocol) {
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

/// Well-posedness: the scene's declaration, else the jittered native reruns; the mode of
/// the static comparisons follows from it.
fn well_posedness(
    declared: Option<Sensitivity>,
    measured: Option<Result<Sensitivity>>,
    out: &mut SceneResult,
) -> Mode {
    let sens = declared.map(Ok).or(measured);
    match sens {
        Some(Ok(s)) => {
            out.well_posed = Some(s.well_posed);
            out.well_posed_reason = s.reason.clone();
            s.mode()
        }
        Some(Err(e)) => {
            out.well_posed_reason = format!("could not be measured: {e}");
            Mode::InvariantsOnly {
                reason: out.well_posed_reason.clone(),
            }
        }
        None => {
            out.well_posed_reason = "could not be measured: no static native run".into();
            Mode::InvariantsOnly {
                reason: out.well_posed_reason.clone(),
            }
        }
    }
}

/// One scene's report row and HTML section from its plan and the outcomes of its jobs
/// (in `plan::jobs` order).
pub(super) fn assemble(
    p: ScenePlan,
    outcomes: Vec<Outcome>,
    analytic: &mut Vec<AnalyticCheck>,
) -> (SceneResult, String) {
    let mut out = SceneResult {
        scene: p.name.clone(),
        description: p.scene.scene.description.clone(),
        particles: 0,
        well_posed: None,
        well_posed_reason: String::new(),
        runs: vec![],
        pairs: vec![],
        error: None,
    };
    let mut outcomes = outcomes.into_iter();
    let Some(Outcome::Native(first, native_wall, measured)) = outcomes.next() else {
        return (out, String::new());
    };
    let native = match first {
        Ok(r) => r,
        Err(e) => {
            out.error = Some(format!("native: {e}"));
            return (out, String::new());
        }
    };
    out.particles = native.particles.len();
    if !native.summary.converged {
        out.error = Some(format!("native: {}", native.summary.converged_by));
    }
    if p.name == "bumpy60_L1_20_smallg" {
        analytic.extend(super::analytic::diamond_checks(&native));
    }
    out.runs.push(run_row(
        "native".into(),
        "live",
        Protocol::Static,
        &native,
        native_wall,
    ));
    let mode = well_posedness(compare::sensitivity::declared(&p.scene), measured, &mut out);
    if !p.scene.friction.is_off() && out.well_posed == Some(false) {
        out.well_posed_reason.push_str(". A frictional static state depends on the path (the tangential springs keep it): per particle, engines of the same model and integrator (native, LAMMPS) are compared all the same, since they follow the same path to floating-point order; LIGGGHTS and YADE run other tangential models and are held to their measured model-difference bands");
    }
    let mut natives = vec![(
        p.natives[0].integrator.clone(),
        Protocol::Static,
        None,
        Some(0),
    )];
    for n in &p.natives[1..] {
        let o = match outcomes.next() {
            Some(Outcome::Native(r, wall, _)) | Some(Outcome::Run(r, wall)) => Some((r, wall)),
            None => None,
        };
        natives.push((n.integrator.clone(), n.protocol, o, None));
    }
    let mut a = Assembly {
        out,
        results: vec![Labeled {
            label: label("", Protocol::Static, true),
            result: native,
        }],
        natives,
        pairs: Vec::new(),
    };
    let mut live = Vec::new();
    for peer in &p.peers {
        let outcome = matches!(peer, PeerPlan::Run { .. })
            .then(|| outcomes.next())
            .flatten();
        let before = a.results.len();
        a.add_peer(peer, outcome);
        if let PeerPlan::Run { protocol, .. } = peer {
            // The peer's result is the first added after `before` (its native may follow).
            if a.results.len() > before {
                live.push((before, *protocol));
            }
        }
    }
    a.add_pinned(p.pinned);
    let first_cmp = a.compare_pairs(&mode, &live);
    let section = html::scene_html(&a.out, &a.results, first_cmp.as_ref());
    (a.out, section)
}
