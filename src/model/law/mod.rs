//! Contact laws: the one place that says, for a normal force law, its force f(δ, v_n), its
//! energy, its stiffness ∂f/∂δ, its highest frequency (for the time-step limit) and its
//! lines in each peer's deck.
//!
//! δ = (d_i + d_j)/2 − r_ij > 0 is the overlap, v_n = (v_j − v_i)·n_ij the normal
//! relative velocity (negative when approaching) and R_eff the contact's effective radius
//! (`reff`: r_i r_j/(r_i + r_j) for a pair, r_i against the flat wall); positive f repels.
//!
//! A law is a small `Copy` type implementing `NormalLaw`; its `force` is written once on
//! `Lanes`, so the pair kernel's scalar, AVX2 and AVX-512 passes are monomorphised for it.
//! The scene's law is the enum `ContactLaw`, matched once per force evaluation (outside
//! the pair loop) by `ContactLaw::visit`. Adding a law: one file with its type and
//! `NormalLaw` impl, one variant of `Normal` and its arm in `visit`.

mod hertz;
pub mod lanes;
mod linear;

pub use hertz::Hertz;
pub use lanes::Lanes;
pub use linear::Linear;

/// Effective radius of a pair contact, r_i r_j/(r_i + r_j) (LAMMPS's and LIGGGHTS's Reff).
#[inline]
pub fn reff(ri: f64, rj: f64) -> f64 {
    ri * rj / (ri + rj)
}

/// Effective radius of a contact with the flat wall: the particle's radius (LAMMPS
/// `wall/gran granular` with a plane, LIGGGHTS `is_wall ? radi`).
#[inline]
pub fn reff_wall(ri: f64) -> f64 {
    ri
}

use std::fmt::Debug;

/// A normal contact force law.
pub trait NormalLaw: Copy + Send + Sync + Debug {
    /// Whether `force` reads `reff`: the pair kernel fills its per-pair effective radii
    /// only for such a law, so the linear kernel computes none.
    const USES_REFF: bool = false;
    /// Normal force (N, positive repels) for overlap `delta` (m, > 0), normal relative
    /// velocity `vn` (m/s) and effective radius `reff` (m), lane-wise.
    fn force<V: Lanes>(&self, delta: V, vn: V, reff: V) -> V;
    /// Elastic energy stored at overlap `delta` (J): ∫₀^δ f(s, 0) ds.
    fn energy(&self, delta: f64, reff: f64) -> f64;
    /// ∂f/∂δ at rest (N/m), the contact's normal stiffness in the static solver's Hessian.
    fn stiffness(&self, delta: f64, reff: f64) -> f64;
    /// A stiffness (N/m) that sets the scales of time, shifts and thresholds where no
    /// particular overlap is at hand.
    fn reference_stiffness(&self) -> f64;
    /// Angular frequency (1/s) and damping ratio of the stiffest normal mode of a pile of
    /// particles of mass at least `m_min`: they bound the stable time step.
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64);
    /// Deck fragments of this law for the peers.
    fn deck(&self) -> Deck;
}

