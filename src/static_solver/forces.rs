//! FIRE's gradient (`System::gradient_into`) and its other per-step passes, on one thread
//! or on the two of its team. The pair forces run four pairs at a time.
//!
//! FIRE evaluates forces hundreds of thousands of times on the buckled flat piles of fig2
//! (1.25 million on the 60° L0 = 40 pile at g = 3), and the pair-by-pair loop, bound by its
//! one square root and two divisions per pair, was 45 % of a FIRE iteration. Here they run
//! on AVX2 lanes: each lane does exactly the IEEE operations of the scalar formula (no FMA,
//! sqrt and division correctly rounded in any width), and the gradient is then summed pair by
//! pair in list order, so the bits do not depend on the width or the threads. A pair not in
//! contact gives −0.0, which leaves the gradient's sums unchanged (they start at +0.0 and so
//! are never −0.0). The pair force is (f/r)·(dx, dz), one division fewer than `eval`'s
//! f·(dx/r, dz/r): FIRE's bits are its own (its path is not Newton's), to rounding the same.

use super::system::{System, NONE};
use crate::force::lanes::V2;
use crate::force::team::Team;
use crate::model::law::{reff, ContactLaw, NormalLaw, Visit};
use crate::model::Particles;
use crate::neighbor::NeighborList;

/// One particle as the lanes read it: x, z, radius.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct Rec([f64; 4]);

impl Rec {
    fn of(x: f64, z: f64, radius: f64) -> Rec {
        Rec([x, z, radius, 0.0])
    }
}

/// Per-pair force buffers, kept between evaluations (no allocation in FIRE's loop).
#[derive(Debug, Default)]
pub(super) struct PairForces {
    rec: Vec<Rec>,
    /// Force on j of each listed pair, [f n_x, f n_z] (−0.0 when not in contact), and one
    /// more entry, −0.0: the padding slot of the list's rows (it changes no sum).
    pub fv: Vec<[f64; 2]>,
}

impl PairForces {
    /// The records of every particle, those from `mid` on by the `team`'s second thread:
    /// each half's pair pass then reads them from its own cache (written on one thread,
    /// they crossed between the cores at every evaluation and two threads were no faster
    /// than one).
    fn records(&mut self, p: &Particles, mid: usize, team: Option<&Team>) {
        let n = p.len();
        self.rec.resize(n, Rec::default());
        let fill = |out: &mut [Rec], from: usize| {
            for (k, r) in out.iter_mut().enumerate() {
                let i = from + k;
                *r = Rec::of(p.x[i], p.z[i], p.radius[i]);
            }
        };
        let (ra, rb) = self.rec.split_at_mut(mid.min(n));
        // Without a team (or a split) the second part is empty.
        let helper = team.filter(|_| mid < n);
        Team::both_or_in_turn(helper, || fill(ra, 0), || fill(rb, mid));
    }

    /// The force of every pair of `nl` at rest, from the records of its `n` particles
    /// (`records`, or FIRE's move), into `fv`, then the padding slot. With a `team` and a
    /// split (`split_of`), the two parts of the list on two threads: each pair's slot gets
    /// the same operations, so the same bits.
    fn pairs(
        &mut self,
        n: usize,
        nl: &NeighborList,
        law: &ContactLaw,
        team: Option<(&Team, usize)>,
    ) {
        // A list built for n particles holds only indices below n (the lanes' loads
        // rely on it), and the records are those of the n particles.
        assert!(
            nl.built_for(n) && self.rec.len() == n,
            "neighbour list or records not of {n} particles"
        );
        let (pi, pj) = (nl.pi(), nl.pj());
        let m = pi.len();
        let split = team.map_or(m, |t| t.1.min(m));
        let helper = team.map(|t| t.0).filter(|_| split < m);
        // Every pair's slot is written by the pass, so the buffer is only resized (FIRE on
        // a 27 000-particle pile spent 3.5 % of its time zeroing it at every evaluation).
        self.fv.resize(m + 1, [0.0; 2]);
        assert!(pj.len() == m);
        let rec = &self.rec;
        let (fa, fb) = self.fv[..m].split_at_mut(split);
        let (pa, pb) = (pi.split_at(split), pj.split_at(split));
        let first = Pass {
            rec,
            pi: pa.0,
            pj: pb.0,
            fv: fa,
        };
        let second = Pass {
            rec,
            pi: pa.1,
            pj: pb.1,
            fv: fb,
        };
        Team::both_or_in_turn(helper, || law.visit(first), || law.visit(second));
        self.fv[m] = [-0.0; 2];
    }
}

