//! Named tolerance sets. Every value is set from measurements of the native solver, with
//! the margin stated; a disagreement is never hidden by widening one.
//!
//! What was measured (pilestress 0.1.0, dt = 1e-5, default stop rule: KE/PE < 1e-14,
//! residual < 1e-8 m_i g, stress change < 1e-9), "noise" meaning the largest difference
//! between two static states that should be the same:
//!
//! | pair of runs                                   | max|dσ| m0g/d0 | /row  | max|dfn| m0g |
//! |------------------------------------------------|---------------|-------|--------------|
//! | smallg verlet vs jitter 1e-12 m, seeds 1, 2, 3  | 3.8e-8        | 5.6e-9| 4.4e-8       |
//! | smallg verlet vs static.residual 1e-10 / 1e-7   | 2.9e-8        | 4.4e-9| 3.4e-8       |
//! | smallg verlet vs leapfrog vs gear5              | 3.6e-8        | 5.4e-9| 4.1e-8       |
//! | fig1a (g = 9.81) verlet vs leapfrog vs gear5    | 2.7e-8        | 3.4e-9| 3.2e-8       |
//! | fig1a jitter seeds 1, 2, 4, 7 (same pattern)    | 9.8e-9        | 1.5e-9| 1.2e-8       |
//! | fnet_bumpy30_L1_19_c_0 integrators and jitters  | 1.8e-10       | 6.6e-11| 2.0e-10     |
//! | fig1b_bumpy30_L1_97 (1717 particles) verlet vs leapfrog | 1.1e-10 | 1.8e-11| 9.8e-11     |
//! | fig1a jitter seeds 3, 5, 6, 8 (mirror pattern)  | 1.15          | 0.185 | 0.76         |
//! | fig1a ramp 10 000 vs 5 000 / 15 000 / 20 000    | 1.60          | 0.20  | 1.85         |
//!
//! The static state does not remember the integrator: verlet, leapfrog and gear5 differ
//! no more than two verlet runs stopped at different steps, because all three have the
//! same fixed point (F = 0, v = 0) and the difference is set by where the stop rule
//! fired (it scales with the residual: 1.2e-8 when one side stops at 1e-10). So
//! identical-protocol and cross-integrator have the same values today; they are kept
//! apart so that a peer measurement (LAMMPS, YADE) can tighten one without the other.
//! Between the noise (≤ 4e-8) and a different static state (≥ 1) lie eight decades; the
//! per-particle tolerances sit about 1.5 decades above the noise.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ToleranceSet {
    pub name: String,
    pub description: String,
    /// Whether the per-particle and per-contact checks are applied.
    pub per_particle: bool,
    /// max |Δσ| per particle and component, m0·g/d0.
    pub stress_abs: f64,
    /// max |Δσ| / row scale.
    pub stress_rel: f64,
    /// max |ΔV|, |ΔH|, |ΔQ| per particle (S units, dimensionless).
    pub profile_abs: f64,
    /// |Δ mean V| of a row (S units).
    pub row_mean_v: f64,
    /// |Δ std V| of a row (S units).
    pub row_std_v: f64,
    /// Contacts allowed in one network and not the other.
    pub unmatched_contacts: usize,
    /// max |Δfn| on shared contacts, m0·g.
    pub force_abs: f64,
    /// max |Δfn| / fn on shared contacts carrying at least `force_rel_floor` m0·g.
    pub force_rel: f64,
    pub force_rel_floor: f64,
    /// |base force − weight| / weight, each side.
    pub base_error: f64,
    /// Virial identity, each side (relative).
    pub virial_error: f64,
    /// |row-1 mean load − exact| / exact, each side.
    pub row1_load: f64,
    /// |σ(stress.csv) − σ(contacts.csv)|, m0·g/d0, each side.
    pub stress_consistency: f64,
    /// Both sides stopped at one fixed step, not at a static state: the static-state checks
    /// (static, base force = weight, row-1 load) are reported but not judged, and the two
    /// must have run the same number of steps.
    #[serde(default)]
    pub fixed_step: bool,
    /// max |Δx|, |Δz| per particle, d0 (judged in fixed-step sets only; 0: not judged).
    #[serde(default)]
    pub position_abs: f64,
    /// max |ΔF| per particle and component (sum of its contact forces), m0·g (fixed-step).
    #[serde(default)]
    pub particle_force_abs: f64,
}

