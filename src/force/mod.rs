//! Force evaluation of a pile: neighbours → contact law → gravity, into `Particles::fx/fz`.
//!
//! The integrators see only the `ForceField` trait, so the same scheme code runs on a pile
//! and on the analytic test oscillators (`integrate::oscillator`).
//!
//! A frictionless scene runs the SIMD pair kernel (`kernel`) and has no rotation; a
//! frictional one (mu > 0) runs `friction`, serial (SIMD pairs), with spins and history.

pub mod friction;
mod kernel;
pub(crate) mod lanes;
pub(crate) mod team;

use crate::integrate::rotation::Spin;
use crate::model::{ContactLaw, ParticleInfo, Particles, Walls};
use crate::neighbor::NeighborList;
use crate::observe::Contact;
pub use kernel::{process_cpu_seconds, Isa, Meter};

/// Something that fills `p.fx`, `p.fz` from the current positions and velocities.
pub trait ForceField {
    fn compute_forces(&mut self, p: &mut Particles);
    /// One whole velocity-Verlet step of length dt, if the field has its own fused one with
    /// the bits of the integrator's (the frictionless pile: `kernel::PairLoop::verlet_step`);
    /// false: nothing done, the integrator steps itself.
    fn verlet_step(&mut self, _p: &mut Particles, _dt: f64) -> bool {
        false
    }
    /// `gs.len()` such steps, step s at gravity `gs[s]`, if the field has them fused across
    /// steps (one pass over the particles per step, not two); false: nothing done.
    fn verlet_steps(&mut self, _p: &mut Particles, _dt: f64, _gs: &[f64]) -> bool {
        false
    }
    /// The rotation the integrator advances with v, if the field has one (friction).
    fn spin(&mut self) -> Option<&mut Spin> {
        None
    }
}

/// The pile's force field: pair contacts from the Verlet list, the flat bottom wall, gravity.
/// Side walls are constraints (zero inverse mass along x), not forces.
#[derive(Debug, Clone)]
pub struct PileField {
    pub law: ContactLaw,
    pub walls: Walls,
    /// Current gravity (m/s²), set by the protocol before each step.
    pub g: f64,
    pub neighbors: NeighborList,
    /// Force evaluations so far (for the cost axis of `pilestress bench`).
    pub evaluations: u64,
    /// The pair loop and its buffers (kept between steps: no allocation in the step).
    pub pairs: kernel::PairLoop,
    /// Friction and rotation (None: the frictionless kernel).
    pub friction: Option<Box<friction::Friction>>,
}

impl PileField {
    pub fn new(law: ContactLaw, walls: Walls, skin: f64) -> Self {
        PileField {
            law,
            walls,
            g: 0.0,
            neighbors: NeighborList::new(skin),
            evaluations: 0,
            pairs: kernel::PairLoop::default(),
            friction: None,
        }
    }

    /// With friction: the frictional pair pass replaces the kernel.
    pub fn with_friction(mut self, f: friction::Friction) -> Self {
        self.friction = Some(Box::new(f));
        self
    }

    /// Contacts of the current state (positive overlap), side-wall reactions included,
    /// with the tangential forces of a frictional field.
    pub fn contacts(&self, p: &Particles, info: &[ParticleInfo]) -> Vec<Contact> {
        match &self.friction {
            Some(f) => f.contacts(p, &self.neighbors, &self.law, &self.walls, info),
            None => crate::observe::contacts(p, &self.neighbors, &self.law, &self.walls, info),
        }
    }
}

impl ForceField for PileField {
    fn compute_forces(&mut self, p: &mut Particles) {
        self.evaluations += 1;
        self.neighbors.prepare(p);
        if let Some(f) = &mut self.friction {
            let isa = self.pairs.isa();
            f.forces(p, &self.neighbors, &self.law, &self.walls, self.g, isa);
            return;
        }
        let n = p.len();
        let first = p.first_mobile;
        // Gravity on mobile particles only; fixed ones carry no force of their own.
        self.pairs.forces(p, &self.neighbors, &self.law, self.g);
        if let Some(zw) = self.walls.bottom {
            // The concrete law is chosen once for the wall, as for the pairs.
            self.law.visit(BottomWall { p, first, n, zw });
        }
    }

    fn spin(&mut self) -> Option<&mut Spin> {
        self.friction.as_mut().map(|f| &mut f.spin)
    }

    /// Frictionless: the fused step (one or two threads). Friction steps serially through
    /// the integrator.
    fn verlet_step(&mut self, p: &mut Particles, dt: f64) -> bool {
        let g = self.g;
        self.verlet_steps(p, dt, &[g])
    }

    /// Frictionless: the fused steps; `g` is left at the last step's.
    fn verlet_steps(&mut self, p: &mut Particles, dt: f64, gs: &[f64]) -> bool {
        if self.friction.is_some() || !self.neighbors.built_for(p.len()) {
            return false;
        }
        self.evaluations += gs.len() as u64;
        let k = kernel::StepConsts {
            law: &self.law,
            wall: self.walls.bottom,
            dt,
        };
        for batch in gs.chunks(MAX_BATCH) {
            self.pairs.verlet_steps(p, &mut self.neighbors, k, batch);
        }
        if let Some(&g) = gs.last() {
            self.g = g;
        }
        true
    }
}

/// The longest batch of fused steps: with a long `check_every` the choice between one
/// thread and two (`kernel::pace`, made between batches) still looks at the other way
/// within ~1000 steps, not only at a static check. Any batching gives the same bits
/// (`determinism::batches_of_steps_give_the_bits_of_single_steps`); a batch boundary costs
/// one pass over the particles.
const MAX_BATCH: usize = 1000;

/// The flat bottom wall's force on the mobile particles `first..n` touching it at height `zw`.
struct BottomWall<'a> {
    p: &'a mut Particles,
    first: usize,
    n: usize,
    zw: f64,
}

impl crate::model::law::Visit for BottomWall<'_> {
    type Out = ();
    #[inline]
    fn visit<L: crate::model::law::NormalLaw>(self, law: L) {
        let BottomWall { p, first, n, zw } = self;
        let r = first..n;
        let (fz, z, vz) = (&mut p.fz[r.clone()], &p.z[r.clone()], &p.vz[r.clone()]);
        wall_forces(&law, fz, z, vz, &p.radius[r], zw);
    }
}

/// Adds the flat bottom wall's force (at height `zw`) to `fz` of the particles of the
/// aligned slices that touch it (mobile ones: the wall pushes nothing fixed).
#[inline]
fn wall_forces<L: crate::model::law::NormalLaw>(
    law: &L,
    fz: &mut [f64],
    z: &[f64],
    vz: &[f64],
    radius: &[f64],
    zw: f64,
) {
    for (((fz, z), vz), r) in fz.iter_mut().zip(z).zip(vz).zip(radius) {
        let pen = r - (z - zw);
        if pen > 0.0 {
            // Normal from the particle to the wall is (0, −1); v_n = v_z of the particle.
            let reff = crate::model::law::reff_wall(*r);
            *fz += law.force(pen, *vz, reff);
        }
    }
}
