//! The pair loop: ~80 % of a step, in two passes.
//!
//! Pass 1 computes the contact force of every listed pair into a flat buffer; its lanes are
//! independent, so it runs 4 (AVX2) or 8 (AVX-512) pairs at a time. Pass 2 gathers the
//! buffer onto the particles (Newton's third law) through fixed-width per-particle rows. The
//! SIMD lanes read the particles from a 32-byte record per particle, `[x, z, vx, vz]`,
//! refreshed from the structure-of-arrays state at every evaluation: one aligned load per
//! particle and a transpose replace the ten gathers per pair that the plain arrays would need
//! (measured here on the 30° L1 = 97 pile: auto-vectorised gathers gained ×1.3 over scalar,
//! the records ×2).
//!
//! Bit-identity: the SIMD and the scalar paths do, for each pair, exactly the IEEE operations
//! of `pair_force`, in the same order (no FMA, no reassociation), and pass 2 is shared, so
//! every instruction set gives the same bits (`tests/it/determinism.rs`, `run --isa`).

use super::lanes::V2;
use crate::model::law::{ContactLaw, NormalLaw, Visit};
use crate::model::Particles;
use crate::neighbor::NeighborList;

mod balance;
mod pace;
pub use pace::{process_cpu_seconds, Meter};
mod pages;
mod step;
pub use step::StepConsts;

/// The instruction set the pair kernel runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Scalar,
    Avx2,
    Avx512,
}

impl Isa {
    /// The fastest set this CPU has (the last of `available`).
    pub fn detect() -> Isa {
        Isa::available().last().copied().unwrap_or(Isa::Scalar)
    }

