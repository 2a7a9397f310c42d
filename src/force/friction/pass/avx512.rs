//! Pass 1 on AVX-512, eight pairs per iteration (`wide::step` on the lanes, mask registers
//! for the tests): half the instructions per pair of AVX2, and the loop is not bound by the
//! divider alone (measured: ×1.1 on the whole frictional step). The remainder goes through
//! the scalar step.

use super::wide::{block, four};
use super::{check, scalar_pass, Consts, Pairs};
use crate::model::law::lanes::F64x8;
use crate::model::law::NormalLaw;
use std::arch::x86_64::*;

/// # Safety
/// The CPU must have AVX-512F.
#[target_feature(enable = "avx512f,avx2")]
pub(super) unsafe fn pass<L: NormalLaw>(mut a: Pairs, law: &L, k: Consts) {
    let m = check(&a);
    let rec = a.rec.as_ptr() as *const f64;
    // [pairs q, q+2 | q+4, q+6] and [q+1, q+3 | q+5, q+7] of side `ix`: unpacklo/hi of the
    // two give (u_q .. u_q+7) and (w_q .. w_q+7) in order.
    macro_rules! lanes {
        ($ix:expr, $q:expr, $off:expr) => {{
            // SAFETY (`four`): AVX2 (implied by AVX-512F), the indices checked, offsets 0, 2, 4.
            let ((e0, o0), (e1, o1)) =
                unsafe { (four(rec, $ix, $q, $off), four(rec, $ix, $q + 4, $off)) };
            let e = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(e0), e1);
            let o = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(o0), o1);
            (e, o)
        }};
    }
    macro_rules! split {
        ($e:expr, $o:expr) => {
            (_mm512_unpacklo_pd($e, $o), _mm512_unpackhi_pd($e, $o))
        };
    }
    let blocks = m / 8;
    for b in 0..blocks {
        let q = 8 * b;
        let (pie, pio) = lanes!(a.pi, q, 0);
        let (pje, pjo) = lanes!(a.pj, q, 0);
        let (vie, vio) = lanes!(a.pi, q, 2);
        let (vje, vjo) = lanes!(a.pj, q, 2);
        let (rie, rio) = lanes!(a.pi, q, 4);
        let (rje, rjo) = lanes!(a.pj, q, 4);
        let (dx, dz) = split!(_mm512_sub_pd(pje, pie), _mm512_sub_pd(pjo, pio));
        let (dvx, dvz) = split!(_mm512_sub_pd(vje, vie), _mm512_sub_pd(vjo, vio));
        let (ri, wi) = split!(rie, rio);
        let (rj, wj) = split!(rje, rjo);
        let d = [dx, dz, dvx, dvz, ri, rj, wi, wj].map(F64x8);
        // SAFETY: q + 8 <= m, the slices as asserted above.
        unsafe { block(&mut a, law, k, q, d) };
    }
    scalar_pass(a, law, k, 8 * blocks);
}
