//! Scene files: the TOML schema, `--set` overrides and validation into typed values.
//!
//! The key names are a contract that user scripts rely on (see README.md, "Scene files").
//! Everything is SI. Validation happens here, before any engine runs, so that a bad key is
//! reported with its name and never discovered half-way through a simulation.

pub mod build;
mod validate;

pub use validate::memory_estimate;

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Slope of the pile, in degrees: 60 means row M has L0 − M particles, 30 means L0 − 3M.
pub const SLOPES: [u32; 2] = [60, 30];

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default)]
    pub scene: Meta,
    pub pile: Pile,
    #[serde(default)]
    pub material: Material,
    #[serde(default)]
    pub protocol: Protocol,
    #[serde(default, rename = "static")]
    pub stop: StaticCriteria,
    #[serde(default)]
    pub neighbor: Neighbor,
    #[serde(default)]
    pub compare: CompareMeta,
    /// Solid friction; absent for the paper's frictionless piles, and then not written
    /// back, so that their outputs keep their bytes. Written whenever any of its keys is
    /// not the default (mu = 0 with a sphere's inertia too: the scene must read back as
    /// itself).
    #[serde(default, skip_serializing_if = "Friction::is_default")]
    pub friction: Friction,
    /// Where the scene came from (a file path, or what stands for one), for messages.
    #[serde(skip)]
    pub origin: Origin,
}

/// The name of a scene's source in error messages. It is not part of the scene's physics, so
/// two scenes that differ only in where they were read from compare equal.
#[derive(Debug, Clone, Default)]
pub struct Origin(pub String);

impl PartialEq for Origin {
    fn eq(&self, _: &Origin) -> bool {
        true
    }
}

