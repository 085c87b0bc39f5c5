mod gaussian;
mod limits;
