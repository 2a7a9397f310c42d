//! The two threads' loop of fused steps between two list builds (`PairLoop::segment`):
//! each thread steps its own slab and the two meet once a step at an `Exchange`.

use super::{
    drift, fetch_for_reading, own_for_writing, shared, slab, Finish, Kick, Shared, Slab, StepConsts,
};
use crate::force::kernel::balance::ticks;
use crate::force::kernel::{Inputs, PairLoop, Rec, RecView};
use crate::force::team::{Exchange, Team};
use crate::model::Particles;
use crate::neighbor::NeighborList;

impl PairLoop {
    /// Steps at the gravities `gs` on two threads until a particle moved beyond the skin
    /// (the list must be rebuilt) or `gs` ends: each thread runs the steps of `pass_1b` on
    /// its slab (`Run::steps`) and publishes its largest squared displacement after each
    /// step's drift (`Exchange`), with the records it wrote, instead of a hand-off per step.
    /// The records alternate between `rec` and `next` by step.
    /// Returns the steps done and the last step's largest squared displacement (0 if it
    /// was the batch's last step, which has no drift).
    pub(super) fn segment(
        &mut self,
        p: &Particles,
        nl: &NeighborList,
        k: StepConsts,
        gs: &[f64],
        m: usize,
        kick: Kick,
    ) -> (usize, f64) {
        let (n, cut) = (p.len(), self.cut);
        let ring = Ring {
            bufs: [
                self.rec.get_mut().as_mut_ptr(),
                self.next.get_mut().as_mut_ptr(),
            ],
            n,
        };
        let (split, halo, c) = (self.split, self.halo, shared(p));
        let exchange = &self.exchange;
        // The boundary pairs start at split.1 (the first pair reaching past the cut), which
        // is at or before split.0 unless no pair reaches past it (then there are none).
        let b0 = split.1.min(split.0);
        let lane = |me: usize| Lane {
            me,
            interior: if me == 0 { (0, b0) } else { (split.0, m) },
            own: if me == 0 { 0..cut } else { cut..n },
            deep: if me == 0 { 0..halo.0 } else { halo.1..n },
            lent: if me == 0 { halo.0..cut } else { cut..halo.1 },
            borrowed: if me == 0 { cut..halo.1 } else { halo.0..cut },
        };
        let a = Inputs {
            rec: (&[][..]).into(),
            pi: nl.pi(),
            pj: nl.pj(),
            reach: nl.reach(),
            reff: &self.reff,
        };
        let run = Run {
            isa: self.isa,
            round: exchange.round(),
            a,
            boundary: (b0, split.0),
            nl,
            c,
            k,
            kick,
            gs,
            ring,
            exchange,
        };
        let (pf, pf1) = (&mut self.pf[..], &mut self.pf1[..]);
        let [w0, w1] = &mut self.work;
        let (mut s0, mut s1) = (slab(w0), slab(w1));
        let (l0, l1) = (lane(0), lane(1));
        let team = self.team.get_or_insert_with(Team::new);
        let ((done, max2, busy0), other) = team.both(
            || run.steps(&l0, &mut s0, pf),
            || run.steps(&l1, &mut s1, pf1),
        );
        debug_assert!(other.0 == done && other.1.to_bits() == max2.to_bits());
        self.balance.record([busy0, other.2]);
        // The steps with a drift wrote the records of the next one, alternately into
        // `next` and `rec`: after an odd count the newest are in `next`.
        let drifts = if done == gs.len() { done - 1 } else { done };
        if drifts % 2 == 1 {
            std::mem::swap(&mut self.rec, &mut self.next);
        }
        (done, max2)
    }
}

/// The two record buffers of a segment, each `n` long: in step t of the segment both
/// threads read buffer t % 2 whole and each writes its own particles' part of buffer
/// (t + 1) % 2; the exchange after the step orders the writes before the other thread's
/// reads in step t + 1. A thread that published step t may already read its own records
/// of buffer (t + 1) % 2 (its interior pairs of step t + 1) while the other one still
/// writes its part: never the same records.
#[derive(Clone, Copy)]
struct Ring {
    bufs: [*mut Rec; 2],
    n: usize,
}

// SAFETY: the pointers are used only as `Ring`'s methods say: each thread writes records
// only of its own range, and only records the other thread does not read meanwhile.
unsafe impl Send for Ring {}
unsafe impl Sync for Ring {}

impl Ring {
    /// Buffer `b` whole, to read.
    ///
    /// # Safety
    /// No thread writes buffer `b` while the slice is alive.
    unsafe fn read(&self, b: usize) -> &[Rec] {
        // SAFETY: `bufs[b]` points to `n` initialised records (`Records::get_mut`).
        unsafe { std::slice::from_raw_parts(self.bufs[b], self.n) }
    }

    /// Buffer `b` as a view, for a thread that reads only its own particles' records.
    ///
    /// # Safety
    /// No record read through the view is written while it lives.
    unsafe fn view(&self, b: usize) -> RecView<'_> {
        // SAFETY: `bufs[b]` points to `n` records, and the caller's promise is the view's.
        unsafe { RecView::raw(self.bufs[b], self.n) }
    }

    /// The records `r` of buffer `b`, to write.
    ///
    /// # Safety
    /// `r` is within `0..n` and only this thread touches those records of buffer `b` while
    /// the slice is alive (the other thread may read its own records of `b`, through a
    /// view).
    #[allow(clippy::mut_from_ref)]
    unsafe fn write(&self, b: usize, r: std::ops::Range<usize>) -> &mut [Rec] {
        assert!(r.start <= r.end && r.end <= self.n);
        // SAFETY: in bounds (asserted), and exclusive by the caller's promise.
        unsafe { std::slice::from_raw_parts_mut(self.bufs[b].add(r.start), r.len()) }
    }
}

