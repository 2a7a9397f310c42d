//! The frictional pair pass in two passes, as the frictionless kernel's.
//!
//! Pass 1 computes, per listed pair, the contact's normal and tangential force and its new
//! history into per-pair records; its lanes are independent, so it runs 4 pairs at a time
//! on AVX2. Pass 2 gathers the records onto the particles through the list's per-particle
//! slot rows. The SIMD lanes read the particles from 32-byte `[x, z, vx, vz]` records (one
//! aligned load and a transpose instead of ten gathers per pair, as the frictionless kernel
//! measured) and gather radius and ω.
//!
//! Bit-identity with the serial loop this replaces (and across `--isa`): per pair, every
//! lane does exactly the IEEE operations of `pair_step` in its order (no FMA, divisions kept
//! as divisions: `dx / r` is not `dx * (1 / r)`). The serial loop added each pair to its
//! particles in list order, `+=` on i and `-=` on j; a particle's pairs in list order are
//! its in-slot row (pairs (i, k), i < k) then its out-slot row (pairs (k, j)), so pass 2
//! adds, in that order, the record "on j" (−f_x, −f_z, torque on j; x − y is x + (−y) in
//! IEEE) and "on i". A pair not in contact, and the padding slot, hold −0.0, and x + (−0.0)
//! is x for every x: the same sums as skipping it.

use super::Tangential;
use crate::force::Isa;
use crate::model::law::{reff, NormalLaw};
use crate::model::Particles;
use crate::neighbor::NeighborList;

/// One particle as the lanes read it, one cache line: `[x, z, vx, vz, r, ω, 0, 0]`.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct Rec([f64; 8]);

/// What a pair adds to its partners: f_x, f_z and torque on i, then on j.
pub(super) type Share = [f64; 6];

/// The "not in contact" share: adding it changes no sum.
const NOTHING: Share = [-0.0; 6];

/// The shares of every pair, one array per component (pass 1 stores whole registers), and
/// one padding slot at m.
#[derive(Debug, Clone, Default)]
pub(super) struct Shares(pub [Vec<f64>; 6]);

impl Shares {
    #[inline(always)]
    fn set(&mut self, q: usize, s: Share) {
        for (c, v) in self.0.iter_mut().zip(s) {
            c[q] = v;
        }
    }
}

/// Buffers of the pass, kept between steps (no allocation in the step once sized).
#[derive(Debug, Clone, Default)]
pub(super) struct Buffers {
    rec: Vec<Rec>,
    shares: Shares,
}

/// Constants of one evaluation.
#[derive(Clone, Copy)]
pub(super) struct Consts {
    pub law: Tangential,
    pub dt: f64,
}

/// What pass 1 reads and writes.
pub(super) struct Pairs<'a> {
    pub rec: &'a [Rec],
    pub pi: &'a [u32],
    pub pj: &'a [u32],
    pub reach: &'a [f64],
    /// History of each pair, advanced in place; whether it slid.
    pub xi: &'a mut [f64],
    pub slid: &'a mut [bool],
    pub shares: &'a mut Shares,
}

impl Buffers {
    /// Records of `p` and share buffers for the list's m pairs (the padding slot set).
    pub(super) fn prepare(&mut self, p: &Particles, omega: &[f64], m: usize) {
        self.rec.clear();
        let pos = p.x.iter().zip(&p.z);
        let vel = p.vx.iter().zip(&p.vz);
        let rot = p.radius.iter().zip(omega);
        let recs = pos.zip(vel).zip(rot);
        self.rec.extend(
            recs.map(|(((x, z), (vx, vz)), (r, w))| Rec([*x, *z, *vx, *vz, *r, *w, 0.0, 0.0])),
        );
        for c in &mut self.shares.0 {
            c.resize(m + 1, -0.0);
        }
        self.shares.set(m, NOTHING);
    }

