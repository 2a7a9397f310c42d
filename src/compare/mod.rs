//! Comparison of two result directories of the same scene: per-particle stress, row
//! profiles and statistics, the contact network, contact forces and the invariants.
//!
//! Every number is computed from the files (`particles.csv`, `contacts.csv`, `stress.csv`),
//! not taken from `summary.json`, so that an engine adapter that writes an inconsistent
//! summary cannot make two results look alike. Stresses are reported in units of
//! m0·g/d0 (σ is a 2D stress, N/m, and m0·g/d0 is the stress of one particle weight on one
//! diameter), forces in units of m0·g.
//!
//! A comparison runs in one of two modes. `Full` applies the per-particle and per-contact
//! checks. `InvariantsOnly` (a scene whose static state is not unique, see
//! `sensitivity`) still computes and reports them, but the verdict rests on the invariants
//! (base force = weight, virial, row-1 mean load) and the row statistics, and says why.

pub mod fields;
pub mod report;
pub mod sensitivity;
pub mod tolerance;

pub use tolerance::ToleranceSet;

use crate::error::{Error, Result};
use crate::io::ResultSet;
use crate::model::{WALL_BOTTOM, WALL_LEFT, WALL_RIGHT};
use crate::observe::{self, profile, Contact, Invariants};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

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
    Disagree,
}

impl Verdict {
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Agree => "AGREE",
            Verdict::AgreeOnInvariantsOnly => "AGREE ON INVARIANTS ONLY",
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
}

impl Comparison {
    /// Attach a well-posedness result (for the report).
    pub fn with_sensitivity(mut self, s: sensitivity::Sensitivity) -> Self {
        self.sensitivity = Some(s);
        self
    }
}

/// Compare two result directories; errors name the directories.
pub fn compare_dirs(a: &Path, b: &Path, tol: &ToleranceSet, mode: Mode) -> Result<Comparison> {
    let ra = ResultSet::read(a)?;
    let rb = ResultSet::read(b)?;
    compare_labeled(
        &ra,
        &a.display().to_string(),
        &rb,
        &b.display().to_string(),
        tol,
        mode,
    )
}

/// Compare two results labelled "A" and "B".
pub fn compare(a: &ResultSet, b: &ResultSet, tol: &ToleranceSet, mode: Mode) -> Result<Comparison> {
    compare_labeled(a, "A", b, "B", tol, mode)
}

/// The threshold above which a listed contact counts.
///
/// Why these values: LAMMPS lists pairs that are exactly touching in the initial lattice
/// with |F| ~ 1e-17 N, i.e. overlaps of a few 1e-19 m (rounding of positions ~1e-2 m);
/// k·ulp(x) ≈ 67 N/m · 7e-18 m ≈ 5e-16 N is the largest force rounding alone can make.
/// A real contact of a static pile carries a share of a weight: the lightest loaded
/// contacts we measured carry ≳ 1e-2 m0·g, and the stop rule bounds the residual force at
/// 1e-8 m_i·g. f_th = 1e-6 m0·g sits two decades above the residual and, at the smallest g
/// of the reference scenes (0.01 m/s², m0·g = 1e-7 N), eight decades above the touching
/// pairs; a contact carrying less than 1e-6 m0·g changes no stress by more than 1e-6 of a
/// particle weight. δ_th = f_th/k is the overlap of a spring carrying f_th, so that the
/// two rules agree for a static contact (v_n = 0); the overlap rule keeps a contact whose
/// dashpot happens to cancel its spring, the force rule keeps side-wall reactions (zero
/// overlap by construction).
pub fn contact_threshold(m0: f64, g: f64, d0: f64, k: f64) -> ContactThreshold {
    let force = 1e-6 * m0 * g;
    let overlap = force / k;
    ContactThreshold {
        overlap,
        overlap_over_d0: overlap / d0,
        force,
        force_over_m0g: 1e-6,
        rule: "counts if overlap > delta_th or |fn| > f_th; f_th = 1e-6 m0 g, delta_th = f_th / k"
            .into(),
    }
}

