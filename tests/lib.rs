//! The single integration-test binary (heavy dependencies link once).

mod control;
mod ddp;
mod foundation;
mod lwr;
mod nn;
#[cfg(feature = "sim")]
mod pour;
mod pr2;
mod rl;
mod support;
