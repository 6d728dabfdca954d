//! `rigidseg reduce`: check and merge farm partials, then segment as `segment` would.

use super::segment::T1FitArg;
use crate::error::{Error, Result};
use crate::farm::mapreduce::{self, ReduceOptions};
use crate::pipeline::{self, SegmentOptions};
use crate::segmentation::T1Fit;
use crate::source::FrameSelection;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Partials from `rigidseg map`, or directories holding them (their *.rsp files).
    #[arg(required = true, value_name = "PART")]
    pub partials: Vec<PathBuf>,
    /// Mesh giving the connectivity: the one every partial was mapped with.
    #[arg(long)]
    pub mesh: PathBuf,
    /// Output directory for report.json, face_labels.npy, vertex_labels.npy and state.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The frames the job covers (START-END): frames of it no partial read are gaps.
    #[arg(long, allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Segment even if frames are missing (they are listed in the report).
    #[arg(long)]
    pub allow_gaps: bool,
    /// Override t1 (radians): tree arcs heavier than this are cut.
    #[arg(long)]
    pub t1: Option<f64>,
    /// Override t2 (faces): segments smaller than this are merged.
    #[arg(long)]
    pub t2: Option<f64>,
    /// Arc weights the exponential fit for t1 sees.
    #[arg(long, value_enum, default_value = "tree")]
    pub t1_fit: T1FitArg,
    /// Weights below this (radians) count as zero: float noise on rigid parts.
    #[arg(long, default_value_t = pipeline::DEFAULT_NOISE_FLOOR)]
    pub noise_floor: f32,
    /// Print report.json to stdout instead of a summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub progress: super::ProgressArgs,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.noise_floor.is_finite() && args.noise_floor >= 0.0) {
        return Err(Error::msg("--noise-floor must be a finite number ≥ 0"));
    }
    let opts = ReduceOptions {
        segment: SegmentOptions {
            t1: args.t1,
            t2: args.t2,
            t1_fit: match args.t1_fit {
                T1FitArg::Tree => T1Fit::Tree,
                T1FitArg::Dual => T1Fit::Dual,
            },
            noise_floor: args.noise_floor,
            ..Default::default()
        },
        expected: args
            .frames
            .as_deref()
            .map(FrameSelection::parse_range)
            .transpose()?,
        allow_gaps: args.allow_gaps,
    };
    let mesh = crate::obj::read_mesh(&args.mesh)?;
    let prepared = pipeline::prepare(&mesh);
    let reduced = mapreduce::reduce(&mesh, &prepared, &args.partials, &opts)?;
    reduced.write(&args.output, &mesh)?;
    if args.json {
        let mut report = reduced.run.report();
        report["coverage"] = reduced.coverage_json();
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
        return Ok(());
    }
    for note in &reduced.notes[1..] {
        eprintln!("rigidseg: reduce: {note}");
    }
    if !args.progress.quiet {
        let s = &reduced.run.segmentation;
        println!(
            "rigidseg reduce: {}: t1 = {:.4} rad cut {} segments, t2 = {:.1} faces merged to {}; wrote {}",
            reduced.notes[0],
            s.t1,
            s.d1,
            s.t2,
            s.d2,
            args.output.display()
        );
    }
    Ok(())
}