    /// Every set this CPU can run, slowest first (for benchmarks and the bit-identity test).
    pub fn available() -> Vec<Isa> {
        let mut v = vec![Isa::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(Isa::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(Isa::Avx512);
            }
        }
        v
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

impl std::str::FromStr for Isa {
    type Err = String;
    fn from_str(s: &str) -> Result<Isa, String> {
        match s {
            "scalar" => Ok(Isa::Scalar),
            "avx2" => Ok(Isa::Avx2),
            "avx512" => Ok(Isa::Avx512),
            _ => Err(format!("expected scalar, avx2 or avx512, got `{s}`")),
        }
    }
}

/// One particle as the SIMD lanes read it.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
pub struct Rec([f64; 4]);

/// The pair loop's buffers and its instruction set.
#[derive(Debug)]
pub struct PairLoop {
    isa: Isa,
    /// Threads of the fused Verlet step (`step`; 1: the calling thread only, at most 2 are
    /// used). Each pair and each particle is computed by exactly one thread with the same
    /// operations, so the bits do not depend on it.
    threads: usize,
    /// The second thread, started at the first step that uses it.
    team: Option<super::team::Team>,
    /// The two threads' step barrier inside a segment of fused steps (`step::segment`).
    exchange: super::team::Exchange,
    /// The fused step's particle split: particles `..cut` (and the pairs whose first particle
    /// is among them) belong to the calling thread, the rest to the helper; `usize::MAX`:
    /// serial. Chosen after each neighbour-list build (`cut_for`: that build count and n)
    /// and after a batch whose times moved `balance` (then `cut_for` is cleared).
    cut: usize,
    cut_for: Option<(u64, usize)>,
    /// Where the cut goes, and whether there is one, from the measured times (`balance`).
    balance: balance::Balance,
    /// The pairs of each thread for `cut`: the calling thread's `..split.0`, the helper's
    /// `split.1..` (the pairs between split.1 and split.0 are computed by both).
    split: (usize, usize),
    /// The boundary rows whose records the other thread reads: `halo.0..cut` (the calling
    /// thread's) and `cut..halo.1` (the helper's).
    halo: (usize, usize),
    rec: pages::Records,
    /// The records the fused step writes on two threads while the other thread may still
    /// read `rec` (swapped with it after each step).
    next: pages::Records,
    /// Each thread's particle state on two threads, between list builds (`pages`).
    work: [pages::SlabStore; 2],
    /// Force on j of each pair, [f n_x, f n_z]: interleaved so pass 2 reads one 16-byte
    /// value per slot.
    pf: Vec<[f64; 2]>,
    /// The helper's pair forces, indexed as `pf` (only its pairs are written and read), so
    /// that the two threads never write one cache line.
    pf1: Vec<[f64; 2]>,
    /// Effective radius r_i r_j/(r_i + r_j) of each pair, filled only for a law that reads
    /// it (Hertz); zeros otherwise, never read (the linear kernel's loads of it are dead).
    reff: Vec<f64>,
}

impl Default for PairLoop {
    fn default() -> Self {
        PairLoop {
            isa: Isa::detect(),
            threads: 1,
            team: None,
            exchange: Default::default(),
            cut: usize::MAX,
            cut_for: None,
            balance: Default::default(),
            split: (0, 0),
            halo: (0, 0),
            rec: Default::default(),
            next: Default::default(),
            work: Default::default(),
            pf: Vec::new(),
            pf1: Vec::new(),
            reff: Vec::new(),
        }
    }
}

impl Clone for PairLoop {
    /// A copy with its own helper thread (started when first needed): two loops never share one.
    fn clone(&self) -> Self {
        PairLoop {
            isa: self.isa,
            threads: self.threads,
            team: None,
            exchange: Default::default(),
            cut: self.cut,
            cut_for: self.cut_for,
            balance: self.balance.clone(),
            split: self.split,
            halo: self.halo,
            rec: self.rec.clone(),
            next: self.next.clone(),
            work: self.work.clone(),
            pf: self.pf.clone(),
            pf1: self.pf1.clone(),
            reff: self.reff.clone(),
        }
    }
}

impl PairLoop {
    /// Run on `isa` instead of the detected one; refused (false) if this CPU lacks it.
    pub fn set_isa(&mut self, isa: Isa) -> bool {
        if Isa::available().contains(&isa) {
            self.isa = isa;
            true
        } else {
            false
        }
    }

    /// The instruction set it runs on (the frictional pass runs on the same).
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Split the fused Verlet step over `threads` threads (at most 2 halves are used; 0
    /// counts as 1; small piles stay serial, see `step::PARALLEL_MIN_PAIRS`).
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Bytes held by the buffers.
    pub fn memory_bytes(&self) -> usize {
        self.rec.memory_bytes()
            + self.next.memory_bytes()
            + self.work.iter().map(|w| w.memory_bytes()).sum::<usize>()
            + 16 * (self.pf.capacity() + self.pf1.capacity())
            + 8 * self.reff.capacity()
    }

    /// Sets `p.fx`, `p.fz` to gravity (`g` on the mobile particles) plus every pair contact
    /// force of the list.
    pub fn forces(&mut self, p: &mut Particles, nl: &NeighborList, law: &ContactLaw, g: f64) {
        let n = p.len();
        let m = self.buffers(p, nl, law);
        self.rec.place(n, self.cut);
        for (r, (((x, z), vx), vz)) in self
            .rec
            .get_mut()
            .iter_mut()
            .zip(p.x.iter().zip(&p.z).zip(&p.vx).zip(&p.vz))
        {
            *r = Rec([*x, *z, *vx, *vz]);
        }
        law.visit(Pass1 {
            isa: self.isa,
            a: &Inputs {
                rec: self.rec.get().into(),
                pi: nl.pi(),
                pj: nl.pj(),
                reach: nl.reach(),
                reff: &self.reff,
            },
            pf: &mut self.pf[..m],
        });
        let out = Store {
            fx: &mut p.fx[..n],
            fz: &mut p.fz[..n],
        };
        let rows = Rows {
            lo: 0,
            hi: n,
            mass: &p.mass[..n],
            first: p.first_mobile,
        };
        gather(nl, &self.pf, rows, g, out);
    }

    /// Sizes the pair buffers for the list (prepared for `p`) and fills the per-pair radii
    /// of a law that reads them; returns the pair count m.
    fn buffers(&mut self, p: &Particles, nl: &NeighborList, law: &ContactLaw) -> usize {
        let n = p.len();
        // The list was prepared for these particles (`NeighborList::prepare`), so every index
        // is below n and `reach` is current; the kernels' unchecked loads rely on this.
        assert!(
            nl.built_for(n),
            "neighbour list not prepared for {n} particles"
        );
        let m = nl.pi().len();
        assert!(nl.pj().len() == m && nl.reach().len() == m);
        // One slot past the pairs: the "no pair" entry of the gather rows, −0.0 (adding it
        // changes no sum).
        self.pf.resize(m + 1, [0.0; 2]);
        self.pf[m] = [-0.0; 2];
        self.reff.resize(m, 0.0);
        if law.uses_reff() {
            let pairs = nl.pi().iter().zip(nl.pj());
            for (r, (&i, &j)) in self.reff.iter_mut().zip(pairs) {
                *r = crate::model::law::reff(p.radius[i as usize], p.radius[j as usize]);
            }
        }
        m
    }
}

/// The particle records pass 1 reads: a pointer and a length rather than a slice, because
/// on two threads one thread reads its own particles' records of a buffer while the other
/// writes its particles' part of the same buffer (`step::Run::steps`), and a slice would
/// claim the whole as unchanging.
#[derive(Clone, Copy)]
struct RecView<'a> {
    ptr: *const Rec,
    len: usize,
    _records: std::marker::PhantomData<&'a [Rec]>,
}

// SAFETY: a view is a shared borrow of records (as `&[Rec]`, which is Send and Sync); what
// may be read through it while another thread writes is the creator's promise (`raw`).
unsafe impl Send for RecView<'_> {}
unsafe impl Sync for RecView<'_> {}

impl<'a> From<&'a [Rec]> for RecView<'a> {
    fn from(r: &'a [Rec]) -> Self {
        RecView {
            ptr: r.as_ptr(),
            len: r.len(),
            _records: std::marker::PhantomData,
        }
    }
}

impl RecView<'_> {
    /// The `len` records at `ptr`.
    ///
    /// # Safety
    /// They stay allocated while the view lives, and no record read through it is written
    /// while it lives.
    unsafe fn raw(ptr: *const Rec, len: usize) -> Self {
        RecView {
            ptr,
            len,
            _records: std::marker::PhantomData,
        }
    }

