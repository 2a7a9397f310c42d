//! Reports: charts and the validation report.

pub mod plot;
