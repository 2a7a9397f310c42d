//! Reports: the fields of a result and the validation report. The charts and network
//! drawings live in [`crate::draw`]; `report::plot` and `report::network` name them here
//! for the report's callers.

pub mod fields;
pub use crate::draw::{network, plot};
pub mod validate;