    fn len(&self) -> usize {
        self.len
    }

    fn as_ptr(&self) -> *const Rec {
        self.ptr
    }

    fn get(&self, i: usize) -> &Rec {
        assert!(i < self.len, "record {i} of {}", self.len);
        // SAFETY: in bounds (asserted); not written meanwhile (`raw`'s promise).
        unsafe { &*self.ptr.add(i) }
    }
}

/// What pass 1 reads.
#[derive(Clone, Copy)]
struct Inputs<'a> {
    rec: RecView<'a>,
    pi: &'a [u32],
    pj: &'a [u32],
    /// r_i + r_j of each pair.
    reach: &'a [f64],
    /// Effective radius of each pair (see `PairLoop::reff`).
    reff: &'a [f64],
}

impl<'a> Inputs<'a> {
    /// The pairs `from..to` (every particle record stays visible).
    fn range(&self, from: usize, to: usize) -> Inputs<'a> {
        Inputs {
            rec: self.rec,
            pi: &self.pi[from..to],
            pj: &self.pj[from..to],
            reach: &self.reach[from..to],
            reff: &self.reff[from..to],
        }
    }
}

/// The particles `lo..hi` whose forces pass 2 computes.
struct Rows<'a> {
    lo: usize,
    hi: usize,
    /// Masses of all particles.
    mass: &'a [f64],
    first: usize,
}

