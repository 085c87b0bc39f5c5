mod api;
mod gaussian;
mod limits;
