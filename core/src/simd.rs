//! The instruction sets that the core's hot elementwise loops are compiled for.

/// Compiles the function it wraps for AVX-512, AVX2 with FMA and SSE4.2 on x86-64 and for
/// NEON on aarch64, beside the baseline, and picks the best the CPU has once, at run time
/// (`multiversion`). The default target is baseline x86-64 (SSE2).
///
/// AVX-512 is in the list, where multiversion's own `"simd"` preset leaves it out: AdamW's
/// pass is bound by its square roots and divisions, not by memory, and its AVX-512 version
/// ran in a little over half the time of its AVX2 one (AMD EPYC, Zen 5, 2026-12-20). None of the loops contracts a multiply and an add into an FMA (Rust does not
/// without being asked), so every version gives the same bits.
macro_rules! simd_versions {
    ($item:item) => {
        #[multiversion::multiversion(targets(
            "x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl",
            "x86_64+avx2+fma",
            "x86_64+sse4.2",
            "aarch64+neon",
        ))]
        $item
    };
}

pub(crate) use simd_versions;
