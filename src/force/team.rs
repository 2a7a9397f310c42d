//! A second thread for the pair loop that waits by spinning, not sleeping.
//!
//! A force evaluation of a 1717-particle pile takes ~35 µs, so handing half of it to a
//! thread pool that sleeps between jobs (rayon's `join` from outside the pool: measured 4×
//! slower than one thread here) loses. The helper here spins on a generation counter, so a
//! hand-off costs a cache-line transfer (~100 ns); between evaluations it keeps spinning,
//! which is what `--threads 2` asks for on a 2-core machine. Only used when asked.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// The job as the helper sees it: a type-erased `&mut (dyn FnMut() + Send)`, valid until `done`
/// reaches its generation (`run` does not return before).
struct Shared {
    generation: AtomicU64,
    done: AtomicU64,
    job: AtomicUsize,
    job_meta: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
}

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
            generation: AtomicU64::new(0),
            done: AtomicU64::new(0),
            job: AtomicUsize::new(0),
            job_meta: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
        });
        let s = Arc::clone(&shared);
        let handle = std::thread::spawn(move || {
            let mut seen = 0u64;
            loop {
                let g = s.generation.load(Ordering::Acquire);
                if g == seen {
                    if s.stop.load(Ordering::Acquire) {
                        return;
                    }
                    std::hint::spin_loop();
                    continue;
                }
                seen = g;
                let parts = [
                    s.job.load(Ordering::Acquire),
                    s.job_meta.load(Ordering::Acquire),
                ];
                // SAFETY: `run` stored a live `&mut (dyn FnMut() + Send)` for generation g, and
                // nothing else touches it until `done == g`; a fat pointer is two words.
                let f: &mut (dyn FnMut() + Send) = unsafe { std::mem::transmute(parts) };
                if std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).is_err() {
                    s.panicked.store(true, Ordering::Release);
                }
                s.done.store(g, Ordering::Release);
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
        s.job.store(parts[0], Ordering::Release);
        s.job_meta.store(parts[1], Ordering::Release);
        let g = s.generation.load(Ordering::Relaxed) + 1;
        s.generation.store(g, Ordering::Release);
        // The helper borrows what `b` captured until it is done: wait for it even if `a`
        // panics, and only then let the panic go on.
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(a));
        while s.done.load(Ordering::Acquire) != g {
            std::hint::spin_loop();
        }
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        assert!(
            !s.panicked.load(Ordering::Acquire),
            "the pair loop's helper thread panicked"
        );
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
