//! `rigidseg map`: accumulate one frame chunk of a cache into a farm partial.

use crate::error::{Error, Result};
use crate::farm::mapreduce;
use crate::pipeline;
use crate::progress::ProgressMode;
use crate::source::FrameSelection;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The animation cache, or pose OBJ files (numbered as frames 1..k).
    #[arg(required = true, value_name = "CACHE")]
    pub inputs: Vec<PathBuf>,
    /// Mesh giving the connectivity (the same for every chunk of the job; an Alembic archive
    /// carries its own).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Frames START-END of this chunk (inclusive, in the cache's numbering; default: all).
    #[arg(long, allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Clip --frames to this range: the whole job's frames, for engines whose last chunk runs past them.
    #[arg(long, value_name = "START-END", allow_hyphen_values = true)]
    pub within: Option<String>,
    /// The partial to write (written to a temporary name, then renamed).
    #[arg(short, long, value_name = "PART")]
    pub output: PathBuf,
    /// Do not weld coincident vertices (must match `reduce`).
    #[arg(long)]
    pub no_weld: bool,
    /// Accumulator threads (default: all cores). The partial does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub input: Box<super::inputs::InputArgs>,
    #[command(flatten)]
    pub progress: super::ProgressArgs,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(t) = args.threads {
        crate::pipeline::check_threads(t)?;
    }
    let range = args
        .frames
        .as_deref()
        .map(FrameSelection::parse_range)
        .transpose()?;
    let within = args
        .within
        .as_deref()
        .map(FrameSelection::parse_range)
        .transpose()?;
    check_partial_path(&args.output)?;
    crate::io::output::check_output_not_input(
        &args.output,
        args.inputs.iter().chain(&args.mesh).map(PathBuf::as_path),
    )?;
    let input = args.input.options()?;
    let mesh = crate::source::open::input_mesh(&args.inputs, &input, args.mesh.as_deref())?;
    let prepared = pipeline::prepare_with(&mesh, !args.no_weld);
    let threads = args.threads.unwrap_or_else(pipeline::default_threads);
    let progress = ProgressMode::detect(args.progress.quiet);
    let partial = mapreduce::map(
        &mesh,
        &prepared,
        &args.inputs,
        &input,
        range,
        within,
        threads,
        progress,
    )?;
    partial.write(&args.output)?;
    if !args.progress.quiet {
        outln!(
            "rigidseg map: frames {}-{} ({} frames) of {}: {} arcs; wrote {}",
            partial.first_frame(),
            partial.last_frame(),
            partial.frames.len(),
            partial.source_name,
            partial.arc_count,
            args.output.display()
        );
    }
    Ok(())
}

/// The partial's path must name a file in a directory we can write, before any frame is read.
fn check_partial_path(path: &std::path::Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::file(
            path,
            "is a directory; -o names the partial file",
        ));
    }
    crate::io::output::check_output_file(path)?;
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) && !path.exists() {
        return Err(Error::file(path, "is a symbolic link to a missing target"));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
    // access(2), not a probe file: a kill must not leave anything behind.
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes())
        .map_err(|_| Error::file(path, "the path holds a NUL byte"))?;
    // SAFETY: a NUL-terminated path; access only reads it.
    if unsafe { libc::access(c.as_ptr(), libc::W_OK) } != 0 {
        let e = std::io::Error::last_os_error();
        return Err(Error::file(
            path,
            format!("cannot write in {}: {}", dir.display(), Error::reason(&e)),
        ));
    }
    Ok(())
}
