//! The pair forces of FIRE's gradient (`System::gradient_into`), four pairs at a time.
//!
//! FIRE evaluates forces hundreds of thousands of times on the buckled flat piles of fig2
//! (1.25 million on the 60° L0 = 40 pile at g = 3), and the pair-by-pair loop, bound by its
//! one square root and two divisions per pair, was 45 % of a FIRE iteration. Here they run
//! on AVX2 lanes: each lane does exactly the IEEE operations of the scalar formula (no FMA,
//! sqrt and division correctly rounded in any width), and the gradient is then summed pair by
//! pair in list order as before, so the bits do not change. A pair not in contact gives −0.0,
//! which leaves the gradient's sums unchanged (they start at +0.0 and so are never −0.0).

use crate::force::team::Team;
use crate::model::law::{reff, ContactLaw, NormalLaw, Visit};
use crate::model::Particles;
use crate::neighbor::NeighborList;

/// One particle as the lanes read it: x, z, radius.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct Rec([f64; 4]);

/// Per-pair force buffers, kept between evaluations (no allocation in FIRE's loop).
#[derive(Debug, Default)]
pub(super) struct PairForces {
    rec: Vec<Rec>,
    /// Force on j of each listed pair, [f n_x, f n_z] (−0.0 when not in contact), and one
    /// more entry, −0.0: the padding slot of the list's rows (it changes no sum).
    pub fv: Vec<[f64; 2]>,
}

impl PairForces {
    /// The force of every pair of `nl` (built for `p`) at rest, into `fv`, then the padding
    /// slot. With a `team` and a split (`split_of`), the two parts of the list on two
    /// threads: each pair's slot gets the same operations, so the same bits.
    pub fn compute(
        &mut self,
        p: &Particles,
        nl: &NeighborList,
        law: &ContactLaw,
        team: Option<(&Team, usize)>,
    ) {
        let n = p.len();
        // A list built for n particles holds only indices below n (the lanes' loads
        // rely on it).
        assert!(
            nl.built_for(n),
            "neighbour list not built for {n} particles"
        );
        let (pi, pj) = (nl.pi(), nl.pj());
        self.rec.clear();
        self.rec
            .extend((0..n).map(|i| Rec([p.x[i], p.z[i], p.radius[i], 0.0])));
        // Every pair's slot is written by the pass, so the buffer is only resized (FIRE on
        // a 27 000-particle pile spent 3.5 % of its time zeroing it at every evaluation).
        let m = pi.len();
        self.fv.resize(m + 1, [0.0; 2]);
        assert!(pj.len() == m);
        let split = team.map_or(m, |t| t.1.min(m));
        let rec = &self.rec;
        let (fa, fb) = self.fv[..m].split_at_mut(split);
        let (pa, pb) = (pi.split_at(split), pj.split_at(split));
        let first = Pass {
            rec,
            pi: pa.0,
            pj: pb.0,
            fv: fa,
        };
        match team {
            Some((team, _)) if split < m => {
                let second = Pass {
                    rec,
                    pi: pa.1,
                    pj: pb.1,
                    fv: fb,
                };
                team.both(|| law.visit(first), || law.visit(second));
            }
            _ => law.visit(first),
        }
        self.fv[m] = [-0.0; 2];
    }
}

/// Pairs from which FIRE's gradient runs on two threads when asked (`System::threads`).
pub(super) const PAR_PAIRS: usize = 16_384;

/// Where the list of `m` pairs is split for two threads: half-way, at a multiple of the
/// lane width (the parts' lanes are then the whole list's).
pub(super) fn split_of(m: usize) -> usize {
    (m / 2) & !7
}

struct Pass<'a> {
    rec: &'a [Rec],
    pi: &'a [u32],
    pj: &'a [u32],
    fv: &'a mut [[f64; 2]],
}

impl Visit for Pass<'_> {
    type Out = ();
    #[inline]
    fn visit<L: NormalLaw>(self, law: L) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2; indices are below rec.len() (`compute`'s list).
            return unsafe { avx2::pass(self, &law) };
        }
        scalar(self, &law, 0);
    }
}

/// The force of one pair as `System::eval` computes it: f(δ) at v = 0 along the unit
/// normal dx/r, dz/r.
#[inline(always)]
fn pair<L: NormalLaw>(a: &Rec, b: &Rec, law: &L) -> [f64; 2] {
    let dx = b.0[0] - a.0[0];
    let dz = b.0[1] - a.0[1];
    let reach = a.0[2] + b.0[2];
    let r2 = dx * dx + dz * dz;
    if r2 < reach * reach {
        let r = r2.sqrt();
        let f = law.force(reach - r, 0.0, reff(a.0[2], b.0[2]));
        [f * (dx / r), f * (dz / r)]
    } else {
        [-0.0, -0.0]
    }
}