/// Pairs from which FIRE's gradient runs on two threads when asked (`System::threads`).
pub(super) const PAR_PAIRS: usize = 16_384;

/// Where the list `pi` (first particles, sorted) is split for two threads: at the first
/// pair of particle `mid` (FIRE's halves, `fire_half`), rounded down to a multiple of the
/// lane width (the parts' lanes are then the whole list's).
pub(super) fn split_of(pi: &[u32], mid: usize) -> usize {
    pi.partition_point(|&i| (i as usize) < mid) & !7
}

/// FIRE's passes over the particles (its layout: `gradient_into`).
impl System {
    /// Start the second thread of `gradient_into` when `threads` > 1 and the list is big
    /// enough to be split (for one FIRE run; a small pile's would only spin).
    /// Not while other jobs took the other core since the last FIRE run (`Meter`): two
    /// threads that wait for each other by spinning lose whole time slices beside them.
    pub fn team_up(&mut self) {
        let big = self.nl.pi().len() >= PAR_PAIRS;
        if self.threads > 1 && big && self.team.is_none() && self.meter.room_for_two() {
            self.team = Some(Team::new());
        }
    }

    /// End it: it waits by spinning, and between FIRE runs (Newton's factorisations, the
    /// stage's λ_min beside them) a spinning thread took the core another one needed
    /// (measured: 2 threads no faster than 1 on the 30° L0 = 400 pile until it was ended).
    pub fn team_down(&mut self) {
        self.team = None;
        self.meter.start();
    }

    /// The gradient of `eval(g, false)` into `grad` and the residual (`residual_of`'s),
    /// without the energy: FIRE needs only the forces, and hundreds of thousands of them.
    /// `grad` is in FIRE's layout, by particle: slot 2k is the x component of mobile
    /// particle `first_mobile + k` (0 where x is fixed), 2k + 1 its z. So a range of
    /// particles is a range of slots, and FIRE's two threads each work on their own half of
    /// every array (with the degrees of freedom in their order, by x, each thread wrote
    /// and read all over the arrays, and two threads were slower than one).
    /// The pair forces come from `forces` (SIMD lanes), then each particle sums its pairs
    /// from the list's rows: first those it is the second particle of, then those it is the
    /// first of, each in list order, then the wall. Because the list is sorted by first
    /// particle and j > i, that is the order in which `eval` adds them pair by pair (the
    /// pair forces differ from `eval`'s in their last bits, see the module's note); the
    /// pair-by-pair scatter waited on its own read-modify-writes and was 45 % of a FIRE
    /// iteration on the flat 60° L0 = 40 pile.
    pub fn gradient_into(&mut self, g: f64, grad: &mut Vec<f64>) -> f64 {
        let (first, n) = (self.p.first_mobile, self.p.len());
        // Every slot is assigned by the gather: no zeroing (see `PairForces::pairs`).
        grad.resize(2 * (n - first), 0.0);
        self.fresh_records();
        self.fire_gradient(g, grad, None)
    }