    /// Pass 1 on `isa`: every pair's shares and new history.
    pub(super) fn pass1<L: NormalLaw>(
        &mut self,
        isa: Isa,
        law: &L,
        k: Consts,
        nl: &NeighborList,
        xi: &mut [f64],
        slid: &mut [bool],
    ) {
        // Every index of a list prepared for these particles is below their count
        // (`NeighborList::prepare`, as the frictionless kernel relies on): the SIMD loads of
        // the records are unchecked.
        assert!(nl.built_for(self.rec.len()));
        let a = Pairs {
            rec: &self.rec,
            pi: nl.pi(),
            pj: nl.pj(),
            reach: nl.reach(),
            xi,
            slid,
            shares: &mut self.shares,
        };
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa` is Avx2 only if the CPU has AVX2 (`Isa::detect`, `set_isa`).
            Isa::Avx2 => unsafe { avx2::pass(a, law, k) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa` is Avx512 only if the CPU has AVX-512F (and so AVX2).
            Isa::Avx512 => unsafe { avx512::pass(a, law, k) },
            _ => scalar_pass(a, law, k, 0),
        }
    }

    /// Pass 2: gravity and the shares of every pair into `fx`, `fz`, `torque`.
    pub(super) fn gather(&self, nl: &NeighborList, p: &mut Particles, torque: &mut [f64], g: f64) {
        // The common widths get rows of a compile-time length (unrolled); the rest the same
        // code with a run-time one. Same operations, same order, same bits.
        match (nl.in_slots().1, nl.out_slots().1) {
            (3, 3) => self.rows::<3, 3>(nl, p, torque, g),
            (3, 4) => self.rows::<3, 4>(nl, p, torque, g),
            (4, 3) => self.rows::<4, 3>(nl, p, torque, g),
            (4, 4) => self.rows::<4, 4>(nl, p, torque, g),
            _ => self.rows::<0, 0>(nl, p, torque, g),
        }
    }

    /// `gather` for row widths `WI`, `WO` (0: the list's).
    #[inline(always)]
    fn rows<const WI: usize, const WO: usize>(
        &self,
        nl: &NeighborList,
        p: &mut Particles,
        torque: &mut [f64],
        g: f64,
    ) {
        let n = p.len();
        let ((ins, wi), (outs, wo)) = (nl.in_slots(), nl.out_slots());
        let wi = if WI > 0 { WI } else { wi };
        let wo = if WO > 0 { WO } else { wo };
        assert!(ins.len() == n * wi && outs.len() == n * wo && torque.len() == n);
        assert!(p.fx.len() == n && p.fz.len() == n && p.mass.len() == n);
        // Slots hold pair indices or the padding index m (`NeighborList`): below m + 1.
        let m = nl.pi().len();
        assert!(self.shares.0.iter().all(|c| c.len() == m + 1));
        let [fxi, fzi, ti, fxj, fzj, tj] = &self.shares.0;
        let rows = ins.chunks_exact(wi).zip(outs.chunks_exact(wo));
        for (i, (row_in, row_out)) in rows.enumerate() {
            let fz = if i < p.first_mobile {
                0.0
            } else {
                -p.mass[i] * g
            };
            let mut s = [0.0, fz, 0.0];
            add_row(&mut s, row_in, [fxj, fzj, tj]);
            add_row(&mut s, row_out, [fxi, fzi, ti]);
            (p.fx[i], p.fz[i], torque[i]) = (s[0], s[1], s[2]);
        }
    }
}

/// Adds the shares of the pairs of `row` (in its order) to `s`; every slot is at most m and
/// each of `c` m + 1 long (asserted by the caller).
#[inline(always)]
fn add_row(s: &mut [f64; 3], row: &[u32], c: [&Vec<f64>; 3]) {
    for &q in row {
        let q = q as usize;
        debug_assert!(c.iter().all(|c| q < c.len()));
        // SAFETY: q < len, the caller's assertion.
        unsafe {
            s[0] += c[0].get_unchecked(q);
            s[1] += c[1].get_unchecked(q);
            s[2] += c[2].get_unchecked(q);
        }
    }
}

/// One pair's step: the shares on i and j, the new history and whether it slid; a pair not
/// in contact gives `NOTHING`, ξ = 0, false. The operations of the serial loop, in order.
#[inline(always)]
fn pair_step<L: NormalLaw>(
    law: &L,
    k: Consts,
    a: &Rec,
    b: &Rec,
    reach: f64,
    xi: f64,
) -> (Share, f64, bool) {
    let dx = b.0[0] - a.0[0];
    let dz = b.0[1] - a.0[1];
    let r2 = dx * dx + dz * dz;
    if r2 >= reach * reach {
        return (NOTHING, 0.0, false);
    }
    let r = r2.sqrt();
    let (nx, nz) = (dx / r, dz / r);
    let (dvx, dvz) = (b.0[2] - a.0[2], b.0[3] - a.0[3]);
    let (ri, rj, wi, wj) = (a.0[4], b.0[4], a.0[5], b.0[5]);
    let delta = reach - r;
    let vn = dvx * nx + dvz * nz;
    // (v_i − v_j)·t with t = (−n_z, n_x), plus the surfaces' rotation.
    let vt = dvx * nz - dvz * nx + (ri * wi + rj * wj);
    let fnorm = law.force(delta, vn, reff(ri, rj));
    let o = super::tangential(k.law, xi, fnorm, vt, k.dt);
    // Force on i: −f_n n + f_t t.
    let fx = -fnorm * nx - o.ft * nz;
    let fz = -fnorm * nz + o.ft * nx;
    let ti = (ri - 0.5 * delta) * o.ft;
    let tj = (rj - 0.5 * delta) * o.ft;
    ([fx, fz, ti, -fx, -fz, tj], o.xi, o.slid)
}

/// Checks the lengths every pass relies on (the indices are below the record count: `pass1`
/// asserts that the list was prepared for these particles); returns the pair count m.
fn check(a: &Pairs) -> usize {
    let m = a.pi.len();
    assert!(a.pj.len() == m && a.reach.len() == m && a.xi.len() == m && a.slid.len() == m);
    assert!(a.shares.0.iter().all(|c| c.len() == m + 1));
    m
}

/// Pass 1 on the pairs `from..`, one at a time.
fn scalar_pass<L: NormalLaw>(a: Pairs, law: &L, k: Consts, from: usize) {
    let m = check(&a);
    for q in from..m {
        let (i, j) = (a.pi[q] as usize, a.pj[q] as usize);
        let (s, xi, slid) = pair_step(law, k, &a.rec[i], &a.rec[j], a.reach[q], a.xi[q]);
        a.shares.set(q, s);
        (a.xi[q], a.slid[q]) = (xi, slid);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(target_arch = "x86_64")]
mod wide;
