//! The command-line arguments: one variant per subcommand, with its help text.

use crate::compare;
use crate::engines;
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
    Run(RunArgs),
    /// Speed against accuracy, stability limits, peers and scaling: CSV + SVG into DIR.
    Bench(BenchArgs),
    /// Every figure of the paper as SVG + CSV, and the claims table (claims.md, claims.csv).
    Figures(FiguresArgs),
    /// Every reference scene on every available engine, compared pairwise, in one report.
    Validate(ValidateArgs),
    /// Compare two result directories of the same scene (exit 0 agree, 2 disagree, 1 error).
    Compare(CompareArgs),
    /// Coarse-grained density and stress fields of a result directory (any engine) on a grid:
    /// fields.csv, sigma_zz.svg (colour map, principal axes), v_row.svg (V(X) of the lowest
    /// mobile row).
    Fields(FieldsArgs),
    /// Write an engine's input deck for a scene (or for every scene of a folder).
    Export(ExportArgs),
    /// Run a scene in a peer engine and write its result in the common schema.
    Peer(PeerRunArgs),
    /// Run scenes in a peer engine and pin the results (the five standard files) as
    /// OUT/<scene name>/, for comparisons without the peer installed.
    Pin(PinArgs),
}

/// Arguments of `pilestress run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// Result directory (replaced atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a scene key, e.g. --set protocol.g=0.01 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Run even if dt exceeds the integrator's stability limit.
    #[arg(long)]
    pub allow_unstable: bool,
    /// Instruction set of the pair kernel: scalar, avx2 or avx512 (default: the fastest this CPU
    /// has). The output is bit-identical either way.
    #[arg(long)]
    pub isa: Option<crate::force::Isa>,
    /// Threads of one MD run (default: all cores; at most 2 are used). The velocity-Verlet
    /// step of a frictionless pile of 1024 listed pairs or more (about 350 particles) is
    /// split between them; smaller piles, friction and the gear5 and leapfrog integrators run
    /// on one. The two threads step in lock-step, which pays only while each has a core: a
    /// run asked for two times both ways as it goes and runs the faster one, and does not
    /// try two while other jobs use the other core. With `protocol.method = "static"` the
    /// FIRE relaxations' force evaluations of 16384 pairs or more are split the same way
    /// (not while other jobs used the other core since the last one). The output is
    /// bit-identical for any count.
    #[arg(long, default_value_t = all_cores(), value_parser = clap::value_parser!(u64).range(1..=256))]
    pub threads: u64,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `pilestress bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Small sweeps for a quick look (and the tests).
    #[arg(long)]
    pub quick: bool,
    #[arg(long)]
    pub out: PathBuf,
    /// Directory of the reference scenes.
    #[arg(long, default_value = "reference/scenes")]
    pub scenes: PathBuf,
    /// Peers to time besides native (those not installed are skipped and said so; `none`
    /// for none). The default is every peer pilestress knows.
    #[arg(long, value_delimiter = ',', default_value = engines::name_list(false))]
    pub engines: Vec<String>,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `pilestress figures`.
#[derive(clap::Args, Debug)]
pub struct FiguresArgs {
    /// Figure families only (comma-separated): fig1, fnet, fphi, figt, fig2, fig3, fdis, fdis2,
    /// fdis3, consts.
    #[arg(long)]
    pub only: Option<String>,
    /// Small piles and 4-member ensembles (for tests); the full set is the default.
    #[arg(long)]
    pub quick: bool,
    /// md, static, or auto (static where the scene schema accepts it, else md).
    #[arg(long, default_value = "auto")]
    pub method: crate::figures::MethodChoice,
    /// The engine that runs the figure scenes (its help lists the registry's engines).
    #[arg(long, default_value = engines::NATIVE, help = engine_help(
        "Run the figure scenes in this engine instead of the native solver; scenes the peer cannot run, or a peer that is not installed, are skipped and listed in skipped.csv",
    ))]
    pub engine: String,
    #[arg(long)]
    pub out: PathBuf,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `pilestress validate`.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Engines to run (those not installed are skipped and said so; an unknown name is an
    /// error). The default is every engine pilestress knows.
    #[arg(long, value_delimiter = ',', default_value = engines::name_list(true))]
    pub engines: Vec<String>,
    /// Directory of the reference scenes.
    #[arg(long, default_value = "reference/scenes")]
    pub scenes: PathBuf,
    /// Directory of the pinned peer results (<dir>/<engine>/<scene>/).
    #[arg(long, default_value = "reference")]
    pub pinned: PathBuf,
    /// The small validation set (see report::validate::QUICK_SCENES).
    #[arg(long)]
    pub quick: bool,
    /// Report directory (report.md, report.html, validation.json).
    #[arg(long)]
    pub report: PathBuf,
    /// claims.csv of `pilestress figures`, to include in the report.
    #[arg(long)]
    pub claims: Option<PathBuf>,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
    /// Kill a peer run (and a peer's version probe) after this many seconds.
    #[arg(long, default_value_t = 1800)]
    pub timeout: u64,
    /// Engine runs at a time (native and peers; default: the cores available). The report
    /// is the same for any count.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: Option<u64>,
}

/// Arguments of `pilestress compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Result directory A.
    pub a: PathBuf,
    /// Result directory B.
    pub b: PathBuf,
    /// Tolerance set: identical-protocol, cross-integrator, invariants-only or fixed-step (two runs stopped at one step)
    /// (default: the scene's [compare] tolerance, else by integrators).
    #[arg(long)]
    pub tolerance: Option<String>,
    /// Check the well-posedness of this scene (rerun natively with a jitter, unless it
    /// declares [compare] well_posed).
    #[arg(long, value_name = "SCENE.toml")]
    pub sensitivity: Option<PathBuf>,
    /// Rerun the well-posedness check even if the scene declares the answer.
    #[arg(long)]
    pub remeasure: bool,
    /// Jitter amplitude of the well-posedness rerun (m).
    #[arg(long, default_value_t = compare::sensitivity::DEFAULT_JITTER)]
    pub jitter: f64,
    /// Seed of a jittered rerun (repeatable; default 1, 2, 3).
    #[arg(long = "seed")]
    pub seed: Vec<u64>,
    /// Also write the comparison as JSON to this file (nothing is written without it).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Arguments of `pilestress fields`.