fn mismatch(la: &str, lb: &str, message: String) -> Error {
    Error::Mismatch {
        a: la.to_string(),
        b: lb.to_string(),
        message,
    }
}

fn rel_close(x: f64, y: f64, eps: f64) -> bool {
    (x - y).abs() <= eps * x.abs().max(y.abs())
}

/// The physical parameters of a scene, (key, value) in the scene file's words: two
/// results differing in any of them are of different piles. Time step, integrator,
/// gravity ramp, method, stopping rule, neighbour list, jitter and the growth ramp of a
/// polydisperse pile are how a pile is computed, not which pile: comparing across them is
/// the point of `compare`.
pub fn physical_parameters(s: &Scene) -> Vec<(&'static str, String)> {
    let (p, m) = (&s.pile, &s.material);
    let f = |v: f64| format!("{v:?}");
    let poly = p.polydispersity.as_ref();
    vec![
        ("pile.slope", p.slope.to_string()),
        ("pile.l0", p.l0.to_string()),
        ("pile.base", format!("{:?}", p.base).to_lowercase()),
        ("pile.spacing_c", f(p.spacing_c)),
        ("pile.boundary_c", f(p.boundary_c)),
        (
            "pile.vacancies",
            format!(
                "[{}]",
                p.vacancies
                    .iter()
                    .map(|v| format!("row {} from_right {}", v.row, v.from_right))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
        (
            "pile.polydispersity.r",
            poly.map(|q| f(q.r)).unwrap_or_else(|| "none".into()),
        ),
        (
            "pile.polydispersity.seed",
            poly.map(|q| q.seed.to_string())
                .unwrap_or_else(|| "none".into()),
        ),
        ("material.d0", f(m.d0)),
        ("material.k_over_m", f(m.k_over_m)),
        ("material.gamma", f(m.gamma)),
        ("material.mass", f(m.mass)),
        ("material.clip_attractive", m.clip_attractive.to_string()),
        ("protocol.g", f(s.protocol.g)),
    ]
}

/// The physical parameters (`physical_parameters`) in which the scene.toml files of two
/// results differ, each with both values; empty when either file does not parse (the
/// summary's fields are checked anyway). The files are read as the schema says, without
/// the validation a scene gets before a run: a result is compared as it was computed.
fn physical_differences(a: &ResultSet, la: &str, b: &ResultSet, lb: &str) -> Vec<String> {
    let (Ok(sa), Ok(sb)) = (
        toml::from_str::<Scene>(&a.scene_toml),
        toml::from_str::<Scene>(&b.scene_toml),
    ) else {
        return Vec::new();
    };
    physical_parameters(&sa)
        .into_iter()
        .zip(physical_parameters(&sb))
        .filter(|(x, y)| x.1 != y.1)
        .map(|((key, x), (_, y))| format!("{key} = {x} in {la}, {y} in {lb}"))
        .collect()
}

/// The two results must describe the same pile: same scene, same physical parameters,
/// particles, rows, masses.
fn check_same_pile(a: &ResultSet, la: &str, b: &ResultSet, lb: &str) -> Result<()> {
    let (sa, sb) = (&a.summary, &b.summary);
    let diffs = physical_differences(a, la, b, lb);
    if !diffs.is_empty() {
        return Err(mismatch(
            la,
            lb,
            format!(
                "the results are of different piles (physical parameters differ in scene.toml): {}",
                diffs.join("; ")
            ),
        ));
    }
    if sa.scene != sb.scene {
        return Err(mismatch(
            la,
            lb,
            format!("different scenes: {:?} and {:?}", sa.scene, sb.scene),
        ));
    }
    if a.particles.len() != b.particles.len() {
        return Err(mismatch(
            la,
            lb,
            format!(
                "different particle counts: {} and {}",
                a.particles.len(),
                b.particles.len()
            ),
        ));
    }
    for (pa, pb) in a.particles.iter().zip(&b.particles) {
        if pa.id != pb.id || pa.row != pb.row || pa.index != pb.index || pa.fixed != pb.fixed {
            return Err(mismatch(
                la,
                lb,
                format!(
                    "particle ids do not match: id {} is row {} index {}{} in one and id {} row {} index {}{} in the other",
                    pa.id, pa.row, pa.index, if pa.fixed { " (fixed)" } else { "" },
                    pb.id, pb.row, pb.index, if pb.fixed { " (fixed)" } else { "" }
                ),
            ));
        }
    }
    for (name, x, y) in [
        ("g", sa.g, sb.g),
        ("d0", sa.d0, sb.d0),
        ("m0", sa.m0, sb.m0),
        ("l", sa.l, sb.l),
        ("mobile mass", sa.mass, sb.mass),
    ] {
        if !rel_close(x, y, 1e-9) {
            return Err(mismatch(
                la,
                lb,
                format!("different {name}: {x:e} and {y:e}"),
            ));
        }
    }
    Ok(())
}

/// Reject what would make the numbers meaningless: stress rows that do not follow the
/// particles, non-finite values, duplicate contacts.
fn check_sane(r: &ResultSet, label: &str) -> Result<()> {
    let bad = |file: &str, message: String| Error::Data {
        path: Path::new(label).join(file),
        message,
    };
    if r.stress.len() != r.particles.len() {
        return Err(bad(
            "stress.csv",
            format!(
                "{} rows for {} particles",
                r.stress.len(),
                r.particles.len()
            ),
        ));
    }
    for (s, p) in r.stress.iter().zip(&r.particles) {
        if s.id != p.id || s.row != p.row {
            return Err(bad(
                "stress.csv",
                format!(
                    "row of id {} (pile row {}) where id {} (pile row {}) was expected",
                    s.id, s.row, p.id, p.row
                ),
            ));
        }
        if !(s.sxx.is_finite() && s.szz.is_finite() && s.sxz.is_finite()) {
            return Err(bad(
                "stress.csv",
                format!("particle {} has a non-finite stress", s.id),
            ));
        }
    }
    for p in &r.particles {
        if !(p.x.is_finite() && p.z.is_finite() && p.d.is_finite() && p.d > 0.0) {
            return Err(bad(
                "particles.csv",
                format!("particle {} has a non-finite position or diameter", p.id),
            ));
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for c in &r.contacts {
        if !(c.overlap.is_finite() && c.fn_.is_finite() && c.fx.is_finite() && c.fz.is_finite()) {
            return Err(bad(
                "contacts.csv",
                format!("contact ({}, {}) has a non-finite value", c.i, c.j),
            ));
        }
        if c.i >= r.particles.len() || c.j >= r.particles.len() as i64 || c.j < WALL_RIGHT {
            return Err(bad(
                "contacts.csv",
                format!(
                    "contact ({}, {}) names a particle or wall that does not exist",
                    c.i, c.j
                ),
            ));
        }
        if c.j >= 0 && c.j as usize == c.i {
            return Err(bad(
                "contacts.csv",
                format!("contact of particle {} with itself", c.i),
            ));
        }
        if !seen.insert(observe::contact_key(c)) {
            return Err(bad(
                "contacts.csv",
                format!("contact ({}, {}) is listed twice", c.i, c.j),
            ));
        }
    }
    let s = &r.summary;
    for (name, v) in [
        ("g", s.g),
        ("d0", s.d0),
        ("m0", s.m0),
        ("l", s.l),
        ("mass", s.mass),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(
                "summary.json",
                format!("{name} must be a finite number > 0, got {v}"),
            ));
        }
    }
    Ok(())
}

/// Spring constant k of the scene (N/m), from the scene.toml beside the result; when it is
/// missing or unreadable, estimated from the static contacts as median(fn/overlap).
fn spring_constant(r: &ResultSet) -> f64 {
    if let Ok(sc) = Scene::from_toml_str(&r.scene_toml, "scene.toml", &[]) {
        return sc.material.k();
    }
    let mut ks: Vec<f64> = r
        .contacts
        .iter()
        .filter(|c| c.overlap > 0.0 && c.fn_ > 0.0)
        .map(|c| c.fn_ / c.overlap)
        .collect();
    ks.sort_by(f64::total_cmp);
    ks.get(ks.len() / 2).copied().unwrap_or(f64::INFINITY)
}

fn particle_ref(r: &ResultSet, id: usize) -> ParticleRef {
    let p = &r.particles[id];
    ParticleRef {
        id,
        row: p.row,
        index: p.index,
    }
}

fn contact_ref(r: &ResultSet, key: (i64, i64)) -> ContactRef {
    let i = particle_ref(r, key.0 as usize);
    if key.1 >= 0 {
        ContactRef {
            i,
            j: Some(particle_ref(r, key.1 as usize)),
            partner: "particle".into(),
        }
    } else {
        ContactRef {
            i,
            j: None,
            partner: match key.1 {
                WALL_BOTTOM => "bottom wall",
                WALL_LEFT => "left wall",
                WALL_RIGHT => "right wall",
                _ => "wall",
            }
            .into(),
        }
    }
}

/// Mean load of the lowest mobile row (m0·g), and the exact value: the weight of every
/// mobile particle at or above it, shared by its particles.
fn row1_load(r: &ResultSet) -> (usize, f64, f64) {
    let s = &r.summary;
    let unit = s.m0 * s.g;
    let Some(row1) = r.particles.iter().filter(|p| !p.fixed).map(|p| p.row).min() else {
        return (0, 0.0, 0.0);
    };
    let mut load = 0.0;
    for c in &r.contacts {
        let ri = r.particles[c.i].row;
        if c.j == WALL_BOTTOM {
            if ri == row1 {
                load += c.fz;
            }
        } else if c.j >= 0 {
            let rj = r.particles[c.j as usize].row;
            if ri == row1 && rj < row1 {
                load += c.fz;
            } else if rj == row1 && ri < row1 {
                load -= c.fz;
            }
        }
    }
    let n = r.particles.iter().filter(|p| p.row == row1).count().max(1) as f64;
    let carried: f64 = r
        .particles
        .iter()
        .filter(|p| !p.fixed && p.row >= row1)
        .map(|p| p.mass * s.g)
        .sum();
    (row1, load / n / unit, carried / n / unit)
}

fn side_info(r: &ResultSet, label: &str, source: &str) -> SideInfo {
    let s = &r.summary;
    let inv = observe::invariants(&r.particles, &r.contacts, s.g);
    let (row1, mean, expected) = row1_load(r);
    let d: Vec<f64> = r.particles.iter().map(|p| p.d).collect();
    let sig = observe::sigma(&d, &r.contacts);
    let unit = s.m0 * s.g / s.d0;
    let consistency = r
        .stress
        .iter()
        .zip(&sig)
        .map(|(f, c)| {
            (f.sxx - c[0])
                .abs()
                .max((f.szz - c[1]).abs())
                .max((f.sxz - c[2]).abs())
        })
        .fold(0.0, f64::max)
        / unit;
    SideInfo {
        label: label.to_string(),
        source: source.to_string(),
        engine: s.engine.clone(),
        engine_version: s.engine_version.clone(),
        integrator: s.integrator.clone(),
        dt: s.dt,
        steps: s.steps,
        converged: s.converged,
        converged_by: s.converged_by.clone(),
        invariants: inv,
        invariants_reported: s.invariants,
        row1,
        row1_mean_load: mean,
        row1_expected_load: expected,
        row1_load_error: if expected != 0.0 {
            (mean - expected).abs() / expected
        } else {
            mean.abs()
        },
        stress_consistency: consistency,
    }
}

/// Compare `a` and `b` (labels name them in errors and in the report).
pub fn compare_labeled(
    a: &ResultSet,
    la: &str,
    b: &ResultSet,
    lb: &str,
    tol: &ToleranceSet,
    mode: Mode,
) -> Result<Comparison> {
    check_sane(a, la)?;
    check_sane(b, lb)?;
    let requested = tol.name.clone();
    let mode = match mode {
        Mode::Full if !tol.per_particle => Mode::InvariantsOnly {
            reason: format!("tolerance set {:?} judges invariants only", tol.name),
        },
        m => m,
    };
    let effective;
    let tol = if matches!(mode, Mode::InvariantsOnly { .. }) && tol.per_particle {
        effective = tolerance::invariants_only();
        &effective
    } else {
        tol
    };
    check_same_pile(a, la, b, lb)?;
    let s = &a.summary;
    let (m0, g, d0) = (s.m0, s.g, s.d0);
    let stress_unit = m0 * g / d0;
    let force_unit = m0 * g;
    let n = a.particles.len();

    // Per-particle stress.
    let max_row = a.particles.iter().map(|p| p.row).max().unwrap_or(0);
    let mut row_scale = vec![0.0f64; max_row + 1];
    for r in [a, b] {
        for st in &r.stress {
            let m = st.sxx.abs().max(st.szz.abs()).max(st.sxz.abs());
            row_scale[st.row] = row_scale[st.row].max(m);
        }
    }
    let names = ["sxx", "szz", "sxz"];
    let mut stress = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let mut e = ComponentError {
            component: name.to_string(),
            max_abs: 0.0,
            worst_abs: None,
            max_rel: 0.0,
            worst_rel: None,
        };
        for id in 0..n {
            let (sa, sb) = (&a.stress[id], &b.stress[id]);
            let (xa, xb) = match k {
                0 => (sa.sxx, sb.sxx),
                1 => (sa.szz, sb.szz),
                _ => (sa.sxz, sb.sxz),
            };
            let diff = (xa - xb).abs();
            let abs = diff / stress_unit;
            let scale = row_scale[sa.row];
            let rel = if diff == 0.0 {
                0.0
            } else {
                diff / scale.max(f64::MIN_POSITIVE)
            };
            if abs > e.max_abs {
                e.max_abs = abs;
                e.worst_abs = Some(particle_ref(a, id));
            }
            if rel > e.max_rel {
                e.max_rel = rel;
                e.worst_rel = Some(particle_ref(a, id));
            }
        }
        stress.push(e);
    }

    // Row profiles and statistics.
    let stats_a = profile::row_stats(&a.stress);
    let stats_b = profile::row_stats(&b.stress);
    let mut rows = Vec::new();
    for (ra, rb) in stats_a.iter().zip(&stats_b) {
        let (mut dv, mut dh, mut dq) = (0.0f64, 0.0f64, 0.0f64);
        for (sa, sb) in a
            .stress
            .iter()
            .zip(&b.stress)
            .filter(|(x, _)| x.row == ra.row)
        {
            dv = dv.max((sa.v - sb.v).abs());
            dh = dh.max((sa.h - sb.h).abs());
            dq = dq.max((sa.q - sb.q).abs());
        }
        rows.push(RowComparison {
            row: ra.row,
            count: ra.count,
            scale: row_scale[ra.row] / stress_unit,
            max_dv: dv,
            max_dh: dh,
            max_dq: dq,
            mean_v_a: ra.mean_v,
            mean_v_b: rb.mean_v,
            std_v_a: ra.std_v,
            std_v_b: rb.std_v,
        });
    }

    // Contact networks.
    let k = spring_constant(a).min(spring_constant(b));
    let threshold = contact_threshold(m0, g, d0, k);
    let counted = |r: &ResultSet| -> (BTreeMap<(i64, i64), Contact>, usize) {
        let mut m = BTreeMap::new();
        let mut ignored = 0;
        for c in &r.contacts {
            if c.overlap > threshold.overlap || c.fn_.abs() > threshold.force {
                m.insert(observe::contact_key(c), *c);
            } else {
                ignored += 1;
            }
        }
        (m, ignored)
    };
    let (ca, ignored_a) = counted(a);
    let (cb, ignored_b) = counted(b);
    let only_in_a: Vec<ContactRef> = ca
        .keys()
        .filter(|k| !cb.contains_key(k))
        .map(|k| contact_ref(a, *k))
        .collect();
    let only_in_b: Vec<ContactRef> = cb
        .keys()
        .filter(|k| !ca.contains_key(k))
        .map(|k| contact_ref(a, *k))
        .collect();
    let in_both = ca.keys().filter(|k| cb.contains_key(k)).count();
    let union = ca.len() + cb.len() - in_both;
    let jaccard = if union == 0 {
        1.0
    } else {
        in_both as f64 / union as f64
    };
    let network = NetworkComparison {
        threshold,
        counted_a: ca.len(),
        counted_b: cb.len(),
        ignored_a,
        ignored_b,
        in_both,
        only_in_a,
        only_in_b,
        jaccard,
    };

    // Forces on shared contacts.
    let mut forces = ForceComparison {
        shared: in_both,
        max_abs: 0.0,
        worst_abs: None,
        max_rel: 0.0,
        worst_rel: None,
        rel_floor: tol.force_rel_floor,
    };
    for (key, x) in &ca {
        let Some(y) = cb.get(key) else { continue };
        let diff = (x.fn_ - y.fn_).abs();
        let abs = diff / force_unit;
        if abs > forces.max_abs {
            forces.max_abs = abs;
            forces.worst_abs = Some(contact_ref(a, *key));
        }
        let big = x.fn_.abs().max(y.fn_.abs());
        if big >= tol.force_rel_floor * force_unit && diff > 0.0 {
            let rel = diff / big;
            if rel > forces.max_rel {
                forces.max_rel = rel;
                forces.worst_rel = Some(contact_ref(a, *key));
            }
        }
    }

    let side_a = side_info(a, "A", la);
    let side_b = side_info(b, "B", lb);
    let full = mode == Mode::Full;
    let checks = build_checks(
        tol, full, &side_a, &side_b, &stress, &rows, &network, &forces,
    );
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| c.applied && !c.passed)
        .map(|c| c.name.clone())
        .collect();
    let (verdict, verdict_reason) = if !failed.is_empty() {
        (
            Verdict::Disagree,
            format!("{} check(s) failed: {}", failed.len(), failed.join("; ")),
        )
    } else {
        match &mode {
            Mode::Full => (
                Verdict::Agree,
                format!(
                    "every check of tolerance set {:?} passed, per particle and per contact",
                    tol.name
                ),
            ),
            Mode::InvariantsOnly { reason } => (
                Verdict::AgreeOnInvariantsOnly,
                format!(
                    "invariants and row statistics agree; per-particle and per-contact differences are reported but not judged: {reason}"
                ),
            ),
        }
    };
    Ok(Comparison {
        scene: s.scene.clone(),
        n_particles: n,
        m0,
        g,
        d0,
        stress_unit,
        force_unit,
        a: side_a,
        b: side_b,
        tolerance: tol.clone(),
        tolerance_requested: requested,
        mode,
        sensitivity: None,
        stress,
        rows,
        network,
        forces,
        fields: fields::field_difference(a, b),
        checks,
        failed,
        verdict,
        verdict_reason,
    })
}

