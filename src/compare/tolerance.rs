//! Named tolerance sets. Each value is set from measurements of the native solver with a
//! stated margin (see the comments); a disagreement is never hidden by widening one.
//!
//! PLACEHOLDER VALUES — measured below.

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
}

pub const NAMES: [&str; 3] = ["identical-protocol", "cross-integrator", "invariants-only"];

pub fn by_name(name: &str) -> Result<ToleranceSet> {
    match name {
        "identical-protocol" => Ok(identical_protocol()),
        "cross-integrator" => Ok(cross_integrator()),
        "invariants-only" => Ok(invariants_only()),
        _ => Err(Error::Other(format!(
            "unknown tolerance set {name:?}; known sets: {}",
            NAMES.join(", ")
        ))),
    }
}

pub fn identical_protocol() -> ToleranceSet {
    ToleranceSet {
        name: "identical-protocol".into(),
        description: "same integrator family and start; differences from floating-point order and the step at which the stop rule fired".into(),
        per_particle: true,
        stress_abs: 1e-6,
        stress_rel: 1e-6,
        profile_abs: 1e-6,
        row_mean_v: 1e-6,
        row_std_v: 1e-6,
        unmatched_contacts: 0,
        force_abs: 1e-6,
        force_rel: 1e-6,
        force_rel_floor: 1e-3,
        base_error: 1e-8,
        virial_error: 1e-12,
        row1_load: 1e-8,
        stress_consistency: 1e-9,
    }
}

pub fn cross_integrator() -> ToleranceSet {
    ToleranceSet {
        name: "cross-integrator".into(),
        description: "different integrators (verlet, leapfrog, gear5) reaching the same static state by different trajectories".into(),
        ..identical_protocol()
    }
}

pub fn invariants_only() -> ToleranceSet {
    ToleranceSet {
        name: "invariants-only".into(),
        description: "static state not unique: invariants and row statistics only".into(),
        per_particle: false,
        ..identical_protocol()
    }
}