/// Pass 1 on the instruction set, for the concrete law: the one dispatch per evaluation.
struct Pass1<'a, 'b> {
    isa: Isa,
    a: &'a Inputs<'a>,
    pf: &'b mut [[f64; 2]],
}

impl Visit for Pass1<'_, '_> {
    type Out = ();
    #[inline]
    fn visit<L: NormalLaw>(self, law: L) {
        let Pass1 { isa, a, pf } = self;
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa` is Avx2 only if the CPU has AVX2 (`detect`, `set_isa`).
            Isa::Avx2 => unsafe { avx2::pass(a, &law, pf) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa` is Avx512 only if the CPU has AVX-512F (`detect`, `set_isa`).
            Isa::Avx512 => unsafe { avx512::pass(a, &law, pf) },
            _ => scalar_pass(a, &law, 0, pf),
        }
    }
}

/// The contact force of one pair: (f n_x, f n_z), the force on j, n pointing from i to j.
/// A pair not in contact gives −0.0, which leaves any sum unchanged, so pass 2 needs no test.
#[inline(always)]
fn pair_force<L: NormalLaw>(ri: &Rec, rj: &Rec, reach: f64, reff: f64, law: &L) -> (f64, f64) {
    let dx = rj.0[0] - ri.0[0];
    let dz = rj.0[1] - ri.0[1];
    let dvx = rj.0[2] - ri.0[2];
    let dvz = rj.0[3] - ri.0[3];
    let r2 = dx * dx + dz * dz;
    let r = r2.sqrt();
    let inv = 1.0 / r;
    let nx = dx * inv;
    let nz = dz * inv;
    let vn = dvx * nx + dvz * nz;
    let f = law.force(reach - r, vn, reff);
    if r2 < reach * reach {
        (f * nx, f * nz)
    } else {
        (-0.0, -0.0)
    }
}