#[allow(clippy::too_many_arguments)]
fn build_checks(
    tol: &ToleranceSet,
    full: bool,
    a: &SideInfo,
    b: &SideInfo,
    stress: &[ComponentError],
    rows: &[RowComparison],
    net: &NetworkComparison,
    forces: &ForceComparison,
) -> Vec<Check> {
    let mut out = Vec::new();
    let mut push =
        |name: String, value: f64, limit: f64, unit: &str, applied: bool, detail: String| {
            out.push(Check {
                name,
                value,
                limit,
                unit: unit.to_string(),
                applied,
                passed: value <= limit,
                detail,
            })
        };
    for side in [a, b] {
        let l = &side.label;
        push(
            format!("{l}: static state reached"),
            if side.converged { 0.0 } else { 1.0 },
            0.0,
            "",
            true,
            side.converged_by.clone(),
        );
        push(
            format!("{l}: base force = weight"),
            side.invariants.base_error,
            tol.base_error,
            "rel",
            true,
            format!(
                "base {:.10e} N, weight {:.10e} N",
                side.invariants.base_force, side.invariants.weight
            ),
        );
        push(
            format!("{l}: virial"),
            side.invariants.virial_error,
            tol.virial_error,
            "rel",
            true,
            String::new(),
        );
        push(
            format!("{l}: row-{} mean load", side.row1),
            side.row1_load_error,
            tol.row1_load,
            "rel",
            true,
            format!(
                "{:.10} m0 g, exact {:.10} m0 g",
                side.row1_mean_load, side.row1_expected_load
            ),
        );
        push(
            format!("{l}: stress.csv follows from contacts.csv"),
            side.stress_consistency,
            tol.stress_consistency,
            "m0 g/d0",
            true,
            String::new(),
        );
    }
    let (mut dmean, mut wmean) = (0.0f64, 0usize);
    let (mut dstd, mut wstd) = (0.0f64, 0usize);
    for r in rows {
        let dm = (r.mean_v_a - r.mean_v_b).abs();
        if dm > dmean {
            dmean = dm;
            wmean = r.row;
        }
        let ds = (r.std_v_a - r.std_v_b).abs();
        if ds > dstd {
            dstd = ds;
            wstd = r.row;
        }
    }
    push(
        "row mean V".into(),
        dmean,
        tol.row_mean_v,
        "S",
        true,
        format!("worst row {wmean}"),
    );
    push(
        "row std V".into(),
        dstd,
        tol.row_std_v,
        "S",
        true,
        format!("worst row {wstd}"),
    );
    for e in stress {
        push(
            format!("{} per particle", e.component),
            e.max_abs,
            tol.stress_abs,
            "m0 g/d0",
            full,
            e.worst_abs
                .map(|p| format!("worst {p}"))
                .unwrap_or_default(),
        );
        push(
            format!("{} per particle / row scale", e.component),
            e.max_rel,
            tol.stress_rel,
            "rel",
            full,
            e.worst_rel
                .map(|p| format!("worst {p}"))
                .unwrap_or_default(),
        );
    }
    for (name, f) in [
        (
            "profile V(X)",
            &(|r: &RowComparison| r.max_dv) as &dyn Fn(&RowComparison) -> f64,
        ),
        ("profile H(X)", &|r: &RowComparison| r.max_dh),
        ("profile Q(X)", &|r: &RowComparison| r.max_dq),
    ] {
        let (mut worst, mut wr) = (0.0f64, 0usize);
        for r in rows {
            if f(r) > worst {
                worst = f(r);
                wr = r.row;
            }
        }
        push(
            name.into(),
            worst,
            tol.profile_abs,
            "S",
            full,
            format!("worst row {wr}"),
        );
    }
    let first = |v: &[ContactRef]| {
        v.first()
            .map(|c| {
                format!(
                    "first: {c}{}",
                    if v.len() > 1 {
                        format!(" (+{} more)", v.len() - 1)
                    } else {
                        String::new()
                    }
                )
            })
            .unwrap_or_default()
    };
    push(
        "contacts only in A".into(),
        net.only_in_a.len() as f64,
        tol.unmatched_contacts as f64,
        "count",
        full,
        first(&net.only_in_a),
    );
    push(
        "contacts only in B".into(),
        net.only_in_b.len() as f64,
        tol.unmatched_contacts as f64,
        "count",
        full,
        first(&net.only_in_b),
    );
    push(
        "contact force |dfn|".into(),
        forces.max_abs,
        tol.force_abs,
        "m0 g",
        full,
        forces
            .worst_abs
            .as_ref()
            .map(|c| format!("worst {c}"))
            .unwrap_or_default(),
    );
    push(
        "contact force |dfn| / fn".into(),
        forces.max_rel,
        tol.force_rel,
        "rel",
        full,
        forces
            .worst_rel
            .as_ref()
            .map(|c| format!("worst {c}"))
            .unwrap_or_default(),
    );
    out
}

