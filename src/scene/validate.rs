//! Validation of a loaded scene: ranges, consistency and what can never work (a pile that
//! cannot fit in memory, constants that overflow f64), each error naming its key.

use super::{Base, IntegratorKind, LawKind, Method, Scene, SLOPES};
use crate::error::{Error, Result};

impl Scene {
    /// Refuses constants whose forces, weights or stresses leave the range of f64: every
    /// scale a run computes with must be a normal number well inside it, or a force
    /// overflows to inf (or underflows to zero) and the run ends in NaN far from its cause.
    fn check_scales(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let m = &self.material;
        let n = self.particle_count() as f64;
        let k = m.k_over_m * m.mass;
        // The inputs themselves first, so the message names the key that is extreme, then
        // each derived scale with the key a user changes to move it.
        let scales = [
            ("material.k_over_m", "k/m", m.k_over_m),
            ("protocol.g", "g", self.protocol.g),
            ("material.d0", "d0", m.d0),
            ("material.mass", "the mass m0", m.mass),
            ("material.mass", "the spring constant k = (k/m) m0", k),
            ("material.mass", "the full-overlap force k d0", k * m.d0),
            (
                "material.mass",
                "the weight of the pile N m0 g",
                n * m.mass * self.protocol.g,
            ),
            (
                "material.mass",
                "the largest spring force N k d0",
                n * k * m.d0,
            ),
            (
                "protocol.g",
                "the weight of a particle m0 g",
                m.mass * self.protocol.g,
            ),
        ];
        const LO: f64 = 1e-200;
        const HI: f64 = 1e200;
        for (key, what, v) in scales {
            if !(v.is_finite() && (LO..=HI).contains(&v.abs())) {
                return Err(bad(
                    key,
                    format!("{what} would be {v:e}, outside [{LO:e}, {HI:e}]: forces and stresses would overflow or underflow f64"),
                ));
            }
        }
        Ok(())
    }