#[derive(clap::Args, Debug)]
pub struct FieldsArgs {
    /// Result directory (native or peer).
    pub result: PathBuf,
    /// Output directory (replaced atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Kernel width W in d0: Lucy's cut-off radius, or the Gaussian's standard deviation.
    #[arg(long, default_value_t = 1.0)]
    pub width: f64,
    /// Grid spacing H in d0.
    #[arg(long, default_value_t = 0.25)]
    pub spacing: f64,
    /// Kernel: lucy (default, as MercuryCG) or gauss (cut off at 3 W, renormalised).
    #[arg(long, value_enum, default_value = "lucy")]
    pub kernel: crate::observe::fields::Kernel,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `pilestress export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Engine name (one of the registry's).
    #[arg(help = engine_help("Engine name"))]
    pub engine: String,
    /// Scene file (TOML); omit with --all.
    pub scene: Option<PathBuf>,
    /// Export every `*.toml` scene of this folder into OUT/<scene name>/.
    #[arg(long, value_name = "DIR", conflicts_with = "scene")]
    pub all: Option<PathBuf>,
    /// Output folder of the deck.
    #[arg(long)]
    pub out: PathBuf,
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write into an existing directory that is not pilestress's own output of this kind:
    /// pilestress's files are written one by one and nothing else in it is touched.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `pilestress peer`.
#[derive(clap::Args, Debug)]
pub struct PeerRunArgs {
    /// Engine name (one of the registry's peers).
    #[arg(help = peer_help("Engine name"))]
    pub engine: String,
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// Result directory (replaced atomically; the peer's log is kept in it).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub peer: PeerArgs,
}

/// Arguments of `pilestress pin`.
#[derive(clap::Args, Debug)]
pub struct PinArgs {
    /// Engine name (one of the registry's peers).
    #[arg(help = peer_help("Engine name"))]
    pub engine: String,
    /// Scene files (TOML).
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
    /// Folder of pinned results, e.g. reference/lammps.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub peer: PeerArgs,
}

/// Options shared by the commands that run a peer.
#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The peer binary (default: the engine's environment variable, then PATH); the
    /// aliases and variables are the registry's (`Engine::binary`).
    #[arg(long = "bin", visible_aliases = engines::bin_flags(), value_name = "PATH", help = engines::bin_help())]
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

/// A help text followed by the engines the registry knows (`what (native, lammps, ...)`).
fn engine_help(what: &str) -> String {
    format!("{what} ({})", engines::names().join(", "))
}

/// A help text followed by the peers the registry knows (`what (lammps, liggghts, ...)`).
fn peer_help(what: &str) -> String {
    format!("{what} ({})", engines::name_list(false).replace(',', ", "))
}

/// The cores this process may run on (1 if unknown): the default of `--threads`.
fn all_cores() -> u64 {
    crate::jobs::default_workers() as u64
}
