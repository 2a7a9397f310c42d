//! A second thread for the pair loop that waits by spinning, not sleeping.
//!
//! A force evaluation of a 1717-particle pile takes ~35 µs, so handing half of it to a
//! thread pool that sleeps between jobs (rayon's `join` from outside the pool: measured 4×
//! slower than one thread here) loses. The helper here spins on a generation counter, so a
//! hand-off costs a cache-line transfer (~100 ns); between evaluations it keeps spinning,
//! which is what `--threads 2` asks for on a 2-core machine. Only used when asked: by the
//! MD pair loop and by the static solver's FIRE gradient.
//!
//! A wait that spins longer than any phase of a step (~50 µs) parks the thread instead: on a
//! machine busy with other jobs one of the two threads is often descheduled, and a partner
//! spinning out its time slice then costs milliseconds per hand-off (measured: a 30 s run took
//! over 10 min at nice 19 beside other jobs). The notifier unparks a parked waiter.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, Thread};

/// The job as the helper sees it: a type-erased `&mut (dyn FnMut() + Send)`, valid until `done`
/// reaches its generation (`run` does not return before).
struct Shared {
    /// The generation, with `stop` and `helper_parked`, on a line of their own: the helper
    /// spins reading it, so each store of the caller's to it is a transfer; the job goes on
    /// another line.
    watched: Line<Watched>,
    /// On a cache line of its own: the helper writes it while the caller spins on it, and
    /// the caller writes `generation` while the helper spins on that.
    done: Line<AtomicU64>,
    /// The job's two words, written before the generation (one line, not watched).
    job: Line<[AtomicUsize; 2]>,
    panicked: AtomicBool,
    /// The caller of `run` is parked (or about to be) waiting for `done`, and its thread.
    caller_parked: AtomicBool,
    caller: Mutex<Option<Thread>>,
}

/// What the helper watches.
struct Watched {
    generation: AtomicU64,
    stop: AtomicBool,
    /// The helper is parked (or about to be) waiting for a generation.
    helper_parked: AtomicBool,
}

/// A value alone on its (pair of) cache line(s).
#[repr(align(128))]
struct Line<T>(T);

/// Spins of a wait before it parks (a pause is ~10–50 ns: ~10–50 ms in all). Measured on
/// the 1717-particle pile, two threads, quiet machine: 2048 spins (~50 µs) 6.4 s, 2^16 6.1 s,
/// 2^22 5.87 s against 7.19 s on one thread: the waits between hand-offs (the static check
/// every `check_every` steps, neighbour rebuilds) are longer than 50 µs, and a parked
/// helper costs a futex wake-up at every one of them. Two threads are asked for explicitly
/// (the default is one), so the wait spins that long before it yields the core.
const SPINS: u32 = 1 << 20;

/// One helper thread, joined on drop.
pub struct Team {
    shared: Arc<Shared>,
    handle: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Team")
    }
}