    /// FIRE's first gradient of a run, with its power sums (`fire_gradient`): the list made
    /// valid and every record written first, as `gradient_into` does.
    pub fn fire_start(
        &mut self,
        g: f64,
        grad: &mut [f64],
        v: &[f64],
        part: &mut [[f64; 2]],
    ) -> f64 {
        self.fresh_records();
        self.fire_gradient(g, grad, Some((v, part)))
    }

    /// The list made valid for the current positions and the records written from them,
    /// each FIRE half on its thread.
    fn fresh_records(&mut self) {
        self.refresh_neighbors();
        let mid = self.fire_half();
        let team = self
            .team
            .as_ref()
            .filter(|_| self.nl.pi().len() >= PAR_PAIRS);
        self.forces.records(&self.p, mid, team);
    }

    /// FIRE's gradient after its move (`fire_move` wrote the records and kept the list
    /// valid): the pair forces, then on each half's thread its gather and, given the
    /// velocities and FIRE's block sums (`power`), the power partials of its blocks
    /// (`fire::power`) while its gradient is in cache. The particles split where FIRE's
    /// arrays are (`fire_half`), the pairs where those particles' pairs start: each
    /// particle's sum is the same either way and a maximum is exact, so the bits do not
    /// depend on the split.
    pub fn fire_gradient(
        &mut self,
        g: f64,
        grad: &mut [f64],
        power: Option<(&[f64], &mut [[f64; 2]])>,
    ) -> f64 {
        self.evaluations += 1;
        let law = self.law;
        let (first, n) = (self.p.first_mobile, self.p.len());
        assert!(grad.len() == 2 * (n - first));
        // A list rebuilt smaller during the FIRE run goes back to one thread.
        let m = self.nl.pi().len();
        let team = self.team.as_ref().filter(|_| m >= PAR_PAIRS);
        let mid = self.fire_half();
        let at = team.map(|t| (t, split_of(self.nl.pi(), mid)));
        self.forces.pairs(n, &self.nl, &law, at);
        let cut = 2 * (mid - first);
        let (ga, gb) = grad.split_at_mut(cut);
        let (pa, pb) = match power {
            Some((v, part)) => {
                assert!(v.len() == 2 * (n - first));
                let (va, vb) = v.split_at(cut);
                let (sa, sb) = part.split_at_mut(cut / super::fire::BLOCK);
                (Some((va, sa)), Some((vb, sb)))
            }
            None => (None, None),
        };
        let half = |range: std::ops::Range<usize>,
                    g_half: &mut [f64],
                    p: Option<(&[f64], &mut [[f64; 2]])>| {
            let r = self.gather(range, g_half, g);
            if let Some((v, part)) = p {
                super::fire::power(g_half, v, part);
            }
            r
        };
        let (ra, rb) =
            Team::both_or_in_turn(team, || half(first..mid, ga, pa), || half(mid..n, gb, pb));
        ra.max(rb)
    }

