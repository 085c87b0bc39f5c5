//! Loops the compiler vectorises, run with the CPU's instruction set: [`vectorized`] runs a
//! [`Kernel`] inside a function compiled with the [`Isa`]'s target features, and the
//! kernel's `#[inline(always)]` body, inlined there, is vectorised for AVX-512 or AVX2/FMA.
//! The same token selects the hand-written kernels ([`super::x86`]): one detection, one
//! dispatch style.
//!
//! (A closure would not do: its body is a function of its own, compiled without the
//! features and called, not inlined.)
//!
//! The results do not depend on the instruction set: Rust never contracts `a * b + c` into
//! a fused multiply-add by itself, and an explicit `f64::mul_add` is exactly rounded on
//! every path (an FMA instruction, or the C library's `fma`), so every lane computes what
//! the portable loop does, bit for bit (tested in the callers).

use super::isa::{Isa, Kind};

/// A loop to vectorise; `run` must be `#[inline(always)]` so that it is compiled inside
/// the target-feature function.
pub(crate) trait Kernel {
    /// What the loop returns.
    type Output;
    /// The loop.
    fn run(self) -> Self::Output;
}

/// Runs `kernel` compiled for `isa` (module docs).
#[inline(always)]
pub(crate) fn vectorized<K: Kernel>(isa: Isa, kernel: K) -> K::Output {
    match isa.kind() {
        // SAFETY: an `Isa` of this kind exists only when the CPU has these features.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { with_avx512(kernel) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => unsafe { with_avx2(kernel) },
        Kind::Portable => kernel.run(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn with_avx512<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}
