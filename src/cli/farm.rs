//! `rigidseg farm`: write a ready map/reduce job for a farm engine.

use crate::error::{Error, Result};
use crate::farm::{self, Engine, JobSpec};
use crate::source::FrameSelection;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The farm engine to write the job for.
    #[arg(value_enum)]
    pub engine: Engine,
    /// The animation cache (or pose OBJ files), as the farm nodes see it.
    #[arg(long, required = true, num_args = 1..)]
    pub cache: Vec<PathBuf>,
    /// Mesh giving the connectivity, as the farm nodes see it (for an Alembic cache: the
    /// archive itself).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Alembic: the mesh object the tasks read (default: the archive's only animated mesh).
    #[arg(long, value_name = "PATH")]
    pub object: Option<String>,
    /// Alembic: every moving mesh of the archive together (map and reduce get `--together`).
    #[arg(long, conflicts_with = "object")]
    pub together: bool,
    /// Whole frames START-END of the job.
    #[arg(long, allow_hyphen_values = true)]
    pub frames: String,
    /// Frames per map task.
    #[arg(long)]
    pub chunk: u64,
    /// Job directory: the job files, and where tasks write partials/, result/ and logs/.
    #[arg(long)]
    pub out: PathBuf,
    /// The rigidseg the farm nodes run (default: this executable).
    #[arg(long)]
    pub rigidseg: Option<PathBuf>,
    /// Job name (default: rigidseg-<mesh file stem>).
    #[arg(long)]
    pub name: Option<String>,
    /// Accumulator threads per map task (default: all cores of the node).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The method the reduce runs (the partials serve both).
    #[arg(long, value_enum, default_value = "rigid")]
    pub method: super::thresholds::MethodArg,
    /// Do not weld coincident vertices (every map and the reduce run `--no-weld`).
    #[arg(long)]
    pub no_weld: bool,
    /// The reduce writes the hierarchy's level with this many segments instead of the
    /// automatic count.
    #[arg(long, value_name = "N")]
    pub segments: Option<usize>,
    /// OpenCue show.
    #[arg(long, default_value = "testing")]
    pub show: String,
    /// OpenCue shot.
    #[arg(long, default_value = "default")]
    pub shot: String,
    /// OpenCue user (default: $USER).
    #[arg(long)]
    pub user: Option<String>,
}

pub fn run(args: Args) -> Result<()> {
    let (a, b) = FrameSelection::parse_range(&args.frames)?;
    if a.fract() != 0.0 || b.fract() != 0.0 {
        return Err(Error::msg(format!(
            "--frames {}: farm engines number frames by integers",
            args.frames
        )));
    }
    if args.segments == Some(0) {
        return Err(Error::msg("--segments 0: give a count of at least 1"));
    }
    if let Some(t) = args.threads {
        crate::pipeline::check_threads(t)?;
    }
    if let Some(stage) = args
        .cache
        .iter()
        .chain([&args.mesh])
        .find(|p| super::usd::is_stage(p))
    {
        return Err(Error::file(
            stage,
            format!(
                "a USD stage: farm tasks run map and reduce, which read OBJ poses and animation caches; {}",
                crate::source::open::USD_HINT
            ),
        ));
    }
    let rigidseg = match args.rigidseg {
        Some(p) => absolute(&p)?,
        None => std::env::current_exe()
            .map_err(|e| Error::msg(format!("cannot find this executable: {e}")))?,
    };
    let stem = args
        .mesh
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "job".into());
    let spec = JobSpec {
        name: args.name.unwrap_or_else(|| format!("rigidseg-{stem}")),
        rigidseg,
        cache: args
            .cache
            .iter()
            .map(|p| absolute(p))
            .collect::<Result<_>>()?,
        mesh: absolute(&args.mesh)?,
        object: args.object,
        together: args.together,
        frames: (a as i64, b as i64),
        chunk: args.chunk,
        jobdir: absolute(&args.out)?,
        threads: args.threads,
        paper: matches!(args.method, super::thresholds::MethodArg::Paper),
        no_weld: args.no_weld,
        segments: args.segments,
        show: args.show,
        shot: args.shot,
        user: args
            .user
            .or_else(|| std::env::var("USER").ok())
            .unwrap_or_else(|| "rigidseg".into()),
    };
    let written = farm::write_job(args.engine, &spec)?;
    for p in spec.cache.iter().chain([&spec.mesh]) {
        if !p.exists() {
            eprintln!(
                "rigidseg: farm: note: {} is not on this machine; the farm nodes must see it there",
                p.display()
            );
        }
    }
    outln!(
        "rigidseg farm: {} chunks of up to {} frames over {}; wrote {}",
        spec.chunks().len(),
        spec.chunk,
        spec.frame_range(),
        written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// An absolute path without touching the file system (the farm's files may live elsewhere).
fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, &e))
}
