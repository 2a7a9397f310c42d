//! Whether the fused step runs on two threads or one, from the wall time of each.
//!
//! Two threads in lock-step pay only while both have a core: beside another job that wants
//! one (two `--threads 2` runs started together on this 2-core AMD EPYC: 13.5–17 s for the
//! pair against 5.2–6.1 s for two one-thread runs, the 1107-particle pile) one of them is
//! often descheduled and the other waits for it at every step. So a run asked for two
//! threads measures the time per step of both ways, in windows of batches, and runs the
//! faster; it looks at the other way again after a number of windows that doubles each
//! time that way loses (up to `MAX_INTERVAL`; at once if one thread lost by more than a
//! switch needs), so on a quiet machine it costs a one-thread window or two per run, and a
//! machine that becomes busy (or quiet) is noticed within a window. Which thread computes
//! a value never changes it (`step`), so the bits do not depend on any of this, only the
//! speed does.

/// Wall ticks a window lasts at least (~4 ms at 2.4 GHz): short batches (a static check
/// every few steps) add up to one.
const WINDOW_TICKS: u64 = 10_000_000;
/// Windows in the faster way before the first look at the other way.
const FIRST_INTERVAL: u32 = 4;
/// The longest wait between two looks at the slower way, in windows.
const MAX_INTERVAL: u32 = 256;
/// Windows a way's time is the least of: a single slow window (measured here: one batch of
/// 1000 steps on two threads in ~150 taking 110 ms instead of 10, a kernel thread on one of
/// the cores) does not make it switch; a machine that stays busy does within `HISTORY`.
const HISTORY: usize = 3;
/// The slower way's last time must beat the faster way's by this factor before a window
/// of the faster way alone makes it switch (one window's time can be off by ~30 %: an
/// interrupt, another job's burst).
const SWITCH: f64 = 0.8;

/// The way of the current window, the last time per step measured for each way, and when
/// to look at the other way again.
#[derive(Debug, Clone)]
pub(super) struct Pace {
    two: bool,
    /// Ticks per step of the last windows (up to `HISTORY`, newest last) of each way since
    /// it was last entered by a look: [one thread, two threads].
    cost: [Vec<f64>; 2],
    /// The window being measured: ticks and steps so far.
    window: (u64, u64),
    /// Windows of the faster way since the last look at the other, and how many to wait.
    since: u32,
    interval: u32,
    /// The current window is a look at the slower way.
    probing: bool,
    /// Held from outside: the way never changes (tests), or it flips every batch.
    held: Option<Hold>,
    /// Steps run each way: [one thread, two threads].
    steps: [u64; 2],
    /// The other jobs' CPU time since the one-thread way was entered.
    meter: Meter,
}

/// A way held from outside (`PairLoop::hold_share`, `PairLoop::flip_threads`).
#[derive(Debug, Clone, Copy)]
enum Hold {
    Two,
    Flip,
}

impl Default for Pace {
    fn default() -> Self {
        Pace {
            two: true,
            cost: [Vec::new(), Vec::new()],
            window: (0, 0),
            since: 0,
            interval: FIRST_INTERVAL,
            probing: false,
            held: None,
            steps: [0, 0],
            meter: Meter::default(),
        }
    }
}

impl Pace {
    /// Whether the next batch runs on two threads.
    pub fn two(&self) -> bool {
        self.two
    }

    /// Two threads, whatever the times.
    pub fn hold_two(&mut self) {
        (self.held, self.two) = (Some(Hold::Two), true);
    }

    /// One way and the other, batch after batch (to test that the bits do not change).
    pub fn flip(&mut self) {
        self.held = Some(Hold::Flip);
    }

    /// Steps run on one thread and on two so far.
    pub fn steps(&self) -> [u64; 2] {
        self.steps
    }

