//! The paper's contact law, Eqs. (1)–(2): f_n = k δ − mu v_n along the normal, with
//! δ = (d_i + d_j)/2 − r_ij > 0 the overlap and v_n = (v_j − v_i)·n_ij (negative when
//! approaching). Positive f_n repels.

/// Spring and dashpot constants, shared by particle pairs and walls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Spring constant k (N/m).
    pub k: f64,
    /// Dashpot coefficient mu (kg/s).
    pub mu: f64,
    /// Clip the force at zero when the dashpot would pull (LAMMPS's `limit_damping`).
    pub clip: bool,
}

impl ContactLaw {
    /// Normal force magnitude (N, positive repels) for overlap `delta` (m) and normal
    /// relative velocity `vn` (m/s).
    #[inline(always)]
    pub fn normal_force(&self, delta: f64, vn: f64) -> f64 {
        let f = self.k * delta - self.mu * vn;
        if self.clip {
            f.max(0.0)
        } else {
            f
        }
    }
}
