//! Contact laws: the one place that says, for a normal force law, its force f(δ, v_n), its
//! energy, its stiffness ∂f/∂δ, its highest frequency (for the time-step limit) and its
//! lines in each peer's deck.
//!
//! δ = (d_i + d_j)/2 − r_ij > 0 is the overlap and v_n = (v_j − v_i)·n_ij the normal
//! relative velocity (negative when approaching); positive f repels.
//!
//! A law is a small `Copy` type implementing `NormalLaw`; its `force` is written once on
//! `Lanes`, so the pair kernel's scalar, AVX2 and AVX-512 passes are monomorphised for it.
//! The scene's law is the enum `ContactLaw`, matched once per force evaluation (outside
//! the pair loop) by `ContactLaw::visit`. Adding a law: one file with its type and
//! `NormalLaw` impl, one variant of `Normal` and its arm in `visit`.

pub mod lanes;
mod linear;

pub use lanes::Lanes;
pub use linear::Linear;

use std::fmt::Debug;

/// A normal contact force law.
pub trait NormalLaw: Copy + Send + Sync + Debug {
    /// Normal force (N, positive repels) for overlap `delta` (m, > 0) and normal relative
    /// velocity `vn` (m/s), lane-wise.
    fn force<V: Lanes>(&self, delta: V, vn: V) -> V;
    /// Elastic energy stored at overlap `delta` (J): ∫₀^δ f(s, 0) ds.
    fn energy(&self, delta: f64) -> f64;
    /// ∂f/∂δ at rest (N/m), the contact's normal stiffness in the static solver's Hessian.
    fn stiffness(&self, delta: f64) -> f64;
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
}

/// Which normal law a scene uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Normal {
    /// f = k δ − mu v_n (the paper's Eqs. 1–2).
    Linear(Linear),
}

/// A normal law clipped at zero: the dashpot may not pull (LAMMPS's `limit_damping`,
/// LIGGGHTS's `limitForce on`). A separate type, so the pair loop of an unclipped law has
/// no branch and no max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clipped<L>(pub L);

impl<L: NormalLaw> NormalLaw for Clipped<L> {
    #[inline(always)]
    fn force<V: Lanes>(&self, delta: V, vn: V) -> V {
        self.0.force(delta, vn).max(V::splat(0.0))
    }
    fn energy(&self, delta: f64) -> f64 {
        self.0.energy(delta)
    }
    fn stiffness(&self, delta: f64) -> f64 {
        self.0.stiffness(delta)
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

    /// Run `v` on the concrete law.
    #[inline]
    pub fn visit<T: Visit>(&self, v: T) -> T::Out {
        match (self.normal, self.clip) {
            (Normal::Linear(l), false) => v.visit(l),
            (Normal::Linear(l), true) => v.visit(Clipped(l)),
        }
    }

    /// Normal force magnitude (N, positive repels) for overlap `delta` (m) and normal
    /// relative velocity `vn` (m/s).
    #[inline]
    pub fn normal_force(&self, delta: f64, vn: f64) -> f64 {
        struct F(f64, f64);
        impl Visit for F {
            type Out = f64;
            #[inline(always)]
            fn visit<L: NormalLaw>(self, law: L) -> f64 {
                law.force(self.0, self.1)
            }
        }
        self.visit(F(delta, vn))
    }

    /// The unclipped normal law (energy, stiffness, modes and decks do not depend on the clip).
    fn base(&self) -> &dyn LawInfo {
        match &self.normal {
            Normal::Linear(l) => l,
        }
    }

    /// See `NormalLaw::energy`.
    pub fn energy(&self, delta: f64) -> f64 {
        self.base().energy(delta)
    }
    /// See `NormalLaw::stiffness`.
    pub fn stiffness(&self, delta: f64) -> f64 {
        self.base().stiffness(delta)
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
    fn energy(&self, delta: f64) -> f64;
    fn stiffness(&self, delta: f64) -> f64;
    fn reference_stiffness(&self) -> f64;
    fn stiffest_mode(&self, m_min: f64) -> (f64, f64);
    fn deck(&self) -> Deck;
}

impl<L: NormalLaw> LawInfo for L {
    fn energy(&self, delta: f64) -> f64 {
        NormalLaw::energy(self, delta)
    }
    fn stiffness(&self, delta: f64) -> f64 {
        NormalLaw::stiffness(self, delta)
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
