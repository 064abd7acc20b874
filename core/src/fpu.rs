//! Flush-to-zero for subnormal floats, for every backend.
//!
//! ReLU units that never fire leave exactly-zero gradients; Adam's moment estimates then
//! decay geometrically into subnormal floats, and arithmetic on subnormals is many times
//! slower on x86. Flushing them to zero (MXCSR FTZ and DAZ; FPCR.FZ on aarch64) leaves the
//! losses unchanged and made one DDPG update 1.7x faster here. The mode is per thread and new
//! threads inherit it from the thread that creates them, so set it at start-up, before any
//! thread pool exists, and again in each thread that runs training.

/// Turns flush-to-zero (and denormals-are-zero) on or off for the calling thread and the
/// threads it creates afterwards. Returns whether the platform supports it.
pub fn set_flush_denormals(on: bool) -> bool {
    imp::set(on)
}

/// Whether flush-to-zero is on in the calling thread.
pub fn flush_denormals() -> bool {
    imp::get()
}

#[cfg(target_arch = "x86_64")]
mod imp {
    use std::arch::asm;

    /// MXCSR bits: flush-to-zero (15) and denormals-are-zero (6).
    const FTZ_DAZ: u32 = (1 << 15) | (1 << 6);

    fn read() -> u32 {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr stores the 32-bit MXCSR register into the given address, which
        // points at a live, writable u32.
        unsafe { asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack)) };
        csr
    }

    pub fn set(on: bool) -> bool {
        let csr = if on {
            read() | FTZ_DAZ
        } else {
            read() & !FTZ_DAZ
        };
        // SAFETY: ldmxcsr loads MXCSR from a live u32; only the FTZ and DAZ bits differ from
        // the current value, which changes rounding of subnormals only.
        unsafe { asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly)) };
        true
    }

    pub fn get() -> bool {
        read() & FTZ_DAZ == FTZ_DAZ
    }
}

#[cfg(target_arch = "aarch64")]
mod imp {
    use std::arch::asm;

    /// FPCR bit 24: flush-to-zero.
    const FZ: u64 = 1 << 24;

    fn read() -> u64 {
        let fpcr: u64;
        // SAFETY: reading FPCR has no side effects.
        unsafe { asm!("mrs {}, fpcr", out(reg) fpcr, options(nomem, nostack)) };
        fpcr
    }

    pub fn set(on: bool) -> bool {
        let fpcr = if on { read() | FZ } else { read() & !FZ };
        // SAFETY: only the FZ bit differs from the current FPCR.
        unsafe { asm!("msr fpcr, {}", in(reg) fpcr, options(nomem, nostack)) };
        true
    }

    pub fn get() -> bool {
        read() & FZ == FZ
    }
}

#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
mod imp {
    pub fn set(_on: bool) -> bool {
        false
    }

    pub fn get() -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flushing_turns_subnormal_results_into_zero() {
        // The compiler does not know that the mode changes float results, so the product is
        // pinned between the mode switches by volatile loads and a volatile store.
        fn product() -> f32 {
            let (a, b) = (f32::MIN_POSITIVE, 0.5f32);
            // SAFETY: volatile access to live locals.
            let (a, b) = unsafe { (std::ptr::read_volatile(&a), std::ptr::read_volatile(&b)) };
            let mut out = 0.0f32;
            // SAFETY: as above.
            unsafe { std::ptr::write_volatile(&mut out, a * b) };
            out
        }
        let handle = std::thread::spawn(move || {
            set_flush_denormals(false);
            let kept = product();
            let supported = set_flush_denormals(true);
            let flushed = product();
            let on = flush_denormals();
            set_flush_denormals(false);
            (kept, supported, flushed, on)
        });
        let (kept, supported, flushed, on) = handle.join().unwrap();
        assert!(kept > 0.0 && kept.is_subnormal());
        if supported {
            assert!(on);
            assert_eq!(flushed, 0.0);
        }
    }
}
