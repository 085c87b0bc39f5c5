//! The single integration-test binary (heavy dependencies link once).

mod foundation;
mod nn;
mod support;
