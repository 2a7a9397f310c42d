//! The lane-wise step of pass 1, written once for the AVX2 and AVX-512 registers: lane l
//! does `pair_step` of its pair, IEEE operation by operation (both branches of the Coulomb
//! test are computed and selected; the sliding one only when a lane slides). Every method
//! is `#[inline(always)]`, so it compiles into the caller's `#[target_feature]` pass with
//! the caller's instruction set, as `model::law::lanes` does for the normal law.

use super::{Consts, Pairs};
use crate::model::law::lanes::{F64x4, F64x8, Lanes};
use crate::model::law::NormalLaw;
use std::arch::x86_64::*;

/// What the step needs beyond `Lanes`: the tests, selection and sign operations.
pub(super) trait Wide: Lanes {
    type Mask: Copy;
    const LANES: usize;
    /// # Safety
    /// `p` valid for `LANES` reads (writes).
    unsafe fn load(p: *const f64) -> Self;
    unsafe fn store(self, p: *mut f64);
    /// `!(self >= o)`, true on NaN (the scalar step's "no contact" test negated).
    fn not_ge(self, o: Self) -> Self::Mask;
    /// `self > o`, false on NaN.
    fn gt(self, o: Self) -> Self::Mask;
    /// `self != o`, true on NaN.
    fn ne(self, o: Self) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Bit l set when lane l of `m` is.
    fn bits(m: Self::Mask) -> u32;
    /// Lane-wise `if m { yes } else { no }`.
    fn select(m: Self::Mask, yes: Self, no: Self) -> Self;
    /// |x| and −x: the sign bit cleared or flipped, as `f64::abs` and `-x`.
    fn abs(self) -> Self;
    fn neg(self) -> Self;
}