/// What the peers' decks say about a law. Numbers are values (the deck writers format
/// them); text is exactly the deck's.
#[derive(Debug, Clone, PartialEq)]
pub struct Deck {
    /// LAMMPS/LIGGGHTS `variable NAME equal VALUE` lines, in order.
    pub variables: Vec<(&'static str, f64)>,
    /// LAMMPS `pair_style granular` model text (after `pair_coeff * *` and in
    /// `wall/gran granular`), referring to the variables; without the clip keyword.
    pub lammps_granular: &'static str,
    /// LIGGGHTS `model ...` names of pair_style gran and fix wall/gran.
    pub liggghts_model: &'static str,
    /// LIGGGHTS model keywords without `limitForce`.
    pub liggghts_keywords: &'static str,
    /// LIGGGHTS per-type-pair `fix ID all property/global PROPERTY peratomtypepair` values
    /// (None: the constant is zero, written `0`, as for the unused tangential ones).
    pub liggghts_properties: Vec<(&'static str, &'static str, Option<f64>)>,
    /// The constants for deck comments: (name, value, unit).
    pub comment: Vec<(&'static str, f64, &'static str)>,
    /// YADE script parameters: (name, value, comment).
    pub yade: Vec<(&'static str, f64, &'static str)>,
    /// The law as the decks' headers write it ("F_n = k delta - mu v_n").
    pub formula: &'static str,
    /// LAMMPS: the comment line and the `variable pe` expression of the pair PE from
    /// `compute pl ... pair/local dist force` reductions (`c_fn2` = Σ f², `c_fsum` = Σ f,
    /// `c_fave` = mean f), `c_pew` added for a flat base.
    pub lammps_pair_pe: (&'static str, String),
    /// LIGGGHTS: the comment lines and the pair PE expression from the overlap reductions
    /// (`c_dsum` = Σ δ, `c_dave` = mean δ).
    pub liggghts_pair_pe: (&'static str, String),
    /// Per-atom expressions of the flat wall's elastic energy and normal force, of
    /// `v_pen` (penetration), `c_rad` (radius) and `vy` (normal velocity).
    pub wall_energy: &'static str,
    pub wall_force: &'static str,
}

/// Which normal law a scene uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Normal {
    /// f = k δ − mu v_n (the paper's Eqs. 1–2).
    Linear(Linear),
    /// f = KN √(R_eff δ) δ − mu v_n (LAMMPS's `granular hertz`, `damping velocity`).
    Hertz(Hertz),
}

/// A normal law clipped at zero: the dashpot may not pull (LAMMPS's `limit_damping`,
/// LIGGGHTS's `limitForce on`). A separate type, so the pair loop of an unclipped law has
/// no branch and no max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clipped<L>(pub L);

impl<L: NormalLaw> NormalLaw for Clipped<L> {
    const USES_REFF: bool = L::USES_REFF;
    #[inline(always)]
    fn force<V: Lanes>(&self, delta: V, vn: V, reff: V) -> V {
        self.0.force(delta, vn, reff).max(V::splat(0.0))
    }
    fn energy(&self, delta: f64, reff: f64) -> f64 {
        self.0.energy(delta, reff)
    }
    fn stiffness(&self, delta: f64, reff: f64) -> f64 {
        self.0.stiffness(delta, reff)
    }
    fn reference_stiffness(&self) -> f64 {
        self.0.reference_stiffness()
    }
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64) {
        self.0.stiffest_mode(m_min)
    }
    fn deck(&self) -> Deck {
        self.0.deck()
    }
}

/// Something generic over the law, run by `ContactLaw::visit` with the concrete law type
/// (the dispatch out of the hot loop).
pub trait Visit {
    type Out;
    fn visit<L: NormalLaw>(self, law: L) -> Self::Out;
}

/// The scene's contact law: the normal law and whether it is clipped at zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    pub normal: Normal,
    /// Clip the force at zero when the dashpot would pull (LAMMPS's `limit_damping`).
    pub clip: bool,
}

impl ContactLaw {
    /// The linear law f = k δ − mu v_n.
    pub fn linear(k: f64, mu: f64, clip: bool) -> ContactLaw {
        ContactLaw {
            normal: Normal::Linear(Linear { k, mu }),
            clip,
        }
    }

    /// The Hertz law (see `Hertz` for its scales).
    pub fn hertz(h: Hertz, clip: bool) -> ContactLaw {
        ContactLaw {
            normal: Normal::Hertz(h),
            clip,
        }
    }

    /// Whether the law reads the effective radius (the pair kernel's per-pair radii).
    pub fn uses_reff(&self) -> bool {
        matches!(self.normal, Normal::Hertz(_))
    }

