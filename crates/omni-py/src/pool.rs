//! The worker threads of large batches and `simulate_many`, safe across `fork`.
//!
//! A forked child inherits a copy of the parent's memory but none of its threads, so a
//! thread pool created before the fork would wait forever for workers that do not exist
//! (rayon's global pool hangs exactly so). The pool is therefore ours, tagged with the
//! process id that made it: a process that finds another id's pool (it is a forked child)
//! leaves that copy alone, never touching its dead workers, and makes its own.

use std::sync::{Arc, Mutex};

use rayon::ThreadPool;

use crate::errors::{Error, Result};

/// The pool and the process that made it.
static POOL: Mutex<Option<(u32, Arc<ThreadPool>)>> = Mutex::new(None);

/// This process's pool, made on first use (in each process). Called with the interpreter
/// held, so the lock is never held across a fork.
pub fn pool() -> Result<Arc<ThreadPool>> {
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((owner, pool)) = slot.as_ref()
        && *owner == pid
    {
        return Ok(pool.clone());
    }
    // A pool of another process (we are its forked child): its workers do not exist here;
    // dropping it would signal them, so its copy is left as it is.
    if let Some(stale) = slot.take() {
        std::mem::forget(stale);
    }
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|k| format!("omnidrive-{k}"))
        .build()
        .map_err(|e| Error::Internal(format!("cannot start worker threads: {e}")))?;
    let pool = Arc::new(pool);
    *slot = Some((pid, pool.clone()));
    Ok(pool)
}
