//! The velocity-Verlet step of a frictionless pile, fused around the pair loop, on one or
//! two threads.
//!
//! Three passes instead of six: (A) kick, drift, the particle records of pass 1 and the
//! displacement check of the neighbour list in one loop; pass 1 over the pairs; (B) the
//! gather of pass 2, the bottom wall and the second half kick in one loop, while the row's
//! force is in registers. Per particle and per pair these are the operations of
//! `integrate::kick_drift`, `PileField::compute_forces` and the half kick, in their order,
//! so the bits are those of the unfused step (`tests/it/determinism.rs`).
//!
//! On two threads the particles are split at `cut`, chosen at each neighbour-list build and
//! after each batch whose measured times moved the balance (`balance`): each
//! thread drifts, gathers and kicks its own particles and computes, into a pair buffer of
//! its own, every pair its gather reads (the pairs along the boundary on both threads), so
//! only the records of the boundary rows cross cores (the pile's particles are numbered row
//! by row, so the two parts are horizontal slabs). In a batch of steps (`verlet_steps`) pass
//! B of a step and pass A of the next are one pass, and between two list builds both
//! threads run the steps in a loop of their own (`segment`) that meets once a step, at an
//! exchange of the largest displacements (the list's check needs both halves), each thread
//! computing its interior pairs and the forces of the rows that read only those before it
//! waits; each thread's state is on pages of its own (`pages`). Which thread computes a
//! value never changes the value, so the bits do not depend on it.

mod segment;

use super::pages::SlabStore;
use super::{gather, Inputs, PairLoop, Pass1, Rec, Rows, Store};
use crate::force::team::Team;
use crate::model::law::{ContactLaw, NormalLaw, Visit};
use crate::model::Particles;
use crate::neighbor::NeighborList;

/// Below this many listed pairs the fused step stays on one thread. Measured here with the
/// threads meeting at one exchange a step (farm-bench medians of 8 pairs, two threads
/// against one): 532 particles ×1.29, the 820-particle flat 60° pile (~2300 pairs) ×1.53,
/// 1107 particles ×1.48; before, with a hand-off a step, the 820-particle pile ran slower
/// on two threads and the threshold was 4096. The 231-particle pile (~600 pairs) stays
/// serial (README).
pub(in crate::force) const PARALLEL_MIN_PAIRS: usize = 1024;

/// The state one thread writes: the particles `lo..lo + x.len()`.
struct Slab<'a> {
    lo: usize,
    x: &'a mut [f64],
    z: &'a mut [f64],
    vx: &'a mut [f64],
    vz: &'a mut [f64],
    fx: &'a mut [f64],
    fz: &'a mut [f64],
}

/// What every thread reads, of all particles.
#[derive(Clone, Copy)]
struct Shared<'a> {
    inv_mx: &'a [f64],
    inv_mz: &'a [f64],
    mass: &'a [f64],
    radius: &'a [f64],
    first: usize,
}

/// All particles as one slab, and what is shared.
fn parts(p: &mut Particles) -> (Slab<'_>, Shared<'_>) {
    let n = p.x.len();
    let (inv_mx, inv_mz) = (&p.inv_mx[..n], &p.inv_mz[..n]);
    let (mass, radius, first) = (&p.mass[..n], &p.radius[..n], p.first_mobile);
    (
        Slab {
            lo: 0,
            x: &mut p.x[..n],
            z: &mut p.z[..n],
            vx: &mut p.vx[..n],
            vz: &mut p.vz[..n],
            fx: &mut p.fx[..n],
            fz: &mut p.fz[..n],
        },
        Shared {
            inv_mx,
            inv_mz,
            mass,
            radius,
            first,
        },
    )
}

/// What is shared, when the slabs are elsewhere.
fn shared(p: &Particles) -> Shared<'_> {
    let n = p.x.len();
    Shared {
        inv_mx: &p.inv_mx[..n],
        inv_mz: &p.inv_mz[..n],
        mass: &p.mass[..n],
        radius: &p.radius[..n],
        first: p.first_mobile,
    }
}

