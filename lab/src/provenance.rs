//! What built the running binary, recorded by every study trial and archive so that a
//! result names the code that made it without a flag: the repository's commit, whether
//! the working tree had uncommitted changes (`dirty`), the Cargo profile, the optimisation
//! level, whether debug assertions were on, the target and the compiler (`lab/build.rs`).

use serde::{Deserialize, Serialize};

/// The build of a binary.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// `git rev-parse HEAD` when it was built (`unknown` outside a repository).
    pub commit: String,
    /// Whether tracked files differed from the commit (`None`: not known).
    pub dirty: Option<bool>,
    /// Cargo's profile (`release`, `debug`).
    pub profile: String,
    /// The optimisation level.
    pub opt_level: String,
    /// Whether debug assertions were compiled in.
    pub debug_assertions: bool,
    /// The target triple.
    pub target: String,
    /// `rustc -V`.
    pub rustc: String,
}

impl Build {
    /// The build of this binary.
    ///
    /// # Panics
    /// Never for a binary built by `lab/build.rs`, which writes the record this parses.
    pub fn current() -> Self {
        serde_json::from_str(env!("NNDDP_LAB_BUILD")).expect("lab/build.rs writes valid JSON")
    }

    /// The commit, abbreviated to 7 characters, with `+dirty` when the tree had changes.
    pub fn label(&self) -> String {
        let short: String = self.commit.chars().take(7).collect();
        match self.dirty {
            Some(true) => format!("{short}+dirty"),
            _ => short,
        }
    }
}
