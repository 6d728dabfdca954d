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
    if args.threads == Some(0) {
        return Err(Error::msg("--threads 0: need at least one thread"));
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
        println!(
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