/// A thread's own storage as its slab.
fn slab(w: &mut SlabStore) -> Slab<'_> {
    let lo = w.lo;
    let [x, z, vx, vz, fx, fz] = w.arrays();
    Slab {
        lo,
        x,
        z,
        vx,
        vz,
        fx,
        fz,
    }
}

impl<'a> Slab<'a> {
    /// The particles before and from `at` (a global index within the slab).
    fn split(self, at: usize) -> (Slab<'a>, Slab<'a>) {
        let k = at - self.lo;
        let (x0, x1) = self.x.split_at_mut(k);
        let (z0, z1) = self.z.split_at_mut(k);
        let (vx0, vx1) = self.vx.split_at_mut(k);
        let (vz0, vz1) = self.vz.split_at_mut(k);
        let (fx0, fx1) = self.fx.split_at_mut(k);
        let (fz0, fz1) = self.fz.split_at_mut(k);
        let s0 = Slab {
            lo: self.lo,
            x: x0,
            z: z0,
            vx: vx0,
            vz: vz0,
            fx: fx0,
            fz: fz0,
        };
        let s1 = Slab {
            lo: at,
            x: x1,
            z: z1,
            vx: vx1,
            vz: vz1,
            fx: fx1,
            fz: fz1,
        };
        (s0, s1)
    }
}

/// Pass A on a slab: kick (h F/m) and drift (dt v) of its mobile particles exactly as
/// `integrate::kick_drift`, the records of all its particles, and the largest squared
/// displacement of its mobile particles from the list's reference positions, computed as
/// `NeighborList::moved_too_far` does (NaN ignored; a max is exact, so the order of the
/// lanes and threads does not matter). `TWICE`: the last step's second half kick first, the
/// same product h F/m added once more (two additions, as the two passes did).
fn drift<const TWICE: bool>(
    s: &mut Slab,
    rec: &mut [Rec],
    c: Shared,
    reference: (&[f64], &[f64]),
    k: Kick,
) -> f64 {
    let (lo, len) = (s.lo, s.x.len());
    assert!(rec.len() == len);
    let f = c.first.clamp(lo, lo + len) - lo;
    for (q, r) in rec[..f].iter_mut().enumerate() {
        *r = Rec([s.x[q], s.z[q], s.vx[q], s.vz[q]]);
    }
    let r = lo + f..lo + len;
    let m = Mobile {
        x: &mut s.x[f..],
        z: &mut s.z[f..],
        vx: &mut s.vx[f..],
        vz: &mut s.vz[f..],
        fx: &s.fx[f..],
        fz: &s.fz[f..],
        imx: &c.inv_mx[r.clone()],
        imz: &c.inv_mz[r.clone()],
        x0: &reference.0[r.clone()],
        z0: &reference.1[r],
        rec: &mut rec[f..],
    };
    #[cfg(target_arch = "x86_64")]
    if k.simd {
        // SAFETY: `simd` only when the CPU has AVX2 (the pair kernel's instruction set).
        return unsafe { simd::drift::<TWICE>(m, k.h, k.dt) };
    }
    drift_scalar::<TWICE>(m, k.h, k.dt)
}

/// The mobile part of a slab in pass A, every slice as long as `x`.
struct Mobile<'a> {
    x: &'a mut [f64],
    z: &'a mut [f64],
    vx: &'a mut [f64],
    vz: &'a mut [f64],
    fx: &'a [f64],
    fz: &'a [f64],
    imx: &'a [f64],
    imz: &'a [f64],
    x0: &'a [f64],
    z0: &'a [f64],
    rec: &'a mut [Rec],
}

