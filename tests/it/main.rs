//! The integration tests, one crate (one link) with a module per subject. Run one subject with
//! `cargo test --release --test it <module>::`, e.g. `cargo test --release --test it compare::`.

mod common;

mod bad_input;
mod bench;
mod collision;
mod compare;
mod determinism;
mod fields;
mod figures;
mod formats;
mod friction;
mod friction_peers;
mod friction_pinned;
mod hertz;
mod impossible_data;
mod interrupt;
mod lammps;
mod lammps_robustness;
mod liggghts;
mod liggghts_robustness;
mod output_contract;
mod peer_paths;
mod piles;
mod proptest_parsers;
mod static_solver;
mod validate;
mod yade;
mod yade_robustness;
mod yade_scripts;
