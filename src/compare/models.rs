//! Known model differences between engines (issue 16): where a peer cannot run pilestress's
//! model exactly, the difference is named here with its reason, and `compare` reports the
//! measured deviation under it as a "model difference" — never hidden by a tolerance.
//!
//! The reference model is LAMMPS's (`pair_style granular … tangential linear_history`,
//! `fix wall/gran granular`): the native solver and LAMMPS run it alike, so they are held to
//! the ordinary tolerance sets. LIGGGHTS 3.8 and YADE 2023.02a differ (README "Tangential
//! models", "The Hertz law"):
//! - a Hertz dashpot that is not constant (LIGGGHTS gamma_n meff √(R δ), YADE 2 β_n √(m̄ k_n(δ))):
//!   the dynamics differ, the static state does not (the dashpot carries nothing at rest),
//!   so such a pair is compared at rest only and is then an ordinary comparison;
//! - a different tangential spring (LIGGGHTS's history update, truncation and lever arm;
//!   YADE's incremental spring without a tangential dashpot): a frictional state depends on
//!   the path, so the state itself differs, at rest and at every step. The comparison
//!   judges the invariants and reports the per-particle deviation against a band measured
//!   for that scene and pair (a factor 3 either way, as `tests/it/friction_peers.rs`), or
//!   unjudged where nothing was measured.

use crate::scene::{LawKind, Scene};
use serde::{Deserialize, Serialize};

/// One named difference of an engine's model from the reference model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelDifference {
    pub engine: String,
    pub name: String,
    pub reason: String,
    /// Only the dynamics differ (a dashpot): the static states are comparable as usual.
    pub dynamics_only: bool,
}

/// A deviation measured for one scene, engine pair and protocol, with the band around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// max |Δσ| over particles and components / max |σ|, as measured.
    pub measured: f64,
    pub low: f64,
    pub high: f64,
    pub how: String,
}

/// What `compare` knows about two engines' models on a scene.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PairRule {
    pub differences: Vec<ModelDifference>,
    /// The measured band of the pair on this scene and protocol, if one was measured.
    pub band: Option<Band>,
}

impl PairRule {
    /// The differences change the state compared: any state-changing one, or a
    /// dynamics-only one when the runs are compared at a fixed step (not at rest).
    pub fn changes_state(&self, fixed_step: bool) -> bool {
        self.differences
            .iter()
            .any(|d| !d.dynamics_only || fixed_step)
    }