/// Pass A without SIMD: `kick_drift`'s loop writing the records, then the displacements.
fn drift_scalar<const TWICE: bool>(m: Mobile, h: f64, dt: f64) -> f64 {
    for (((((x, z), (vx, vz)), (fx, fz)), (imx, imz)), r) in
        m.x.iter_mut()
            .zip(m.z.iter_mut())
            .zip(m.vx.iter_mut().zip(m.vz.iter_mut()))
            .zip(m.fx.iter().zip(m.fz))
            .zip(m.imx.iter().zip(m.imz))
            .zip(m.rec.iter_mut())
    {
        if TWICE {
            *vx += h * fx * imx;
            *vz += h * fz * imz;
        }
        *vx += h * fx * imx;
        *vz += h * fz * imz;
        *x += dt * *vx;
        *z += dt * *vz;
        *r = Rec([*x, *z, *vx, *vz]);
    }
    crate::neighbor::max_displacement2(m.x, m.z, m.x0, m.z0)
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::Mobile;
    use std::arch::x86_64::*;

    /// Pass A four particles at a time: the same IEEE operations per particle as
    /// `drift_scalar` (no FMA), the records written by a 4×4 transpose, and the running
    /// maximum as `maxpd(d, max)`, which is `if d > max { d } else { max }` lane-wise.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn drift<const TWICE: bool>(m: Mobile, h: f64, dt: f64) -> f64 {
        let n = m.x.len();
        assert!([m.z.len(), m.vx.len(), m.vz.len(), m.fx.len(), m.fz.len()] == [n; 5]);
        assert!(
            [
                m.imx.len(),
                m.imz.len(),
                m.x0.len(),
                m.z0.len(),
                m.rec.len()
            ] == [n; 5]
        );
        let (hv, dtv) = (_mm256_set1_pd(h), _mm256_set1_pd(dt));
        let mut max = _mm256_setzero_pd();
        let blocks = n / 4;
        // SAFETY (the loads and stores): q + 3 < n and every slice is n long (asserted);
        // records are 32-byte aligned (`Rec`).
        unsafe {
            let ld = |s: &[f64], q: usize| _mm256_loadu_pd(s.as_ptr().add(q));
            for b in 0..blocks {
                let q = 4 * b;
                let fx = _mm256_mul_pd(_mm256_mul_pd(hv, ld(m.fx, q)), ld(m.imx, q));
                let fz = _mm256_mul_pd(_mm256_mul_pd(hv, ld(m.fz, q)), ld(m.imz, q));
                let (mut vx, mut vz) = (ld(m.vx, q), ld(m.vz, q));
                if TWICE {
                    vx = _mm256_add_pd(vx, fx);
                    vz = _mm256_add_pd(vz, fz);
                }
                let vx = _mm256_add_pd(vx, fx);
                let vz = _mm256_add_pd(vz, fz);
                let x = _mm256_add_pd(ld(m.x, q), _mm256_mul_pd(dtv, vx));
                let z = _mm256_add_pd(ld(m.z, q), _mm256_mul_pd(dtv, vz));
                _mm256_storeu_pd(m.vx.as_mut_ptr().add(q), vx);
                _mm256_storeu_pd(m.vz.as_mut_ptr().add(q), vz);
                _mm256_storeu_pd(m.x.as_mut_ptr().add(q), x);
                _mm256_storeu_pd(m.z.as_mut_ptr().add(q), z);
                let t0 = _mm256_unpacklo_pd(x, z); // x0 z0 x2 z2
                let t1 = _mm256_unpackhi_pd(x, z); // x1 z1 x3 z3
                let t2 = _mm256_unpacklo_pd(vx, vz);
                let t3 = _mm256_unpackhi_pd(vx, vz);
                let rec = m.rec.as_mut_ptr().add(q) as *mut f64;
                _mm256_store_pd(rec, _mm256_permute2f128_pd::<0x20>(t0, t2));
                _mm256_store_pd(rec.add(4), _mm256_permute2f128_pd::<0x20>(t1, t3));
                _mm256_store_pd(rec.add(8), _mm256_permute2f128_pd::<0x31>(t0, t2));
                _mm256_store_pd(rec.add(12), _mm256_permute2f128_pd::<0x31>(t1, t3));
                let dx = _mm256_sub_pd(x, ld(m.x0, q));
                let dz = _mm256_sub_pd(z, ld(m.z0, q));
                let d = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dz, dz));
                max = _mm256_max_pd(d, max);
            }
        }
        let mut lanes = [0.0f64; 4];
        // SAFETY: four f64 into a four-f64 array.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), max) };
        let q = 4 * blocks;
        let tail = Mobile {
            x: &mut m.x[q..],
            z: &mut m.z[q..],
            vx: &mut m.vx[q..],
            vz: &mut m.vz[q..],
            fx: &m.fx[q..],
            fz: &m.fz[q..],
            imx: &m.imx[q..],
            imz: &m.imz[q..],
            x0: &m.x0[q..],
            z0: &m.z0[q..],
            rec: &mut m.rec[q..],
        };
        let rest = super::drift_scalar::<TWICE>(tail, h, dt);
        lanes.iter().copied().fold(rest, f64::max)
    }
}