    /// FIRE's move of one step, each half on its thread: its velocities steered
    /// (v ← keep v − mix ∇E), its particles moved by v dt, their records written for the
    /// next pair pass and their largest squared displacement since the list's build taken;
    /// then the list is rebuilt if that is due, as `refresh_neighbors` would. One pass
    /// over each half where there were three (steer, move, records) and a serial one (the
    /// list's check), with the same operations: the bits of those passes.
    pub fn fire_move(&mut self, v: &mut [f64], grad: &[f64], keep: f64, mix: f64, dt: f64) {
        let (first, mid, n) = (self.p.first_mobile, self.fire_half(), self.p.len());
        let cut = 2 * (mid - first);
        assert!(grad.len() == 2 * (n - first) && v.len() == grad.len());
        assert!(self.forces.rec.len() == n && self.nl.built_for(n));
        let (xref, zref) = self.nl.reference();
        let radius = &self.p.radius;
        let (xa, xb) = self.p.x.split_at_mut(mid);
        let (za, zb) = self.p.z.split_at_mut(mid);
        let (reca, recb) = self.forces.rec.split_at_mut(mid);
        let (va, vb) = v.split_at_mut(cut);
        let (ga, gb) = grad.split_at(cut);
        let half = |x: &mut [f64],
                    z: &mut [f64],
                    rec: &mut [Rec],
                    v: &mut [f64],
                    g: &[f64],
                    from: usize| {
            // Four running maxima, as `neighbor::max_displacement2`: a max is exact.
            let mut lanes = [0.0f64; 4];
            let rows = x.iter_mut().zip(z.iter_mut()).zip(rec.iter_mut());
            let slots = v.chunks_exact_mut(2).zip(g.chunks_exact(2));
            for (k, (((x, z), rec), (v, g))) in rows.zip(slots).enumerate() {
                let i = from + k;
                v[0] = keep * v[0] - mix * g[0];
                v[1] = keep * v[1] - mix * g[1];
                *x += v[0] * dt;
                *z += v[1] * dt;
                *rec = Rec::of(*x, *z, radius[i]);
                let (dx, dz) = (*x - xref[i], *z - zref[i]);
                let d = dx * dx + dz * dz;
                let l = &mut lanes[k % 4];
                *l = if d > *l { d } else { *l };
            }
            lanes.iter().copied().fold(0.0, f64::max)
        };
        let (ma, mb) = Team::both_or_in_turn(
            self.team.as_ref(),
            || {
                half(
                    &mut xa[first..],
                    &mut za[first..],
                    &mut reca[first..],
                    va,
                    ga,
                    first,
                )
            },
            || half(xb, zb, recb, vb, gb, mid),
        );
        // The list only: FIRE needs no stiffness, and the pattern waits for the next
        // evaluation (`refresh_neighbors`). Rebuilt at every list rebuild, it was a tenth of
        // the long FIRE runs of the 30° L0 = 800 pile.
        if self.nl.needs_rebuild_moved(&self.p, ma.max(mb)) {
            self.nl.build(&self.p);
        }
    }

    /// The first particle of the second half of FIRE's arrays: slots split at a multiple
    /// of `fire::BLOCK`, so that each thread sums whole blocks.
    pub fn fire_half(&self) -> usize {
        let (first, n) = (self.p.first_mobile, self.p.len());
        first + super::fire::half_cut(2 * (n - first)) / 2
    }

    /// The gradient of particles `range` from the pair forces into `out`, and their largest
    /// residual. The common row widths get loops of a compile-time trip count, as MD's
    /// pass 2 (same operations, same order, so the same bits for any width).
    fn gather(&self, range: std::ops::Range<usize>, out: &mut [f64], g: f64) -> f64 {
        match (self.nl.in_slots().1, self.nl.out_slots().1) {
            (3, 3) => self.gather_rows::<3, 3>(range, out, g),
            (3, 4) => self.gather_rows::<3, 4>(range, out, g),
            (4, 3) => self.gather_rows::<4, 3>(range, out, g),
            (4, 4) => self.gather_rows::<4, 4>(range, out, g),
            _ => self.gather_rows::<0, 0>(range, out, g),
        }
    }

