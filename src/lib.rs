//! pilestress: static stresses and contact networks of 2D frictionless spring-dashpot piles
//! (S. Luding, Phys. Rev. E 55, 4720 (1997)), with a harness that runs the same pile in
//! LAMMPS, LIGGGHTS and YADE and asserts agreement.
//!
//! Data flow: `scene` (TOML → typed scene → initial state) → `run` (MD in `solver`: per step
//! `neighbor` → `model::law` via `force` → `integrate`; or the quasi-static `static_solver`;
//! static detection in `run::detect`) → `observe` (contacts, stress, network, profiles) → `io`
//! (result directories) → `compare` / `report` / `figures`, drawn by `draw`. The peers
//! (`engines`) write the same `io` results from their dumps.

pub mod error;
pub mod force;
pub mod integrate;
pub mod model;
pub mod neighbor;
pub mod scene;

pub use error::{Error, Result};
pub mod analytic;
pub mod bench;
pub mod cli;
pub mod compare;
pub mod draw;
pub mod engines;
pub mod figures;
pub mod interrupt;
pub mod io;
pub mod jobs;
pub mod observe;
pub mod reference;
pub mod report;
pub mod run;
pub mod solver;
pub mod static_solver;
