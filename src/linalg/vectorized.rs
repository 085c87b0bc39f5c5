//! Loops the compiler vectorises, run with the CPU's instruction set: [`vectorized`] calls
//! a portable body from inside a function compiled with the [`Isa`]'s target features, so
//! the body, inlined there, is vectorised for AVX-512 or AVX2/FMA. The same token selects
//! the hand-written kernels ([`super::x86`]): one detection, one dispatch style.
//!
//! The results do not depend on the instruction set: Rust never contracts `a * b + c` into
//! a fused multiply-add by itself, so every lane computes what the portable loop does, bit
//! for bit (tested in the callers).

use super::isa::{Isa, Kind};

/// Runs `body` compiled for `isa` (module docs). `body` should be a closure around
/// `#[inline(always)]` code so that it is inlined into the target-feature function.
#[inline(always)]
pub(crate) fn vectorized<R>(isa: Isa, body: impl FnOnce() -> R) -> R {
    match isa.kind() {
        // SAFETY: an `Isa` of this kind exists only when the CPU has these features.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { with_avx512(body) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => unsafe { with_avx2(body) },
        Kind::Portable => body(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn with_avx512<R>(body: impl FnOnce() -> R) -> R {
    body()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2<R>(body: impl FnOnce() -> R) -> R {
    body()
}