impl std::ops::Deref for Origin {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Short name used in reports and output folders.
    #[serde(default)]
    pub name: String,
    /// What configuration of the paper this scene reproduces.
    #[serde(default)]
    pub description: String,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Base {
    /// Row 0 immobile (the paper's "bumpy bottom").
    Bumpy,
    /// Row 0 mobile on a smooth flat wall; outermost row-0 particles held in x by side walls.
    Flat,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Vacancy {
    /// Row M of the removed particle.
    pub row: usize,
    /// Position R in the row counted from the right, starting at 1.
    pub from_right: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Polydispersity {
    /// Width r of the diameter distribution: d_i = d0 (1 + r_i), r_i uniform in [−r/2, r/2].
    pub r: f64,
    /// Seed of the ChaCha8 generator that draws r_i (row by row, left to right).
    #[serde(default)]
    pub seed: u64,
    /// Steps over which the diameters change linearly from d0 to d0 (1 + r_i).
    #[serde(default = "default_grow_steps")]
    pub ramp_steps: u64,
}

fn default_grow_steps() -> u64 {
    20_000
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pile {
    /// 60 or 30 (degrees).
    pub slope: u32,
    /// Number of particles in row 0.
    pub l0: usize,
    /// "bumpy" or "flat".
    pub base: Base,
    /// Bumpy base: row-0 centre spacing is d0 (1 + c).
    #[serde(default)]
    pub spacing_c: f64,
    /// Flat base: the two outermost row-0 particles have diameter (1 + c) d0.
    #[serde(default)]
    pub boundary_c: f64,
    /// Particles removed from the pile.
    #[serde(default)]
    pub vacancies: Vec<Vacancy>,
    /// Optional polydispersity, applied to the relaxed monodisperse pile.
    #[serde(default)]
    pub polydispersity: Option<Polydispersity>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Reference diameter d0 (m).
    #[serde(default = "d_d0")]
    pub d0: f64,
    /// Spring constant over particle mass, k/m (1/s²). The paper writes k/m_ij; only k/m
    /// reproduces its t_c and ε (see README.md).
    #[serde(default = "d_k_over_m")]
    pub k_over_m: f64,
    /// gamma = mu / (2 m_ij) for two mobile particles of mass m, i.e. mu = gamma m (1/s).
    #[serde(default = "d_gamma")]
    pub gamma: f64,
    /// Mass m0 of a particle of diameter d0 (kg). S and all reported ratios do not depend on it.
    #[serde(default = "d_mass")]
    pub mass: f64,
    /// Clip the normal force at zero (no attractive pull at the end of a contact), like
    /// LAMMPS's `limit_damping`. The paper does not clip.
    #[serde(default)]
    pub clip_attractive: bool,
    /// The normal law: `linear` (the paper's, the default) or `hertz` (LAMMPS's
    /// `granular hertz`, with the dashpot mu of `gamma`). Written back only when not linear.
    #[serde(default, skip_serializing_if = "LawKind::is_linear")]
    pub law: LawKind,
    /// Hertz constant KN (Pa) of f = KN·sqrt(R_eff δ)·δ − mu v_n, as LAMMPS's `pair_coeff * *
    /// hertz KN ETA ... damping velocity`; used when `law = "hertz"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hertz_kn: Option<f64>,
}

/// Which normal force law `[material]` names.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    #[default]
    Linear,
    Hertz,
}

impl LawKind {
    pub fn is_linear(&self) -> bool {
        *self == LawKind::Linear
    }
}

/// `[friction]`: Coulomb friction with a tangential spring and dashpot, exactly LAMMPS's
/// `tangential linear_history KT XGAMMAT MU` (rolling and twisting off).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Coulomb coefficient; 0 (the default) is frictionless and models no rotation.
    #[serde(default)]
    pub mu: f64,
    /// Tangential spring (N/m); default 2/7 of the normal k (equal normal and tangential
    /// periods for solid spheres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kt: Option<f64>,
    /// Tangential dashpot as a fraction of the normal one (LAMMPS's x_gamma_t); default 1.
    #[serde(default = "d_gamma_t_ratio")]
    pub gamma_t_ratio: f64,
    /// Rotational inertia of a particle: a disc's I = m d²/8 (LAMMPS `fix nve/sphere disc`)
    /// or a sphere's I = m d²/10. Part of the model: never swapped silently.
    #[serde(default)]
    pub inertia: Inertia,
}

fn d_gamma_t_ratio() -> f64 {
    1.0
}

impl Default for Friction {
    fn default() -> Self {
        Friction {
            mu: 0.0,
            kt: None,
            gamma_t_ratio: d_gamma_t_ratio(),
            inertia: Inertia::Disc,
        }
    }
}

impl Friction {
    /// Every key at its default (nothing to write back).
    pub fn is_default(&self) -> bool {
        *self == Friction::default()
    }
    /// No friction: the frictionless kernel, no rotation, no tangential state.
    pub fn is_off(&self) -> bool {
        self.mu == 0.0
    }
    /// The tangential spring (N/m) for a material of normal stiffness `k`.
    pub fn kt(&self, k: f64) -> f64 {
        self.kt.unwrap_or(2.0 / 7.0 * k)
    }
}

/// Rotational inertia of the particles of a frictional scene.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Inertia {
    #[default]
    Disc,
    Sphere,
}

impl Inertia {
    /// I / (m d²): 1/8 for a disc, 1/10 for a sphere.
    pub fn factor(&self) -> f64 {
        match self {
            Inertia::Disc => 0.125,
            Inertia::Sphere => 0.1,
        }
    }
}

fn d_d0() -> f64 {
    1.5e-3
}
fn d_k_over_m() -> f64 {
    6.67e6
}
fn d_gamma() -> f64 {
    1.67e3
}
fn d_mass() -> f64 {
    1.0e-5
}

impl Default for Material {
    fn default() -> Self {
        Material {
            d0: d_d0(),
            k_over_m: d_k_over_m(),
            gamma: d_gamma(),
            mass: d_mass(),
            clip_attractive: false,
            law: LawKind::Linear,
            hertz_kn: None,
        }
    }
}

impl Material {
    /// Spring constant k (N/m).
    pub fn k(&self) -> f64 {
        self.k_over_m * self.mass
    }
    /// Dashpot coefficient mu (kg/s).
    pub fn mu(&self) -> f64 {
        self.gamma * self.mass
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorKind {
    /// Fifth-order Gear predictor-corrector (six values), the paper's scheme.
    Gear5,
    /// Velocity Verlet, as LAMMPS and LIGGGHTS integrate (`fix nve`).
    Verlet,
    /// Leapfrog as YADE's NewtonIntegrator: v += dt F(x, v)/m, then x += dt v.
    Leapfrog,
}

impl IntegratorKind {
    /// Every integrator, the paper's first: what bench and validate sweep over.
    pub const ALL: [IntegratorKind; 3] = [
        IntegratorKind::Gear5,
        IntegratorKind::Verlet,
        IntegratorKind::Leapfrog,
    ];

    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::Gear5 => "gear5",
            IntegratorKind::Verlet => "verlet",
            IntegratorKind::Leapfrog => "leapfrog",
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Molecular dynamics with the gravity ramp (the paper's method).
    Md,
    /// Quasi-static continuation in g with Newton force balance (`static_solver`).
    Static,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// Final gravity g (m/s²).
    #[serde(default = "d_g")]
    pub g: f64,
    /// Gravity grows linearly from 0 to g over this many steps: g_n = g min(n/N, 1).
    #[serde(default = "d_ramp")]
    pub ramp_steps: u64,
    /// Time step (s).
    #[serde(default = "d_dt")]
    pub dt: f64,
    #[serde(default = "d_integrator")]
    pub integrator: IntegratorKind,
    #[serde(default = "d_method")]
    pub method: Method,
    /// Gravity stages of the quasi-static solver (method "static"): g_s = g s/K.
    #[serde(default = "d_static_stages")]
    pub static_stages: usize,
    /// Give up (exit non-zero, "not converged") after this many steps.
    #[serde(default = "d_max_steps")]
    pub max_steps: u64,
    /// Uniform random displacement of every mobile particle in [−jitter, jitter] (m), for
    /// well-posedness checks. Zero for the reference runs.
    #[serde(default)]
    pub jitter: f64,
    /// Seed of the jitter generator.
    #[serde(default)]
    pub seed: u64,
}

fn d_g() -> f64 {
    9.81
}
fn d_ramp() -> u64 {
    10_000
}
fn d_dt() -> f64 {
    1e-5
}
fn d_integrator() -> IntegratorKind {
    IntegratorKind::Verlet
}
fn d_method() -> Method {
    Method::Md
}
fn d_static_stages() -> usize {
    8
}
fn d_max_steps() -> u64 {
    5_000_000
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol {
            g: d_g(),
            ramp_steps: d_ramp(),
            dt: d_dt(),
            integrator: d_integrator(),
            method: d_method(),
            static_stages: d_static_stages(),
            max_steps: d_max_steps(),
            jitter: 0.0,
            seed: 0,
        }
    }
}

/// The static state is reached when all three criteria hold at one check.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StaticCriteria {
    /// Kinetic over elastic energy below this.
    #[serde(default = "d_ke")]
    pub ke_over_pe: f64,
    /// Largest residual force on a mobile particle below this fraction of its weight m_i g.
    /// It bounds the base-force error: |base force − weight| / weight ≤ residual.
    #[serde(default = "d_res")]
    pub residual: f64,
    /// Largest change of a per-particle stress component since the previous check, relative
    /// to the largest stress component in the pile, below this.
    #[serde(default = "d_dstress")]
    pub stress_change: f64,
    /// Steps between checks (after the gravity ramp).
    #[serde(default = "d_every")]
    pub check_every: u64,
}

fn d_ke() -> f64 {
    1e-14
}
fn d_res() -> f64 {
    1e-9
}
fn d_dstress() -> f64 {
    1e-9
}
fn d_every() -> u64 {
    1000
}

impl Default for StaticCriteria {
    fn default() -> Self {
        StaticCriteria {
            ke_over_pe: d_ke(),
            residual: d_res(),
            stress_change: d_dstress(),
            check_every: d_every(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Neighbor {
    /// Verlet skin in units of d0; the list is rebuilt when a particle has moved skin/2.
    #[serde(default = "d_skin")]
    pub skin: f64,
}

fn d_skin() -> f64 {
    0.2
}

impl Default for Neighbor {
    fn default() -> Self {
        Neighbor { skin: d_skin() }
    }
}

/// How results of this scene are compared between engines.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct CompareMeta {
    /// Named tolerance set (see `compare::ToleranceSet`); empty means "derive from the scene".
    #[serde(default)]
    pub tolerance: String,
    /// Declared well-posedness: "yes", "no" (state known not to be unique) or "" (measure).
    #[serde(default)]
    pub well_posed: String,
}

impl Scene {
    /// Read a scene file, apply `key=value` overrides, and validate.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Scene::from_toml_str(&text, &path.display().to_string(), overrides)
    }

    /// Parse scene text; `origin` names the file in messages.
    pub fn from_toml_str(text: &str, origin: &str, overrides: &[String]) -> Result<Scene> {
        let mut value: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| Error::SceneSyntax {
                    path: origin.to_string(),
                    message: e.to_string().trim_end().to_string(),
                })?;
        for assignment in overrides {
            apply_override(&mut value, assignment)?;
        }
        let de = toml::Value::Table(value);
        let mut scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            Error::SceneKey {
                path: origin.to_string(),
                key: if key == "." {
                    "(top level)".into()
                } else {
                    key
                },
                message: e.into_inner().to_string(),
            }
        })?;
        scene.origin = Origin(origin.to_string());
        scene.validate()?;
        Ok(scene)
    }

