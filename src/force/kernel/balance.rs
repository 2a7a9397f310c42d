//! Where the two threads of the fused step split the particles, from the time each one
//! spends on its part.
//!
//! The cost model of `choose_cut` (per pair, per row, per mobile particle) put the cut of
//! the 30° L1 = 97 pile (1717 particles) where the helper's part took 23 % longer than the
//! caller's (timestamps per phase, 2-core AMD EPYC: 37 000 against 30 200 cycles a step),
//! so the caller spun 20 % of every step at the exchange: its pairs cost 7.4 cycles each,
//! the helper's 8.9, which no count of pairs and rows predicts. Here each batch of steps
//! measures both threads' busy time (the time outside the exchange's wait) and moves the
//! share of the cost model's total that goes below the cut until the two are equal. The
//! cut only says which thread computes a value, never the value (`step`), so the bits do
//! not depend on the timings; only the speed does.

/// Measured imbalance below which the split stays (a new cut costs nothing, but noise
/// should not move it every batch).
const TOLERANCE: f64 = 0.01;
/// Busy time of a batch below which it says nothing (in ticks: ~0.1 ms).
const MIN_TICKS: u64 = 200_000;
/// Largest change of the share after one batch.
const MAX_MOVE: f64 = 0.02;
/// The caller's share of the cost model's total stays within these bounds.
const SHARE: (f64, f64) = (0.25, 0.75);

/// The caller's share of the work (by the cost model), and the busy time measured since it
/// was last set; and whether to split at all (`pace`).
#[derive(Debug, Clone)]
pub(super) struct Balance {
    pub pace: super::pace::Pace,
    share: f64,
    busy: [u64; 2],
    /// A share set from outside (`hold`): the times do not move it.
    held: bool,
}

impl Default for Balance {
    fn default() -> Self {
        Balance {
            pace: Default::default(),
            share: 0.5,
            busy: [0, 0],
            held: false,
        }
    }
}

impl Balance {
    /// Keep the share at `share` (clamped to the bounds) whatever the times.
    pub fn hold(&mut self, share: f64) {
        self.share = share.clamp(SHARE.0, SHARE.1);
        self.held = true;
        self.pace.hold_two();
    }

    /// The caller's share of the cost model's total: the cut goes where it is reached.
    pub fn share(&self) -> f64 {
        self.share
    }

    /// Add the busy ticks of the two threads' parts of a segment.
    pub fn record(&mut self, busy: [u64; 2]) {
        self.busy[0] += busy[0];
        self.busy[1] += busy[1];
    }

    /// After a batch: the share at which both parts would take as long, if the measured
    /// time per unit of modelled cost of each part holds; true if it moved (the cut must be
    /// chosen again).
    pub fn rebalance(&mut self) -> bool {
        let [b0, b1] = self.busy;
        // Short batches (a check every few steps) add up until they say something.
        if self.held || b0 + b1 < MIN_TICKS {
            return false;
        }
        self.busy = [0, 0];
        if b0 == 0 || b1 == 0 {
            return false;
        }
        let (b0, b1) = (b0 as f64, b1 as f64);
        if (b0 - b1).abs() <= TOLERANCE * (b0 + b1) {
            return false;
        }
        // Cost per modelled unit of each part, then the share equalising them.
        let (c0, c1) = (b0 / self.share, b1 / (1.0 - self.share));
        let target = c1 / (c0 + c1);
        // Halfway, and by at most MAX_MOVE: one batch's timing can be off (an interrupt on
        // one core, measured: a batch of 1000 steps 30 % slower on one side).
        let step = (0.5 * (target - self.share)).clamp(-MAX_MOVE, MAX_MOVE);
        self.share = (self.share + step).clamp(SHARE.0, SHARE.1);
        true
    }
}

/// A cheap monotonic tick count for busy times: the time-stamp counter on x86-64 (a few
/// nanoseconds to read), elsewhere nanoseconds since the first call.
#[inline]
pub(super) fn ticks() -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: RDTSC is part of x86-64 and has no preconditions.
        unsafe { std::arch::x86_64::_rdtsc() }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
        START
            .get_or_init(std::time::Instant::now)
            .elapsed()
            .as_nanos() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A part that costs twice as much per modelled unit gets a smaller share: from 0.5 with
    /// busy times 1 : 2 the equalising share is 2/3 for the caller (then 0.68, 0.70 for the
    /// same times at the moved shares); the share moves halfway there but by at most
    /// MAX_MOVE a batch: 0.52, 0.54, 0.56, then 0.58 for times in proportion to the
    /// shares at the same costs per unit.
    #[test]
    fn the_slower_part_gets_less() {
        let mut b = Balance::default();
        for want in [0.52, 0.54, 0.56] {
            b.record([1_000_000, 2_000_000]);
            assert!(b.rebalance());
            assert!(
                (b.share() - want).abs() < 1e-12,
                "{} against {want}",
                b.share()
            );
        }
        // Times of the new share's parts in the ratio of its shares (the cost per unit of
        // each part as above): halfway to 2/3.
        b.record([560_000 * 2, 440_000 * 4]);
        assert!(b.rebalance());
        assert!((b.share() - 0.58).abs() < 1e-12);
        // Balanced within the tolerance, or too short a batch: no move.
        b.record([1_000_000, 1_005_000]);
        assert!(!b.rebalance());
        b.record([1_000, 9_000]);
        assert!(!b.rebalance());
        assert!((b.share() - 0.58).abs() < 1e-12);
        // ...but short batches add up: 200 of them are a long one (shares as above).
        for _ in 0..200 {
            b.record([580 * 2, 420 * 4]);
            if b.rebalance() {
                break;
            }
        }
        assert!((b.share() - 0.60).abs() < 1e-12, "{}", b.share());
    }
}
