//! A native run: the options, and the choice between MD (`solver`) and the quasi-static
//! solver (`static_solver`), which share these options and the result assembly
//! (`io::ResultSet::assemble`) but not each other.

pub mod detect;

use crate::error::Result;
use crate::io::ResultSet;
use crate::scene::{Method, Scene};

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run even when dt exceeds the integrator's stability limit.
    pub allow_unstable: bool,
    /// Show a progress spinner on a terminal.
    pub progress: bool,
    /// Path of the scene file, recorded in the summary.
    pub scene_file: String,
    /// Instruction set of the pair kernel (None: the fastest this CPU has). Results are
    /// bit-identical either way; the choice exists to show that, and for benchmarks.
    pub isa: Option<crate::force::Isa>,
    /// Threads of the MD pair loop and of the static solver's FIRE gradient (0 or 1: one).
    /// Results are bit-identical for any count.
    pub threads: usize,
    /// Leave out λ_min of the static path's intermediate equilibria: only the report's
    /// near-buckling note reads them (the path and the state are the same bits). `figures`
    /// sets it: its pool fills both cores, where the Lanczos thread beside each stage cost
    /// ~20 % of a polydisperse member's CPU (0.92 → 0.73 s user, AMD EPYC).
    pub skip_path_spectrum: bool,
}

/// Run a scene with the native engine to its static state, by the scene's method.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<ResultSet> {
    match scene.protocol.method {
        Method::Static => crate::static_solver::run(scene, opts),
        Method::Md => crate::solver::run_md(scene, opts),
    }
}