    /// `gather` for row widths `WI`, `WO` (0: read them from the list). Each particle sums
    /// x and z in two lanes of one register: the pairs it is second of (subtracted), then
    /// those it is first of (added), in list order, then the wall; the chain of one
    /// particle no longer waits on a branchy loop, so consecutive particles overlap.
    #[inline(always)]
    fn gather_rows<const WI: usize, const WO: usize>(
        &self,
        range: std::ops::Range<usize>,
        out: &mut [f64],
        g: f64,
    ) -> f64 {
        let law = self.law;
        let fv = &self.forces.fv;
        let ((ins, wi), (outs, wo)) = (self.nl.in_slots(), self.nl.out_slots());
        let wi = if WI > 0 { WI } else { wi };
        let wo = if WO > 0 { WO } else { wo };
        let n = self.p.len();
        assert!(ins.len() == n * wi && outs.len() == n * wo && range.end <= n);
        assert!(out.len() == 2 * range.len());
        let from = range.start;
        // Slots hold pair indices or the padding index m, and fv has m + 1 entries.
        assert!(fv.len() == self.nl.pi().len() + 1);
        let at = |q: u32| {
            // SAFETY: q <= m < fv.len() (the list's slot rows, private to it).
            V2::load(unsafe { fv.get_unchecked(q as usize) })
        };
        // The largest |F|/(m g) without a square root and a division per particle (the
        // divider was a third of this pass): each of four lanes (one per i mod 4) keeps the
        // particle of the largest |F|²/(m g)², compared crosswise as |F_i|² w_k² > |F_k|² w_i²,
        // and only its |F|/w is computed. That is the largest of the particles' |F|/w
        // (equal to rounding: the same particle unless two are within an ulp) in any split.
        let mut best = [(0.0f64, 1.0f64); 4];
        for i in range {
            let mut s = V2::new(0.0, 0.0 + self.p.mass[i] * g);
            for &q in &ins[i * wi..(i + 1) * wi] {
                s = s.sub(at(q));
            }
            for &q in &outs[i * wo..(i + 1) * wo] {
                s = s.add(at(q));
            }
            let (gx, mut gz) = s.get();
            if let Some(zw) = self.walls.bottom {
                let pen = self.p.radius[i] - (self.p.z[i] - zw);
                if pen > 0.0 {
                    let reff = crate::model::law::reff_wall(self.p.radius[i]);
                    gz -= law.normal_force(pen, 0.0, reff);
                }
            }
            let rx = if self.dof_x[i] != NONE { gx } else { 0.0 };
            out[2 * (i - from)] = rx;
            out[2 * (i - from) + 1] = gz;
            let w = self.p.mass[i] * g;
            let f2 = rx * rx + gz * gz;
            let b = &mut best[i % 4];
            // A NaN force is never the largest (as in `residual_of`'s max).
            if f2 * (b.1 * b.1) > b.0 * (w * w) {
                *b = (f2, w);
            }
        }
        best.iter()
            .fold(0.0, |a: f64, &(f2, w)| a.max(f2.sqrt() / w))
    }

    /// The FIRE team, between `team_up` and `team_down`.
    pub fn team(&self) -> Option<&Team> {
        self.team.as_ref()
    }

    /// 1/m of each of FIRE's slots (`gradient_into`), 0 for a fixed x: its velocity and
    /// step then stay 0.
    pub fn slot_inverse_masses(&self) -> Vec<f64> {
        (self.p.first_mobile..self.p.len())
            .flat_map(|i| {
                let w = 1.0 / self.p.mass[i];
                [if self.dof_x[i] != NONE { w } else { 0.0 }, w]
            })
            .collect()
    }

    /// The lightest mobile particle's mass (kg), for FIRE's time step.
    pub fn lightest(&self) -> f64 {
        self.p.mass[self.p.first_mobile..]
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
    }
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

/// The force of one pair (`System::eval`'s to rounding): f(δ) at v = 0 along the unit
/// normal, as (f/r)·(dx, dz).
#[inline(always)]
fn pair<L: NormalLaw>(a: &Rec, b: &Rec, law: &L) -> [f64; 2] {
    let dx = b.0[0] - a.0[0];
    let dz = b.0[1] - a.0[1];
    let reach = a.0[2] + b.0[2];
    let r2 = dx * dx + dz * dz;
    if r2 < reach * reach {
        let r = r2.sqrt();
        let f = law.force(reach - r, 0.0, reff(a.0[2], b.0[2]));
        let f_r = f / r;
        [f_r * dx, f_r * dz]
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
            let f_r = _mm256_div_pd(f, r);
            let fx = _mm256_mul_pd(f_r, dx);
            let fz = _mm256_mul_pd(f_r, dz);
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