/// Kick constants of a pass: h, dt, and whether AVX2 may be used.
#[derive(Clone, Copy)]
struct Kick {
    h: f64,
    dt: f64,
    simd: bool,
}

/// Pass 1 on the pairs `from..to` (into `pf`, indexed by pair) and pass B on a slab, for
/// the concrete law: the rows' forces (`gather`), the bottom wall's on its mobile particles
/// as `PileField`'s wall pass adds it, then the second half kick (h F/m) as the Verlet
/// integrator's unless the next step's pass A follows (`h` None: it does that kick): each a
/// loop of its own over the slab, which is in this core's L1 (a single fused loop was
/// measured slower: it does not vectorise). The gather and the wall are for the slab's
/// rows `rows` (global indices), the kick for all its rows, so that a thread can gather
/// the rows that read only its own pairs before it waits for the other's (`segment`).
/// The rows read only pairs computed by now: of `from..to`, of an earlier `Finish`, and
/// the padding slot (see `PairLoop::split`).
struct Finish<'a, 'b, 'c> {
    isa: super::Isa,
    a: Inputs<'a>,
    pairs: (usize, usize),
    rows: std::ops::Range<usize>,
    nl: &'a NeighborList,
    pf: &'b mut [[f64; 2]],
    s: &'b mut Slab<'c>,
    c: Shared<'a>,
    g: f64,
    wall: Option<f64>,
    h: Option<f64>,
}

impl Visit for Finish<'_, '_, '_> {
    type Out = ();
    #[inline]
    fn visit<L: NormalLaw>(self, law: L) {
        let Finish {
            isa,
            a,
            pairs: (from, to),
            rows,
            nl,
            pf,
            s,
            c,
            g,
            wall,
            h,
        } = self;
        let a = a.range(from, to);
        Pass1 {
            isa,
            a: &a,
            pf: &mut pf[from..to],
        }
        .visit(law);
        let (lo, len) = (s.lo, s.x.len());
        assert!(lo <= rows.start && rows.start <= rows.end && rows.end <= lo + len);
        let (r0, r1) = (rows.start - lo, rows.end - lo);
        let out = Store {
            fx: &mut s.fx[r0..r1],
            fz: &mut s.fz[r0..r1],
        };
        let gathered = Rows {
            lo: rows.start,
            hi: rows.end,
            mass: c.mass,
            first: c.first,
        };
        gather(nl, pf, gathered, g, out);
        if let Some(zw) = wall {
            let w = c.first.clamp(rows.start, rows.end);
            let (w0, radius) = (w - lo, &c.radius[w..rows.end]);
            let (fz, z, vz) = (&mut s.fz[w0..r1], &s.z[w0..r1], &s.vz[w0..r1]);
            super::super::wall_forces(&law, fz, z, vz, radius, zw);
        }
        if let Some(h) = h {
            let f = c.first.clamp(lo, lo + len) - lo;
            let r = lo + f..lo + len;
            let (imx, imz) = (&c.inv_mx[r.clone()], &c.inv_mz[r]);
            let (vx, vz) = (&mut s.vx[f..], &mut s.vz[f..]);
            crate::integrate::kick(vx, vz, &s.fx[f..], &s.fz[f..], imx, imz, h);
        }
    }
}

