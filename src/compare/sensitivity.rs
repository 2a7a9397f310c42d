//! Well-posedness: is the static state of a scene a function of the scene, or of the
//! trajectory that reached it?
//!
//! The scene is run natively twice, unjittered and with every mobile particle displaced by
//! a tiny uniform random amount (`protocol.jitter`, recorded seed). If the two static states
//! differ beyond the identical-protocol tolerances, the state is not unique (the buckled
//! 60° pile flips its pattern under a 1e-12 m jitter) and two engines can only be asked to
//! agree on the invariants and row statistics. A scene's `[compare] well_posed` declares the
//! answer without the reruns.

use super::{compare_labeled, tolerance, Mode, ParticleRef, Verdict};
use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use serde::{Deserialize, Serialize};

/// Default jitter amplitude (m): far below any overlap of a static pile (≥ 1e-9 m at
/// g = 0.01) yet ~1e5 ulps of a position, so the two trajectories really differ.
pub const DEFAULT_JITTER: f64 = 1e-12;
/// Seeds of the reruns: at g = 9.81 the 60° pile L1 = 20 keeps its pattern for seeds 1
/// and 2 and flips for seed 3, so one seed is not enough.
pub const DEFAULT_SEEDS: [u64; 3] = [1, 2, 3];

/// How far the static state moved under one jittered rerun.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Movement {
    pub seed: u64,
    /// Whether this rerun stayed within the identical-protocol tolerances.
    pub within: bool,
    /// max |Δσ| over particles and components, m0·g/d0, and relative to the row scale.
    pub stress_abs: f64,
    pub stress_rel: f64,
    /// max |Δσ| over the largest |σ| of either run (the peer tests' measure).
    #[serde(default)]
    pub stress_of_largest: f64,
    pub worst: Option<ParticleRef>,
    pub contacts_only_unjittered: usize,
    pub contacts_only_jittered: usize,
    pub jaccard: f64,
    /// max |Δfn| on shared contacts, m0·g.
    pub force_abs: f64,
    /// Largest change of a row's std of V (S units): a mirror-image flip leaves it alone.
    pub row_std_v: f64,
    pub steps_jittered: u64,
    /// The identical-protocol checks this rerun failed.
    pub failed: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    pub scene: String,
    /// "measured" (reruns) or "declared" (`[compare] well_posed`).
    pub source: String,
    pub well_posed: bool,
    /// Jitter amplitude (m) and the seeds of the reruns.
    pub jitter: f64,
    pub seeds: Vec<u64>,
    /// The tolerance set the movement was judged with.
    pub tolerance: String,
    pub steps_unjittered: u64,
    pub movements: Vec<Movement>,
    pub reason: String,
}

impl Sensitivity {
    /// The comparison mode this result calls for.
    pub fn mode(&self) -> Mode {
        if self.well_posed {
            Mode::Full
        } else {
            Mode::InvariantsOnly {
                reason: format!("not well-posed: {}", self.reason),
            }
        }
    }
}

fn run_native(scene: &Scene) -> Result<crate::io::ResultSet> {
    let origin: &str = &scene.origin;
    let r = solver::run(
        scene,
        &RunOptions {
            allow_unstable: false,
            progress: false,
            scene_file: origin.to_string(),
            isa: None,
            threads: 1,
            skip_path_spectrum: false,
        },
    )?;
    if !r.summary.converged {
        return Err(Error::Other(format!(
            "{origin}: well-posedness check: the native run (jitter {:e} m, seed {}) did not reach a static state, so the check cannot judge: {}",
            scene.protocol.jitter, scene.protocol.seed, r.summary.converged_by
        )));
    }
    Ok(r)
}

/// The jitter and seeds of a well-posedness check are usable: checked before any run.
fn check_jitter(jitter: f64, seeds: &[u64]) -> Result<()> {
    if !(jitter.is_finite() && jitter > 0.0) {
        return Err(Error::Other(format!(
            "well-posedness check: the jitter must be a finite number > 0 m, got {jitter}"
        )));
    }
    if seeds.is_empty() {
        return Err(Error::Other(
            "well-posedness check: at least one seed is needed".into(),
        ));
    }
    Ok(())
}

/// Rerun `scene` unjittered and once per seed jittered; the scene is well-posed when every
/// jittered static state stays within the identical-protocol tolerances of the unjittered
/// one. All seeds are run (a pattern may flip for one seed in several, as the 60° pile at
/// g = 9.81 does), so the report is the same whatever the outcome.
pub fn measure(scene: &Scene, jitter: f64, seeds: &[u64]) -> Result<Sensitivity> {
    check_jitter(jitter, seeds)?;
    let mut plain = scene.clone();
    plain.protocol.jitter = 0.0;
    let r0 = run_native(&plain)?;
    measure_from(&r0, scene, jitter, seeds)
}