/// The pairs from `from` on, one at a time.
fn scalar<L: NormalLaw>(s: Pass, law: &L, from: usize) {
    let pairs = s.pi.iter().zip(s.pj).skip(from);
    for (out, (&i, &j)) in s.fv.iter_mut().skip(from).zip(pairs) {
        *out = pair(&s.rec[i as usize], &s.rec[j as usize], law);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Pass;
    use crate::model::law::lanes::F64x4;
    use crate::model::law::NormalLaw;
    use std::arch::x86_64::*;

    /// Four pairs per iteration, lane by lane the operations of `super::pair`; the
    /// remainder through it.
    ///
    /// # Safety
    /// The CPU must have AVX2 and every index of `s.pi`, `s.pj` must be below `s.rec.len()`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pass<L: NormalLaw>(s: Pass, law: &L) {
        let m = s.pi.len();
        assert!(s.pj.len() == m && s.fv.len() == m);
        let rec = s.rec.as_ptr() as *const f64;
        let nothing = _mm256_set1_pd(-0.0);
        macro_rules! load {
            ($i:expr) => {{
                // SAFETY: the index is below rec.len() (caller's contract); records are
                // 32-byte aligned.
                unsafe { _mm256_load_pd(rec.add(4 * $i as usize)) }
            }};
        }
        let blocks = m / 4;
        for b in 0..blocks {
            let q = 4 * b;
            // [xj, zj, rj, 0] and [xi, zi, ri, 0] of the four pairs, transposed to lanes.
            let (ai, aj) = (&s.pi[q..q + 4], &s.pj[q..q + 4]);
            macro_rules! lanes {
                ($r0:expr, $r1:expr, $r2:expr, $r3:expr) => {{
                    let t0 = _mm256_unpacklo_pd($r0, $r1); // x0 x1 r0 r1
                    let t1 = _mm256_unpackhi_pd($r0, $r1); // z0 z1 0 0
                    let t2 = _mm256_unpacklo_pd($r2, $r3);
                    let t3 = _mm256_unpackhi_pd($r2, $r3);
                    (
                        _mm256_permute2f128_pd::<0x20>(t0, t2),
                        _mm256_permute2f128_pd::<0x20>(t1, t3),
                        _mm256_permute2f128_pd::<0x31>(t0, t2),
                    )
                }};
            }
            let (xi, zi, ri) = lanes!(load!(ai[0]), load!(ai[1]), load!(ai[2]), load!(ai[3]));
            let (xj, zj, rj) = lanes!(load!(aj[0]), load!(aj[1]), load!(aj[2]), load!(aj[3]));
            let dx = _mm256_sub_pd(xj, xi);
            let dz = _mm256_sub_pd(zj, zi);
            let reach = _mm256_add_pd(ri, rj);
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dz, dz));
            let r = _mm256_sqrt_pd(r2);
            let reff = if L::USES_REFF {
                _mm256_div_pd(_mm256_mul_pd(ri, rj), reach)
            } else {
                _mm256_setzero_pd()
            };
            let delta = F64x4(_mm256_sub_pd(reach, r));
            let f = law.force(delta, F64x4(_mm256_setzero_pd()), F64x4(reff)).0;
            let touching = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_mul_pd(reach, reach));
            let fx = _mm256_mul_pd(f, _mm256_div_pd(dx, r));
            let fz = _mm256_mul_pd(f, _mm256_div_pd(dz, r));
            let fx = _mm256_blendv_pd(nothing, fx, touching);
            let fz = _mm256_blendv_pd(nothing, fz, touching);
            let lo = _mm256_unpacklo_pd(fx, fz); // fx0 fz0 fx2 fz2
            let hi = _mm256_unpackhi_pd(fx, fz); // fx1 fz1 fx3 fz3
                                                 // SAFETY: q + 3 < m = fv.len(); [f64; 2] is two contiguous f64.
            unsafe {
                let out = s.fv.as_mut_ptr().add(q) as *mut f64;
                _mm256_storeu_pd(out, _mm256_permute2f128_pd::<0x20>(lo, hi));
                _mm256_storeu_pd(out.add(4), _mm256_permute2f128_pd::<0x31>(lo, hi));
            }
        }
        super::scalar(s, law, 4 * blocks);
    }
}
