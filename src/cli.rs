//! The command line: parses arguments into typed options and calls the library.

use crate::compare;
use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "pilestress",
    version,
    about = "Static stresses and contact networks of 2D frictionless granular piles, validated against LAMMPS, LIGGGHTS and YADE"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scene with the native solver to its static state.
    Run {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Result directory (replaced atomically).
        #[arg(long)]
        out: PathBuf,
        /// Override a scene key, e.g. --set protocol.g=0.01 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Run even if dt exceeds the integrator's stability limit.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// Speed against accuracy, stability limits, peers and scaling: CSV + SVG into DIR.
    Bench {
        /// Small sweeps for a quick look (and the tests).
        #[arg(long)]
        quick: bool,
        #[arg(long)]
        out: PathBuf,
        /// Directory of the reference scenes.
        #[arg(long, default_value = "reference/scenes")]
        scenes: PathBuf,
        /// Peers to time besides native (those not installed are skipped and said so).
        #[arg(long, value_delimiter = ',', default_value = "lammps,liggghts,yade")]
        engines: Vec<String>,
    },
    /// Compare two result directories of the same scene (exit 0 agree, 2 disagree, 1 error).
    Compare {
        /// Result directory A.
        a: PathBuf,
        /// Result directory B.
        b: PathBuf,
        /// Tolerance set: identical-protocol, cross-integrator or invariants-only
        /// (default: the scene's [compare] tolerance, else by integrators).
        #[arg(long)]
        tolerance: Option<String>,
        /// Check the well-posedness of this scene (rerun natively with a jitter, unless it
        /// declares [compare] well_posed).
        #[arg(long, value_name = "SCENE.toml")]
        sensitivity: Option<PathBuf>,
        /// Rerun the well-posedness check even if the scene declares the answer.
        #[arg(long)]
        remeasure: bool,
        /// Jitter amplitude of the well-posedness rerun (m).
        #[arg(long, default_value_t = compare::sensitivity::DEFAULT_JITTER)]
        jitter: f64,
        /// Seed of a jittered rerun (repeatable; default 1, 2, 3).
        #[arg(long = "seed")]
        seed: Vec<u64>,
        /// Where to write the comparison as JSON (default ./compare.json).
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

/// Exit status: 0 success, 1 error, 2 "ran but did not converge / did not agree".
pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Run {
            scene,
            out,
            set,
            allow_unstable,
        } => {
            let sc = Scene::load(&scene, &set)?;
            let opts = RunOptions {
                allow_unstable,
                progress: true,
                scene_file: scene.display().to_string(),
            };
            let res = solver::run(&sc, &scene.display().to_string(), &opts)?;
            res.write(&out)?;
            let s = &res.summary;
            println!(
                "{}: {} particles, {} steps, {:.2} s wall, {}",
                s.scene,
                s.n_particles,
                s.steps,
                s.wall_seconds,
                if s.converged {
                    "static"
                } else {
                    "NOT CONVERGED"
                }
            );
            println!("  {}", s.converged_by);
            println!(
                "  base force / weight - 1 = {:.2e}, virial error {:.2e}, max overlap {:.2e} d0",
                (s.invariants.base_force - s.invariants.weight) / s.invariants.weight,
                s.invariants.virial_error,
                s.max_overlap_over_d0
            );
            println!("  results in {}", out.display());
            Ok(if s.converged { 0 } else { 2 })
        }
        Command::Bench {
            quick,
            out,
            scenes,
            engines,
        } => {
            let opts = crate::bench::BenchOptions {
                quick,
                scenes,
                engines,
            };
            let r = crate::bench::run(&opts, &out)?;
            print!("{}", crate::bench::summary_text(&r));
            println!("tables and charts in {}", out.display());
            Ok(0)
        }
        Command::Compare {
            a,
            b,
            tolerance,
            sensitivity,
            remeasure,
            jitter,
            seed,
            json,
        } => compare::run_cli(&compare::CompareOptions {
            a,
            b,
            tolerance,
            sensitivity,
            remeasure,
            jitter,
            seeds: seed,
            json,
        }),
    }
}

pub fn main_exit() -> i32 {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                Error::Other(_) => 1,
                _ => 1,
            }
        }
    }
}
