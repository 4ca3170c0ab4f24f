//! A pool of worker threads for the commands that run many independent simulations (sweep, regress).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The worker count: `jobs` if given, else the available cores; at least 1 and at most `n`.
pub fn workers(jobs: Option<usize>, n: usize) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get())).clamp(1, n.max(1))
}

/// Runs `f(i)` for `i` in `0..n` on `jobs` threads, each taking the next index when it is free; no new index is
/// started once `cancel` is raised. Results come back by index (`None`: not run). A run that panics is
/// `Some(Err(message))`, one failed result: the other runs and their results are kept.
pub fn run_indexed<R: Send>(
    n: usize,
    jobs: usize,
    cancel: &AtomicBool,
    f: impl Fn(usize) -> R + Sync,
) -> Vec<Option<Result<R, String>>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R, String>>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= n || cancel.load(Ordering::Relaxed) {
                        break;
                    }
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(i))).map_err(panic_message);
                    match results.lock() {
                        Ok(mut v) => v[i] = Some(r),
                        Err(poisoned) => poisoned.into_inner()[i] = Some(r),
                    }
                }
            });
        }
    });
    results.into_inner().unwrap_or_else(|p| p.into_inner())
}

/// The text of a panic's payload.
pub fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    let text = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into());
    format!("internal error (a bug; please report it): {text}")
}