/// Pass 1 on pairs `from..`, one at a time.
fn scalar_pass<L: NormalLaw>(a: &Inputs, law: &L, from: usize, pf: &mut [[f64; 2]]) {
    let pairs = a.pi.iter().zip(a.pj).zip(a.reach).zip(a.reff);
    for (out, (((&i, &j), &reach), &reff)) in pf.iter_mut().zip(pairs).skip(from) {
        let (fx, fz) = pair_force(
            a.rec.get(i as usize),
            a.rec.get(j as usize),
            reach,
            reff,
            law,
        );
        *out = [fx, fz];
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{scalar_pass, Inputs};
    use crate::model::law::lanes::F64x4;
    use crate::model::law::NormalLaw;
    use std::arch::x86_64::*;

    /// Pass 1, four pairs per iteration; the remainder goes through the scalar formula.
    ///
    /// # Safety
    /// The CPU must have AVX2, every index of `a.pi`, `a.pj` must be below `a.rec.len()`, and
    /// `pf`, `a.reach` must be as long as `a.pi`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pass<L: NormalLaw>(a: &Inputs, law: &L, pf: &mut [[f64; 2]]) {
        let m = a.pi.len();
        assert!(a.pj.len() == m && a.reach.len() == m && a.reff.len() == m && pf.len() == m);
        let n = a.rec.len();
        let rec = a.rec.as_ptr() as *const f64;
        let (one, nothing) = (_mm256_set1_pd(1.0), _mm256_set1_pd(-0.0));
        // A macro, not a closure, so that the load is compiled with this function's AVX2.
        macro_rules! load {
            ($i:expr) => {{
                let i = $i as usize;
                debug_assert!(i < n);
                // SAFETY: i < n (caller's contract); records are 32-byte aligned (`Rec`).
                unsafe { _mm256_load_pd(rec.add(4 * i)) }
            }};
        }
        let blocks = m / 4;
        for b in 0..blocks {
            let q = 4 * b;
            // d_l = rec_j − rec_i = [dx, dz, dvx, dvz] of pair q + l.
            let d0 = _mm256_sub_pd(load!(a.pj[q]), load!(a.pi[q]));
            let d1 = _mm256_sub_pd(load!(a.pj[q + 1]), load!(a.pi[q + 1]));
            let d2 = _mm256_sub_pd(load!(a.pj[q + 2]), load!(a.pi[q + 2]));
            let d3 = _mm256_sub_pd(load!(a.pj[q + 3]), load!(a.pi[q + 3]));
            // Transpose: lanes become pairs.
            let t0 = _mm256_unpacklo_pd(d0, d1); // dx0 dx1 dvx0 dvx1
            let t1 = _mm256_unpackhi_pd(d0, d1); // dz0 dz1 dvz0 dvz1
            let t2 = _mm256_unpacklo_pd(d2, d3);
            let t3 = _mm256_unpackhi_pd(d2, d3);
            let dx = _mm256_permute2f128_pd::<0x20>(t0, t2);
            let dvx = _mm256_permute2f128_pd::<0x31>(t0, t2);
            let dz = _mm256_permute2f128_pd::<0x20>(t1, t3);
            let dvz = _mm256_permute2f128_pd::<0x31>(t1, t3);
            // SAFETY: q + 3 < m and every slice here is m long (asserted above).
            let reach = unsafe { _mm256_loadu_pd(a.reach.as_ptr().add(q)) };
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dz, dz));
            let r = _mm256_sqrt_pd(r2);
            let inv = _mm256_div_pd(one, r);
            let nx = _mm256_mul_pd(dx, inv);
            let nz = _mm256_mul_pd(dz, inv);
            let vn = _mm256_add_pd(_mm256_mul_pd(dvx, nx), _mm256_mul_pd(dvz, nz));
            // The law on lanes (a clip is maxpd, 0 on NaN like the scalar f64::max).
            // SAFETY: as for `reach` (unused, and not loaded, by a law without radii).
            let reff = F64x4(unsafe { _mm256_loadu_pd(a.reff.as_ptr().add(q)) });
            let f = law.force(F64x4(_mm256_sub_pd(reach, r)), F64x4(vn), reff).0;
            let touching = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_mul_pd(reach, reach));
            let fx = _mm256_blendv_pd(nothing, _mm256_mul_pd(f, nx), touching);
            let fz = _mm256_blendv_pd(nothing, _mm256_mul_pd(f, nz), touching);
            // Interleave back to [fx, fz] per pair: pairs 0, 1 then 2, 3.
            let lo = _mm256_unpacklo_pd(fx, fz); // fx0 fz0 fx2 fz2
            let hi = _mm256_unpackhi_pd(fx, fz); // fx1 fz1 fx3 fz3
            let p01 = _mm256_permute2f128_pd::<0x20>(lo, hi);
            let p23 = _mm256_permute2f128_pd::<0x31>(lo, hi);
            // SAFETY: as for `reach`; [f64; 2] is two contiguous f64.
            unsafe {
                let out = pf.as_mut_ptr().add(q) as *mut f64;
                _mm256_storeu_pd(out, p01);
                _mm256_storeu_pd(out.add(4), p23);
            }
        }
        scalar_pass(a, law, 4 * blocks, pf);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{scalar_pass, Inputs};
    use crate::model::law::lanes::F64x8;
    use crate::model::law::NormalLaw;
    use std::arch::x86_64::*;

    /// Pass 1, eight pairs per iteration (half the instructions per pair of AVX2, which
    /// matters because the loop is bound by the latency of sqrt and div in flight).
    ///
    /// # Safety
    /// As `avx2::pass`, with AVX-512F instead of AVX2.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn pass<L: NormalLaw>(a: &Inputs, law: &L, pf: &mut [[f64; 2]]) {
        let m = a.pi.len();
        assert!(a.pj.len() == m && a.reach.len() == m && a.reff.len() == m && pf.len() == m);
        let n = a.rec.len();
        let rec = a.rec.as_ptr() as *const f64;
        let (one, nothing) = (_mm512_set1_pd(1.0), _mm512_set1_pd(-0.0));
        // rec_j − rec_i of pair q, as four lanes.
        macro_rules! diff {
            ($q:expr) => {{
                let (i, j) = (a.pi[$q] as usize, a.pj[$q] as usize);
                debug_assert!(i < n && j < n);
                // SAFETY: i, j < n (caller's contract); records are 32-byte aligned.
                unsafe {
                    _mm256_sub_pd(
                        _mm256_load_pd(rec.add(4 * j)),
                        _mm256_load_pd(rec.add(4 * i)),
                    )
                }
            }};
        }
        // Two pairs in one register: [pair a | pair b].
        macro_rules! two {
            ($qa:expr, $qb:expr) => {
                _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(diff!($qa)), diff!($qb))
            };
        }
        // Output interleave [fx0 fz0 fx1 fz1 ...] from unpacklo/hi (see below).
        let first = _mm512_set_epi64(11, 10, 3, 2, 9, 8, 1, 0);
        let second = _mm512_set_epi64(15, 14, 7, 6, 13, 12, 5, 4);
        let blocks = m / 8;
        for b in 0..blocks {
            let q = 8 * b;
            // D0 = [p0|p2], D1 = [p1|p3], D2 = [p4|p6], D3 = [p5|p7], each pair [dx dz dvx dvz].
            let d0 = two!(q, q + 2);
            let d1 = two!(q + 1, q + 3);
            let d2 = two!(q + 4, q + 6);
            let d3 = two!(q + 5, q + 7);
            let t0 = _mm512_unpacklo_pd(d0, d1); // dx0 dx1 dvx0 dvx1 dx2 dx3 dvx2 dvx3
            let t1 = _mm512_unpackhi_pd(d0, d1); // dz0 dz1 dvz0 dvz1 dz2 dz3 dvz2 dvz3
            let t2 = _mm512_unpacklo_pd(d2, d3); // the same for pairs 4..7
            let t3 = _mm512_unpackhi_pd(d2, d3);
            // 128-bit blocks 0 and 2 of each: the positions; blocks 1 and 3: the velocities.
            let dx = _mm512_shuffle_f64x2::<0x88>(t0, t2);
            let dvx = _mm512_shuffle_f64x2::<0xDD>(t0, t2);
            let dz = _mm512_shuffle_f64x2::<0x88>(t1, t3);
            let dvz = _mm512_shuffle_f64x2::<0xDD>(t1, t3);
            // SAFETY: q + 7 < m and every slice here is m long (asserted above).
            let reach = unsafe { _mm512_loadu_pd(a.reach.as_ptr().add(q)) };
            let r2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dz, dz));
            let r = _mm512_sqrt_pd(r2);
            let inv = _mm512_div_pd(one, r);
            let nx = _mm512_mul_pd(dx, inv);
            let nz = _mm512_mul_pd(dz, inv);
            let vn = _mm512_add_pd(_mm512_mul_pd(dvx, nx), _mm512_mul_pd(dvz, nz));
            // The law on lanes (a clip is maxpd, 0 on NaN like the scalar f64::max).
            // SAFETY: as for `reach` (unused, and not loaded, by a law without radii).
            let reff = F64x8(unsafe { _mm512_loadu_pd(a.reff.as_ptr().add(q)) });
            let f = law.force(F64x8(_mm512_sub_pd(reach, r)), F64x8(vn), reff).0;
            let touching = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, _mm512_mul_pd(reach, reach));
            let fx = _mm512_mask_blend_pd(touching, nothing, _mm512_mul_pd(f, nx));
            let fz = _mm512_mask_blend_pd(touching, nothing, _mm512_mul_pd(f, nz));
            let lo = _mm512_unpacklo_pd(fx, fz); // fx0 fz0 fx2 fz2 fx4 fz4 fx6 fz6
            let hi = _mm512_unpackhi_pd(fx, fz); // fx1 fz1 fx3 fz3 fx5 fz5 fx7 fz7
                                                 // SAFETY: as for `reach`; [f64; 2] is two contiguous f64.
            unsafe {
                let out = pf.as_mut_ptr().add(q) as *mut f64;
                _mm512_storeu_pd(out, _mm512_permutex2var_pd(lo, first, hi));
                _mm512_storeu_pd(out.add(8), _mm512_permutex2var_pd(lo, second, hi));
            }
        }
        scalar_pass(a, law, 8 * blocks, pf);
    }
}