/// Options of `pilestress compare`.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    pub a: std::path::PathBuf,
    pub b: std::path::PathBuf,
    pub tolerance: Option<String>,
    pub sensitivity: Option<std::path::PathBuf>,
    /// Rerun the well-posedness check even if the scene declares the answer.
    pub remeasure: bool,
    pub jitter: f64,
    /// Seeds of the jittered reruns (default `sensitivity::DEFAULT_SEEDS`).
    pub seeds: Vec<u64>,
    pub json: Option<std::path::PathBuf>,
}

/// The tolerance set for a pair of results: the one asked for, else the scene's
/// `[compare] tolerance`, else identical-protocol when both used the same integrator and
/// cross-integrator when not.
pub fn choose_tolerance(asked: Option<&str>, a: &ResultSet, b: &ResultSet) -> Result<ToleranceSet> {
    if let Some(name) = asked {
        return tolerance::by_name(name);
    }
    if let Ok(sc) = Scene::from_toml_str(&a.scene_toml, "scene.toml", &[]) {
        if !sc.compare.tolerance.is_empty() {
            return tolerance::by_name(&sc.compare.tolerance);
        }
    }
    Ok(if a.summary.integrator == b.summary.integrator {
        tolerance::identical_protocol()
    } else {
        tolerance::cross_integrator()
    })
}

