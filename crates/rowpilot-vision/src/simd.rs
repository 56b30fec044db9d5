//! Runtime CPU dispatch for the hot loops.
//!
//! The product is built for the baseline of its target (x86-64: SSE2), so one binary runs on every robot
//! computer. The few loops that vectorise well (the Fourier sums of the vanishing-point score, the
//! morphology's row operations) are compiled a second time with AVX2 and chosen at run time when the CPU has
//! it, as OpenCV does with its dispatched kernels. Both builds compute the same results: Rust never contracts
//! `a * b + c` into a fused multiply-add on its own and never reorders float sums, so enabling the wider
//! instructions changes the speed, not the numbers.

/// Whether the CPU supports AVX2 (std caches the answer after the first call).
#[inline]
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Calls `$f(args)` through a copy compiled with AVX2 when the CPU has it, else directly. `$f` must be
/// `#[inline(always)]` so that its body is compiled inside the AVX2 wrapper.
macro_rules! dispatch_avx2 {
    ($f:path, ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?) => {{
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            fn with_avx2($($arg: $ty),*) $(-> $ret)? {
                $f($($arg),*)
            }
            if $crate::simd::has_avx2() {
                // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of
                // `with_avx2`'s target feature.
                return unsafe { with_avx2($($arg),*) };
            }
        }
        $f($($arg),*)
    }};
}
pub(crate) use dispatch_avx2;