impl PairLoop {
    /// `gs.len()` velocity-Verlet steps of a frictionless pile, step s at gravity `gs[s]`
    /// (each `Integrator::step` of `Verlet` with `PileField::compute_forces`, the same bits):
    /// the list is prepared for `p` (it was, at the set-up evaluation, for this particle
    /// count). Pass B of a step and pass A of the next are one pass over the particles (and
    /// one exchange on two threads); the last step ends with a plain pass B, so `p` is the
    /// state after the last step, as after as many single steps.
    pub fn verlet_steps(
        &mut self,
        p: &mut Particles,
        nl: &mut NeighborList,
        k: StepConsts,
        gs: &[f64],
    ) {
        let n = p.len();
        assert!(
            nl.built_for(n),
            "neighbour list not built for {n} particles"
        );
        if gs.is_empty() {
            return;
        }
        let kick = Kick {
            h: 0.5 * k.dt,
            dt: k.dt,
            simd: self.isa != super::Isa::Scalar,
        };
        let start = super::balance::ticks();
        self.rec.place(n, self.cut);
        self.next.place(n, self.cut);
        let mut max2 = self.pass_a(p, nl, kick);
        let (mut s, mut m) = (0, 0);
        while s < gs.len() {
            // The radii do not change within the batch, so after its first step the list
            // is only rebuilt, and `p` only read, when a particle moved too far.
            if s == 0 || nl.beyond_skin(max2) {
                // From the second step on, the threads' pages hold the state (`update_cut`).
                if s > 0 && self.cut < n {
                    self.work.iter().for_each(|w| w.store(p));
                }
                // The last batch's times moved the balance: a new cut for the same list.
                if s == 0 && self.cut < n && self.balance.rebalance() {
                    self.cut_for = None;
                }
                nl.prepare_moved(p, Some(max2));
                m = self.buffers(p, nl, k.law);
                self.update_cut(nl, p, m);
            }
            if self.cut < n {
                let done;
                (done, max2) = self.segment(p, nl, k, &gs[s..], m, kick);
                s += done;
            } else {
                let next = (s + 1 < gs.len()).then_some(kick);
                max2 = self.pass_1b(p, nl, k, gs[s], m, next);
                s += 1;
            }
        }
        if self.cut < n {
            self.work.iter().for_each(|w| w.store(p));
        }
        // The batch's wall time for the choice between one thread and two (`pace`): a new
        // way takes effect at the next batch's first step.
        let ticks = super::balance::ticks().saturating_sub(start);
        let pace = &mut self.balance.pace;
        if self.threads > 1 && pace.record(ticks, gs.len() as u64, self.cut < n) {
            self.cut_for = None;
        }
    }

    /// Pass A of the first step of a batch, on `p`, split where the last step's pass B was
    /// (the particles stay in one cache); returns the largest squared displacement.
    fn pass_a(&mut self, p: &mut Particles, nl: &NeighborList, kick: Kick) -> f64 {
        let (n, cut) = (p.len(), self.cut);
        let (slab, c) = parts(p);
        let rec = self.rec.get_mut();
        let reference = nl.reference();
        if cut < n {
            let (mut s0, mut s1) = slab.split(cut);
            let (r0, r1) = rec.split_at_mut(cut);
            let team = self.team.get_or_insert_with(Team::new);
            let (m0, m1) = team.both(
                || drift::<false>(&mut s0, r0, c, reference, kick),
                || drift::<false>(&mut s1, r1, c, reference, kick),
            );
            // Neither is NaN (`drift`'s maxima start at 0 and ignore NaN).
            m0.max(m1)
        } else {
            let mut slab = slab;
            drift::<false>(&mut slab, rec, c, reference, kick)
        }
    }

