//! The backends compiled into this build, selected by name at run time.
//!
//! A run is written once, generic over [`Backend`], as a [`BackendJob`]; [`run_on`] picks the
//! backend by name and runs the job on it.

use hgb_core::tensor::Backend;

use crate::error::Error;

/// Every backend hgb knows, with the cargo feature that compiles it (`None`: always built).
pub const KNOWN: &[(&str, Option<&str>)] = &[
    ("native", None),
    ("candle", Some("candle")),
    ("burn-ndarray", Some("burn")),
    ("burn-flex", Some("burn")),
    ("tch", Some("tch")),
];

/// The names of the backends compiled into this build.
pub fn compiled() -> Vec<&'static str> {
    let mut names = vec!["native"];
    if cfg!(feature = "candle") {
        names.push("candle");
    }
    if cfg!(feature = "burn") {
        names.extend(["burn-ndarray", "burn-flex"]);
    }
    if cfg!(feature = "tch") {
        names.push("tch");
    }
    names
}

/// One line per compiled backend: its name, version and thread settings.
pub fn describe() -> Vec<String> {
    #[cfg_attr(
        not(any(feature = "candle", feature = "burn", feature = "tch")),
        allow(unused_mut)
    )]
    let mut lines = vec![format!(
        "native  hgb-core {} (faer matrix products, single-threaded)",
        env!("CARGO_PKG_VERSION")
    )];
    #[cfg(feature = "candle")]
    lines.push(format!(
        "candle  candle-core {} on CPU, {} thread(s) (RAYON_NUM_THREADS / CANDLE_NUM_THREADS)",
        env!("HGB_CANDLE_CORE_VERSION"),
        hgb_candle::CandleBackend::threads()
    ));
    #[cfg(feature = "burn")]
    for name in ["burn-ndarray", "burn-flex"] {
        lines.push(format!("{name:<13}{}", hgb_burn::describe()));
    }
    #[cfg(feature = "tch")]
    lines.push(format!(
        "tch     tch {} over libtorch {} on CPU, {} thread(s)",
        env!("HGB_TCH_VERSION"),
        hgb_tch::TchBackend::version(),
        hgb_tch::TchBackend::threads()
    ));
    lines
}

/// Readies the process for the backends; call it first thing in `main`:
///
/// - one thread for candle's and rayon's pools, unless `RAYON_NUM_THREADS` or
///   `CANDLE_NUM_THREADS` say otherwise (with more, their spin-waiting pools fight for the
///   cores on these small networks: 31 updates/s for candle's defaults on 2 cores, against
///   about 200 with one);
/// - flush-to-zero and denormals-are-zero when `flush_denormals` (new threads inherit it);
/// - with burn, this thread inside rayon's global pool, so that burn's operations run on it
///   instead of waking a pool thread and waiting for it.
///
/// It fails only when rayon's global pool was built before (by an earlier call, say): burn
/// then runs, slower.
///
/// # Safety
///
/// It sets environment variables: no other thread may exist yet.
pub unsafe fn init_process(flush_denormals: bool) -> Result<(), Error> {
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            // SAFETY: the caller guarantees that no other thread exists.
            unsafe { std::env::set_var(var, "1") };
        }
    }
    hgb_core::fpu::set_flush_denormals(flush_denormals);
    #[cfg(feature = "burn")]
    hgb_burn::init_threads(0).map_err(|e| Error::Threads(e.to_string()))?;
    Ok(())
}

/// What [`init_worker_thread`] set up; keep it while the thread runs jobs.
pub struct WorkerThread {
    #[cfg(feature = "burn")]
    _burn: hgb_burn::WorkerPool,
}

/// Readies a thread that runs jobs beside others (a sweep's job runners), after
/// [`init_process`] on the main thread: with burn, the thread becomes the only worker of a
/// rayon pool of its own, so that the operations it starts run on it (rayon's global pool
/// has one thread, the main one, which is busy waiting for the runners: without this,
/// they would wait forever).
pub fn init_worker_thread() -> Result<WorkerThread, Error> {
    Ok(WorkerThread {
        #[cfg(feature = "burn")]
        _burn: hgb_burn::init_worker_thread().map_err(|e| Error::Threads(e.to_string()))?,
    })
}

/// Work to run on whichever backend is chosen.
pub trait BackendJob {
    type Output;
    /// Runs the job on `backend`.
    fn run<B: Backend>(self, backend: B) -> Self::Output;
}

/// Refuses a backend name that is unknown or not compiled in, naming what is allowed.
pub fn check(name: &str) -> Result<(), Error> {
    if compiled().contains(&name) {
        return Ok(());
    }
    match KNOWN.iter().find(|(n, _)| *n == name) {
        Some((_, Some(feature))) => Err(Error::BackendNotCompiled {
            name: name.to_string(),
            feature: feature.to_string(),
        }),
        _ => Err(Error::UnknownBackend {
            name: name.to_string(),
            compiled: compiled().join(", "),
        }),
    }
}

/// Runs `job` on the backend called `name`.
pub fn run_on<J: BackendJob>(name: &str, job: J) -> Result<J::Output, Error> {
    check(name)?;
    match name {
        #[cfg(feature = "candle")]
        "candle" => Ok(job.run(hgb_candle::CandleBackend::cpu())),
        #[cfg(feature = "burn")]
        "burn-ndarray" => Ok(job.run(hgb_burn::BurnBackend::ndarray())),
        #[cfg(feature = "burn")]
        "burn-flex" => Ok(job.run(hgb_burn::BurnBackend::flex())),
        #[cfg(feature = "tch")]
        "tch" => Ok(job.run(hgb_tch::TchBackend::cpu())),
        _ => Ok(job.run(hgb_core::native::NativeBackend)),
    }
}
