//! What a comparison is made of: the mode and verdict, the references to particles and
//! contacts, the per-quantity results and the `Comparison` that holds them (its JSON is
//! `compare --json`'s).

use super::{fields, sensitivity, ToleranceSet};
use crate::observe::Invariants;
use serde::{Deserialize, Serialize};

/// How much of the comparison the verdict rests on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case")]
pub enum Mode {
    /// Per particle and per contact (a well-posed static state).
    Full,
    /// Invariants and row statistics only; `reason` says why (declared or measured).
    InvariantsOnly { reason: String },
}

/// The outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Agree,
    /// Agreement on the invariants and row statistics; the per-particle state was not
    /// compared (see `Comparison::mode` for the reason).
    AgreeOnInvariantsOnly,
    /// A known model difference (`models`): the invariants agree and the per-particle
    /// deviation is the models' (within its measured band, or unjudged where none was
    /// measured). Not a failure, and not an agreement either.
    ModelDifference,
    Disagree,
}

impl Verdict {
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Agree => "AGREE",
            Verdict::AgreeOnInvariantsOnly => "AGREE ON INVARIANTS ONLY",
            Verdict::ModelDifference => "MODEL DIFFERENCE",
            Verdict::Disagree => "DISAGREE",
        }
    }
}

/// A particle, named so that a user can find it in the pile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParticleRef {
    pub id: usize,
    pub row: usize,
    /// Position in the row, from the left, starting at 1.
    pub index: usize,
}

impl std::fmt::Display for ParticleRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "#{} (row {}, index {})", self.id, self.row, self.index)
    }
}

/// A contact: a pair of particles (i < j) or a particle and a wall.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ContactRef {
    pub i: ParticleRef,
    /// The partner particle, or None for a wall.
    pub j: Option<ParticleRef>,
    /// "particle", "bottom wall", "left wall" or "right wall".
    pub partner: String,
}

impl std::fmt::Display for ContactRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.j {
            Some(j) => write!(f, "{} – {}", self.i, j),
            None => write!(f, "{} – {}", self.i, self.partner),
        }
    }
}

/// Contact-counting threshold, stated in the output in SI and in pile units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactThreshold {
    /// A contact counts if its overlap exceeds this (m) ...
    pub overlap: f64,
    pub overlap_over_d0: f64,
    /// ... or the magnitude of its normal force exceeds this (N).
    pub force: f64,
    pub force_over_m0g: f64,
    pub rule: String,
}

/// Error of one stress component over all particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentError {
    pub component: String,
    /// max |σ_A − σ_B| in m0·g/d0.
    pub max_abs: f64,
    pub worst_abs: Option<ParticleRef>,
    /// max |σ_A − σ_B| / (max |σ| over the particle's row, both sides, all components).
    pub max_rel: f64,
    pub worst_rel: Option<ParticleRef>,
}

/// One row: profile deviations (V, H, Q are S = σ l/(m g), dimensionless) and statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowComparison {
    pub row: usize,
    pub count: usize,
    /// Row scale: max |σ| over the row, both sides, all components (m0·g/d0).
    pub scale: f64,
    pub max_dv: f64,
    pub max_dh: f64,
    pub max_dq: f64,
    pub mean_v_a: f64,
    pub mean_v_b: f64,
    pub std_v_a: f64,
    pub std_v_b: f64,
}

/// The contact networks side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkComparison {
    pub threshold: ContactThreshold,
    pub counted_a: usize,
    pub counted_b: usize,
    /// Listed contacts below the threshold (e.g. LAMMPS's exactly touching pairs).
    pub ignored_a: usize,
    pub ignored_b: usize,
    pub in_both: usize,
    pub only_in_a: Vec<ContactRef>,
    pub only_in_b: Vec<ContactRef>,
    /// |A ∩ B| / |A ∪ B| (1 for two empty networks).
    pub jaccard: f64,
}

/// Normal forces of the contacts in both networks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForceComparison {
    pub shared: usize,
    /// max |Δfn| in m0·g.
    pub max_abs: f64,
    pub worst_abs: Option<ContactRef>,
    /// max |Δfn| / max(|fn_A|, |fn_B|) over shared contacts carrying at least
    /// `rel_floor` m0·g (a relative error of a nearly unloaded contact says nothing).
    pub max_rel: f64,
    pub worst_rel: Option<ContactRef>,
    pub rel_floor: f64,
}

/// What one side's files say about themselves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideInfo {
    /// "A" or "B".
    pub label: String,
    /// The directory (or description) the result came from.
    pub source: String,
    pub engine: String,
    pub engine_version: String,
    pub integrator: String,
    pub dt: f64,
    pub steps: u64,
    pub converged: bool,
    pub converged_by: String,
    /// Invariants recomputed from particles.csv and contacts.csv.
    pub invariants: Invariants,
    /// As summary.json reports them.
    pub invariants_reported: Invariants,
    /// Lowest mobile row and the mean load (vertical force from the row below or the
    /// bottom wall) of its particles, in m0·g, with the exact value (weight it carries).
    pub row1: usize,
    pub row1_mean_load: f64,
    pub row1_expected_load: f64,
    pub row1_load_error: f64,
    /// max |σ(stress.csv) − σ(contacts.csv)| in m0·g/d0: the stress file must follow from
    /// the contacts by the common observables code.
    pub stress_consistency: f64,
}

/// One pass/fail check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    pub name: String,
    pub value: f64,
    pub limit: f64,
    pub unit: String,
    /// Whether the verdict rests on it (per-particle checks are not applied in
    /// invariants-only mode).
    pub applied: bool,
    pub passed: bool,
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub scene: String,
    pub n_particles: usize,
    /// Units: m0 (kg), g (m/s²), d0 (m); stress unit m0·g/d0 (N/m), force unit m0·g (N).
    pub m0: f64,
    pub g: f64,
    pub d0: f64,
    pub stress_unit: f64,
    pub force_unit: f64,
    pub a: SideInfo,
    pub b: SideInfo,
    /// The tolerance set applied. In invariants-only mode it is the invariants-only set
    /// whatever was asked (the row statistics of a non-unique state cannot be held to
    /// per-particle tolerances); `tolerance_requested` names what was asked.
    pub tolerance: ToleranceSet,
    pub tolerance_requested: String,
    pub mode: Mode,
    /// Filled in when a well-posedness check ran (or was declared).
    pub sensitivity: Option<sensitivity::Sensitivity>,
    pub stress: Vec<ComponentError>,
    pub rows: Vec<RowComparison>,
    pub network: NetworkComparison,
    pub forces: ForceComparison,
    /// Field-level difference (coarse-grained σ on a common grid), reported in every mode.
    #[serde(default)]
    pub fields: Option<fields::FieldDifference>,
    pub checks: Vec<Check>,
    pub failed: Vec<String>,
    pub verdict: Verdict,
    pub verdict_reason: String,
    /// The known model differences of the two engines on this scene (empty when both run
    /// the reference model), with the measured band if any.
    #[serde(default)]
    pub model: super::models::PairRule,
    /// max |Δσ| over particles and components / max |σ| of either side.
    #[serde(default)]
    pub deviation: f64,
}

impl Comparison {
    /// Attach a well-posedness result (for the report).
    pub fn with_sensitivity(mut self, s: sensitivity::Sensitivity) -> Self {
        self.sensitivity = Some(s);
        self
    }
}