    /// After `prepare_moved` (`m` pairs): on a list build or a new particle count, the
    /// particle split and each thread's pairs (the pairs the rows before the cut read are
    /// those whose first particle is before it; the rows from it read only pairs whose
    /// second particle is from it, all at or after the first such pair: the list is in
    /// order of first particle), the records placed for it; then on two threads each
    /// thread's state copied from `p` into its own pages (`pages`).
    fn update_cut(&mut self, nl: &NeighborList, p: &Particles, m: usize) {
        let n = self.rec.len();
        if self.cut_for != Some((nl.builds, n)) {
            self.cut = self.choose_cut(nl, p.first_mobile);
            self.cut_for = Some((nl.builds, n));
            let (pi, pj) = (nl.pi(), nl.pj());
            let q = pi.partition_point(|&i| (i as usize) < self.cut);
            let q1 = pj.iter().position(|&j| j as usize >= self.cut).unwrap_or(m);
            self.split = (q, q1);
            let cut = self.cut;
            self.halo = if cut < n {
                let below = pi.get(q1).map_or(cut, |&i| (i as usize).min(cut));
                let above = pj[..q].iter().map(|&j| j as usize + 1).max();
                (below, above.unwrap_or(cut).clamp(cut, n))
            } else {
                (0, 0)
            };
            self.rec.place(n, self.cut);
            self.next.place(n, self.cut);
        }
        if self.cut < n {
            self.pf1.resize(m + 1, [0.0; 2]);
            self.pf1[m] = [-0.0; 2];
            let [w0, w1] = &mut self.work;
            w0.load(p, 0, self.cut);
            w1.load(p, self.cut, n);
        }
    }

    /// Pass 1 and pass B of a step at gravity `g` on one thread, then, when `next` is given,
    /// pass A of the next step in the same pass (its largest squared displacement is
    /// returned; 0 without).
    fn pass_1b(
        &mut self,
        p: &mut Particles,
        nl: &NeighborList,
        k: StepConsts,
        g: f64,
        m: usize,
        next: Option<Kick>,
    ) -> f64 {
        let n = p.len();
        let (mut slab, c) = parts(p);
        k.law.visit(Finish {
            isa: self.isa,
            a: Inputs {
                rec: self.rec.get().into(),
                pi: nl.pi(),
                pj: nl.pj(),
                reach: nl.reach(),
                reff: &self.reff,
            },
            pairs: (0, m),
            rows: 0..n,
            nl,
            pf: &mut self.pf[..],
            s: &mut slab,
            c,
            g,
            wall: k.wall,
            h: if next.is_some() {
                None
            } else {
                Some(0.5 * k.dt)
            },
        });
        match next {
            Some(kick) => drift::<true>(&mut slab, self.rec.get_mut(), c, nl.reference(), kick),
            None => 0.0,
        }
    }

    /// Split the two-thread step at a fixed `share` of the modelled work for the caller
    /// (clamped to 0.25–0.75) instead of the one the threads' times choose: for the tests
    /// that the bits do not depend on the split.
    pub fn hold_share(&mut self, share: f64) {
        self.balance.hold(share);
        self.cut_for = None;
    }

    /// Run one batch of steps on one thread and the next on two, whatever the times: for
    /// the test that the choice (`pace`) does not change the bits.
    pub fn flip_threads(&mut self) {
        self.balance.pace.flip();
    }

    /// Steps of `verlet_steps` run on one thread and on two so far (with two asked for).
    pub fn steps_by_threads(&self) -> [u64; 2] {
        self.balance.pace.steps()
    }