pub const NAMES: [&str; 4] = [
    "identical-protocol",
    "cross-integrator",
    "invariants-only",
    "fixed-step",
];

pub fn by_name(name: &str) -> Result<ToleranceSet> {
    match name {
        "identical-protocol" => Ok(identical_protocol()),
        "cross-integrator" => Ok(cross_integrator()),
        "invariants-only" => Ok(invariants_only()),
        "fixed-step" => Ok(fixed_step()),
        _ => Err(Error::Other(format!(
            "unknown tolerance set {name:?}; known sets: {}",
            NAMES.join(", ")
        ))),
    }
}

/// Checks every static state must pass, whatever the set: they follow from the stop rule
/// and from algebra, not from the trajectory.
fn invariant_limits() -> ToleranceSet {
    ToleranceSet {
        name: String::new(),
        description: String::new(),
        per_particle: true,
        stress_abs: 0.0,
        stress_rel: 0.0,
        profile_abs: 0.0,
        row_mean_v: 0.0,
        row_std_v: 0.0,
        unmatched_contacts: 0,
        force_abs: 0.0,
        force_rel: 0.0,
        force_rel_floor: 0.0,
        // |base − W|/W is the mean vertical residual, and the stop rule bounds every
        // residual by 1e-8 m_i g, so a state that passed the rule cannot exceed 1e-8.
        // Measured: ≤ 1.8e-10 (smallg, residual 1e-7 run), ≤ 8.4e-12 at g = 9.81. A peer
        // stopped by a looser rule fails here, as it should: it is not static enough.
        base_error: 1e-8,
        // Σ σ_i V_i = −Σ l⊗f holds by construction up to rounding over ~500 contacts:
        // measured ≤ 2.4e-15; 1e-12 leaves 400× for bigger piles.
        virial_error: 1e-12,
        // The row-1 load is the weight above it up to the residuals of the rows above:
        // the same bound as the base force. Measured ≤ 1.8e-10.
        row1_load: 1e-8,
        // stress.csv must be σ(contacts.csv) by the common observables code: measured 0
        // (bit-identical through the CSV round trip). 1e-10 m0 g/d0 allows a different
        // summation order (rounding ~1e-15 of the stress, ~1e-14 m0 g/d0) and is two
        // decades under the noise of a static state.
        stress_consistency: 1e-10,
        fixed_step: false,
        position_abs: 0.0,
        particle_force_abs: 0.0,
    }
}

/// Same integrator family and start; differences from floating-point order and from the
/// step at which the stop rule fired.
pub fn identical_protocol() -> ToleranceSet {
    ToleranceSet {
        name: "identical-protocol".into(),
        description: "same integrator family and start; differences only from floating-point order and the stop rule".into(),
        per_particle: true,
        // Measured noise 3.8e-8 m0 g/d0 (jitter 1e-12 m, stop-rule variations): ×26.
        stress_abs: 1e-6,
        // Measured 5.6e-9 of the row scale: ×36. (The top row's scale is 0.5 m0 g/d0, so
        // this is as strict as stress_abs there and stricter below.)
        stress_rel: 2e-7,
        // V, H, Q = σ l/(m g) = σ/(m0 g/d0) · (l/d0)/N: measured 3.6e-9: ×28.
        profile_abs: 1e-7,
        // Row mean V measured ≤ 3.0e-10, row std V ≤ 4.8e-10: ×33 and ×21.
        row_mean_v: 1e-8,
        row_std_v: 1e-8,
        // The networks were identical in every measured pair of the same state (Jaccard 1
        // at the 1e-6 m0 g threshold); a different state changes ≥ 14 contacts.
        unmatched_contacts: 0,
        // Measured 4.4e-8 m0 g: ×23.
        force_abs: 1e-6,
        // Relative error of contacts carrying ≥ 0.1 m0 g: measured ≤ 1.6e-7 with a floor
        // of 1e-3 m0 g; with the floor at 0.1 m0 g the absolute noise alone cannot give
        // more than 4.4e-7, so 5e-6 is ×11 over that bound. Lighter contacts are judged by
        // force_abs only: a relative error of a nearly unloaded contact says nothing.
        force_rel: 5e-6,
        force_rel_floor: 0.1,
        ..invariant_limits()
    }
}

