mod ensemble;
mod model;
mod online;
mod propagation;
mod rectified;
mod training;