    /// The scene as TOML, with every default filled in (written beside every result).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// A display name: the `scene.name` key, or a description of the geometry.
    pub fn display_name(&self) -> String {
        if !self.scene.name.is_empty() {
            return self.scene.name.clone();
        }
        format!(
            "{}{}_L0_{}",
            match self.pile.base {
                Base::Bumpy => "bumpy",
                Base::Flat => "flat",
            },
            self.pile.slope,
            self.pile.l0
        )
    }

    /// Number of particles in row M before vacancies (zero above the top row).
    pub fn row_len(&self, m: usize) -> usize {
        let drop = if self.pile.slope == 60 { 1 } else { 3 };
        self.pile.l0.saturating_sub(drop * m)
    }

    /// Number of rows H.
    pub fn rows(&self) -> usize {
        if self.pile.slope == 60 {
            self.pile.l0
        } else {
            (self.pile.l0 - 1) / 3 + 1
        }
    }

    /// Number of particles before vacancies (row 0 included).
    pub fn particle_count(&self) -> usize {
        (0..self.rows()).map(|m| self.row_len(m)).sum()
    }
}

/// Apply `a.b.c=value` to a TOML table. The value is parsed as a TOML value (number, bool,
/// string in quotes, array); a bare word that is not TOML is taken as a string.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let err = |message: String| Error::Override {
        assignment: assignment.to_string(),
        message,
    };
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| err("expected key=value".into()))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        return Err(err("empty key".into()));
    }
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for part in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(err(format!("`{part}` is not a table"))),
        };
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