// SAFETY (both impls): the types are built only inside functions compiled with their
// feature (the passes, selected only when the CPU has it), and every method is inlined there.
impl Wide for F64x4 {
    type Mask = __m256d;
    const LANES: usize = 4;
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        F64x4(unsafe { _mm256_loadu_pd(p) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        unsafe { _mm256_storeu_pd(p, self.0) }
    }
    #[inline(always)]
    fn not_ge(self, o: Self) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_NGE_UQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn ne(self, o: Self) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_NEQ_UQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn and(a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_and_pd(a, b) }
    }
    #[inline(always)]
    fn bits(m: __m256d) -> u32 {
        unsafe { _mm256_movemask_pd(m) as u32 }
    }
    #[inline(always)]
    fn select(m: __m256d, yes: Self, no: Self) -> Self {
        F64x4(unsafe { _mm256_blendv_pd(no.0, yes.0, m) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64x4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    #[inline(always)]
    fn neg(self) -> Self {
        F64x4(unsafe { _mm256_xor_pd(_mm256_set1_pd(-0.0), self.0) })
    }
}

impl Wide for F64x8 {
    type Mask = __mmask8;
    const LANES: usize = 8;
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        F64x8(unsafe { _mm512_loadu_pd(p) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        unsafe { _mm512_storeu_pd(p, self.0) }
    }
    #[inline(always)]
    fn not_ge(self, o: Self) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn ne(self, o: Self) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn and(a: __mmask8, b: __mmask8) -> __mmask8 {
        a & b
    }
    #[inline(always)]
    fn bits(m: __mmask8) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn select(m: __mmask8, yes: Self, no: Self) -> Self {
        F64x8(unsafe { _mm512_mask_blend_pd(m, no.0, yes.0) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64x8(unsafe { _mm512_abs_pd(self.0) })
    }
    #[inline(always)]
    fn neg(self) -> Self {
        // AVX-512F has no `xor_pd`: the integer xor of the sign bit.
        let sign = unsafe { _mm512_castpd_si512(_mm512_set1_pd(-0.0)) };
        F64x8(unsafe { _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(self.0), sign)) })
    }
}

/// The 16 bytes at `off` of the records of the particles `ix[q..q + 4]` as two registers:
/// [u_0, w_0 | u_2, w_2] and [u_1, w_1 | u_3, w_3] (their unpacklo/hi are the u and w lanes
/// in order). One 16-byte load and insert per record instead of a gather per value.
///
/// # Safety
/// AVX2; every index of `ix[q..q + 4]` below the record count of `rec`, off ≤ 6 and even.
#[inline(always)]
pub(super) unsafe fn four(rec: *const f64, ix: &[u32], q: usize, off: usize) -> (__m256d, __m256d) {
    // A function, not a closure: inlined into the caller's instruction set.
    #[inline(always)]
    unsafe fn two(rec: *const f64, a: u32, b: u32, off: usize) -> __m256d {
        let (a, b) = (a as usize, b as usize);
        // SAFETY: the caller's contract; records are 64-byte aligned, off even.
        unsafe {
            let lo = _mm256_castpd128_pd256(_mm_load_pd(rec.add(8 * a + off)));
            _mm256_insertf128_pd::<1>(lo, _mm_load_pd(rec.add(8 * b + off)))
        }
    }
    // SAFETY: the caller's contract.
    unsafe {
        (
            two(rec, ix[q], ix[q + 2], off),
            two(rec, ix[q + 1], ix[q + 3], off),
        )
    }
}

/// Pass 1 on the pairs q..q + LANES from their loaded lanes `d` = [dx, dz, dvx, dvz] of
/// record_j − record_i and [r_i, r_j, ω_i, ω_j]: `step` and its stores.
///
/// # Safety
/// q + LANES <= m, `a`'s slices as `pass` asserts (xi, slid, reach m long, shares m + 1).
#[inline(always)]
pub(super) unsafe fn block<V: Wide, L: NormalLaw>(
    a: &mut Pairs,
    law: &L,
    k: Consts,
    q: usize,
    d: [V; 8],
) {
    debug_assert!(q + V::LANES <= a.pi.len());
    // SAFETY: the caller's contract.
    unsafe {
        let reach = V::load(a.reach.as_ptr().add(q));
        let (xi, shares, slid) = step(law, k, d, reach, V::load(a.xi.as_ptr().add(q)));
        xi.store(a.xi.as_mut_ptr().add(q));
        for l in 0..V::LANES {
            *a.slid.get_unchecked_mut(q + l) = slid & (1 << l) != 0;
        }
        for (c, v) in a.shares.0.iter_mut().zip(shares) {
            v.store(c.as_mut_ptr().add(q));
        }
    }
}

/// `pair_step` on every lane: the new ξ, the six share components (`Shares` order) and
/// the bits of the lanes that slid.
#[inline(always)]
fn step<V: Wide, L: NormalLaw>(law: &L, k: Consts, d: [V; 8], reach: V, xi: V) -> (V, [V; 6], u32) {
    let [dx, dz, dvx, dvz, ri, rj, wi, wj] = d;
    let zero = V::splat(0.0);
    let r2 = dx.mul(dx).add(dz.mul(dz));
    let touching = r2.not_ge(reach.mul(reach));
    let r = r2.sqrt();
    let (nx, nz) = (dx.div(r), dz.div(r));
    let delta = reach.sub(r);
    let vn = dvx.mul(nx).add(dvz.mul(nz));
    let vt = dvx.mul(nz).sub(dvz.mul(nx)).add(ri.mul(wi).add(rj.mul(wj)));
    let reff = if L::USES_REFF {
        ri.mul(rj).div(ri.add(rj))
    } else {
        zero
    };
    let fnorm = law.force(delta, vn, reff);
    let (xi, ft, slid) = tangential(k, xi, fnorm, vt, touching);
    let nfn = fnorm.neg();
    let fx = nfn.mul(nx).sub(ft.mul(nz));
    let fz = nfn.mul(nz).add(ft.mul(nx));
    let hd = V::splat(0.5).mul(delta);
    let ti = ri.sub(hd).mul(ft);
    let tj = rj.sub(hd).mul(ft);
    // (A function, not a closure: inlined into the caller's instruction set.)
    let (fx, fz) = (keep(touching, fx), keep(touching, fz));
    let (gx, gz) = (keep(touching, fx.neg()), keep(touching, fz.neg()));
    let shares = [fx, fz, keep(touching, ti), gx, gz, keep(touching, tj)];
    (V::select(touching, xi, zero), shares, V::bits(slid))
}

/// `v` where touching, else −0.0 (adds nothing).
#[inline(always)]
fn keep<V: Wide>(touching: V::Mask, v: V) -> V {
    V::select(touching, v, V::splat(-0.0))
}

/// `super::super::tangential` on the lanes: the new ξ, f_t and the lanes that slid (among
/// `touching`).
#[inline(always)]
fn tangential<V: Wide>(k: Consts, xi: V, fnorm: V, vt: V, touching: V::Mask) -> (V, V, V::Mask) {
    let (kt, gt) = (k.law.kt, V::splat(k.law.gamma_t));
    let zero = V::splat(0.0);
    let mut xi = xi.add(vt.mul(V::splat(k.dt)));
    let mut ft = V::splat(-kt).mul(xi).sub(gt.mul(vt));
    let fscrit = V::splat(k.law.mu).mul(fnorm.abs());
    let a = ft.abs();
    let slid = V::and(a.gt(fscrit), touching);
    if V::bits(slid) != 0 {
        let moved = xi.ne(zero);
        // The scalar step's `-1.0 / kt`, the same IEEE division.
        let back = fscrit.mul(ft).div(a).add(gt.mul(vt));
        let xs = V::splat(-1.0 / kt).mul(back);
        let fs = ft.mul(fscrit.div(a));
        xi = V::select(V::and(slid, moved), xs, xi);
        ft = V::select(slid, V::select(moved, fs, zero), ft);
    }
    (xi, ft, slid)
}
