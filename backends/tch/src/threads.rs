//! libtorch's thread pools: one thread each unless the user says otherwise.

use crate::NAME;
use hgb_core::tensor::{BackendError, BackendResult};
use std::sync::Once;

static DEFAULT: Once = Once::new();

/// Sets libtorch's intra-op and inter-op pools to one thread, once per process, the first
/// time the backend is made or asked about its threads.
pub(crate) fn ensure_default() {
    DEFAULT.call_once(|| {
        // The inter-op pool's size can be set only before the process has run parallel work
        // (code using tch directly may have); then it stays libtorch's, which hgb never uses.
        let _ = set_interop(1);
        tch::set_num_threads(1);
    });
}

/// `at::set_num_interop_threads(n)`, its refusal as an error (tch's wrapper would panic).
fn set_interop(n: i32) -> Result<(), String> {
    // SAFETY: plain calls into torch-sys's C API: the setter catches every C++ exception and
    // leaves its message as a `strdup`ed string that `get_and_reset_last_err` hands over (or
    // a null pointer), which is read and then freed once here.
    unsafe {
        torch_sys::at_set_num_interop_threads(n);
        let err = torch_sys::get_and_reset_last_err();
        if err.is_null() {
            return Ok(());
        }
        let message = std::ffi::CStr::from_ptr(err).to_string_lossy().into_owned();
        libc::free(err.cast());
        Err(message)
    }
}

/// How many threads libtorch's CPU operations use.
pub(crate) fn threads() -> usize {
    ensure_default();
    usize::try_from(tch::get_num_threads()).unwrap_or(1)
}

/// Sets how many threads libtorch's CPU operations use, refusing 0.
pub(crate) fn set_threads(n: usize) -> BackendResult<()> {
    match i32::try_from(n) {
        Ok(n) if n >= 1 => {
            ensure_default();
            tch::set_num_threads(n);
            Ok(())
        }
        _ => Err(BackendError::Framework {
            backend: NAME,
            message: format!(
                "cannot run libtorch on {n} threads: expected 1 to {}",
                i32::MAX
            ),
        }),
    }
}