    /// After a batch of `steps` steps that took `ticks` (wall) and ran on two threads or
    /// not (`ran_two`: a small pile stays on one either way): true if the way changes for
    /// the next one.
    pub fn record(&mut self, ticks: u64, steps: u64, ran_two: bool) -> bool {
        self.steps[usize::from(ran_two)] += steps;
        match self.held {
            Some(Hold::Two) => return false,
            Some(Hold::Flip) => {
                self.two = !self.two;
                return true;
            }
            None => {}
        }
        self.window.0 += ticks;
        self.window.1 += steps;
        if self.window.0 < WINDOW_TICKS || self.window.1 == 0 {
            return false;
        }
        let (t, s) = std::mem::take(&mut self.window);
        let (me, other) = (usize::from(self.two), usize::from(!self.two));
        let h = &mut self.cost[me];
        if h.len() == HISTORY {
            h.remove(0);
        }
        h.push(t as f64 / s as f64);
        let was = self.two;
        let least = |h: &[f64]| h.iter().copied().reduce(f64::min);
        // This way's list was just pushed to; the other's may be empty.
        let mine = least(&self.cost[me]).unwrap_or(f64::INFINITY);
        match least(&self.cost[other]) {
            // The other way was never measured: look at it now.
            None => self.look(),
            Some(theirs) => {
                if self.probing {
                    // The look ends: run the faster way; a look that lost waits longer
                    // before the next one. A look at one thread that lost by more than the
                    // margin that makes a switch (below) waits the longest: two threads are
                    // then watched by that rule (another job on a core slows the lock-step
                    // threads far past it), and the looks would only cost slow windows (~2 %
                    // of the steps of a 1001-particle run, doubling from 4). Not a look at
                    // two threads: one slow window (an interrupt) can lose it by as much,
                    // and nothing would look again soon.
                    self.probing = false;
                    self.since = 0;
                    if mine < theirs {
                        self.interval = FIRST_INTERVAL;
                    } else {
                        self.interval = if !self.two && mine * SWITCH > theirs {
                            MAX_INTERVAL
                        } else {
                            (2 * self.interval).min(MAX_INTERVAL)
                        };
                        self.two = !self.two;
                    }
                } else {
                    self.since += 1;
                    // This way became much slower than the other was, or it is time to
                    // look at the other again.
                    if mine * SWITCH > theirs || self.since >= self.interval {
                        self.look();
                    }
                }
            }
        }
        // Gone to one thread (a look, or back from one at two): the other jobs' time counts
        // from here.
        if was && !self.two {
            self.meter.start();
        }
        self.two != was
    }

    /// The next window is a look at the other way, timed afresh; but from one thread not
    /// while other jobs use the cores the second thread needs: the look waits another
    /// interval. (With looks by their times alone, two `--threads 2` runs of the
    /// 1107-particle pile started together took 7.8–8.6 s against 4.6–5.3 s for two
    /// one-thread runs: a look at two threads beside another run costs many windows.)
    fn look(&mut self) {
        if !self.two && !self.meter.room_for_two() {
            self.since = 0;
            return;
        }
        (self.probing, self.two) = (true, !self.two);
        self.cost[usize::from(self.two)].clear();
    }
}

/// The CPU time other jobs took since `start` (Linux: `/proc/stat` less this process's own
/// time), in cores: whether two threads of this run would each have one.
#[derive(Debug, Clone, Default)]
pub struct Meter {
    since: Option<Sample>,
    /// For tests: the cores other jobs use, instead of measuring.
    #[cfg(test)]
    fake: Option<f64>,
}

/// The machine's busy and total time summed over its CPUs (seconds), its CPUs, and this
/// process's CPU time (seconds).
#[derive(Debug, Clone, Copy)]
struct Sample {
    busy: f64,
    total: f64,
    cpus: f64,
    own: f64,
}

impl Meter {
    /// From now on.
    pub fn start(&mut self) {
        self.since = Sample::now();
    }

    /// True unless the other jobs' time since `start` leaves less than 1.5 cores free;
    /// also true where it cannot be measured (not Linux, or less than 0.05 s since the
    /// start): then the look's time decides.
    pub fn room_for_two(&mut self) -> bool {
        #[cfg(test)]
        if let Some(others) = self.fake {
            return others <= 0.5;
        }
        let (Some(a), Some(b)) = (self.since, Sample::now()) else {
            return true;
        };
        let elapsed = (b.total - a.total) / b.cpus;
        if elapsed < 0.05 {
            return true;
        }
        let theirs = (b.busy - a.busy) - (b.own - a.own);
        self.since = Some(b);
        b.cpus - theirs.max(0.0) / elapsed >= 1.5
    }
}

impl Sample {
    fn now() -> Option<Sample> {
        let stat = std::fs::read_to_string("/proc/stat").ok()?;
        let mut lines = stat.lines();
        let cpu: Vec<f64> = lines
            .next()?
            .split_whitespace()
            .skip(1)
            .map(|f| f.parse().ok())
            .collect::<Option<_>>()?;
        let cpus = lines.filter(|l| l.starts_with("cpu")).count().max(1) as f64;
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        let hz = if hz > 0 { hz as f64 } else { 100.0 };
        // user nice system idle iowait irq softirq steal ..., in clock ticks.
        let field = |k: usize| cpu.get(k).copied().unwrap_or(0.0) / hz;
        let busy = field(0) + field(1) + field(2) + field(5) + field(6) + field(7);
        Some(Sample {
            busy,
            total: busy + field(3) + field(4),
            cpus,
            own: process_cpu_seconds(),
        })
    }
}