fn read_dir(dir: &Path) -> Result<ResultSet> {
    if !dir.is_dir() {
        return Err(Error::Read {
            path: dir.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such result directory"),
        });
    }
    ResultSet::read(dir)
}

/// `pilestress compare`: print the table, write compare.json; 0 agree, 2 disagree.
pub fn run_cli(o: &CompareOptions) -> Result<i32> {
    let (la, lb) = (o.a.display().to_string(), o.b.display().to_string());
    // The JSON goes only where --json says, and never over a file pilestress did not write:
    // checked before the (possibly long) well-posedness reruns.
    if let Some(p) = &o.json {
        crate::io::output::check_json_file(p)?;
    }
    let ra = read_dir(&o.a)?;
    let rb = read_dir(&o.b)?;
    let tol = choose_tolerance(o.tolerance.as_deref(), &ra, &rb)?;
    let mut sens = None;
    if let Some(path) = &o.sensitivity {
        let sc = Scene::load(path, &[])?;
        if sc.display_name() != ra.summary.scene {
            return Err(mismatch(
                &la,
                &path.display().to_string(),
                format!(
                    "the results are of scene {:?}, the scene file is {:?}",
                    ra.summary.scene,
                    sc.display_name()
                ),
            ));
        }
        sens = Some(sensitivity::assess(
            &sc,
            o.jitter,
            if o.seeds.is_empty() {
                &sensitivity::DEFAULT_SEEDS
            } else {
                &o.seeds
            },
            o.remeasure,
        )?);
    } else if let Ok(sc) = Scene::from_toml_str(&ra.scene_toml, &format!("{la}/scene.toml"), &[]) {
        sens = sensitivity::declared(&sc);
    }
    let mode = if let Some(s) = &sens {
        s.mode()
    } else {
        Mode::Full
    };
    let mut c = compare_labeled(&ra, &la, &rb, &lb, &tol, mode)?;
    if let Some(s) = sens {
        c = c.with_sensitivity(s);
    }
    print!("{}", report::render(&c));
    if let Some(json_path) = &o.json {
        let mut v = serde_json::to_value(&c)
            .map_err(|e| Error::Other(format!("cannot serialise the comparison: {e}")))?;
        if let Some(obj) = v.as_object_mut() {
            // Marks the file as pilestress's, so a later --json may replace it.
            obj.insert(
                "pilestress".into(),
                serde_json::Value::String(env!("CARGO_PKG_VERSION").into()),
            );
        }
        let mut bytes = serde_json::to_vec_pretty(&v)
            .map_err(|e| Error::Other(format!("cannot serialise the comparison: {e}")))?;
        bytes.push(b'\n');
        crate::io::write_file_atomic(json_path, &bytes)?;
        println!("  written {}", json_path.display());
    }
    Ok(if c.verdict == Verdict::Disagree { 2 } else { 0 })
}