/// Different integrators (verlet, leapfrog, gear5) reaching the same static state by
/// different trajectories.
pub fn cross_integrator() -> ToleranceSet {
    ToleranceSet {
        name: "cross-integrator".into(),
        description: "different integrators (verlet, leapfrog, gear5) reaching the same static state by different trajectories".into(),
        // Measured verlet/leapfrog/gear5 at g = 0.01 and 9.81: 3.6e-8 m0 g/d0 (×28),
        // 5.4e-9 of the row scale (×37), profile 3.4e-9 (×29), row mean/std V
        // 1.9e-10/4.5e-10 (×50/×22), forces 4.1e-8 m0 g (×24), relative 1.6e-7 at a
        // 1e-3 m0 g floor. The same values as identical-protocol: see the module notes.
        ..identical_protocol()
    }
}

/// Static state not unique: the invariants and the row statistics, never per particle.
pub fn invariants_only() -> ToleranceSet {
    ToleranceSet {
        name: "invariants-only".into(),
        description: "static state not unique: invariants and row statistics only".into(),
        per_particle: false,
        // The row mean of V is fixed by the row's load up to the directions of its
        // contacts, which leave the lattice at O(overlap/d0) (1.2e-2 at g = 9.81 for the
        // 60° pile). Measured between different buckled patterns of fig1a (ramp 5 000 to
        // 30 000 steps): 1.8e-4; mirror-image flips under a jitter: 1.7e-11. 1e-3: ×5.5.
        row_mean_v: 1e-3,
        // The spread of V in a row depends on the pattern: 3.9e-2 vs 4.7e-2 between the
        // two fig1a patterns (|Δ| ≤ 7.5e-3; mirror flips 1.7e-10). 2e-2 (×2.7) accepts
        // any buckled pattern and still fails a pile that did not buckle (std ~1e-5)
        // against one that did (std ~4e-2).
        row_std_v: 2e-2,
        // Per-particle values are reported but not judged; these limits only say how
        // far they are from identical-protocol agreement.
        ..identical_protocol()
    }
}

/// Same integrator, same start, both stopped at one fixed step shortly after the gravity
/// ramp (`validate --quick`): the state there is a function of the protocol, whether or not
/// the static state is unique, so every per-particle check applies, positions and net forces
/// too. What differs is floating-point order, amplified by the dynamics: measured at step
/// ramp + 1000 (11 000) on the eight quick scenes, native against LAMMPS and LIGGGHTS
/// (verlet) and YADE (leapfrog against native leapfrog): max |Δσ| ≤ 3.0e-11 m0 g/d0 and
/// 3.9e-12 of the row scale against LAMMPS/LIGGGHTS (the buckled 60° pile; 3e-15 on the
/// others), 2.6e-9 and 1.3e-9 against YADE (smallg); positions ≤ 3.0e-13 d0, net forces
/// ≤ 7.1e-9 m0 g. The buckled pile amplifies the noise ×10 per ~4000 steps past the ramp
/// (2.3e-10 at 15 000, 5.8e-7 at 20 000, 2.0e-3 at 40 000 steps against LAMMPS), which is
/// why the step is taken right after the ramp. The per-particle limits are those of
/// identical-protocol (≥ ×380 over the worst measured pair); positions 1e-10 d0 (×330) and
/// net forces 1e-6 m0 g (×140, as force_abs).
pub fn fixed_step() -> ToleranceSet {
    ToleranceSet {
        name: "fixed-step".into(),
        description: "same integrator and start, both stopped at one fixed step after the ramp: per particle (positions, net forces, stresses) and per contact; no static-state checks".into(),
        fixed_step: true,
        position_abs: 1e-10,
        particle_force_abs: 1e-6,
        ..identical_protocol()
    }
}
