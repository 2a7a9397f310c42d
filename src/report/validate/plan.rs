//! The runs of a validation, planned before any starts so that they can run side by side
//! (`jobs`): per scene the native runs each comparison needs (one per integrator and
//! protocol), every live peer that supports the scene, and the well-posedness reruns.
//!
//! Protocols. The full validation compares static states. `--quick` runs the live peers
//! to one fixed step shortly after the gravity ramp and compares every particle there
//! with a native run stopped at the same step: after a deterministic ramp the state at a
//! given step is a function of the protocol, so it tests an identical implementation as
//! sharply as the static state (the `fixed-step` tolerance set, argued in
//! `compare::tolerance`), at a few percent of a peer's cost. The pinned peer results and
//! the analytic checks are static states in both, against the native static run.

use super::ValidateOptions;
use crate::compare::models;
use crate::compare::sensitivity::{self, Sensitivity};
use crate::engines::{self, PeerOptions};
use crate::error::Result;
use crate::io::ResultSet;
use crate::jobs::Job;
use crate::reference;
use crate::scene::{IntegratorKind, Method, Scene};
use std::time::Instant;

/// Steps past the end of the gravity ramp at which `--quick` compares with the live peers.
/// On the buckled 60° pile floating-point differences grow ×10 per ~4000 steps after the
/// ramp (`compare::tolerance::fixed_step`), so the step is taken soon after it.
pub const FIXED_STEPS_AFTER_RAMP: u64 = 1000;

/// Where a run stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Protocol {
    Static,
    FixedStep(u64),
}

impl Protocol {
    /// As the report says it.
    pub fn describe(self) -> String {
        match self {
            Protocol::Static => "static state".into(),
            Protocol::FixedStep(n) => {
                format!("fixed step {n} (ramp + {FIXED_STEPS_AFTER_RAMP})")
            }
        }
    }
}

/// The scene stopped at the fixed step: MD only (the quasi-static solver has no steps) and
/// monodisperse (a polydisperse scene grows its discs after the first static state).
pub fn fixed_step_scene(s: &Scene) -> Option<Scene> {
    if s.protocol.method != Method::Md || s.pile.polydispersity.is_some() {
        return None;
    }
    let mut f = s.clone();
    f.protocol.max_steps = s.protocol.ramp_steps + FIXED_STEPS_AFTER_RAMP;
    // A residual no run reaches, so no engine's stop rule fires before the step limit.
    f.stop.residual = 1e-300;
    Scene::from_toml_str(&f.to_toml(), &s.origin, &[]).ok()
}

/// One native run: its integrator and protocol, and the scene it runs.
pub struct NativePlan {
    pub integrator: String,
    pub protocol: Protocol,
    pub scene: Scene,
}

pub enum PeerPlan {
    Unsupported {
        engine: String,
        why: String,
    },
    Run {
        engine: String,
        scene: Box<Scene>,
        protocol: Protocol,
    },
}

/// Everything one scene's validation runs and reads.
pub struct ScenePlan {
    pub scene: Scene,
    pub name: String,
    /// The first is the scene as it is, to its static state.
    pub natives: Vec<NativePlan>,
    pub peers: Vec<PeerPlan>,
    pub pinned: Vec<(String, Result<ResultSet>)>,
}

/// What a job gives back.
pub enum Outcome {
    Run(Result<ResultSet>, f64),
    /// The scene's own static run, and its well-posedness when it had to be measured.
    Native(Result<ResultSet>, f64, Option<Result<Sensitivity>>),
}

impl ScenePlan {
    /// The native run of `integrator` and `protocol`, added (as `scene` runs) if new.
    fn need_native(&mut self, scene: &Scene, protocol: Protocol) {
        let integrator = scene.protocol.integrator.name().to_string();
        if !self
            .natives
            .iter()
            .any(|n| n.integrator == integrator && n.protocol == protocol)
        {
            self.natives.push(NativePlan {
                integrator,
                protocol,
                scene: scene.clone(),
            });
        }
    }
}

/// The plan of one scene: which peers run it and how, which pinned results there are.
pub fn plan_scene(
    scene: Scene,
    peers: &[Box<dyn engines::Engine>],
    opts: &ValidateOptions,
) -> ScenePlan {
    let name = scene.display_name();
    let mut p = ScenePlan {
        natives: vec![NativePlan {
            integrator: scene.protocol.integrator.name().into(),
            protocol: Protocol::Static,
            scene: scene.clone(),
        }],
        pinned: read_pinned(&opts.pinned, &name),
        scene,
        name,
        peers: Vec::new(),
    };
    for e in peers {
        if let Err(why) = e.supports(&p.scene) {
            p.peers.push(PeerPlan::Unsupported {
                engine: e.name().into(),
                why: why.to_string(),
            });
            continue;
        }
        let adapted = e.adapt(&p.scene);
        // A peer whose model differs from the reference in its dynamics only (the Hertz
        // dashpot of LIGGGHTS and YADE, `compare::models`) is compared at rest, quick or not.
        let fixed = opts.quick && !models::static_only(e.name(), &p.scene);
        let (scene, protocol) = match fixed.then(|| fixed_step_scene(&adapted)).flatten() {
            Some(f) => {
                let n = f.protocol.max_steps;
                (f, Protocol::FixedStep(n))
            }
            None => (adapted, Protocol::Static),
        };
        p.need_native(&scene, protocol);
        p.peers.push(PeerPlan::Run {
            engine: e.name().into(),
            scene: Box::new(models::peer_scene(e.name(), &scene)),
            protocol,
        });
    }
    for sc in pinned_scenes(&p) {
        p.need_native(&sc, Protocol::Static);
    }
    p
}