    /// Refuses a pile that cannot fit in memory, before anything is allocated.
    fn check_memory(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let n = self.particle_count();
        let need = memory_estimate(n, self.rows(), self.protocol.method);
        if let Some(avail) = available_memory() {
            if need > avail {
                return Err(bad(
                    "pile.l0",
                    format!(
                        "{} gives {n} particles, which need at least {:.1} GiB ({:?} method); this machine has {:.1} GiB available",
                        self.pile.l0,
                        need / 1073741824.0,
                        self.protocol.method,
                        avail / 1073741824.0
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Slope, size, spacings and bases of `[pile]`.
    fn check_pile(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let p = &self.pile;
        if !SLOPES.contains(&p.slope) {
            return Err(bad(
                "pile.slope",
                format!("must be 60 or 30, got {}", p.slope),
            ));
        }
        let min_l0 = if p.slope == 60 { 2 } else { 4 };
        if p.l0 < min_l0 || p.l0 > 20_000 {
            return Err(bad(
                "pile.l0",
                format!(
                    "must be between {min_l0} and 20000 for a {}° pile, got {}",
                    p.slope, p.l0
                ),
            ));
        }
        finite_in(bad, "pile.spacing_c", p.spacing_c, -0.5, 1.0)?;
        finite_in(bad, "pile.boundary_c", p.boundary_c, -0.5, 1.0)?;
        match p.base {
            Base::Bumpy if p.boundary_c != 0.0 => {
                return Err(bad(
                    "pile.boundary_c",
                    "applies to a flat base only (the bumpy base varies its spacing with pile.spacing_c)".into(),
                ))
            }
            Base::Flat if p.spacing_c != 0.0 => {
                return Err(bad(
                    "pile.spacing_c",
                    "applies to a bumpy base only (the flat base varies its boundary particles with pile.boundary_c)".into(),
                ))
            }
            _ => {}
        }
        Ok(())
    }

    /// `pile.vacancies` name existing, distinct, mobile particles; a polydispersity changes some diameter.
    fn check_vacancies_and_sizes(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let p = &self.pile;
        for (n, v) in p.vacancies.iter().enumerate() {
            let key = format!("pile.vacancies[{n}]");
            if v.row >= self.rows() {
                return Err(bad(
                    &key,
                    format!(
                        "row {} does not exist (the pile has rows 0..{})",
                        v.row,
                        self.rows() - 1
                    ),
                ));
            }
            if p.base == Base::Bumpy && v.row == 0 {
                return Err(bad(&key, "row 0 of a bumpy pile is the immobile base; remove a particle from row 1 or above".into()));
            }
            let len = self.row_len(v.row);
            if v.from_right == 0 || v.from_right > len {
                return Err(bad(&key, format!("from_right must be between 1 and {len} (row {} has {len} particles), got {}", v.row, v.from_right)));
            }
            if p.vacancies[..n].contains(v) {
                return Err(bad(&key, "the same particle is removed twice".into()));
            }
        }
        if let Some(poly) = &p.polydispersity {
            finite_in(bad, "pile.polydispersity.r", poly.r, 0.0, 0.5)?;
            // A size spread that rounds away (d0 (1 ± r/2) == d0 in f64) or a growth of
            // zero steps would leave the pile monodisperse while the scene says otherwise.
            let d = self.material.d0;
            if d * (1.0 + 0.5 * poly.r) == d {
                return Err(bad(
                    "pile.polydispersity.r",
                    format!(
                        "{} changes no diameter (d0 (1 + r/2) rounds to d0): the pile would stay monodisperse; remove [pile.polydispersity] or give r > 0",
                        poly.r
                    ),
                ));
            }
            if poly.ramp_steps == 0 {
                return Err(bad(
                    "pile.polydispersity.ramp_steps",
                    "must be at least 1 (the diameters grow over this many steps)".into(),
                ));
            }
        }
        Ok(())
    }

    /// `[material]`: positive scales, an underdamped contact.
    fn check_material(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let m = &self.material;
        positive(bad, "material.d0", m.d0)?;
        positive(bad, "material.k_over_m", m.k_over_m)?;
        positive(bad, "material.mass", m.mass)?;
        if !(m.gamma.is_finite() && m.gamma >= 0.0) {
            return Err(bad(
                "material.gamma",
                format!("must be a finite number >= 0, got {}", m.gamma),
            ));
        }
        // A hertz_kn on a linear scene would be silently unused: an error, so that a
        // script that forgot `law = "hertz"` never reports a linear pile as Hertzian.
        match (m.law, m.hertz_kn) {
            (LawKind::Hertz, None) => {
                return Err(bad(
                    "material.hertz_kn",
                    "is required with law = \"hertz\" (KN of f = KN sqrt(R_eff delta) delta, Pa)"
                        .into(),
                ))
            }
            (LawKind::Hertz, Some(kn)) => positive(bad, "material.hertz_kn", kn)?,
            (LawKind::Linear, Some(_)) => {
                return Err(bad(
                    "material.hertz_kn",
                    "is used only with law = \"hertz\"; set material.law = \"hertz\" or remove it"
                        .into(),
                ))
            }
            (LawKind::Linear, None) => {}
        }
        // Against an immobile partner the contact is an oscillator with omega0² = k/m and
        // damping gamma/2; two mobile particles have omega0² = 2k/m and damping gamma. The
        // collision must be underdamped in both cases, or t_c and ε do not exist.
        if m.gamma * m.gamma >= 2.0 * m.k_over_m {
            return Err(bad(
                "material.gamma",
                format!(
                    "{} 1/s overdamps the contact (gamma² must be below 2 k/m = {:e})",
                    m.gamma,
                    2.0 * m.k_over_m
                ),
            ));
        }
        Ok(())
    }

    /// `[friction]`: a coefficient and constants that make a contact law.
    fn check_friction(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let f = &self.friction;
        if !(f.mu.is_finite() && f.mu >= 0.0) {
            return Err(bad(
                "friction.mu",
                format!("must be a finite number >= 0, got {}", f.mu),
            ));
        }
        if f.mu > 0.0 {
            // Friction is path-dependent: the static state depends on how the contacts were
            // loaded (the history), and no energy exists to minimise.
            if self.protocol.method == Method::Static {
                return Err(bad(
                    "protocol.method",
                    "\"static\" cannot run a frictional scene (friction.mu > 0): the tangential forces depend on the loading path, which only MD follows; use \"md\"".into(),
                ));
            }
            if self.protocol.integrator == IntegratorKind::Gear5 {
                return Err(bad(
                    "protocol.integrator",
                    "\"gear5\" does not integrate the rotation of a frictional scene (friction.mu > 0); use \"verlet\" (LAMMPS's nve/sphere) or \"leapfrog\" (YADE's)".into(),
                ));
            }
        }
        if let Some(kt) = f.kt {
            positive(bad, "friction.kt", kt)?;
        }
        if !(f.gamma_t_ratio.is_finite() && f.gamma_t_ratio >= 0.0) {
            return Err(bad(
                "friction.gamma_t_ratio",
                format!("must be a finite number >= 0, got {}", f.gamma_t_ratio),
            ));
        }
        Ok(())
    }

    /// `[protocol]`: gravity, time step, ramp and step limits, jitter, static stages.
    fn check_protocol(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let m = &self.material;
        let pr = &self.protocol;
        if !(pr.g.is_finite() && pr.g > 0.0) {
            return Err(bad(
                "protocol.g",
                format!("must be a finite number > 0, got {}", pr.g),
            ));
        }
        positive(bad, "protocol.dt", pr.dt)?;
        if pr.max_steps == 0 {
            return Err(bad("protocol.max_steps", "must be at least 1".into()));
        }
        if pr.ramp_steps >= pr.max_steps {
            return Err(bad(
                "protocol.ramp_steps",
                format!(
                    "{} is not below protocol.max_steps = {}",
                    pr.ramp_steps, pr.max_steps
                ),
            ));
        }
        if !(pr.jitter.is_finite() && pr.jitter >= 0.0 && pr.jitter < 0.01 * m.d0) {
            return Err(bad(
                "protocol.jitter",
                format!("must be between 0 and d0/100, got {}", pr.jitter),
            ));
        }
        if pr.static_stages == 0 || pr.static_stages > 100_000 {
            return Err(bad(
                "protocol.static_stages",
                format!("must be between 1 and 100000, got {}", pr.static_stages),
            ));
        }
        Ok(())
    }

    /// `[static]`: positive thresholds, a first check before the step limit.
    fn check_stop(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let pr = &self.protocol;
        let s = &self.stop;
        positive(bad, "static.ke_over_pe", s.ke_over_pe)?;
        positive(bad, "static.residual", s.residual)?;
        positive(bad, "static.stress_change", s.stress_change)?;
        if s.check_every == 0 {
            return Err(bad("static.check_every", "must be at least 1".into()));
        }
        if s.check_every > pr.max_steps {
            return Err(bad(
                "static.check_every",
                format!(
                    "{} is beyond protocol.max_steps = {}: the run would end before its first static check",
                    s.check_every, pr.max_steps
                ),
            ));
        }
        Ok(())
    }

    /// Every check of a loaded scene, each error naming its key.
    pub(super) fn validate(&self) -> Result<()> {
        let origin: &str = &self.origin;
        let bad = |key: &str, message: String| Error::SceneKey {
            path: origin.to_string(),
            key: key.to_string(),
            message,
        };
        check_name(&bad, &self.scene.name)?;
        self.check_pile(&bad)?;
        self.check_vacancies_and_sizes(&bad)?;
        self.check_material(&bad)?;
        self.check_friction(&bad)?;
        self.check_protocol(&bad)?;
        self.check_stop(&bad)?;
        if !self.compare.tolerance.is_empty()
            && !crate::compare::tolerance::NAMES.contains(&self.compare.tolerance.as_str())
        {
            return Err(bad(
                "compare.tolerance",
                format!(
                    "unknown tolerance set {:?}; known sets: {}",
                    self.compare.tolerance,
                    crate::compare::tolerance::NAMES.join(", ")
                ),
            ));
        }
        self.check_scales(&bad)?;
        self.check_memory(&bad)?;
        finite_in(&bad, "neighbor.skin", self.neighbor.skin, 1e-3, 2.0)?;
        if !["", "yes", "no"].contains(&self.compare.well_posed.as_str()) {
            return Err(bad(
                "compare.well_posed",
                format!(
                    "must be \"yes\", \"no\" or empty, got {:?}",
                    self.compare.well_posed
                ),
            ));
        }
        Ok(())
    }
}

/// Bytes a run of a pile of `n` particles needs at least: the MD state and neighbour list
/// take ~300 bytes a particle (measured by `bench`); the quasi-static solver's profile
/// Cholesky holds 2n rows of a band about 2·(2 rows + 2) wide. A rough lower bound: a scene
/// above it cannot run, one below may still be slow.
pub fn memory_estimate(n: usize, rows: usize, method: Method) -> f64 {
    let md = 400.0 * n as f64;
    match method {
        Method::Md => md,
        Method::Static => md + 8.0 * 2.0 * n as f64 * 2.0 * (2.0 * rows as f64 + 2.0),
    }
}

/// Memory available to a new allocation (MemAvailable of /proc/meminfo), if the system says.
fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// `scene.name` names result folders (`pin`, `export --all`, `figures`): it must not steer a
/// path out of the folder it is written into, nor hide it (a leading dot).
fn check_name(bad: &dyn Fn(&str, String) -> Error, name: &str) -> Result<()> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '+');
    if name.len() > 128 {
        return Err(bad(
            "scene.name",
            format!("is {} characters long; at most 128", name.len()),
        ));
    }
    if let Some(c) = name.chars().find(|&c| !ok_char(c)) {
        return Err(bad(
            "scene.name",
            format!(
                "{name:?} contains {c:?}: a scene name names a folder, so it may hold only letters, digits and _ - . + (no path separators or spaces)"
            ),
        ));
    }
    if name.starts_with('.') {
        return Err(bad(
            "scene.name",
            format!("{name:?} starts with a dot (\"..\" or a hidden folder); start it with a letter or digit"),
        ));
    }
    Ok(())
}

fn positive(bad: &dyn Fn(&str, String) -> Error, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(key, format!("must be a finite number > 0, got {v}")))
    }
}

fn finite_in(
    bad: &dyn Fn(&str, String) -> Error,
    key: &str,
    v: f64,
    lo: f64,
    hi: f64,
) -> Result<()> {
    if v.is_finite() && v >= lo && v < hi {
        Ok(())
    } else {
        Err(bad(key, format!("must be in [{lo}, {hi}), got {v}")))
    }
}
