//! Pass 1 on AVX2, four pairs per iteration (`wide::step` on the lanes); the remainder goes
//! through the scalar step.

use super::wide::{block, four};
use super::{check, scalar_pass, Consts, Pairs};
use crate::model::law::lanes::F64x4;
use crate::model::law::NormalLaw;
use std::arch::x86_64::*;

/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn pass<L: NormalLaw>(mut a: Pairs, law: &L, k: Consts) {
    let m = check(&a);
    let rec = a.rec.as_ptr() as *const f64;
    // SAFETY (`four`): AVX2, the indices checked, offsets 0, 2, 4.
    macro_rules! lanes {
        ($ix:expr, $q:expr, $off:expr) => {
            unsafe { four(rec, $ix, $q, $off) }
        };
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
        let d = [dx, dz, dvx, dvz, ri, rj, wi, wj].map(F64x4);
        // SAFETY: q + 4 <= m, the slices as asserted above.
        unsafe { block(&mut a, law, k, q, d) };
    }
    scalar_pass(a, law, k, 4 * blocks);
}
