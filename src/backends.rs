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
    names
}

/// One line per compiled backend: its name, version and thread settings.
pub fn describe() -> Vec<String> {
    #[cfg_attr(not(feature = "candle"), allow(unused_mut))]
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
    lines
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
        _ => Ok(job.run(hgb_core::native::NativeBackend)),
    }
}
