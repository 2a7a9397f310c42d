//! Pass 1 on AVX2, four pairs per iteration: lane l does `pair_step` of pair q + l, IEEE
//! operation by operation (both branches of the Coulomb test are computed and blended; the
//! sliding one only when a lane slides). The remainder goes through the scalar step.

use super::{scalar_pass, Consts, Pairs};
use crate::model::law::lanes::F64x4;
use crate::model::law::NormalLaw;
use std::arch::x86_64::*;

/// # Safety
/// The CPU must have AVX2; every index of `a.pi`, `a.pj` must be below `a.rec.len()` (a
/// list prepared for these particles).
#[target_feature(enable = "avx2")]
pub(super) unsafe fn pass<L: NormalLaw>(a: Pairs, law: &L, k: Consts) {
    let m = a.pi.len();
    assert!(a.pj.len() == m && a.reach.len() == m && a.xi.len() == m && a.slid.len() == m);
    assert!(a.shares.0.iter().all(|c| c.len() == m + 1));
    let n = a.rec.len();
    let rec = a.rec.as_ptr() as *const f64;
    // Macros, not closures, so that the intrinsics compile with this function's AVX2.
    macro_rules! splat {
        ($v:expr) => {
            _mm256_set1_pd($v)
        };
    }
    let sign = splat!(-0.0);
    let (zero, half, nothing) = (splat!(0.0), splat!(0.5), splat!(-0.0));
    // [u_a, w_a | u_b, w_b]: the 16 bytes at `off` of the records of particles a and b.
    macro_rules! two {
        ($a:expr, $b:expr, $off:expr) => {{
            let (ia, ib) = ($a as usize, $b as usize);
            debug_assert!(ia < n && ib < n);
            // SAFETY: indices below n (caller's contract); off + 2 <= 8 f64 per record.
            unsafe {
                let lo = _mm256_castpd128_pd256(_mm_load_pd(rec.add(8 * ia + $off)));
                _mm256_insertf128_pd::<1>(lo, _mm_load_pd(rec.add(8 * ib + $off)))
            }
        }};
    }
    // Lanes (u_0, u_1, u_2, u_3) and (w_0, ...) of pairs q..q + 4 of the side `ix`.
    macro_rules! lanes {
        ($ix:expr, $q:expr, $off:expr) => {{
            let e = two!($ix[$q], $ix[$q + 2], $off); // u0 w0 | u2 w2
            let o = two!($ix[$q + 1], $ix[$q + 3], $off); // u1 w1 | u3 w3
            (e, o)
        }};
    }
    let blocks = m / 4;
    for b in 0..blocks {
        let q = 4 * b;
        let (pie, pio) = lanes!(a.pi, q, 0);
        let (pje, pjo) = lanes!(a.pj, q, 0);
        let (vie, vio) = lanes!(a.pi, q, 2);
        let (vje, vjo) = lanes!(a.pj, q, 2);
        let (rie, rio) = lanes!(a.pi, q, 4);
        let (rje, rjo) = lanes!(a.pj, q, 4);
        let (de, dd) = (_mm256_sub_pd(pje, pie), _mm256_sub_pd(pjo, pio));
        let (dx, dz) = (_mm256_unpacklo_pd(de, dd), _mm256_unpackhi_pd(de, dd));
        let (ve, vd) = (_mm256_sub_pd(vje, vie), _mm256_sub_pd(vjo, vio));
        let (dvx, dvz) = (_mm256_unpacklo_pd(ve, vd), _mm256_unpackhi_pd(ve, vd));
        let (ri, wi) = (_mm256_unpacklo_pd(rie, rio), _mm256_unpackhi_pd(rie, rio));
        let (rj, wj) = (_mm256_unpacklo_pd(rje, rjo), _mm256_unpackhi_pd(rje, rjo));
        // SAFETY: q + 3 < m and reach, xi are m long (asserted above).
        let (reach, xi0) = unsafe {
            (
                _mm256_loadu_pd(a.reach.as_ptr().add(q)),
                _mm256_loadu_pd(a.xi.as_ptr().add(q)),
            )
        };
        let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dz, dz));
        // The scalar `r2 >= reach²` returns "no contact": touching is its negation.
        let touching = _mm256_cmp_pd::<_CMP_NGE_UQ>(r2, _mm256_mul_pd(reach, reach));
        let r = _mm256_sqrt_pd(r2);
        let nx = _mm256_div_pd(dx, r);
        let nz = _mm256_div_pd(dz, r);
        let delta = _mm256_sub_pd(reach, r);
        let vn = _mm256_add_pd(_mm256_mul_pd(dvx, nx), _mm256_mul_pd(dvz, nz));
        let spin = _mm256_add_pd(_mm256_mul_pd(ri, wi), _mm256_mul_pd(rj, wj));
        let vt = _mm256_add_pd(
            _mm256_sub_pd(_mm256_mul_pd(dvx, nz), _mm256_mul_pd(dvz, nx)),
            spin,
        );
        let reff = if L::USES_REFF {
            _mm256_div_pd(_mm256_mul_pd(ri, rj), _mm256_add_pd(ri, rj))
        } else {
            zero
        };
        let fnorm = law.force(F64x4(delta), F64x4(vn), F64x4(reff)).0;
        // SAFETY: AVX2 (this function's contract).
        let (xi, ft, slid) = unsafe { tangential(k, xi0, fnorm, vt, touching) };
        let nfn = _mm256_xor_pd(fnorm, sign);
        let fx = _mm256_sub_pd(_mm256_mul_pd(nfn, nx), _mm256_mul_pd(ft, nz));
        let fz = _mm256_add_pd(_mm256_mul_pd(nfn, nz), _mm256_mul_pd(ft, nx));
        let hd = _mm256_mul_pd(half, delta);
        let ti = _mm256_mul_pd(_mm256_sub_pd(ri, hd), ft);
        let tj = _mm256_mul_pd(_mm256_sub_pd(rj, hd), ft);
        macro_rules! keep {
            ($v:expr) => {
                _mm256_blendv_pd(nothing, $v, touching)
            };
        }
        let (fx, fz, ti, tj) = (keep!(fx), keep!(fz), keep!(ti), keep!(tj));
        let (gx, gz) = (
            keep!(_mm256_xor_pd(fx, sign)),
            keep!(_mm256_xor_pd(fz, sign)),
        );
        let xi = _mm256_blendv_pd(zero, xi, touching);
        let bits = _mm256_movemask_pd(slid);
        // SAFETY: q + 3 < m; xi, slid are m long and each share array m + 1 (asserted).
        unsafe {
            _mm256_storeu_pd(a.xi.as_mut_ptr().add(q), xi);
            for l in 0..4 {
                *a.slid.get_unchecked_mut(q + l) = bits & (1 << l) != 0;
            }
            for (c, v) in a.shares.0.iter_mut().zip([fx, fz, ti, gx, gz, tj]) {
                _mm256_storeu_pd(c.as_mut_ptr().add(q), v);
            }
        }
    }
    scalar_pass(a, law, k, 4 * blocks);
}