    /// Run `v` on the concrete law.
    #[inline]
    pub fn visit<T: Visit>(&self, v: T) -> T::Out {
        match (self.normal, self.clip) {
            (Normal::Linear(l), false) => v.visit(l),
            (Normal::Linear(l), true) => v.visit(Clipped(l)),
            (Normal::Hertz(l), false) => v.visit(l),
            (Normal::Hertz(l), true) => v.visit(Clipped(l)),
        }
    }

    /// Normal force magnitude (N, positive repels) for overlap `delta` (m), normal
    /// relative velocity `vn` (m/s) and effective radius `reff` (m).
    #[inline]
    pub fn normal_force(&self, delta: f64, vn: f64, reff: f64) -> f64 {
        struct F(f64, f64, f64);
        impl Visit for F {
            type Out = f64;
            #[inline(always)]
            fn visit<L: NormalLaw>(self, law: L) -> f64 {
                law.force(self.0, self.1, self.2)
            }
        }
        self.visit(F(delta, vn, reff))
    }

    /// The unclipped normal law (energy, stiffness, modes and decks do not depend on the clip).
    fn base(&self) -> &dyn LawInfo {
        match &self.normal {
            Normal::Linear(l) => l,
            Normal::Hertz(l) => l,
        }
    }

    /// See `NormalLaw::energy`.
    pub fn energy(&self, delta: f64, reff: f64) -> f64 {
        self.base().energy(delta, reff)
    }
    /// See `NormalLaw::stiffness`.
    pub fn stiffness(&self, delta: f64, reff: f64) -> f64 {
        self.base().stiffness(delta, reff)
    }
    /// See `NormalLaw::reference_stiffness`.
    pub fn reference_stiffness(&self) -> f64 {
        self.base().reference_stiffness()
    }
    /// See `NormalLaw::stiffest_mode`.
    pub fn stiffest_mode(&self, m_min: f64) -> (f64, f64) {
        self.base().stiffest_mode(m_min)
    }
    /// See `NormalLaw::deck`.
    pub fn deck(&self) -> Deck {
        self.base().deck()
    }

    /// The LAMMPS `granular` model text, with `limit_damping` if clipped.
    pub fn lammps_granular(&self) -> String {
        let clip = if self.clip { " limit_damping" } else { "" };
        format!("{}{clip}", self.deck().lammps_granular)
    }

    /// The LIGGGHTS model keywords, with `limitForce on` if clipped (else `off`).
    pub fn liggghts_keywords(&self) -> String {
        let on = if self.clip { "on" } else { "off" };
        format!("{} limitForce {on}", self.deck().liggghts_keywords)
    }

    /// "spring k = 1e0 N/m and dashpot mu = 2e0 kg/s", numbers as `num` writes them.
    pub fn describe(&self, num: impl Fn(f64) -> String) -> String {
        let parts: Vec<String> = self
            .deck()
            .comment
            .iter()
            .map(|(name, v, unit)| format!("{name} = {} {unit}", num(*v)))
            .collect();
        parts.join(" and ")
    }
}

/// The non-generic part of `NormalLaw`, object-safe, for the scalar queries of `ContactLaw`.
trait LawInfo {
    fn energy(&self, delta: f64, reff: f64) -> f64;
    fn stiffness(&self, delta: f64, reff: f64) -> f64;
    fn reference_stiffness(&self) -> f64;
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64);
    fn deck(&self) -> Deck;
}

impl<L: NormalLaw> LawInfo for L {
    fn energy(&self, delta: f64, reff: f64) -> f64 {
        NormalLaw::energy(self, delta, reff)
    }
    fn stiffness(&self, delta: f64, reff: f64) -> f64 {
        NormalLaw::stiffness(self, delta, reff)
    }
    fn reference_stiffness(&self) -> f64 {
        NormalLaw::reference_stiffness(self)
    }
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64) {
        NormalLaw::stiffest_mode(self, m_min)
    }
    fn deck(&self) -> Deck {
        NormalLaw::deck(self)
    }
}