/// The scene as each pinned result integrated it.
pub fn pinned_scenes(p: &ScenePlan) -> Vec<Scene> {
    p.pinned
        .iter()
        .filter_map(|(_, r)| r.as_ref().ok())
        .map(|r| pinned_scene(&p.scene, r))
        .collect()
}

/// `scene` with the integrator a pinned result names.
pub fn pinned_scene(scene: &Scene, r: &ResultSet) -> Scene {
    let mut sc = scene.clone();
    if let Ok(kind) = toml::Value::String(r.summary.integrator.clone()).try_into::<IntegratorKind>()
    {
        sc.protocol.integrator = kind;
    }
    sc
}

/// The pinned peer results of scene `name` (`<pinned>/<engine>/<name>/`), by engine.
fn read_pinned(pinned: &std::path::Path, name: &str) -> Vec<(String, Result<ResultSet>)> {
    let Ok(dirs) = reference::list_dir(pinned) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for d in dirs.into_iter().filter(|d| d.1).map(|d| d.0) {
        let eng = d
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = d.join(name);
        if !reference::exists(&dir.join("summary.json")) || eng == "scenes" {
            continue;
        }
        out.push((eng, reference::read_result(&dir)));
    }
    out
}

/// Rough cost of a run in seconds, for the estimate of what is left and the start order:
/// ns per atom-step measured by `pilestress bench` (README) × particles × steps.
fn cost(engine: &str, scene: &Scene, protocol: Protocol) -> f64 {
    let ns = match engine {
        "native" => 10.0,
        "lammps" => 120.0,
        "liggghts" => 150.0,
        "yade" => 620.0,
        _ => 200.0,
    };
    let l0 = scene.pile.l0 as f64;
    let particles = if scene.pile.slope == 60 {
        l0 * l0 / 2.0
    } else {
        l0 * l0 / 6.0
    };
    let steps = match (protocol, scene.protocol.method) {
        (Protocol::FixedStep(n), _) => n as f64,
        (_, Method::Static) => 1e4,
        // Static states of the reference piles take ~40 ramps.
        _ => 40.0 * scene.protocol.ramp_steps as f64,
    };
    let start = if engine == "native" { 0.0 } else { 1.0 };
    start + ns * 1e-9 * particles * steps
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

/// The jobs of one scene, in the order `scene::assemble` takes their outcomes: the natives
/// (the first with the well-posedness reruns when the scene does not declare it), then
/// the peers that run.
pub fn jobs<'a>(p: &'a ScenePlan, opts: &'a ValidateOptions) -> Vec<Job<'a, Outcome>> {
    let mut out: Vec<Job<'a, Outcome>> = Vec::new();
    for (k, n) in p.natives.iter().enumerate() {
        let measure = k == 0 && sensitivity::declared(&p.scene).is_none();
        let mut c = cost("native", &n.scene, n.protocol);
        if measure {
            c *= 1.0 + sensitivity::DEFAULT_SEEDS.len() as f64;
        }
        out.push(Job {
            label: format!(
                "{}: native ({}, {}){}",
                p.name,
                n.integrator,
                n.protocol.describe(),
                if measure {
                    " + well-posedness reruns"
                } else {
                    ""
                }
            ),
            cost: c,
            work: Box::new(move || {
                let t = Instant::now();
                let r = run_native(&n.scene);
                let wall = t.elapsed().as_secs_f64();
                let sens = match (&r, measure) {
                    (Ok(r0), true) => Some(sensitivity::measure_from(
                        r0,
                        &n.scene,
                        sensitivity::DEFAULT_JITTER,
                        &sensitivity::DEFAULT_SEEDS,
                    )),
                    _ => None,
                };
                Outcome::Native(r, wall, sens)
            }),
        });
    }
    for peer in &p.peers {
        let PeerPlan::Run {
            engine,
            scene,
            protocol,
        } = peer
        else {
            continue;
        };
        out.push(Job {
            label: format!("{}: {engine} ({})", p.name, protocol.describe()),
            cost: cost(engine, scene, *protocol),
            work: Box::new(move || {
                let t = Instant::now();
                let r = engines::by_name(engine).and_then(|e| {
                    e.run(
                        scene,
                        &PeerOptions {
                            scene_file: (*scene.origin).into(),
                            time_limit: opts.time_limit,
                            ..Default::default()
                        },
                    )
                });
                Outcome::Run(r, t.elapsed().as_secs_f64())
            }),
        });
    }
    out
}
