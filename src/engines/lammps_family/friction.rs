//! The tangential part of the LAMMPS-family decks: what a frictional scene (`[friction]`
//! with mu > 0) adds to a deck, and nothing for a frictionless one, whose decks keep their
//! bytes.
//!
//! LAMMPS: `tangential linear_history KT XGT MU` in `pair_coeff` and in `fix wall/gran`
//! (KT = friction.kt, XGT = friction.gamma_t_ratio, MU = friction.mu), `fix nve/sphere disc`
//! (I = m d²/8) or plain `fix nve/sphere` (I = m d²/10). Measured on Debian's 29 Sep 2021
//! build: `compute pair/local ... p1 p2 p3 p4` gives the tangential force on the first atom
//! (p1..p3) and its magnitude (p4), while `fx fy fz` are the normal part only; `fix
//! wall/gran ... contacts` gives per atom the contact flag, the wall's force (x, y, z), the
//! contact point and the radius.
//!
//! LIGGGHTS 3.8: `model hooke/stiffness tangential history` with kt, gammat_abs = XGT · ETA,
//! coefficientFriction = MU and `tangential_damping on`; its `fix nve/sphere` integrates a
//! sphere's inertia only (a `disc` keyword is "Illegal fix nve/sphere command").

use crate::engines::process::exp_num as num;
use crate::error::{Error, Result};
use crate::scene::{Friction, Inertia, Scene};
use std::fmt::Write as _;

/// Relative margin under which |f_t| = mu f_n counts as sliding in a peer's dump: at a
/// static state the final force re-evaluation (full-step velocities, no history update)
/// moves the dashpot parts of f_n and f_t by ~1e-12 relative (velocities ~1e-14 m/s), so a
/// truncated contact reads within 1e-12 of the limit and a sticking one is far below it.
pub const SLIDING_MARGIN: f64 = 1e-9;

/// The scene's friction, or None when it is frictionless.
pub(crate) fn of(scene: &Scene) -> Option<&Friction> {
    (!scene.friction.is_off()).then_some(&scene.friction)
}

/// The LAMMPS `granular` model text of the scene: the law's own (frictionless) text, or
/// with friction its `tangential` part replaced by `linear_history ${kt} ${xgt} ${muf}`
/// (variables written by `variables`).
pub(crate) fn lammps_granular(scene: &Scene) -> Result<String> {
    let law = crate::scene::build::contact_law(scene);
    let text = law.lammps_granular();
    if of(scene).is_none() {
        return Ok(text);
    }
    // "<normal> tangential <model> <coeffs...> damping <model> [limit_damping]"
    let (normal, rest) = text
        .split_once(" tangential ")
        .ok_or_else(|| bad_fragment(&text))?;
    let (_, tail) = rest
        .split_once(" damping ")
        .ok_or_else(|| bad_fragment(&text))?;
    Ok(format!(
        "{normal} tangential linear_history ${{kt}} ${{xgt}} ${{muf}} damping {tail}"
    ))
}

fn bad_fragment(text: &str) -> Error {
    Error::Engine {
        engine: "lammps".into(),
        message: format!(
            "the contact law's LAMMPS text {text:?} has no `tangential ... damping ...` part to put friction into"
        ),
        log_tail: String::new(),
    }
}

/// `variable kt/xgt/muf equal ...` of a frictional scene (nothing otherwise).
pub(crate) fn variables(s: &mut String, scene: &Scene) {
    if let Some(f) = of(scene) {
        let kt = f.kt(scene.material.k());
        let _ = writeln!(
            s,
            "# Friction: tangential spring kt (N/m), dashpot xgt * mu, Coulomb coefficient muf"
        );
        let _ = writeln!(s, "variable        kt equal {}", num(kt));
        let _ = writeln!(s, "variable        xgt equal {}", num(f.gamma_t_ratio));
        let _ = writeln!(s, "variable        muf equal {}", num(f.mu));
    }
}

/// The integrating fix of LAMMPS's mobile particles: `nve` without friction (no rotation),
/// `nve/sphere disc` or `nve/sphere` with it.
pub(crate) fn lammps_integrate_fix(scene: &Scene) -> &'static str {
    match of(scene).map(|f| f.inertia) {
        None => "nve",
        Some(Inertia::Disc) => "nve/sphere disc",
        Some(Inertia::Sphere) => "nve/sphere",
    }
}

/// LIGGGHTS has a sphere's inertia only: a frictional scene must ask for it.
pub(crate) fn liggghts_check(scene: &Scene) -> Result<()> {
    let Some(f) = of(scene) else { return Ok(()) };
    let refuse = |key: &str, message: &str| Error::SceneKey {
        path: scene.origin.to_string(),
        key: key.into(),
        message: message.into(),
    };
    if f.inertia == Inertia::Disc {
        return Err(refuse(
            "friction.inertia",
            "is \"disc\", but LIGGGHTS 3.8's fix nve/sphere integrates a sphere's inertia I = m d^2/10 only \
             (it has no disc keyword); run LIGGGHTS with --set friction.inertia=sphere and compare it with \
             engines under the same setting (the inertia is part of the model, never swapped silently)",
        ));
    }
    if scene.pile.base == crate::scene::Base::Flat {
        return Err(refuse(
            "pile.base",
            "is \"flat\" with friction: the LIGGGHTS adapter cannot read its wall's tangential force \
             (pair/gran/local lists particle pairs only), so a frictional pile runs in LIGGGHTS on a bumpy base only",
        ));
    }
    Ok(())
}

/// LIGGGHTS per-type-pair properties and model keywords of a frictional scene, replacing
/// the law's zero tangential constants: kt, gammat_abs = XGT · ETA, coefficientFriction.
pub(crate) fn liggghts_properties(
    scene: &Scene,
    props: &mut [(&'static str, &'static str, Option<f64>)],
) {
    let Some(f) = of(scene) else { return };
    let m = &scene.material;
    for p in props.iter_mut() {
        match p.1 {
            "kt" => p.2 = Some(f.kt(m.k())),
            "gammat_abs" => p.2 = Some(f.gamma_t_ratio * m.mu()),
            "coefficientFriction" => p.2 = Some(f.mu),
            _ => {}
        }
    }
}

/// LIGGGHTS model names and keywords with the tangential model switched to `history` and
/// its damping on (frictionless: unchanged).
pub(crate) fn liggghts_model(scene: &Scene, names: &str, keywords: &str) -> (String, String) {
    if of(scene).is_none() {
        return (names.to_string(), keywords.to_string());
    }
    (
        names.replace("tangential no_history", "tangential history"),
        keywords.replace("tangential_damping off", "tangential_damping on"),
    )
}

/// The tangential component of a peer contact (whose fx, fz are the total force on i):
/// f_t = f · t with t = (−n_z, n_x), and whether it is at the Coulomb limit.
pub(crate) fn set_tangential(c: &mut crate::observe::Contact, mu: f64) {
    c.ft = -c.fx * c.nz + c.fz * c.nx;
    c.sliding = mu > 0.0 && c.ft.abs() >= mu * c.fn_.abs() * (1.0 - SLIDING_MARGIN);
}