/// The tangential step (`super::super::tangential`) of the lanes: the new ξ, f_t and the
/// lanes that slid (among `touching`).
///
/// # Safety
/// AVX2.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn tangential(
    k: Consts,
    xi0: __m256d,
    fnorm: __m256d,
    vt: __m256d,
    touching: __m256d,
) -> (__m256d, __m256d, __m256d) {
    let sign = _mm256_set1_pd(-0.0);
    let zero = _mm256_setzero_pd();
    let mu = _mm256_set1_pd(k.law.mu);
    let nkt = _mm256_set1_pd(-k.law.kt);
    let gt = _mm256_set1_pd(k.law.gamma_t);
    let dt = _mm256_set1_pd(k.dt);
    // The scalar step's `-1.0 / kt`, the same IEEE division.
    let ninv = _mm256_set1_pd(-1.0 / k.law.kt);
    let mut xi = _mm256_add_pd(xi0, _mm256_mul_pd(vt, dt));
    let mut ft = _mm256_sub_pd(_mm256_mul_pd(nkt, xi), _mm256_mul_pd(gt, vt));
    let fscrit = _mm256_mul_pd(mu, _mm256_andnot_pd(sign, fnorm));
    let abs = _mm256_andnot_pd(sign, ft);
    let slid = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(abs, fscrit), touching);
    if _mm256_movemask_pd(slid) != 0 {
        let moved = _mm256_cmp_pd::<_CMP_NEQ_UQ>(xi, zero);
        let back = _mm256_add_pd(
            _mm256_div_pd(_mm256_mul_pd(fscrit, ft), abs),
            _mm256_mul_pd(gt, vt),
        );
        let xs = _mm256_mul_pd(ninv, back);
        let fs = _mm256_mul_pd(ft, _mm256_div_pd(fscrit, abs));
        xi = _mm256_blendv_pd(xi, xs, _mm256_and_pd(slid, moved));
        ft = _mm256_blendv_pd(ft, _mm256_blendv_pd(zero, fs, moved), slid);
    }
    (xi, ft, slid)
}