impl Team {
    pub fn new() -> Team {
        let shared = Arc::new(Shared {
            watched: Line(Watched {
                generation: AtomicU64::new(0),
                stop: AtomicBool::new(false),
                helper_parked: AtomicBool::new(false),
            }),
            done: Line(AtomicU64::new(0)),
            job: Line([AtomicUsize::new(0), AtomicUsize::new(0)]),
            panicked: AtomicBool::new(false),
            caller_parked: AtomicBool::new(false),
            caller: Mutex::new(None),
        });
        let s = Arc::clone(&shared);
        let handle = std::thread::spawn(move || {
            let (mut seen, mut spins) = (0u64, 0u32);
            loop {
                let g = s.watched.0.generation.load(Ordering::SeqCst);
                if g == seen {
                    if s.watched.0.stop.load(Ordering::SeqCst) {
                        return;
                    }
                    spins += 1;
                    if spins < SPINS {
                        std::hint::spin_loop();
                    } else {
                        // Announce, then look again: `run` stores the generation before it
                        // reads the flag (both SeqCst), so one of the two sees the other.
                        s.watched.0.helper_parked.store(true, Ordering::SeqCst);
                        if s.watched.0.generation.load(Ordering::SeqCst) == seen
                            && !s.watched.0.stop.load(Ordering::SeqCst)
                        {
                            std::thread::park();
                        }
                        s.watched.0.helper_parked.store(false, Ordering::SeqCst);
                    }
                    continue;
                }
                (seen, spins) = (g, 0);
                let parts = [
                    s.job.0[0].load(Ordering::Acquire),
                    s.job.0[1].load(Ordering::Acquire),
                ];
                // SAFETY: `run` stored a live `&mut (dyn FnMut() + Send)` for generation g, and
                // nothing else touches it until `done == g`; a fat pointer is two words.
                let f: &mut (dyn FnMut() + Send) = unsafe { std::mem::transmute(parts) };
                if std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).is_err() {
                    s.panicked.store(true, Ordering::Release);
                }
                s.done.0.store(g, Ordering::SeqCst);
                if s.caller_parked.load(Ordering::SeqCst) {
                    if let Some(t) = s.caller.lock().ok().and_then(|c| c.clone()) {
                        t.unpark();
                    }
                }
            }
        });
        Team {
            shared,
            handle: Some(handle),
        }
    }

    /// Runs `a` on the calling thread and `b` on the helper, and returns when both are done.
    pub fn run(&self, a: impl FnOnce(), b: &mut (dyn FnMut() + Send)) {
        let s = &self.shared;
        // SAFETY: a fat reference is two words; the helper reads it back only for this
        // generation, and this function waits for it to finish before `b` can go away.
        let parts: [usize; 2] = unsafe { std::mem::transmute(b) };
        s.job.0[0].store(parts[0], Ordering::Release);
        s.job.0[1].store(parts[1], Ordering::Release);
        let g = s.watched.0.generation.load(Ordering::Relaxed) + 1;
        s.watched.0.generation.store(g, Ordering::SeqCst);
        if s.watched.0.helper_parked.load(Ordering::SeqCst) {
            if let Some(h) = &self.handle {
                h.thread().unpark();
            }
        }
        // The helper borrows what `b` captured until it is done: wait for it even if `a`
        // panics, and only then let the panic go on.
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(a));
        let mut spins = 0u32;
        while s.done.0.load(Ordering::SeqCst) != g {
            spins += 1;
            if spins < SPINS {
                std::hint::spin_loop();
                continue;
            }
            // As the helper's park: announce, look again, park (a spurious wake loops).
            if let Ok(mut c) = s.caller.lock() {
                *c = Some(std::thread::current());
            }
            s.caller_parked.store(true, Ordering::SeqCst);
            if s.done.0.load(Ordering::SeqCst) != g {
                std::thread::park();
            }
            s.caller_parked.store(false, Ordering::SeqCst);
        }
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        assert!(
            !s.panicked.load(Ordering::Acquire),
            "the pair loop's helper thread panicked"
        );
    }

    /// Runs `a` here and `b` on the helper, and returns both results.
    pub fn both<A, B: Send>(&self, a: impl FnOnce() -> A, b: impl FnOnce() -> B + Send) -> (A, B) {
        let (mut b, mut rb, mut ra) = (Some(b), None, None);
        self.run(|| ra = Some(a()), &mut || {
            if let Some(b) = b.take() {
                rb = Some(b());
            }
        });
        match (ra, rb) {
            (Some(a), Some(b)) => (a, b),
            // `run` returns only after both jobs ran (a panic in either is re-raised there).
            _ => unreachable!("the team ran both jobs"),
        }
    }

    /// `both` on `team` if there is one, else `a` then `b` on this thread.
    pub fn both_or_in_turn<A, B: Send>(
        team: Option<&Team>,
        a: impl FnOnce() -> A,
        b: impl FnOnce() -> B + Send,
    ) -> (A, B) {
        match team {
            Some(t) => t.both(a, b),
            None => (a(), b()),
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.watched.0.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// The step barrier of two threads running one loop of steps (the fused MD step's
/// segments between list builds): each publishes, per step, its step number and one value
/// on a line of its own and waits for the other's. Against a `Team::run` hand-off per step
/// (the job's words, the generation, the captures, the result and `done`: four to five
/// transfers between the cores one after the other, ~1 500 + ~2 000 cycles a step measured
/// on the 1717-particle pile) the two threads here wait for one transfer each, at the same
/// time, and can do work between publishing and waiting. The release store of the step
/// number also publishes everything its thread wrote before it (the step's particle
/// records) to the other thread's acquire load.
#[derive(Debug, Default)]
pub struct Exchange {
    slots: [Slot; 2],
}

/// One thread's line: its last step and its value of the last two steps (by parity: the
/// other thread may read step t's while this one already published t + 1, never later).
#[derive(Debug, Default)]
#[repr(align(128))]
struct Slot {
    step: AtomicU64,
    value: [AtomicU64; 2],
    /// This thread panicked: it will publish no more (the other one stops waiting).
    gone: AtomicBool,
}

/// Spins of an exchange before it yields the core at each look: a step's imbalance is a few
/// µs, so only a partner descheduled by a busy machine is waited for that long, and the
/// yield lets it run.
const EXCHANGE_SPINS: u32 = 1 << 14;

impl Exchange {
    /// The last step both threads published (they are equal between segments).
    pub fn round(&self) -> u64 {
        self.slots[0].step.load(Ordering::Acquire)
    }

    /// Publish `value` as thread `me`'s (0 or 1) of step `t` (one more than its last), and
    /// with it everything this thread wrote before.
    pub fn publish(&self, me: usize, t: u64, value: f64) {
        let mine = &self.slots[me];
        mine.value[(t & 1) as usize].store(value.to_bits(), Ordering::Relaxed);
        mine.step.store(t, Ordering::Release);
    }

    /// The other thread's value of step `t` (this thread's own is published), once the
    /// other one published it. Panics if the other thread panicked (`leave`) instead of
    /// waiting for ever.
    pub fn wait(&self, me: usize, t: u64) -> f64 {
        let other = &self.slots[1 - me];
        let mut spins = 0u32;
        while other.step.load(Ordering::Acquire) < t {
            assert!(
                !other.gone.load(Ordering::Relaxed),
                "the other thread of the step panicked"
            );
            if spins < EXCHANGE_SPINS {
                spins += 1;
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        f64::from_bits(other.value[(t & 1) as usize].load(Ordering::Relaxed))
    }

    /// A guard for thread `me`'s loop: if the loop panics, the other thread's `wait` panics
    /// too instead of waiting for a step that never comes (`Team::run` then re-raises it).
    pub fn leave_on_panic(&self, me: usize) -> Leaving<'_> {
        Leaving { exchange: self, me }
    }
}

/// See `Exchange::leave_on_panic`.
pub struct Leaving<'a> {
    exchange: &'a Exchange,
    me: usize,
}

impl Drop for Leaving<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.exchange.slots[self.me]
                .gone
                .store(true, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each thread gets the other's value of the same step, never one a step old or new,
    /// over many steps with work of different lengths between them (the parity slots), and
    /// what a thread wrote before publishing is seen by the other after waiting (the
    /// release/acquire pair that orders the particle records in the MD step).
    #[test]
    fn exchange_pairs_the_values_of_one_step_and_publishes_the_writes_before_it() {
        let ex = Exchange::default();
        let steps = 20_000u64;
        let cells: [Vec<AtomicU64>; 2] =
            std::array::from_fn(|_| (0..8).map(|_| AtomicU64::new(0)).collect());
        // Read once, before either thread publishes (as `PairLoop::segment` does).
        let base = ex.round();
        let run = |me: usize| {
            let (mut bad, mut sink) = (0usize, 0u64);
            for t in 1..=steps {
                // Uneven work, so that either thread is sometimes ahead.
                for k in 0..(t * (me as u64 + 3)) % 97 {
                    sink = sink.wrapping_add(k * t);
                }
                cells[me][(t % 8) as usize].store(t, Ordering::Relaxed);
                let value = (1000 * me as u64 + t) as f64;
                ex.publish(me, base + t, value);
                let theirs = ex.wait(me, base + t);
                // Counted, not asserted: a thread that panicked here would leave the other
                // waiting for ever.
                let stale = cells[1 - me][(t % 8) as usize].load(Ordering::Relaxed) < t;
                bad += usize::from(theirs != (1000 * (1 - me) as u64 + t) as f64 || stale);
            }
            (bad, sink)
        };
        let (bad0, bad1) = std::thread::scope(|s| {
            let other = s.spawn(|| run(1));
            let mine = run(0);
            (mine.0, other.join().unwrap().0)
        });
        assert_eq!(
            (bad0, bad1),
            (0, 0),
            "steps with the wrong value or a stale write"
        );
        assert_eq!(ex.round(), steps);
    }

    /// A thread that panics in the loop makes the other one's wait panic, not hang.
    #[test]
    fn a_panic_on_one_side_ends_the_other_sides_wait() {
        let ex = Exchange::default();
        let outcome = std::thread::scope(|s| {
            let other = s.spawn(|| {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let _guard = ex.leave_on_panic(1);
                    ex.publish(1, 1, 1.0);
                    panic!("a bug in the helper's step");
                }))
                .is_err()
            });
            let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let _guard = ex.leave_on_panic(0);
                ex.publish(0, 1, 0.0);
                assert_eq!(ex.wait(0, 1), 1.0);
                ex.publish(0, 2, 0.0);
                ex.wait(0, 2)
            }));
            (mine.is_err(), other.join().unwrap())
        });
        assert_eq!(outcome, (true, true));
    }
}
