//! The frictional YADE deck: the same driver with its contact law given a tangential part.
//! The frictionless driver text is not touched (its decks keep their bytes); a frictional
//! deck's driver.py is that text with the anchored replacements below, each one checked.
//!
//! Law (measured on 2023.02a, see README "Tangential models"): `Law2_ScGeom_LudingPhys_Basic`
//! with frictionAngle = atan(mu) and ks = friction.kt has an incremental tangential spring
//! ks with a Coulomb limit |f_s| ≤ mu |F_n| (F_n dashpot included): its normal law stays the
//! paper's, exactly. It has no tangential dashpot parameter (friction.gamma_t_ratio does not
//! apply). Spheres rotate about y (blockedDOFs "yXZ") with the scene's inertia set directly
//! (a disc's m d²/8 or a sphere's m d²/10). The flat floor is a frictionless script force,
//! so frictional scenes need a bumpy base.

use crate::error::{Error, Result};
use crate::scene::Scene;

/// (anchor in driver.py, replacement): each anchor must occur exactly once.
const PATCHES: [(&str, &str); 5] = [
    (
        "ks=K, PhiF=1.0, G0=MU,\n                  frictionAngle=0.0,",
        "ks=KT, PhiF=1.0, G0=MU,\n                  frictionAngle=math.atan(MU_F),",
    ),
    (
        "\"xyXYZ\" if XHELD[i] else \"yXYZ\"",
        "\"xyXZ\" if XHELD[i] else \"yXZ\"\n        b.state.inertia = Vector3(1.0, 1.0, 1.0) * (INERTIA_F * b.state.mass * 4.0 * R[i] * R[i])",
    ),
    (
        "F = I.phys.normalForce  # force on id2",
        "F = I.phys.normalForce + I.phys.shearForce  # force on id2 (normal + tangential)",
    ),
    // The static test reads YADE's own forces of the last step (normal and tangential): the
    // script's frictionless re-evaluation would leave the tangential forces out.
    (
        "def current_contacts():\n",
        "def current_contacts():\n    return yade_forces() + floor_contacts()\n\n\ndef current_contacts_normal():\n",
    ),
    (
        "def floor_contacts():\n",
        "def yade_forces():\n    out = []\n    for I in O.interactions:\n        if not I.isReal or (FIXED[I.id1] and FIXED[I.id2]) or not I.geom.penetrationDepth > 0.0:\n            continue\n        n = I.geom.normal\n        F = I.phys.normalForce + I.phys.shearForce\n        out.append((I.id1, I.id2, n[0], n[1], n[2], I.geom.penetrationDepth, -F[0], -F[1], -F[2]))\n    return out\n\n\ndef floor_contacts():\n",
    ),
];

/// The driver of a frictional scene.
pub fn driver(base: &str) -> String {
    let mut s = base.to_string();
    for (from, to) in PATCHES {
        debug_assert_eq!(s.matches(from).count(), 1, "driver.py anchor {from:?}");
        s = s.replacen(from, to, 1);
    }
    s
}

/// Frictional scenes YADE cannot run as pilestress models them.
pub fn check(scene: &Scene) -> Result<()> {
    if scene.friction.is_off() {
        return Ok(());
    }
    if scene.pile.base == crate::scene::Base::Flat {
        return Err(Error::SceneKey {
            path: scene.origin.to_string(),
            key: "friction.mu".into(),
            message: "with a flat base is not supported by the YADE adapter: its floor is a frictionless \
                      force of the script (a YADE Wall loses the Luding spring force); use a bumpy base"
                .into(),
        });
    }
    Ok(())
}

/// The parameters a frictional params.py adds (nothing for a frictionless scene).
pub fn params(scene: &Scene, k: f64) -> String {
    use crate::engines::process::python_num as num;
    let f = &scene.friction;
    if f.is_off() {
        return String::new();
    }
    format!(
        "MU_F = {}  # Coulomb coefficient: frictionAngle = atan(MU_F)\nKT = {}  # tangential spring ks (N/m)\nINERTIA_F = {}  # I / (m d^2) (no tangential dashpot in this law)\n",
        num(f.mu),
        num(f.kt(k)),
        num(f.inertia.factor())
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_anchor_occurs_once() {
        for (from, _) in super::PATCHES {
            assert_eq!(super::super::DRIVER.matches(from).count(), 1, "{from:?}");
        }
    }
}