/// As `measure`, with an unjittered native run of `scene` already at hand (saves a run).
pub fn measure_from(
    r0: &crate::io::ResultSet,
    scene: &Scene,
    jitter: f64,
    seeds: &[u64],
) -> Result<Sensitivity> {
    let origin: &str = &scene.origin;
    check_jitter(jitter, seeds)?;
    let base = Scene::from_toml_str(&r0.scene_toml, "baseline scene.toml", &[])?;
    let mut expected = scene.clone();
    expected.protocol.jitter = 0.0;
    expected.protocol.seed = base.protocol.seed;
    if r0.summary.engine != "native" || base != expected || !r0.summary.converged {
        return Err(Error::Other(format!(
            "{origin}: well-posedness check: the baseline must be a static, unjittered native run of this very scene (it is a {} run of {:?}, jitter {:e} m{})",
            r0.summary.engine,
            r0.summary.scene,
            base.protocol.jitter,
            if r0.summary.converged { "" } else { ", not static" }
        )));
    }
    let tol = tolerance::identical_protocol();
    let mut movements = Vec::new();
    for &seed in seeds {
        let mut jittered = scene.clone();
        jittered.protocol.jitter = jitter;
        jittered.protocol.seed = seed;
        // The scene's own validation bounds the jitter (below d0/100).
        let jittered = Scene::from_toml_str(&jittered.to_toml(), origin, &[])?;
        let r1 = run_native(&jittered)?;
        let c = compare_labeled(r0, "unjittered", &r1, "jittered", &tol, Mode::Full)?;
        let worst = c
            .stress
            .iter()
            .max_by(|x, y| x.max_abs.total_cmp(&y.max_abs))
            .cloned();
        movements.push(Movement {
            seed,
            within: c.verdict == Verdict::Agree,
            stress_abs: worst.as_ref().map(|w| w.max_abs).unwrap_or(0.0),
            stress_rel: c.stress.iter().map(|e| e.max_rel).fold(0.0, f64::max),
            stress_of_largest: c.deviation,
            worst: worst.and_then(|w| w.worst_abs),
            contacts_only_unjittered: c.network.only_in_a.len(),
            contacts_only_jittered: c.network.only_in_b.len(),
            jaccard: c.network.jaccard,
            force_abs: c.forces.max_abs,
            row_std_v: c
                .rows
                .iter()
                .map(|r| (r.std_v_a - r.std_v_b).abs())
                .fold(0.0, f64::max),
            steps_jittered: r1.summary.steps,
            failed: c.failed,
        });
    }
    let well_posed = movements.iter().all(|m| m.within);
    let worst = movements
        .iter()
        .max_by(|x, y| x.stress_abs.total_cmp(&y.stress_abs))
        .expect("at least one seed");
    let moved: Vec<String> = movements
        .iter()
        .filter(|m| !m.within)
        .map(|m| m.seed.to_string())
        .collect();
    let reason = if well_posed {
        format!(
            "{} reruns with a {jitter:e} m jitter (seeds {:?}) moved the static state by at most {:.3e} m0 g/d0 ({:.3e} of the row scale), no contact changed: within {}",
            movements.len(), seeds, worst.stress_abs, worst.stress_rel, tol.name
        )
    } else {
        format!(
            "{} of {} reruns with a {jitter:e} m jitter moved the static state beyond the {} tolerances (seed {}): by {:.3e} m0 g/d0 ({:.3e} of the row scale, {:.3e} of the largest stress) at particle {}; {} contacts opened and {} closed (Jaccard {:.4}); max |dfn| {:.3e} m0 g",
            moved.len(),
            movements.len(),
            tol.name,
            moved.join(", "),
            worst.stress_abs,
            worst.stress_rel,
            worst.stress_of_largest,
            worst.worst.map(|p| p.to_string()).unwrap_or_else(|| "-".into()),
            worst.contacts_only_unjittered,
            worst.contacts_only_jittered,
            worst.jaccard,
            worst.force_abs,
        )
    };
    Ok(Sensitivity {
        scene: scene.display_name(),
        source: "measured".into(),
        well_posed,
        jitter,
        seeds: seeds.to_vec(),
        tolerance: tol.name,
        steps_unjittered: r0.summary.steps,
        movements,
        reason,
    })
}

/// The scene's declaration if it has one (and `remeasure` is false), else `measure`.
pub fn assess(scene: &Scene, jitter: f64, seeds: &[u64], remeasure: bool) -> Result<Sensitivity> {
    let declared = scene.compare.well_posed.as_str();
    if !remeasure && (declared == "yes" || declared == "no") {
        return Ok(declared_result(scene));
    }
    measure(scene, jitter, seeds)
}

/// The result a `[compare] well_posed` declaration gives, or None if the scene has none.
pub fn declared(scene: &Scene) -> Option<Sensitivity> {
    match scene.compare.well_posed.as_str() {
        "yes" | "no" => Some(declared_result(scene)),
        _ => None,
    }
}

fn declared_result(scene: &Scene) -> Sensitivity {
    let origin: &str = &scene.origin;
    let yes = scene.compare.well_posed == "yes";
    Sensitivity {
        scene: scene.display_name(),
        source: "declared".into(),
        well_posed: yes,
        jitter: 0.0,
        seeds: Vec::new(),
        tolerance: String::new(),
        steps_unjittered: 0,
        movements: Vec::new(),
        reason: format!(
            "{origin} declares [compare] well_posed = \"{}\" (not rerun)",
            scene.compare.well_posed
        ),
    }
}
