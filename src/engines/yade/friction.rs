//! The frictional YADE deck: the same driver (it models friction when params.py defines
//! MU_F), with the parameters below.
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
