//! The single integration-test binary (heavy dependencies link once).

mod ddp;
mod foundation;
mod lwr;
mod nn;
mod pour;
mod rl;
mod support;
