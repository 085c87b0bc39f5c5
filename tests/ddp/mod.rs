mod chain;
mod planner;
mod reward;
