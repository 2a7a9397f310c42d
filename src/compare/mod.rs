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
//!
//! The rooms: `types` (what a comparison holds), `inputs` (same pile, sane files),
//! `metrics` (the numbers), `checks` (the checks and the verdict), `report` (the table).

mod checks;
pub mod fields;
mod inputs;
mod metrics;
pub mod models;
pub mod report;
pub mod sensitivity;
pub mod tolerance;
mod types;

pub use inputs::physical_parameters;
pub use metrics::contact_threshold;
pub use tolerance::ToleranceSet;
pub use types::*;

use crate::error::{Error, Result};
use crate::io::ResultSet;
use crate::scene::Scene;
use inputs::mismatch;
use std::path::Path;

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

/// Compare `a` and `b` (labels name them in errors and in the report).
pub fn compare_labeled(
    a: &ResultSet,
    la: &str,
    b: &ResultSet,
    lb: &str,
    tol: &ToleranceSet,
    mode: Mode,
) -> Result<Comparison> {
    inputs::check_sane(a, la)?;
    inputs::check_sane(b, lb)?;
    let requested = tol.name.clone();
    let mode = match mode {
        Mode::Full if !tol.per_particle => Mode::InvariantsOnly {
            reason: format!("tolerance set {:?} judges invariants only", tol.name),
        },
        m => m,
    };
    let (rule, model_forced, mode) = model_rule(a, la, b, tol, mode);
    let effective;
    let tol = if matches!(mode, Mode::InvariantsOnly { .. }) && tol.per_particle {
        effective = tolerance::ToleranceSet {
            fixed_step: tol.fixed_step,
            ..tolerance::invariants_only()
        };
        &effective
    } else {
        tol
    };
    inputs::check_same_pile(a, la, b, lb)?;
    let s = &a.summary;
    let (m0, g, d0) = (s.m0, s.g, s.d0);
    let stress_unit = m0 * g / d0;
    let force_unit = m0 * g;

    let row_scale = metrics::row_scales(a, b);
    let stress = metrics::stress_errors(a, b, &row_scale, stress_unit);
    let rows = metrics::row_comparisons(a, b, &row_scale, stress_unit);

    let k = metrics::spring_constant(a).min(metrics::spring_constant(b));
    let threshold = contact_threshold(m0, g, d0, k);
    let (ca, ignored_a) = metrics::counted_contacts(a, &threshold);
    let (cb, ignored_b) = metrics::counted_contacts(b, &threshold);
    let network = metrics::network_comparison(a, (&ca, ignored_a), (&cb, ignored_b), threshold);
    let forces = metrics::force_comparison(
        a,
        &ca,
        &cb,
        network.in_both,
        tol.force_rel_floor,
        force_unit,
    );

    let side_a = metrics::side_info(a, "A", la);
    let side_b = metrics::side_info(b, "B", lb);
    let full = mode == Mode::Full;
    let mut checks = checks::build_checks(
        tol,
        full,
        (&side_a, &side_b),
        &stress,
        &rows,
        &network,
        &forces,
    );
    if tol.fixed_step {
        let state = metrics::particle_state_diff(a, b, d0, force_unit);
        checks.extend(checks::fixed_step_checks(
            tol,
            full,
            (&side_a, &side_b),
            &state,
        ));
    }
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| c.applied && !c.passed)
        .map(|c| c.name.clone())
        .collect();
    let (mut verdict, mut verdict_reason) = checks::verdict(&failed, &mode, tol);
    let mut failed = failed;
    let deviation = models::deviation(&stress, &rows);
    if model_forced {
        (verdict, verdict_reason) =
            models::judge(&rule, deviation, verdict, verdict_reason, &mut failed);
    }
    Ok(Comparison {
        scene: s.scene.clone(),
        n_particles: a.particles.len(),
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
        model: rule,
        deviation,
    })
}

/// The known model differences of `a`'s and `b`'s engines on their scene (`models`), and
/// whether they change the compared state: then the per-particle verdict moves onto the
/// measured band (reported, never hidden by a tolerance) and the checks judge invariants.
fn model_rule(
    a: &ResultSet,
    la: &str,
    b: &ResultSet,
    tol: &ToleranceSet,
    mode: Mode,
) -> (models::PairRule, bool, Mode) {
    let rule = Scene::from_toml_str(&a.scene_toml, &format!("{la}/scene.toml"), &[])
        .map(|sc| {
            let step = tol.fixed_step.then_some(a.summary.steps);
            models::rule(&a.summary.engine, &b.summary.engine, &sc, step)
        })
        .unwrap_or_default();
    let forced = rule.changes_state(tol.fixed_step);
    let mode = match mode {
        Mode::Full if forced => Mode::InvariantsOnly {
            reason: format!(
                "model difference ({}): the per-particle deviation is the models', not judged by the tolerance set",
                rule.names()
            ),
        },
        m => m,
    };
    (rule, forced, mode)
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
    } else if tol.fixed_step {
        // At a fixed step the state is a function of the protocol: whether the static
        // state is unique does not matter there.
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
