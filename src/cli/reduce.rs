//! `rigidseg reduce`: check and merge farm partials, then segment as `segment` would.

use crate::error::Result;
use crate::farm::mapreduce::{self, ReduceOptions};
use crate::pipeline;
use crate::source::FrameSelection;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Partials from `rigidseg map`, or directories holding them (their *.rsp files).
    #[arg(required = true, value_name = "PART")]
    pub partials: Vec<PathBuf>,
    /// Mesh giving the connectivity: the one every partial was mapped with (OBJ, or the
    /// Alembic archive itself).
    #[arg(long)]
    pub mesh: PathBuf,
    /// With an Alembic --mesh: the mesh object (default: the only animated mesh).
    #[arg(long, value_name = "PATH")]
    pub object: Option<String>,
    /// With an Alembic --mesh: every moving mesh together, as `map --together` read them.
    #[arg(long, conflicts_with = "object")]
    pub together: bool,
    /// Output directory for report.json, face_labels.npy, vertex_labels.npy and state.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The frames the job covers (START-END): frames of it no partial read are gaps.
    #[arg(long, allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Segment even if frames are missing (they are listed in the report).
    #[arg(long)]
    pub allow_gaps: bool,
    #[command(flatten)]
    pub thresholds: super::thresholds::ThresholdArgs,
    /// Print report.json to stdout instead of a summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub progress: super::ProgressArgs,
}

pub fn run(args: Args) -> Result<()> {
    let opts = ReduceOptions {
        segment: args.thresholds.options()?,
        expected: args
            .frames
            .as_deref()
            .map(FrameSelection::parse_range)
            .transpose()?,
        allow_gaps: args.allow_gaps,
    };
    crate::io::output::claim_output(&args.output)?;
    let input = crate::source::InputOptions {
        object: args.object.clone(),
        together: args.together,
        ..Default::default()
    };
    let mesh = crate::source::open::read_mesh_file(&args.mesh, &input)?;
    let mesh = mapreduce::wound_as_partials(mesh, &args.partials)?;
    pipeline::check_segments(&mesh, &opts.segment)?;
    let prepared = pipeline::prepare_with(&mesh, opts.segment.weld);
    let reduced = mapreduce::reduce(&mesh, &prepared, &args.partials, &opts)?;
    reduced.write(&args.output, &mesh)?;
    reduced.run.print_warnings();
    if args.json {
        let mut report = reduced.run.report();
        report["coverage"] = reduced.coverage_json();
        outln!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
        return Ok(());
    }
    for note in &reduced.notes[1..] {
        eprintln!("rigidseg: reduce: {note}");
    }
    if !args.progress.quiet {
        outln!(
            "rigidseg reduce: {}: {}; wrote {}",
            reduced.notes[0],
            reduced.run.how_segmented(),
            args.output.display()
        );
    }
    Ok(())
}
