//! Vector lanes: how the pair loops and the gravity walk are written so that the compiler
//! turns them into vector instructions, and the AVX build of them chosen at run time.
//!
//! A loop over [`LANES`] values side by side (one array per quantity), whose body is scalar
//! arithmetic without branches (a choice written as a select or masked by arithmetic),
//! compiles to one vector instruction per operation, `sqrt` and `div` included. Every lane
//! computes exactly what the scalar code computes, and the callers add the lanes' results in
//! their list order, so a vectorised sum is the scalar sum to the last bit.
//!
//! x86-64 guarantees SSE2 (two `f64` per register); [`with_avx`] runs a computation compiled
//! a second time with AVX (four) when the CPU has it.

/// Values handled together: one AVX register of `f64`.
pub const LANES: usize = 4;

/// `f()`, compiled for AVX when the CPU has it. `f` should be an `#[inline(always)]`
/// closure over `#[inline(always)]` functions: only code inlined into it gets the AVX build.
#[inline(always)]
pub fn with_avx<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        return unsafe { avx(f) };
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn avx<R>(f: impl FnOnce() -> R) -> R {
    f()
}
