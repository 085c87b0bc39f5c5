mod api;
mod gaussian;
mod limits;
mod modules;
mod properties;
mod properties_contract;
mod properties_tasks;
