//! The paper's linear law, Eqs. (1)–(2): f = k δ − mu v_n.

use super::{Deck, Lanes, NormalLaw};

/// Spring k (N/m) and dashpot mu (kg/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linear {
    pub k: f64,
    pub mu: f64,
}

impl NormalLaw for Linear {
    #[inline(always)]
    fn force<V: Lanes>(&self, delta: V, vn: V, _reff: V) -> V {
        V::splat(self.k).mul(delta).sub(V::splat(self.mu).mul(vn))
    }

    fn energy(&self, delta: f64, _reff: f64) -> f64 {
        0.5 * self.k * delta * delta
    }

    fn stiffness(&self, _delta: f64, _reff: f64) -> f64 {
        self.k
    }

    fn reference_stiffness(&self) -> f64 {
        self.k
    }

    /// For the close-packed triangular lattice the dynamical matrix at the zone-boundary M
    /// point has eigenvalue 6 k/m, the largest of any mode (coordination 6); its damping
    /// ratio is mu ω / (2k).
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64) {
        let w = (6.0 * self.k / m_min).sqrt();
        (w, self.mu * w / (2.0 * self.k))
    }

    fn deck(&self) -> Deck {
        Deck {
            variables: vec![("k", self.k), ("mu", self.mu)],
            lammps_granular: "hooke ${k} ${mu} tangential linear_nohistory 0 0 damping velocity",
            liggghts_model: "model hooke/stiffness tangential no_history",
            liggghts_keywords: "absolute_damping on tangential_damping off",
            liggghts_properties: vec![
                ("kn", "kn", Some(self.k)),
                ("kt", "kt", None),
                ("gn", "gamman_abs", Some(self.mu)),
                ("gt", "gammat_abs", None),
                ("cf", "coefficientFriction", None),
            ],
            comment: vec![("spring k", self.k, "N/m"), ("dashpot mu", self.mu, "kg/s")],
            yade: vec![
                ("K", self.k, "spring constant k = (k/m) m0 (N/m)"),
                ("MU", self.mu, "dashpot mu = gamma m0 (kg/s)"),
            ],
            formula: "F_n = k delta - mu v_n",
            lammps_pair_pe: (
                "pair PE as sum f_n^2/(2k) (no overlap per contact in LAMMPS)",
                "c_fn2/(2*v_k)".into(),
            ),
            liggghts_pair_pe: (
                "# tallies no energy, so the pair PE is the lower bound k (sum delta)(mean delta)/2 <= sum k delta^2/2\n# (Cauchy-Schwarz): KE/PE is overestimated, the criterion is stricter, never looser.",
                "0.5*v_k*c_dsum*c_dave".into(),
            ),
            wall_energy: "0.5*v_k*v_pen^2",
            wall_force: "(v_k*v_pen-v_mu*vy)",
        }
    }
}
