mod api;
mod gaussian;
mod limits;
mod properties;