/// What one thread of a segment owns: its pairs (its interior ones, and the boundary pairs
/// `split.1..split.0` both compute), its particles (whose records it writes),
/// and the boundary records among them that the other thread reads.
struct Lane {
    me: usize,
    /// Its pairs that read only its own particles' records.
    interior: (usize, usize),
    own: std::ops::Range<usize>,
    /// Its rows that read only its interior pairs (the others are `lent`).
    deep: std::ops::Range<usize>,
    /// Its rows that the other thread reads. Every row of its own that reads a boundary
    /// pair is among them: before the cut such rows are from the first boundary pair's
    /// first particle on, from the cut up to the largest second particle of a pair that
    /// starts before the cut.
    lent: std::ops::Range<usize>,
    /// The other thread's boundary records that this one's pairs read.
    borrowed: std::ops::Range<usize>,
}

/// What both threads of a segment read.
struct Run<'a> {
    isa: crate::force::Isa,
    /// The exchange's round at the segment's start.
    round: u64,
    a: Inputs<'a>,
    /// The boundary pairs (first particle before the cut, second from it).
    boundary: (usize, usize),
    nl: &'a NeighborList,
    c: Shared<'a>,
    k: StepConsts<'a>,
    kick: Kick,
    gs: &'a [f64],
    ring: Ring,
    exchange: &'a Exchange,
}

impl Run<'_> {
    /// One thread's steps of the segment (see `PairLoop::segment`): the operations of
    /// `pass_1b` on its slab, step after step. Its interior pairs and the gather of its deep
    /// rows (~70 % of its step on the 1001-particle pile; the pairs alone are ~40 %) come
    /// first, before it waits for the other thread's last step, so that the wait (a
    /// transfer between the cores, ~400 cycles here, and the two threads' jitter) overlaps
    /// work; the boundary pairs, the gather of its lent rows and the drift follow. Measured
    /// against the pairs alone before the wait, batch by batch in one process (the two ways
    /// alternating, 6 runs of 300 000 steps, two threads): 0.8–2.0 % less time a step in 5
    /// of 6 runs, 0.6 % more in one. Also returns the ticks it was busy (not waiting at the
    /// exchange), for `Balance`.
    fn steps(&self, lane: &Lane, s: &mut Slab, pf: &mut [[f64; 2]]) -> (usize, f64, u64) {
        let start = ticks();
        let mut waited = 0;
        let busy = |waited: u64| ticks().saturating_sub(start).saturating_sub(waited);
        let _leaving = self.exchange.leave_on_panic(lane.me);
        let reference = self.nl.reference();
        let h = 0.5 * self.k.dt;
        let mut mine = 0.0f64;
        for (t, &g) in self.gs.iter().enumerate() {
            let (from, to) = (t % 2, (t + 1) % 2);
            let last = t + 1 == self.gs.len();
            // SAFETY: its interior pairs read only this thread's records of `from`, written by
            // this thread (the last step's drift) and not written in this step.
            let own = unsafe { self.ring.view(from) };
            // Its interior pairs and the forces of its deep rows (into `s.fx`, `s.fz`, which
            // the next step's gather overwrites before anything reads them if this step is
            // dropped below: velocities and positions only change after the wait).
            self.k.law.visit(Finish {
                isa: self.isa,
                a: Inputs { rec: own, ..self.a },
                pairs: lane.interior,
                rows: lane.deep.clone(),
                nl: self.nl,
                pf: &mut *pf,
                s: &mut *s,
                c: self.c,
                g,
                wall: self.k.wall,
                h: None,
            });
            if t > 0 {
                // The other thread's last step: its records of `from` and its displacement.
                // Both threads compute the same maximum (exact, NaN ignored by `drift`), so
                // both stop at the same step; this step's interior forces are then dropped.
                let w0 = ticks();
                let theirs = self.exchange.wait(lane.me, self.round + t as u64);
                waited += ticks().saturating_sub(w0);
                let max2 = mine.max(theirs);
                if self.nl.beyond_skin(max2) {
                    return (t, max2, busy(waited));
                }
                // SAFETY: the other thread published its records of `from` and writes none
                // of `from` in this step.
                fetch_for_reading(unsafe { &self.ring.read(from)[lane.borrowed.clone()] });
            }
            if !last {
                // SAFETY: the `lent` records are this thread's (in `own`), of buffer `to`,
                // which the other thread read in the last step (it is past it: waited for
                // above) and does not read in this one.
                own_for_writing(unsafe { self.ring.write(to, lane.lent.clone()) });
            }
            // SAFETY: as for the prefetch above: nothing writes `from` in this step.
            let rec = unsafe { self.ring.read(from) }.into();
            self.k.law.visit(Finish {
                isa: self.isa,
                a: Inputs { rec, ..self.a },
                pairs: self.boundary,
                rows: lane.lent.clone(),
                nl: self.nl,
                pf: &mut *pf,
                s: &mut *s,
                c: self.c,
                g,
                wall: self.k.wall,
                h: last.then_some(h),
            });
            if last {
                return (t + 1, 0.0, busy(waited));
            }
            // SAFETY: as for `own_for_writing` above: this thread's part of buffer `to`.
            let out = unsafe { self.ring.write(to, lane.own.clone()) };
            mine = drift::<true>(s, out, self.c, reference, self.kick);
            self.exchange
                .publish(lane.me, self.round + t as u64 + 1, mine);
        }
        (self.gs.len(), 0.0, busy(waited))
    }
}