    /// "engine: name; ..." for messages.
    pub fn names(&self) -> String {
        self.differences
            .iter()
            .map(|d| format!("{}: {}", d.engine, d.name))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// The model an engine runs: native and LAMMPS run the reference model.
fn family(engine: &str) -> &str {
    match engine {
        "native" | "lammps" => "lammps",
        e => e,
    }
}

fn diff(engine: &str, name: &str, reason: &str, dynamics_only: bool) -> ModelDifference {
    ModelDifference {
        engine: engine.into(),
        name: name.into(),
        reason: reason.into(),
        dynamics_only,
    }
}

/// The differences of `engine`'s model from the reference model on `scene`.
fn of_engine(engine: &str, scene: &Scene) -> Vec<ModelDifference> {
    let hertz = scene.material.law == LawKind::Hertz;
    let friction = !scene.friction.is_off();
    let mut out = Vec::new();
    match engine {
        "liggghts" => {
            if hertz {
                out.push(diff(engine, "Hertz dashpot", "no LIGGGHTS 3.8 Hertz model has a constant dashpot: hertz/stiffness damps with gamma_n meff √(R δ), equal to the scene's mu only at the reference overlap, so the trajectories differ and only the static state is compared", true));
            }
            if friction {
                out.push(diff(engine, "tangential history update", "ξ += v_t dt is added before the projection onto the new tangent plane and its length is not restored (LAMMPS rotates ξ and rescales it to its old length first)", false));
                out.push(diff(engine, "Coulomb truncation", "the limit is tested on the spring alone (kt |ξ| > mu |F_n|) and the tangential dashpot acts only while sticking (LAMMPS tests spring + dashpot)", false));
                out.push(diff(
                    engine,
                    "lever arm",
                    "the relative tangential velocity uses ω (r − δ/2), LAMMPS ω r",
                    false,
                ));
            }
        }
        "yade" => {
            if hertz {
                out.push(diff(engine, "Hertz dashpot", "Law2_ScGeom_MindlinPhys_Mindlin damps with 2 β_n √(m̄ k_n(δ)) ∝ δ^(1/4), equal to mu only at the reference overlap; its residual under pilestress's law stalls at 1.3e-8 m g, so its run stops at static.residual = 2e-8 (YADE_HERTZ_RESIDUAL); only the static state is compared", true));
            }
            if friction {
                out.push(diff(engine, "no tangential dashpot", "Law2_ScGeom_LudingPhys_Basic has a tangential spring only: gamma_t_ratio does not apply", false));
                out.push(diff(engine, "incremental shear force", "f_s += −ks v_t dt, rotated with the contact, limited to mu |F_n| with F_n unclipped (LAMMPS keeps the displacement history ξ and limits spring + dashpot)", false));
            }
        }
        _ => {}
    }
    out
}

/// The residual (in m_i g) at which YADE's Hertz runs stop: its residual under pilestress's
/// law stalls at 1.34e-8 (measured on hertz_bumpy60_L1_8_smallg, 400 000 steps, KE/PE
/// 9.5e-18) while its stresses agree with native (leapfrog) to 3.8e-10 m0 g/d0, so its
/// rule at the default 1e-9 never holds; 2e-8 is ×1.5 above the stall. Stopped there, the
/// L1 = 8 pile agrees to 1.5e-10 of the largest stress, the L1 = 20 one to 1.5e-9.
pub const YADE_HERTZ_RESIDUAL: f64 = 2e-8;

/// Per-particle deviations measured by `pilestress compare` on the reference scenes
/// (LAMMPS 29 Sep 2021, LIGGGHTS 3.8, YADE 2023.02a): (scene, engine family A, B, fixed
/// step or 0 for the static states, max |Δσ| / max |σ|). Each is the model difference
/// itself: native against LAMMPS on the same scene gives 1.6e-10 (static; mu = 0.1:
/// 1.4e-10) and 8.2e-11 (step 6000), and a 1e-12 m jitter of the start moves the static
/// state by 5.4e-6. The pinned results give the same numbers as the live runs.
const MEASURED: &[(&str, &str, &str, u64, f64)] = &[
    // 9.262e-4 / 5.1935 m0 g/d0 (sxx of #88 over the row-1 scale), native vs LIGGGHTS.
    (
        "fric_bumpy30_L1_19_mu_0_5",
        "lammps",
        "liggghts",
        0,
        1.78e-4,
    ),
    // 1.140e-3 / 5.2266 at step ramp + 1000, native and LAMMPS vs LIGGGHTS alike.
    (
        "fric_bumpy30_L1_19_mu_0_5",
        "lammps",
        "liggghts",
        6000,
        2.18e-4,
    ),
    // 9.290e-4 / 5.1935, native (leapfrog) vs YADE.
    ("fric_bumpy30_L1_19_mu_0_5", "lammps", "yade", 0, 1.79e-4),
    // 2.220e-3 / 5.2266 at step 6000, native (leapfrog) vs YADE.
    ("fric_bumpy30_L1_19_mu_0_5", "lammps", "yade", 6000, 4.25e-4),
    // LIGGGHTS (verlet) vs YADE (leapfrog), static: 3.9e-6, far closer to each other than
    // to LAMMPS, and at the level of the jitter's 5.4e-6 (so partly the path): at rest
    // both hold the Coulomb limit on the spring alone, with no dashpot in it, while LAMMPS
    // truncates spring + dashpot during the loading.
    ("fric_bumpy30_L1_19_mu_0_5", "liggghts", "yade", 0, 3.9e-6),
    // mu = 0.1 (full set only), static: LAMMPS vs LIGGGHTS 4.18e-4 (tests/it/friction_peers
    // measures 4.2e-4 on the same pile), vs YADE 6.78e-4, LIGGGHTS vs YADE 5.47e-4.
    (
        "fric_bumpy30_L1_19_mu_0_1",
        "lammps",
        "liggghts",
        0,
        4.18e-4,
    ),
    ("fric_bumpy30_L1_19_mu_0_1", "lammps", "yade", 0, 6.78e-4),
    ("fric_bumpy30_L1_19_mu_0_1", "liggghts", "yade", 0, 5.47e-4),
];

/// The band of a measured deviation: a factor 3 either way. The low side says the
/// difference is still there (an adapter that suddenly agrees to 1e-9 has changed its
/// model), the high side that it is no larger than measured.
fn band_of(measured: f64, how: String) -> Band {
    Band {
        measured,
        low: measured / 3.0,
        high: measured * 3.0,
        how,
    }
}

/// The rule for results of engines `a` and `b` on `scene`, compared at rest
/// (`fixed_step` = None) or at one step.
pub fn rule(a: &str, b: &str, scene: &Scene, fixed_step: Option<u64>) -> PairRule {
    let (fa, fb) = (family(a), family(b));
    if fa == fb {
        return PairRule::default();
    }
    let mut differences = of_engine(fa, scene);
    differences.extend(of_engine(fb, scene));
    let step = fixed_step.unwrap_or(0);
    let name = scene.display_name();
    let band = MEASURED
        .iter()
        .find(|m| {
            m.0 == name && m.3 == step && ((m.1 == fa && m.2 == fb) || (m.1 == fb && m.2 == fa))
        })
        .map(|m| {
            band_of(
                m.4,
                format!(
                    "measured {:.2e} ({} vs {}, {}), band ×/÷ 3",
                    m.4,
                    m.1,
                    m.2,
                    if m.3 == 0 {
                        "static states".to_string()
                    } else {
                        format!("step {}", m.3)
                    }
                ),
            )
        });
    PairRule { differences, band }
}

/// Whether engine `engine` must be compared at rest only on `scene` (a dynamics-only
/// difference from the reference model: the Hertz dashpot).
pub fn static_only(engine: &str, scene: &Scene) -> bool {
    of_engine(family(engine), scene)
        .iter()
        .any(|d| d.dynamics_only)
}

/// The scene as `engine` must run it here: YADE's Hertz runs stop at YADE_HERTZ_RESIDUAL.
pub fn peer_scene(engine: &str, scene: &Scene) -> Scene {
    let mut s = scene.clone();
    if engine == "yade" && scene.material.law == LawKind::Hertz {
        s.stop.residual = s.stop.residual.max(YADE_HERTZ_RESIDUAL);
    }
    s
}

/// max |Δσ| over particles and components over the largest |σ| of either side (the
/// "of the largest stress" of the peer tests).
pub fn deviation(stress: &[super::ComponentError], rows: &[super::RowComparison]) -> f64 {
    let d = stress.iter().map(|e| e.max_abs).fold(0.0, f64::max);
    let scale = rows.iter().map(|r| r.scale).fold(0.0, f64::max);
    if scale > 0.0 {
        d / scale
    } else {
        0.0
    }
}

/// The verdict of a comparison under a state-changing model difference: invariants that
/// fail stay a disagreement; otherwise the deviation against the measured band decides
/// (outside it: the model or the adapter changed, a disagreement), or it is reported
/// unjudged where no band was measured.
pub fn judge(
    rule: &PairRule,
    deviation: f64,
    verdict: super::Verdict,
    reason: String,
    failed: &mut Vec<String>,
) -> (super::Verdict, String) {
    use super::Verdict;
    if verdict == Verdict::Disagree {
        return (verdict, reason);
    }
    let named = rule.names();
    match &rule.band {
        Some(b) if deviation < b.low || deviation > b.high => {
            failed.push("model-difference band".into());
            (
                Verdict::Disagree,
                format!("per-particle deviation {deviation:.3e} of the largest stress is outside the band [{:.2e}, {:.2e}] of the known model difference ({named}; {})", b.low, b.high, b.how),
            )
        }
        Some(b) => (
            Verdict::ModelDifference,
            format!("invariants agree; per-particle deviation {deviation:.3e} of the largest stress, within the band [{:.2e}, {:.2e}] of the known model difference ({named}; {})", b.low, b.high, b.how),
        ),
        None => (
            Verdict::ModelDifference,
            format!("invariants agree; per-particle deviation {deviation:.3e} of the largest stress, from the known model difference ({named}); no band measured for this scene and pair, so not judged"),
        ),
    }
}
