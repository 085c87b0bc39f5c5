mod adjoint;
mod batch;
mod chain;
mod ilqr;
mod planner;
mod reward;
mod rules;
mod total;
