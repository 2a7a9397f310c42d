//! The command-line arguments: one variant per subcommand, with its help text.

use crate::compare;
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
        /// Instruction set of the pair kernel: scalar, avx2 or avx512 (default: the fastest this CPU
        /// has). The output is bit-identical either way.
        #[arg(long)]
        isa: Option<crate::force::Isa>,
        /// Write into an existing directory that is not pilestress's own output of this kind:
        /// pilestress's files are written one by one and nothing else in it is touched.
        #[arg(long)]
        force: bool,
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
        /// Peers to time besides native (those not installed are skipped and said so; `none`
        /// for none).
        #[arg(long, value_delimiter = ',', default_value = "lammps,liggghts,yade")]
        engines: Vec<String>,
        /// Write into an existing directory that is not pilestress's own output of this kind:
        /// pilestress's files are written one by one and nothing else in it is touched.
        #[arg(long)]
        force: bool,
    },
    /// Every figure of the paper as SVG + CSV, and the claims table (claims.md, claims.csv).
    Figures {
        /// Figure families only (comma-separated): fig1, fnet, fphi, figt, fig2, fig3, fdis, fdis2,
        /// fdis3, consts.
        #[arg(long)]
        only: Option<String>,
        /// Small piles and 4-member ensembles (for tests); the full set is the default.
        #[arg(long)]
        quick: bool,
        /// md, static, or auto (static where the scene schema accepts it, else md).
        #[arg(long, default_value = "auto")]
        method: crate::figures::MethodChoice,
        /// Run the figure scenes in this engine (native, lammps, liggghts, yade) instead of
        /// the native solver; scenes the peer cannot run, or a peer that is not installed,
        /// are skipped and listed in skipped.csv.
        #[arg(long, default_value = "native")]
        engine: String,
        #[arg(long)]
        out: PathBuf,
        /// Write into an existing directory that is not pilestress's own output of this kind:
        /// pilestress's files are written one by one and nothing else in it is touched.
        #[arg(long)]
        force: bool,
    },
    /// Every reference scene on every available engine, compared pairwise, in one report.
    Validate {
        /// Engines to run (those not installed are skipped and said so; an unknown name is an
        /// error).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "native,lammps,liggghts,yade"
        )]
        engines: Vec<String>,
        /// Directory of the reference scenes.
        #[arg(long, default_value = "reference/scenes")]
        scenes: PathBuf,
        /// Directory of the pinned peer results (<dir>/<engine>/<scene>/).
        #[arg(long, default_value = "reference")]
        pinned: PathBuf,
        /// The small validation set (see report::validate::QUICK_SCENES).
        #[arg(long)]
        quick: bool,
        /// Report directory (report.md, report.html, validation.json).
        #[arg(long)]
        report: PathBuf,
        /// claims.csv of `pilestress figures`, to include in the report.
        #[arg(long)]
        claims: Option<PathBuf>,
        /// Write into an existing directory that is not pilestress's own output of this kind:
        /// pilestress's files are written one by one and nothing else in it is touched.
        #[arg(long)]
        force: bool,
        /// Kill a peer run (and a peer's version probe) after this many seconds.
        #[arg(long, default_value_t = 1800)]
        timeout: u64,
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
        /// Also write the comparison as JSON to this file (nothing is written without it).
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Coarse-grained density and stress fields of a result directory (any engine) on a grid:
    /// fields.csv, sigma_zz.svg (colour map, principal axes), v_row.svg (V(X) of the lowest
    /// mobile row).
    Fields {
        /// Result directory (native or peer).
        result: PathBuf,
        /// Output directory (replaced atomically).
        #[arg(long)]
        out: PathBuf,
        /// Kernel width W in d0: Lucy's cut-off radius, or the Gaussian's standard deviation.
        #[arg(long, default_value_t = 1.0)]
        width: f64,
        /// Grid spacing H in d0.
        #[arg(long, default_value_t = 0.25)]
        spacing: f64,
        /// Kernel: lucy (default, as MercuryCG) or gauss (cut off at 3 W, renormalised).
        #[arg(long, value_enum, default_value = "lucy")]
        kernel: crate::observe::fields::Kernel,
        /// Write into an existing directory that is not pilestress's own output of this kind:
        /// pilestress's files are written one by one and nothing else in it is touched.
        #[arg(long)]
        force: bool,
    },
    /// Write an engine's input deck for a scene (or for every scene of a folder).
    Export {
        /// Engine name (lammps, native, ...).
        engine: String,
        /// Scene file (TOML); omit with --all.
        scene: Option<PathBuf>,
        /// Export every `*.toml` scene of this folder into OUT/<scene name>/.
        #[arg(long, value_name = "DIR", conflicts_with = "scene")]
        all: Option<PathBuf>,
        /// Output folder of the deck.
        #[arg(long)]
        out: PathBuf,
        /// Override a scene key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Write into an existing directory that is not pilestress's own output of this kind:
        /// pilestress's files are written one by one and nothing else in it is touched.
        #[arg(long)]
        force: bool,
    },
    /// Run a scene in a peer engine and write its result in the common schema.
    Peer {
        /// Engine name (lammps, ...).
        engine: String,
        /// Scene file (TOML).
        scene: PathBuf,
        /// Result directory (replaced atomically; the peer's log is kept in it).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        peer: PeerArgs,
    },
    /// Run scenes in a peer engine and pin the results (the five standard files) as
    /// OUT/<scene name>/, for comparisons without the peer installed.
    Pin {
        /// Engine name (lammps, ...).
        engine: String,
        /// Scene files (TOML).
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// Folder of pinned results, e.g. reference/lammps.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        peer: PeerArgs,
    },
}

/// Options shared by the commands that run a peer.
#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The peer binary (default: the engine's environment variable, e.g. PILESTRESS_LMP, then PATH).
    #[arg(long = "bin", visible_aliases = ["lmp", "yade", "liggghts"], value_name = "PATH")]
    pub binary: Option<PathBuf>,
    /// Kill the peer after this many seconds.
    #[arg(long, default_value_t = 1800)]
    pub timeout: u64,
    /// Run under `mpirun --allow-run-as-root -np N`.
    #[arg(long, value_name = "N")]
    pub mpi: Option<usize>,
    /// Keep the peer's working folder (deck, log, dumps) here instead of a temporary one
    /// (`pin` with several scenes keeps DIR/<scene name>/).
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
}
