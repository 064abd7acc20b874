//! The backends hgb knows, in one table, and the one selected by name at run time.
//!
//! A run is written once, generic over [`Backend`], as a [`BackendJob`]; [`run_on`] picks the
//! backend by name and runs the job on it. [`KNOWN`], [`compiled`], [`describe`] and
//! [`run_on`] all follow from the table in the `registry!` call below: a backend is one line
//! there (its name, the cargo feature that compiles it, its constructor and its description).

use hgb_core::tensor::Backend;

use crate::error::Error;

/// A backend hgb knows, compiled into this build or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Known {
    /// The name users select it by (`--backend`), which is also its [`Backend::name`].
    pub name: &'static str,
    /// The cargo feature that compiles it (`None`: always built).
    pub feature: Option<&'static str>,
    /// Whether this build has it.
    pub compiled: bool,
}

/// Defines [`KNOWN`], [`run_on`] and [`describe`] from one table:
/// `"name" [feature] => constructor, description;` where `[feature]` is `["feature"]` or `[]`
/// (always built). The constructor and the description are compiled only with the feature,
/// and a name that matches no compiled backend is refused: no arm falls back to another
/// backend.
macro_rules! registry {
    ($($name:literal [$($feature:literal)?] => $backend:expr, $describe:expr;)+) => {
        /// Every backend hgb knows, in the order `hgb backends` lists them.
        pub const KNOWN: &[Known] = &[$(Known {
            name: $name,
            feature: registry!(@feature $($feature)?),
            compiled: registry!(@compiled $($feature)?),
        }),+];

        /// Runs `job` on the backend called `name`, refusing a name that is unknown or not
        /// compiled in ([`check`]).
        pub fn run_on<J: BackendJob>(name: &str, job: J) -> Result<J::Output, Error> {
            $(registry!(@when [$($feature)?] if name == $name {
                return Ok(job.run($backend));
            });)+
            Err(refusal(name))
        }

        /// One line per compiled backend: its name, version and thread settings.
        pub fn describe() -> Vec<String> {
            #[allow(unused_mut)]
            let mut lines = Vec::new();
            $(registry!(@when [$($feature)?] {
                lines.push(format!("{:<13}{}", $name, $describe));
            });)+
            lines
        }
    };
    (@feature) => { None };
    (@feature $feature:literal) => { Some($feature) };
    (@compiled) => { true };
    (@compiled $feature:literal) => { cfg!(feature = $feature) };
    (@when [] $($body:tt)+) => { $($body)+ };
    (@when [$feature:literal] $($body:tt)+) => { #[cfg(feature = $feature)] $($body)+ };
}

registry! {
    "native" [] => hgb_core::native::NativeBackend,
        format!("hgb-core {} (faer matrix products, single-threaded)", env!("CARGO_PKG_VERSION"));
    "candle" ["candle"] => hgb_candle::CandleBackend::cpu(),
        format!(
            "candle-core {} on CPU, {} thread(s) (RAYON_NUM_THREADS / CANDLE_NUM_THREADS)",
            env!("HGB_CANDLE_CORE_VERSION"),
            hgb_candle::CandleBackend::threads()
        );
    "burn-ndarray" ["burn"] => hgb_burn::BurnBackend::ndarray(), hgb_burn::describe();
    "burn-flex" ["burn"] => hgb_burn::BurnBackend::flex(), hgb_burn::describe();
    "tch" ["tch"] => hgb_tch::TchBackend::cpu(),
        format!(
            "tch {} over libtorch {} on CPU, {} thread(s)",
            env!("HGB_TCH_VERSION"),
            hgb_tch::TchBackend::version(),
            hgb_tch::TchBackend::threads()
        );
}

/// Readies the process for the backends; call it first thing in `main`:
///
/// - one thread for candle's and rayon's pools, unless `RAYON_NUM_THREADS` or
///   `CANDLE_NUM_THREADS` say otherwise (with more, their spin-waiting pools fight for the
///   cores on these small networks; `RAYON_NUM_THREADS=2 CANDLE_NUM_THREADS=2 cargo bench
///   --bench ddpg_update` measures the difference);
/// - one thread for burn-ndarray's matrix products (the `matrixmultiply` crate, which
///   otherwise starts a thread per physical core and yields to the scheduler while it waits
///   for them), unless `MATMUL_NUM_THREADS` says otherwise;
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
    for var in THREAD_VARS {
        if std::env::var_os(var).is_none() {
            // SAFETY: the caller guarantees that no other thread exists.
            unsafe { std::env::set_var(var, "1") };
        }
    }
    hgb_core::fpu::set_flush_denormals(flush_denormals);
    #[cfg(feature = "burn")]
    hgb_burn::init_threads(0).map_err(|e| Error::Threads(Box::new(e)))?;
    Ok(())
}

