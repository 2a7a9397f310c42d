//! The Hertz normal law exactly as LAMMPS's `pair_style granular` computes
//! `pair_coeff * * hertz KN ETA tangential linear_nohistory 0 0 damping velocity`
//! (pair_granular.cpp, 2021): a = sqrt(R_eff δ), f = KN a δ − ETA v_n, with
//! R_eff = r_i r_j/(r_i + r_j) for two particles and r_i against a flat wall (LAMMPS's
//! `fix wall/gran granular` with a plane, LIGGGHTS's `is_wall ? radi`), ETA = the scene's
//! dashpot mu = gamma m0.

use super::{Deck, Lanes, NormalLaw};

/// Hertz constant KN (Pa), dashpot mu (kg/s), and the two overlaps that give the law its
/// scales (a Hertz contact has no stiffness of its own): `delta_ref`, the overlap of a
/// contact carrying the weight of the pile's tallest column, and `delta_max`, an overlap
/// no contact of the scene exceeds (see `build::contact_law`), both at `r_bound`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hertz {
    pub kn: f64,
    pub mu: f64,
    /// The largest effective radius of a contact of the scene (m).
    pub r_bound: f64,
    pub delta_ref: f64,
    pub delta_max: f64,
}

impl Hertz {
    /// The overlap at which a contact of effective radius `reff` carries the force `f`
    /// (at rest): δ = (f/(KN √R))^(2/3).
    pub fn overlap_at(kn: f64, reff: f64, f: f64) -> f64 {
        (f / (kn * reff.sqrt())).powf(2.0 / 3.0)
    }
}

impl NormalLaw for Hertz {
    const USES_REFF: bool = true;

    /// LAMMPS's operations in its order: a = sqrt(dR), knfac·δ = (KN a) δ, minus ETA v_n.
    #[inline(always)]
    fn force<V: Lanes>(&self, delta: V, vn: V, reff: V) -> V {
        let a = delta.mul(reff).sqrt();
        V::splat(self.kn)
            .mul(a)
            .mul(delta)
            .sub(V::splat(self.mu).mul(vn))
    }

    /// ∫₀^δ KN √R s^(3/2) ds = (2/5) KN √(R δ) δ².
    fn energy(&self, delta: f64, reff: f64) -> f64 {
        0.4 * self.kn * (reff * delta).sqrt() * delta * delta
    }

    /// ∂f/∂δ = (3/2) KN √(R δ).
    fn stiffness(&self, delta: f64, reff: f64) -> f64 {
        1.5 * self.kn * (reff * delta).sqrt()
    }

    /// The stiffness of a contact carrying one column's weight: the stiff contacts near the
    /// base, the scale the static solver's eigenvalue and shift thresholds are relative to.
    fn reference_stiffness(&self) -> f64 {
        self.stiffness(self.delta_ref, self.r_bound)
    }

    /// The linear law's bound (6 k/m, damping ratio mu ω/(2k): the M-point mode of a
    /// close-packed lattice) with every contact at the largest stiffness the scene can reach,
    /// k_max = (3/2) KN √(R_bound δ_max). The Hessian Σ k_c b_c b_cᵀ only grows when a k_c
    /// grows, so no mode of the pile is stiffer than this, and the dashpot matrix mu Σ b_c b_cᵀ
    /// is exactly (mu/k_max) times that bound's stiffness: the same damped oscillator the
    /// linear law gives the time-step check.
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64) {
        let k = self.stiffness(self.delta_max, self.r_bound);
        let w = (6.0 * k / m_min).sqrt();
        (w, self.mu * w / (2.0 * k))
    }

    fn deck(&self) -> Deck {
        Deck {
            variables: vec![("kn", self.kn), ("mu", self.mu), ("rb", self.r_bound)],
            lammps_granular: "hertz ${kn} ${mu} tangential linear_nohistory 0 0 damping velocity",
            // LIGGGHTS's spring is exactly this one (normal_model_hertz_stiffness.h: kn =
            // k_n sqrt(R delta), R = radi for a wall), its dashpot is gamma_n meff sqrt(R delta):
            // the LIGGGHTS adapter sets gamma_n (`gamman`, here None) from the scene so that it
            // equals mu at the reference overlap (`liggghts::hertz_gamma_n`).
            liggghts_model: "model hertz/stiffness tangential no_history",
            liggghts_keywords: "tangential_damping off",
            liggghts_properties: vec![
                ("kn", "kn", Some(self.kn)),
                ("kt", "kt", None),
                ("gn", "gamman", None),
                ("gt", "gammat", None),
                ("cf", "coefficientFriction", None),
            ],
            comment: vec![("Hertz KN", self.kn, "Pa"), ("dashpot mu", self.mu, "kg/s")],
            yade: vec![
                ("KN", self.kn, "Hertz constant KN of f = KN sqrt(R delta) delta (Pa)"),
                ("MU", self.mu, "dashpot mu = gamma m0 (kg/s)"),
            ],
            formula: "F_n = KN sqrt(Reff delta) delta - mu v_n",
            // E_c = (2/5) f δ = (2/5) f^(5/3) (KN √R_c)^(−2/3); f^(5/3) is convex, so
            // Σ f^(5/3) ≥ Σf · f̄^(2/3) (Jensen), and R_c ≤ R_bound: a lower bound of the pair
            // PE, so KE/PE is overestimated and the criterion stricter, never looser.
            lammps_pair_pe: (
                "pair PE as the lower bound (2/5) (sum f)(mean f/(kn sqrt(rb)))^(2/3) (Jensen; no overlap per contact in LAMMPS)",
                "0.4*c_fsum*(c_fave/(v_kn*sqrt(v_rb)))^(2/3)".into(),
            ),
            // Σ δ^(5/2) ≥ Σδ · δ̄^(3/2) (Jensen) with R_bound: not a lower bound where R_c <
            // R_bound (flat base: pairs have half the wall's R), so the LIGGGHTS criterion
            // may be looser there by (R_c/R_bound)^(1/2); it only decides when to stop.
            liggghts_pair_pe: (
                "# tallies no energy, so the pair PE is 0.4 kn sqrt(rb) (sum delta)(mean delta)^1.5 <= sum 0.4 kn sqrt(R delta) delta^2\n# (Jensen) where every contact has R = rb.",
                "0.4*v_kn*sqrt(v_rb)*c_dsum*c_dave^1.5".into(),
            ),
            wall_energy: "0.4*v_kn*sqrt(c_rad*v_pen)*v_pen^2",
            wall_force: "(v_kn*sqrt(c_rad*v_pen)*v_pen-v_mu*vy)",
        }
    }
}
