//! The `rigidseg` command line: one module per subcommand, each an `Args` and a `run`.

/// `println!` that returns an error instead of panicking when standard output fails
/// ([`write_line`]); use it inside a function returning [`crate::Result`].
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::write_line(format_args!($($arg)*))?
    };
}

pub mod alembic;
pub mod demo;
pub mod eval;
pub mod farm;
pub mod inputs;
pub mod levels;
pub mod map;
pub mod motion;
pub mod preview;
pub mod reduce;
pub mod relabel;
pub mod segment;
pub mod thresholds;
pub mod usd;
pub mod view;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "rigidseg",
    version,
    about = "Split an animated mesh into near-rigid parts"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once per process; boxing would buy nothing
pub enum Command {
    /// Segment a mesh from its poses (OBJ files) or an animation cache.
    Segment(segment::Args),
    /// Build an articulated creature in code, segment it and check the parts.
    Demo(demo::Args),
    /// Accumulate one frame chunk of a cache into a farm partial.
    Map(map::Args),
    /// Check and merge farm partials, then segment: the same labels as one `segment`.
    Reduce(reduce::Args),
    /// Write a ready map/reduce job for a farm engine (openjd, slurm, opencue, deadline).
    Farm(farm::Args),
    /// New labels from OUTDIR's state: any segment count of the hierarchy, or new t1/t2.
    Relabel(relabel::Args),
    /// The segment counts the hierarchy offers, with the arc weight at each step (and, on a rigid run, how far apart its sides turn).
    Levels(levels::Args),
    /// Compare OUTDIR's segments with ground-truth labels (coverage, Rand index, Hamming, GCE/LCE).
    Eval(eval::Args),
    /// A PNG of OUTDIR's segments: the rest mesh flat-shaded from a few views, with a caption.
    Preview(preview::Args),
    /// One self-contained HTML page: the mesh in WebGL with a part-count slider.
    View(view::Args),
    /// The rigid motion of OUTDIR's segments over the frames: transforms, residuals, a UsdSkel layer.
    Motion(motion::Args),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> crate::Result<()> {
    match cli.command {
        Command::Segment(a) => segment::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Map(a) => map::run(a),
        Command::Reduce(a) => reduce::run(a),
        Command::Farm(a) => farm::run(a),
        Command::Relabel(a) => relabel::run(a),
        Command::Levels(a) => levels::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Preview(a) => preview::run(a),
        Command::View(a) => view::run(a),
        Command::Motion(a) => motion::run(a),
    }
}

/// Flags every command that reads frames shares.
#[derive(Debug, Clone, clap::Args)]
pub struct ProgressArgs {
    /// No progress output on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Writes one line to standard output. A reader that went away (`rigidseg eval ... | head`)
/// gives [`crate::Error::stdout_closed`], which ends the run quietly; any other failure (a full
/// disk under a redirect) is an error naming standard output.
pub(crate) fn write_line(line: std::fmt::Arguments) -> crate::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_fmt(line)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => crate::Error::stdout_closed(),
            _ => crate::Error::msg(format!("standard output: {}", crate::Error::reason(&e))),
        })
}
