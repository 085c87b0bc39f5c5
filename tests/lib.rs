//! The single integration-test binary (heavy dependencies link once).

mod foundation;
mod lwr;
mod nn;
mod support;
