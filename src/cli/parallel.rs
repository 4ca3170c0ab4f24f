//! A pool of worker threads for the commands that run many independent simulations (sweep, regress).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The worker count: `jobs` if given, else the available cores; at least 1 and at most `n`.
pub fn workers(jobs: Option<usize>, n: usize) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get())).clamp(1, n.max(1))
}

/// Runs `f(i)` for `i` in `0..n` on `jobs` threads, each taking the next index when it is free; no new index is
/// started once `cancel` is raised. Results come back by index (`None`: not run).
pub fn run_indexed<R: Send>(
    n: usize,
    jobs: usize,
    cancel: &AtomicBool,
    f: impl Fn(usize) -> R + Sync,
) -> Vec<Option<R>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= n || cancel.load(Ordering::Relaxed) {
                        break;
                    }
                    let r = f(i);
                    results.lock().expect("no panics while holding the lock")[i] = Some(r);
                }
            });
        }
    });
    results.into_inner().expect("workers joined")
}
