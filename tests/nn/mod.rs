mod model;
mod propagation;
mod rectified;
mod training;
