//! rayon's global pool with the training thread as one of its workers (see the crate docs).

/// Why [`init_threads`] could not build the pool: rayon's global pool already exists (built
/// by an earlier call, or by the first parallel operation of any library).
#[derive(Debug, thiserror::Error)]
#[error("building rayon's global thread pool: {0}")]
pub struct ThreadsError(#[from] rayon::ThreadPoolBuildError);

/// Builds rayon's global thread pool with `n` threads (`0`: rayon's default,
/// `RAYON_NUM_THREADS` or one per logical core), the calling thread being one of them.
///
/// Operations that burn starts from the calling thread then run on it directly instead of
/// being handed to a pool thread and waited for; with `n = 1` no other thread is started at
/// all. Call it once, at start-up, from the thread that will run training, before anything
/// uses rayon (an error then says that the pool exists already, and nothing changes). The
/// calling thread stays an ordinary thread otherwise: it may return from `main`, and a
/// parallel operation started from another thread is run by the pool's other workers, or, with
/// `n = 1`, waits until the calling thread next runs rayon work.
pub fn init_threads(n: usize) -> Result<(), ThreadsError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .use_current_thread()
        .build_global()?;
    Ok(())
}

/// How many threads rayon's global pool has. Builds the pool with rayon's defaults if nothing
/// has yet, so call it after [`init_threads`].
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// Whether the calling thread is a worker of rayon's global pool, that is, whether burn's
/// operations started here run here.
pub fn in_pool() -> bool {
    rayon::current_thread_index().is_some()
}

/// A thread pool whose only worker is the thread that made it ([`init_worker_thread`]); keep it
/// for as long as that thread runs burn's operations.
pub struct WorkerPool {
    _pool: rayon::ThreadPool,
}

/// Makes the calling thread the only worker of a thread pool of its own, for threads other
/// than the one [`init_threads`] was called from (a sweep's job runners): burn's operations
/// started on it then run on it. Without this, with `init_threads(1)` they would wait for the
/// `init_threads` thread to run rayon work, which a thread waiting for its job runners never
/// does. Rayon keeps the pool's bookkeeping until the process ends (a leak of a few hundred
/// bytes per call): call it once per thread.
pub fn init_worker_thread() -> Result<WorkerPool, ThreadsError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build()?;
    Ok(WorkerPool { _pool: pool })
}
