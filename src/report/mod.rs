//! Reports: charts and the validation report.

pub mod fields;
pub mod network;
pub mod plot;
pub mod validate;
