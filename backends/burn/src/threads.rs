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
