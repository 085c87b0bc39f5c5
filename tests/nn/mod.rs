mod ensemble;
mod epistemic;
mod model;
mod online;
mod propagation;
mod python_parity;
mod rectified;
mod training;
