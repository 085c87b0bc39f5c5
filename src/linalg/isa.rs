//! The instruction set the kernels run with, as a token: an [`Isa`] can only be made by
//! detecting what this CPU supports, so the safe functions that take one cannot be handed
//! an instruction set the CPU lacks.

/// Which kernels an [`Isa`] selects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    #[cfg(target_arch = "x86_64")]
    Avx512,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Portable,
}

/// An instruction set this CPU supports (its field is private: made only here).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Isa {
    kind: Kind,
}

/// The vector instruction sets, best first.
#[cfg(target_arch = "x86_64")]
const VECTOR: [Kind; 2] = [Kind::Avx512, Kind::Avx2];
#[cfg(not(target_arch = "x86_64"))]
const VECTOR: [Kind; 0] = [];

/// Whether this CPU can run the kernels of `kind`.
fn supported(kind: Kind) -> bool {
    match kind {
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => {
            std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        Kind::Portable => true,
    }
}

impl Isa {
    /// The best instruction set of this CPU (feature detection is cached by `std`).
    pub(crate) fn detect() -> Isa {
        let kind = VECTOR
            .into_iter()
            .find(|k| supported(*k))
            .unwrap_or(Kind::Portable);
        Isa { kind }
    }

    /// Which kernels it selects.
    pub(crate) fn kind(self) -> Kind {
        self.kind
    }
}

/// Every instruction set the kernels can use on this CPU, best first (for the tests, which
/// check each one).
#[cfg(test)]
pub(crate) fn available() -> Vec<Isa> {
    VECTOR
        .into_iter()
        .filter(|k| supported(*k))
        .chain([Kind::Portable])
        .map(|kind| Isa { kind })
        .collect()
}
