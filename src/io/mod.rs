//! Result directories: the schema every engine's result is written in (`schema.rs`), and
//! reading and writing them (`files.rs`).
//!
//! A result directory holds `particles.csv`, `contacts.csv`, `stress.csv`, `summary.json`
//! and `scene.toml` (the scene with every default filled in). It is written to a temporary
//! sibling directory and renamed into place, so a failed run never leaves a half-written
//! result behind.

mod files;
pub mod formats;
pub mod output;
mod schema;
pub use files::{read_csv, read_text, write_dir_atomic};
pub use output::{write_file_atomic, Kind, Out};
pub use schema::*;
