//! A small pool for independent runs (native solver, peer processes): up to `workers` at a
//! time, each result in its job's slot, so what is assembled from them never depends on
//! which worker ran what or in which order they finished. Runs are single-threaded and
//! deterministic, so running them side by side changes their timing, not their bytes.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// One independent run: what the progress report calls it, a rough cost (arbitrary units,
/// for the estimate of what is left and to start the longest first), and the work.
pub struct Job<'a, T> {
    pub label: String,
    pub cost: f64,
    pub work: Box<dyn FnOnce() -> T + Send + 'a>,
}

/// What a pool tells about its jobs as they start and finish (called from the workers).
pub trait Progress: Sync {
    fn started(&self, label: &str);
    fn finished(&self, label: &str, seconds: f64, cost: f64);
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {
    fn started(&self, _: &str) {}
    fn finished(&self, _: &str, _: f64, _: f64) {}
}

/// The number of workers to use when none is asked for: the cores available.
pub fn default_workers() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Run every job, at most `workers` at once, the costliest first (a long peer run started
/// last would leave the other cores idle at the end); returns the results in job order.
pub fn run<'a, T: Send>(jobs: Vec<Job<'a, T>>, workers: usize, progress: &dyn Progress) -> Vec<T> {
    let n = jobs.len();
    let mut order: Vec<usize> = (0..n).collect();
    // Stable sort: equal costs keep their job order, so the start order is deterministic.
    order.sort_by(|&a, &b| jobs[b].cost.total_cmp(&jobs[a].cost));
    let slots: Vec<Mutex<Option<Job<'a, T>>>> =
        jobs.into_iter().map(|j| Mutex::new(Some(j))).collect();
    let results: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let worker = || loop {
        let k = next.fetch_add(1, Ordering::SeqCst);
        let Some(&i) = order.get(k) else { break };
        let Some(job) = slots[i].lock().unwrap_or_else(|e| e.into_inner()).take() else {
            continue;
        };
        progress.started(&job.label);
        let t = Instant::now();
        let r = (job.work)();
        progress.finished(&job.label, t.elapsed().as_secs_f64(), job.cost);
        *results[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
    };
    std::thread::scope(|s| {
        for _ in 1..workers.clamp(1, n.max(1)) {
            s.spawn(worker);
        }
        worker();
    });
    results
        .into_iter()
        .map(|m| {
            m.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every job ran")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_job_order_whatever_the_workers() {
        for workers in [1, 2, 3, 8] {
            let jobs: Vec<Job<usize>> = (0..20)
                .map(|i| Job {
                    label: format!("job {i}"),
                    cost: (i % 7) as f64,
                    work: Box::new(move || {
                        std::thread::sleep(std::time::Duration::from_millis((i % 3) as u64));
                        i * i
                    }),
                })
                .collect();
            let r = run(jobs, workers, &Silent);
            assert_eq!(r, (0..20).map(|i| i * i).collect::<Vec<_>>());
        }
    }
}