/// CPU seconds this process used so far, all its threads (`bench` times runs with it).
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes only into the timespec passed.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds windows of `per_step` ticks a step (one window per call) for the way the pace
    /// chose; returns the ways it ran.
    fn run(p: &mut Pace, windows: usize, per_step: [u64; 2]) -> Vec<bool> {
        (0..windows)
            .map(|_| {
                let two = p.two();
                p.record(per_step[usize::from(two)] * 1000, 1000, two);
                two
            })
            .collect()
    }

    /// On a quiet machine (two threads ×1.7 faster) it measures two threads, then one, then
    /// stays on two without a look at one thread for `MAX_INTERVAL` windows (the look lost
    /// by more than a switch needs), and one slow window does not move it; with two threads
    /// only ×1.1 faster it looks at one thread after 8, 16 … windows of two; after the
    /// machine gets busy (two threads 3× slower than one) it is on one thread within
    /// `HISTORY` windows and looks at two threads ever more rarely, and not at all while
    /// another job is seen on the other core; a quiet machine again brings two threads back
    /// at the next look.
    #[test]
    fn runs_the_faster_way_and_looks_at_the_other_ever_more_rarely() {
        let mut p = Pace::default();
        p.meter.fake = Some(0.0);
        let quiet = [17_000, 10_000];
        let ways = run(&mut p, 40, quiet);
        assert_eq!(&ways[..2], &[true, false], "both ways measured first");
        assert!(ways[2..].iter().all(|&two| two), "{ways:?}");
        let ways = run(&mut p, MAX_INTERVAL as usize, quiet);
        let ones: Vec<usize> = (0..ways.len()).filter(|&w| !ways[w]).collect();
        // The look at window 1 ends at window 2: the next after MAX_INTERVAL more.
        assert_eq!(ones, vec![MAX_INTERVAL as usize + 2 - 40]);
        let mut close = Pace::default();
        close.meter.fake = Some(0.0);
        let ways = run(&mut close, 40, [11_000, 10_000]);
        let ones: Vec<usize> = (0..40).filter(|&w| !ways[w]).collect();
        // The first look lost narrowly: looks after 8, then 16 windows of two threads.
        assert_eq!(ones, vec![1, 10, 27]);
        assert!(p.two());
        assert!(
            !p.record(100 * 10_000 * 1000, 1000, true),
            "one slow window"
        );
        let busy = [17_000, 51_000];
        p.meter.fake = Some(0.0);
        let ways = run(&mut p, 200, busy);
        let first_one = ways.iter().position(|&two| !two).unwrap();
        assert!(first_one <= HISTORY, "{ways:?}");
        let twos = ways[first_one..].iter().filter(|&&two| two).count();
        assert!(twos <= 6, "{twos} looks at two threads in 200 busy windows");
        // Another job seen on the other core: no look at two threads at all.
        p.meter.fake = Some(1.0);
        assert!(run(&mut p, 600, busy).iter().all(|&two| !two));
        p.meter.fake = Some(0.0);
        let ways = run(&mut p, MAX_INTERVAL as usize + 2, quiet);
        assert!(ways.last() == Some(&true), "two threads again when quiet");
        assert_eq!(
            p.steps().iter().sum::<u64>(),
            1000 * (843 + 2 * MAX_INTERVAL as u64)
        );
    }

    /// A look at two threads that one slow window (an interrupt) lost by far is tried again
    /// after the doubled interval, not the longest: nothing else would look again.
    #[test]
    fn a_look_at_two_threads_lost_to_one_slow_window_is_tried_again_soon() {
        let mut q = Pace::default();
        q.meter.fake = Some(0.0);
        // One thread faster at first: it runs on one thread.
        run(&mut q, 3, [10_000, 17_000]);
        assert!(!q.two());
        // Now two threads are faster, but the next look at them meets a slow window.
        let mut windows = 0;
        while !q.two() {
            q.record(17_000 * 1000, 1000, false);
            windows += 1;
            assert!(windows < 10, "no look at two threads");
        }
        q.record(60_000 * 1000, 1000, true);
        assert!(!q.two(), "the look lost");
        let ways = run(&mut q, 20, [17_000, 10_000]);
        assert!(q.two(), "{ways:?}");
    }

    /// Short batches add up to a window; held ways ignore the times.
    #[test]
    fn short_batches_add_up_and_held_ways_stay() {
        let mut p = Pace::default();
        for _ in 0..99 {
            assert!(!p.record(WINDOW_TICKS / 100, 10, true));
        }
        assert!(
            p.record(WINDOW_TICKS / 100, 10, true),
            "the 100th batch ends a window"
        );
        assert!(!p.two());
        let mut h = Pace::default();
        h.hold_two();
        assert!(!h.record(u64::MAX / 2, 1, true) && h.two());
        h.flip();
        assert!(h.record(1, 1, true) && !h.two());
        assert!(h.record(1, 1, false) && h.two());
        assert_eq!(h.steps(), [1, 2]);
    }
}
