//! The command line: parses arguments into typed options and calls the library.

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
    /// Write a peer engine's input deck for a scene (engines: yade).
    Export {
        /// Engine name.
        engine: String,
        /// Scene file (TOML).
        scene: PathBuf,
        /// Directory of the deck.
        #[arg(long)]
        out: PathBuf,
        /// Override a scene key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a scene in a peer engine and write its result in the common schema (engines: yade).
    Peer {
        /// Engine name.
        engine: String,
        /// Scene file (TOML).
        scene: PathBuf,
        /// Result directory (replaced atomically).
        #[arg(long)]
        out: PathBuf,
        /// Override a scene key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The YADE binary (else $PILESTRESS_YADE, else `yade` on PATH).
        #[arg(long)]
        yade: Option<PathBuf>,
        /// Kill the peer after this many seconds.
        #[arg(long, default_value_t = 1800.0)]
        timeout: f64,
        /// Keep the peer's working directory (deck, log, raw outputs) here.
        #[arg(long)]
        keep: Option<PathBuf>,
        /// Do not run: parse the finished run kept in --keep DIR again.
        #[arg(long)]
        reuse: bool,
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
        Command::Export {
            engine,
            scene,
            out,
            set,
        } => match engine.as_str() {
            "yade" => crate::engines::yade::cli_export(&scene, &set, &out),
            other => Err(Error::Other(format!(
                "export: engine {other:?} is not available here (known: yade)"
            ))),
        },
        Command::Peer {
            engine,
            scene,
            out,
            set,
            yade,
            timeout,
            keep,
            reuse,
        } => match engine.as_str() {
            "yade" => {
                crate::engines::yade::cli_peer(&scene, &out, &set, yade, timeout, keep, reuse)
            }
            other => Err(Error::Other(format!(
                "peer: engine {other:?} is not available here (known: yade)"
            ))),
        },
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
