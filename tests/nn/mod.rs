mod ensemble;
mod epistemic;
mod model;
mod online;
mod propagation;
mod rectified;
mod training;