/// The environment variables [`init_process`] sets to 1 where they are unset: the thread
/// counts of candle's and rayon's pools and of burn-ndarray's matrix products.
pub const THREAD_VARS: [&str; 3] = [
    "RAYON_NUM_THREADS",
    "CANDLE_NUM_THREADS",
    "MATMUL_NUM_THREADS",
];

/// What [`init_training_thread`] set up; puts the thread's floating-point mode back when
/// dropped.
pub struct TrainingThread {
    flushed_before: bool,
    _worker: WorkerThread,
}

impl Drop for TrainingThread {
    fn drop(&mut self) {
        hgb_core::fpu::set_flush_denormals(self.flushed_before);
    }
}

/// [`init_process`]'s set-up, as far as it goes, for a thread that trains in a process hgb
/// did not start (the Python package's): flush-to-zero on for the calling thread (and the
/// threads it starts) until the guard drops, so that a run computes as `hgb train` computes
/// it, and with burn a rayon pool of its own ([`init_worker_thread`]). The environment
/// variables ([`THREAD_VARS`]) are not set: other threads exist there already, and the
/// variables would change every library of that process that reads them.
pub fn init_training_thread() -> Result<TrainingThread, Error> {
    let flushed_before = hgb_core::fpu::flush_denormals();
    let worker = init_worker_thread()?;
    hgb_core::fpu::set_flush_denormals(true);
    Ok(TrainingThread {
        flushed_before,
        _worker: worker,
    })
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
        _burn: hgb_burn::init_worker_thread().map_err(|e| Error::Threads(Box::new(e)))?,
    })
}

/// Work to run on whichever backend is chosen.
pub trait BackendJob {
    type Output;
    /// Runs the job on `backend`.
    fn run<B: Backend>(self, backend: B) -> Self::Output;
}

/// The names of the backends compiled into this build.
pub fn compiled() -> Vec<&'static str> {
    compiled_among(KNOWN)
}

/// The names of the backends of `known` that are compiled in.
fn compiled_among(known: &[Known]) -> Vec<&'static str> {
    known
        .iter()
        .filter(|k| k.compiled)
        .map(|k| k.name)
        .collect()
}

/// Refuses a backend name that is unknown or not compiled in, naming what is allowed.
pub fn check(name: &str) -> Result<(), Error> {
    match KNOWN.iter().find(|k| k.name == name) {
        Some(k) if k.compiled => Ok(()),
        _ => Err(refusal(name)),
    }
}

/// Why `name` cannot run in this build: the feature that compiles it, or the names that can.
fn refusal(name: &str) -> Error {
    refusal_among(KNOWN, name)
}

/// Why `name` cannot run among the backends `known` (this build's, or a test's stand-in for
/// another build's).
fn refusal_among(known: &[Known], name: &str) -> Error {
    match known.iter().find(|k| k.name == name) {
        Some(Known {
            feature: Some(feature),
            compiled: false,
            ..
        }) => Error::BackendNotCompiled {
            name: name.to_string(),
            feature: feature.to_string(),
        },
        _ => Error::UnknownBackend {
            name: name.to_string(),
            compiled: compiled_among(known).join(", "),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The name of the backend a job runs on.
    struct Name;

    impl BackendJob for Name {
        type Output = &'static str;
        fn run<B: Backend>(self, backend: B) -> &'static str {
            backend.name()
        }
    }

    #[test]
    fn every_compiled_backend_runs_under_its_own_name_and_no_other_name_runs() {
        let compiled = compiled();
        assert_eq!(compiled[0], "native");
        for name in &compiled {
            assert_eq!(run_on(name, Name).unwrap(), *name);
        }
        assert_eq!(describe().len(), compiled.len());
        for k in KNOWN.iter().filter(|k| !k.compiled) {
            match run_on(k.name, Name) {
                Err(Error::BackendNotCompiled { feature, .. }) => {
                    assert_eq!(Some(feature.as_str()), k.feature)
                }
                other => panic!("{}: {other:?}", k.name),
            }
        }
        assert!(matches!(
            run_on("jax", Name),
            Err(Error::UnknownBackend { .. })
        ));
    }

    /// The default build's table (burn and tch left out), whatever this build compiled: the
    /// refusal a user of `cargo run --release` meets names the feature to turn on.
    #[test]
    fn a_backend_left_out_is_refused_with_its_feature_and_an_unknown_one_with_the_compiled() {
        let default_build: Vec<Known> = KNOWN
            .iter()
            .map(|k| Known {
                compiled: matches!(k.feature, None | Some("candle")),
                ..*k
            })
            .collect();
        let message = refusal_among(&default_build, "tch").to_string();
        assert!(
            message.contains("tch") && message.contains("--features tch"),
            "{message}"
        );
        let message = refusal_among(&default_build, "burn-flex").to_string();
        assert!(message.contains("--features burn"), "{message}");
        let message = refusal_among(&default_build, "jax").to_string();
        assert!(
            message.contains("jax") && message.contains("native, candle"),
            "{message}"
        );
        assert!(!message.contains("tch"), "{message}");
    }
}
