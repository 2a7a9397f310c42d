//! The result schema: what every engine's result holds, in memory and in its files.

use crate::observe::{Contact, Invariants, ParticleRecord, StressRecord};
use serde::{Deserialize, Serialize};

/// One static criterion, its threshold, the value at the end and when it first held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    pub name: String,
    pub threshold: f64,
    /// The last value; not finite when undefined (no check yet, or no previous stress at
    /// the first check: infinite). summary.json omits an undefined value (README "Result
    /// directory"); it reads back as infinite, i.e. not below its threshold.
    #[serde(
        default = "undefined_criterion",
        skip_serializing_if = "not_finite",
        deserialize_with = "f64_or_null_criterion"
    )]
    pub value: f64,
    pub held: bool,
    /// Step at which it held at every check since (None if it did not hold at the end;
    /// summary.json omits it then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_since: Option<u64>,
}

fn not_finite(v: &f64) -> bool {
    !v.is_finite()
}

fn undefined_criterion() -> f64 {
    f64::INFINITY
}

fn undefined() -> f64 {
    f64::NAN
}

/// A number that older pilestress versions wrote as `null` when it was not finite.
fn f64_or_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn f64_or_null_criterion<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// Each criterion's last value against its threshold, for "not converged" messages.
pub fn criteria_values(criteria: &[Criterion]) -> String {
    criteria
        .iter()
        .map(|c| {
            format!(
                "{} = {:.3e} ({} {:.1e})",
                c.name,
                c.value,
                if c.held { "<" } else { "not <" },
                c.threshold
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// How a run ended, in the words every engine's summary uses: which criteria held since
/// when, or which did not when the step limit stopped the run.
pub fn converged_by(criteria: &[Criterion], converged: bool, max_steps: u64) -> String {
    if converged {
        criteria
            .iter()
            .map(|c| {
                format!(
                    "{} = {:.3e} < {:.1e} since step {}",
                    c.name,
                    c.value,
                    c.threshold,
                    c.held_since.unwrap_or(0)
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    } else {
        format!(
            "not converged: step limit protocol.max_steps = {max_steps} reached; {}",
            criteria_values(criteria)
        )
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scene: String,
    pub scene_file: String,
    pub engine: String,
    pub engine_version: String,
    pub integrator: String,
    pub dt: f64,
    pub g: f64,
    pub ramp_steps: u64,
    pub steps: u64,
    pub converged: bool,
    /// Human-readable: which criteria held and when, or why the run stopped.
    pub converged_by: String,
    pub criteria: Vec<Criterion>,
    /// KE/PE at the end; undefined (not finite, omitted from summary.json, NaN when read
    /// back) when PE = 0 or no check ran.
    #[serde(
        default = "undefined",
        skip_serializing_if = "not_finite",
        deserialize_with = "f64_or_null"
    )]
    pub ke_over_pe: f64,
    pub wall_seconds: f64,
    pub version: String,
    pub n_particles: usize,
    pub n_mobile: usize,
    pub n_contacts: usize,
    /// l (m), mobile mass (kg), d0 (m), m0 (kg).
    pub l: f64,
    pub mass: f64,
    pub d0: f64,
    pub m0: f64,
    /// Largest overlap over d0 in the static state.
    pub max_overlap_over_d0: f64,
    pub invariants: Invariants,
    #[serde(default)]
    pub neighbor_builds: u64,
    #[serde(default)]
    pub force_evaluations: u64,
    #[serde(default)]
    pub notes: Vec<String>,
    /// Quasi-static solver diagnostics (`protocol.method = "static"`); absent for MD and peers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_solver: Option<StaticReport>,
}

/// How a run ended, as its engine reports it: the summary fields that do not follow from
/// the scene and the final state (`Summary::of_run` counts those).
#[derive(Debug, Clone)]
pub struct RunEnd {
    pub engine: String,
    pub engine_version: String,
    pub steps: u64,
    pub converged: bool,
    pub converged_by: String,
    pub criteria: Vec<Criterion>,
    pub ke_over_pe: f64,
    pub wall_seconds: f64,
    pub notes: Vec<String>,
}

impl RunEnd {
    /// How a native run (MD or quasi-static) ended: the engine fields are pilestress's own.
    pub fn native(
        steps: u64,
        converged: bool,
        converged_by: String,
        criteria: Vec<Criterion>,
        ke_over_pe: f64,
        wall_seconds: f64,
        notes: Vec<String>,
    ) -> RunEnd {
        RunEnd {
            engine: "native".into(),
            engine_version: format!("pilestress {}", env!("CARGO_PKG_VERSION")),
            steps,
            converged,
            converged_by,
            criteria,
            ke_over_pe,
            wall_seconds,
            notes,
        }
    }
}

impl Summary {
    /// The summary of an MD run of `scene` that ended in `records` and `contacts`. What is
    /// counted from the final state (mobile mass, particle and contact counts, the largest
    /// overlap) is counted here, so that every engine's summary counts it the same way;
    /// runs that report more (native counters, the static solver) set those fields with
    /// struct-update syntax.
    pub fn of_run(
        scene: &crate::scene::Scene,
        scene_file: &str,
        geometry: &crate::scene::build::Geometry,
        records: &[ParticleRecord],
        contacts: &[Contact],
        invariants: Invariants,
        end: RunEnd,
    ) -> Summary {
        let pr = &scene.protocol;
        Summary {
            scene: scene.display_name(),
            scene_file: scene_file.to_string(),
            engine: end.engine,
            engine_version: end.engine_version,
            integrator: pr.integrator.name().into(),
            dt: pr.dt,
            g: pr.g,
            ramp_steps: pr.ramp_steps,
            steps: end.steps,
            converged: end.converged,
            converged_by: end.converged_by,
            criteria: end.criteria,
            ke_over_pe: end.ke_over_pe,
            wall_seconds: end.wall_seconds,
            version: env!("CARGO_PKG_VERSION").into(),
            n_particles: records.len(),
            n_mobile: records.iter().filter(|r| !r.fixed).count(),
            n_contacts: contacts.len(),
            l: geometry.l,
            mass: records.iter().filter(|r| !r.fixed).map(|r| r.mass).sum(),
            d0: geometry.d0,
            m0: geometry.m0,
            max_overlap_over_d0: contacts.iter().map(|c| c.overlap).fold(0.0, f64::max)
                / geometry.d0,
            invariants,
            neighbor_builds: 0,
            force_evaluations: 0,
            notes: end.notes,
            static_solver: None,
        }
    }
}

/// What the quasi-static solver did along the gravity path, and the buckling indicator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticReport {
    /// Gravity stages solved (after adaptive halving).
    pub stages: usize,
    pub newton_iterations: usize,
    /// Contacts lost and gained between the ends of successive stages.
    pub contacts_opened: usize,
    pub contacts_closed: usize,
    /// Smallest eigenvalue of the final stiffness matrix over k (near zero: near buckling).
    pub min_eigenvalue_over_k: f64,
    /// Smallest λ_min/k over the solved equilibria of the path (final one included), and
    /// the gravity where it occurred (m/s²).
    pub min_eigenvalue_path_over_k: f64,
    pub min_eigenvalue_path_g: f64,
    /// λ_min/k at the end of the first gravity stage (nearly the unloaded stiffness).
    pub min_eigenvalue_first_stage_over_k: f64,
    /// min_eigenvalue_path_over_k below `static_solver::NEAR_BUCKLING` × the first stage's.
    pub near_buckling: bool,
    /// The stiffness was not positive definite somewhere on the path (a buckling point
    /// was passed: the state reached depends on the path).
    pub path_indefinite: bool,
    /// Gravity at which that first happened (m/s²); omitted when it never happened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_indefinite_g: Option<f64>,
    pub negative_curvature_steps: usize,
    /// How Newton got past the points where it could make no progress: "none", or "fire"
    /// (FIRE relaxations on the unstable branch to a stable state at that load, then
    /// Newton again).
    #[serde(default = "no_continuation")]
    pub continuation: String,
    /// FIRE relaxations and their force evaluations.
    #[serde(default)]
    pub fire_runs: usize,
    #[serde(default)]
    pub fire_iterations: usize,
    /// Gravity of the first unstable equilibrium (saddle) the path met past its first
    /// stage, from which the continuation relaxed (m/s²): the pile buckled there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub buckled_at_g: Option<f64>,
    /// The final state is stable: λ_min ≥ −1e-8 k (the tolerance of `negative` curvature).
    #[serde(default)]
    pub stable: bool,
}

fn no_continuation() -> String {
    "none".into()
}

/// A row of `contacts.csv`. `j` is a particle id or a wall code (−1 bottom, −2 left,
/// −3 right); f is the force on i.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactRow {
    pub i: usize,
    pub j: i64,
    pub nx: f64,
    pub nz: f64,
    pub overlap: f64,
    #[serde(rename = "fn")]
    pub fn_: f64,
    pub fx: f64,
    pub fz: f64,
    pub kind: String,
}

/// A row of `contacts.csv` of a frictional scene: `ContactRow`'s columns, then the
/// tangential force on i along t = (−n_z, n_x) and whether the contact is at the Coulomb
/// limit. Reading accepts both forms (the two columns default to 0 and false).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrictionContactRow {
    pub i: usize,
    pub j: i64,
    pub nx: f64,
    pub nz: f64,
    pub overlap: f64,
    #[serde(rename = "fn")]
    pub fn_: f64,
    pub fx: f64,
    pub fz: f64,
    pub kind: String,
    #[serde(default)]
    pub ft: f64,
    #[serde(default)]
    pub sliding: bool,
}

impl From<&Contact> for FrictionContactRow {
    fn from(c: &Contact) -> Self {
        let r = ContactRow::from(c);
        FrictionContactRow {
            i: r.i,
            j: r.j,
            nx: r.nx,
            nz: r.nz,
            overlap: r.overlap,
            fn_: r.fn_,
            fx: r.fx,
            fz: r.fz,
            kind: r.kind,
            ft: c.ft,
            sliding: c.sliding,
        }
    }
}

impl From<&FrictionContactRow> for Contact {
    fn from(c: &FrictionContactRow) -> Self {
        Contact {
            i: c.i,
            j: c.j,
            nx: c.nx,
            nz: c.nz,
            overlap: c.overlap,
            fn_: c.fn_,
            fx: c.fx,
            fz: c.fz,
            ft: c.ft,
            sliding: c.sliding,
        }
    }
}

impl From<&Contact> for ContactRow {
    fn from(c: &Contact) -> Self {
        ContactRow {
            i: c.i,
            j: c.j,
            nx: c.nx,
            nz: c.nz,
            overlap: c.overlap,
            fn_: c.fn_,
            fx: c.fx,
            fz: c.fz,
            kind: if c.j >= 0 {
                "particle".into()
            } else {
                "wall".into()
            },
        }
    }
}

/// Everything in a result directory.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultSet {
    pub particles: Vec<ParticleRecord>,
    pub contacts: Vec<Contact>,
    pub stress: Vec<StressRecord>,
    pub summary: Summary,
    pub scene_toml: String,
    /// The scene has friction: contacts.csv carries `ft` and `sliding`.
    pub frictional: bool,
    /// Angular velocity per particle (rad/s, about the axis out of the x–z plane, sign as
    /// in the frictional pass: the slip at the bottom wall is v_x + r ω), when the engine
    /// reported it; empty otherwise. Only a frictional result writes it (particles.csv's
    /// `omega` column), so frictionless outputs keep their bytes.
    pub omega: Vec<f64>,
    /// Steps of native MD's fused step run on one thread and on two, with two asked for
    /// (zeros otherwise): told on the terminal, never written (timings choose it).
    pub threads: [u64; 2],
}

/// A row of `particles.csv` of a frictional result that holds the spin: the paper's
/// columns, then `omega` (rad/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrictionParticleRow {
    pub id: usize,
    pub row: usize,
    pub index: usize,
    pub x: f64,
    pub z: f64,
    pub d: f64,
    pub mass: f64,
    pub fixed: bool,
    pub fx: f64,
    pub fz: f64,
    pub omega: f64,
}

impl FrictionParticleRow {
    pub fn new(p: &ParticleRecord, omega: f64) -> Self {
        FrictionParticleRow {
            id: p.id,
            row: p.row,
            index: p.index,
            x: p.x,
            z: p.z,
            d: p.d,
            mass: p.mass,
            fixed: p.fixed,
            fx: p.fx,
            fz: p.fz,
            omega,
        }
    }
}

/// The `omega` column alone, read from a particles.csv that has it.
#[derive(Debug, Clone, Deserialize)]
pub struct OmegaCell {
    pub omega: f64,
}

impl ResultSet {
    /// The result of a run of `scene` (any engine: MD, static, a peer) that ended in
    /// `records` and `contacts`: stress, invariants and summary from the same observables
    /// code. Engines that count more (native counters, the static solver's report) set
    /// those summary fields on the returned set.
    pub fn assemble(
        scene: &crate::scene::Scene,
        scene_file: &str,
        geometry: &crate::scene::build::Geometry,
        records: Vec<ParticleRecord>,
        contacts: Vec<Contact>,
        end: RunEnd,
    ) -> ResultSet {
        let g = scene.protocol.g;
        let mass: f64 = records.iter().filter(|r| !r.fixed).map(|r| r.mass).sum();
        let scale = crate::observe::Scale {
            l: geometry.l,
            x_left: geometry.x_left,
            mass,
            g,
        };
        let stress = crate::observe::stress_records(&records, &contacts, &scale);
        let inv = crate::observe::invariants(&records, &contacts, g);
        let summary = Summary::of_run(scene, scene_file, geometry, &records, &contacts, inv, end);
        ResultSet {
            particles: records,
            contacts,
            stress,
            summary,
            scene_toml: scene.to_toml(),
            frictional: !scene.friction.is_off(),
            omega: Vec::new(),
            threads: [0, 0],
        }
    }
}

/// Undefined stress quantities (s = smin/smax with smax = 0, phi of an isotropic
/// tensor) are NaN in memory and an empty cell in stress.csv.
pub mod undefined_cell {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> std::result::Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}