    /// The first particle of the helper's part, when the step runs on two threads.
    pub fn split_at(&self) -> Option<usize> {
        (self.cut < self.rec.len()).then_some(self.cut)
    }

    /// The particle split for the current list: serial (`usize::MAX`) on one thread or below
    /// `PARALLEL_MIN_PAIRS`; else where the work before it is the caller's share
    /// (`balance`, from the threads' measured times; 0.5 at first) of the step's, by the
    /// costs measured on the 30° L1 = 97 pile (per pair of pass 1: 10; per row of the gather:
    /// 11; per mobile particle's kicks and drift: 12), so that neither thread waits long at
    /// the exchange of a step.
    fn choose_cut(&self, nl: &NeighborList, first: usize) -> usize {
        let (pi, n) = (nl.pi(), self.rec.len());
        if self.threads < 2 || !self.balance.pace.two() || pi.len() < PARALLEL_MIN_PAIRS {
            return usize::MAX;
        }
        let cost = |i: usize| 11 + if i >= first { 12 } else { 0 };
        let total = 10 * pi.len() + (0..n).map(cost).sum::<usize>();
        let below = self.balance.share() * total as f64;
        let (mut acc, mut q) = (0, 0);
        for i in 0..n {
            let start = q;
            while q < pi.len() && pi[q] as usize == i {
                q += 1;
            }
            acc += 10 * (q - start) + cost(i);
            if acc as f64 >= below {
                return i + 1;
            }
        }
        usize::MAX
    }
}

/// Ask for the cache lines of the records `r` in the exclusive state (PREFETCHW) before the
/// step's forces, so that the drift writing them later does not wait: these are the boundary
/// rows' lines of the buffer the other thread read in the last step, i.e. shared with its
/// core, and each write to one waited for the other core to give it up. Measured on the
/// 1717-particle pile (two threads, 72 boundary records a side): pass A of each thread
/// ~5 500 → ~3 800 cycles a step (3 400 on one core). A hint: no value changes.
fn own_for_writing(r: &[Rec]) {
    #[cfg(target_arch = "x86_64")]
    if *PREFETCHW {
        for rec in r.iter().step_by(2) {
            // SAFETY: a prefetch reads nothing and cannot fault; the CPU has the
            // instruction (CPUID, `PREFETCHW`).
            unsafe {
                std::arch::asm!("prefetchw [{0}]", in(reg) rec as *const Rec, options(nostack, preserves_flags, readonly));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// Ask for the cache lines of the other thread's boundary records `r`, just published, all
/// at once: the pair loop's gathers would otherwise miss on them one after the other, each
/// a transfer from the other core (~150 ns here). Measured on the 1717-particle pile (36
/// lines a side): pass 1 + B of each thread ~18 700 → ~18 200 cycles a step. A hint: no
/// value changes.
fn fetch_for_reading(r: &[Rec]) {
    #[cfg(target_arch = "x86_64")]
    for rec in r.iter().step_by(2) {
        // SAFETY: a prefetch reads nothing and cannot fault; SSE is part of x86-64.
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>((rec as *const Rec).cast());
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// The CPU has PREFETCHW (CPUID 8000_0001h, ECX bit 8): records are 32 bytes, two a line.
#[cfg(target_arch = "x86_64")]
static PREFETCHW: std::sync::LazyLock<bool> = std::sync::LazyLock::new(|| {
    let max = std::arch::x86_64::__cpuid(0x8000_0000).eax;
    max >= 0x8000_0001 && std::arch::x86_64::__cpuid(0x8000_0001).ecx & (1 << 8) != 0
});

/// What a step needs besides the state and gravity: the law, the bottom wall's height, dt.
#[derive(Clone, Copy)]
pub struct StepConsts<'a> {
    pub law: &'a ContactLaw,
    pub wall: Option<f64>,
    pub dt: f64,
}
