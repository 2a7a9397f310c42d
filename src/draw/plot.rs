//! Small SVG charts (plotters' SVG backend) returned as strings, so that they can be written
//! as files or inlined into the HTML report: line charts ([`Chart`]), grouped bars
//! ([`BarChart`]) and the ticks and labels they share. One import path for the callers
//! (`report::plot` re-exports it).
//!
//! Every chart gets the same typography: ticks chosen in [`ticks`](super::ticks), the legend
//! in a strip to the right of the plot, a colour-blind-safe palette with a distinct marker
//! shape per series (readable in grey).

pub use super::bars::BarChart;
pub use super::chart::{Chart, Series};
pub use super::ticks::{
    linear_labels, linear_ticks, log_ticks, superscript, ticks, value_label, Ticks,
};
