pub mod adjoint;
mod batch;
mod chain;
mod feedback;
mod ilqr;
mod planner;
mod reward;
mod rules;
mod total;