/// Pass 2: Newton's third law, as a gather per particle (no read-modify-write chains through
/// memory, which made a scatter latency-bound). Per particle: gravity, then the pairs where
/// it is second in list order, then the sum over its own pairs (first index), subtracted.
/// Padding slots add −0.0, which changes nothing.
///
fn gather(nl: &NeighborList, pf: &[[f64; 2]], p: Rows, g: f64, out: Store) {
    // The common widths get loops of a compile-time trip count (unrolled); the rest the
    // same code with a run-time count. Same operations, same order, same bits.
    match (nl.in_slots().1, nl.out_slots().1) {
        (3, 3) => gather_rows::<3, 3>(nl, pf, p, g, out),
        (3, 4) => gather_rows::<3, 4>(nl, pf, p, g, out),
        (4, 3) => gather_rows::<4, 3>(nl, pf, p, g, out),
        (4, 4) => gather_rows::<4, 4>(nl, pf, p, g, out),
        _ => gather_rows::<0, 0>(nl, pf, p, g, out),
    }
}

/// `gather` for row widths `WI`, `WO` (0: read them from the list).
#[inline(always)]
fn gather_rows<const WI: usize, const WO: usize>(
    nl: &NeighborList,
    pf: &[[f64; 2]],
    p: Rows,
    g: f64,
    out: Store,
) {
    let Rows {
        lo,
        hi,
        mass,
        first,
    } = p;
    let n = mass.len();
    let ((ins, wi), (outs, wo)) = (nl.in_slots(), nl.out_slots());
    let wi = if WI > 0 { WI } else { wi };
    let wo = if WO > 0 { WO } else { wo };
    assert!(ins.len() == n * wi && outs.len() == n * wo);
    assert!(lo <= hi && hi <= n);
    let Store { fx, fz } = out;
    assert!(fx.len() == hi - lo && fz.len() == hi - lo);
    let (ins, outs) = (&ins[lo * wi..hi * wi], &outs[lo * wo..hi * wo]);
    // Slots hold pair indices or the padding index m, never more (`NeighborList`, whose
    // slot rows are private to it), and pf has m + 1 entries.
    assert!(pf.len() == nl.pi().len() + 1);
    let at = |q: u32| {
        // SAFETY: q <= m < pf.len(), as above.
        V2::load(unsafe { pf.get_unchecked(q as usize) })
    };
    for (k, (row_in, row_out)) in ins.chunks_exact(wi).zip(outs.chunks_exact(wo)).enumerate() {
        let i = lo + k;
        let mut s = V2::new(0.0, if i < first { 0.0 } else { -mass[i] * g });
        for &q in row_in {
            s = s.add(at(q));
        }
        let mut a = V2::new(0.0, 0.0);
        for &q in row_out {
            a = a.sub(at(q));
        }
        (fx[k], fz[k]) = s.add(a).get();
    }
}

/// The forces of the rows `lo..`, slot k for particle `lo + k`.
struct Store<'a> {
    fx: &'a mut [f64],
    fz: &'a mut [f64],
}
