use crate::error::{Error, Result};
use crate::pipeline::{self, SegmentOptions};
use crate::progress::ProgressMode;
use crate::source::{self, FrameSelection};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose OBJ files (same vertices in the same order), or one animation cache (PC2, MDD, EXR)
    /// or USD stage.
    #[arg(required_unless_present = "dump")]
    pub inputs: Vec<PathBuf>,
    /// Output directory for report.json, face_labels.npy, vertex_labels.npy and state.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Mesh giving the connectivity (default: the first pose; required for a cache).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    #[command(flatten)]
    pub thresholds: super::thresholds::ThresholdArgs,
    /// Accumulator threads (default: all cores). Labels do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Only frames START-END (inclusive, in the cache's own numbering).
    #[arg(long, allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Read every Nth selected frame.
    #[arg(long, default_value_t = 1)]
    pub step: usize,
    /// Print report.json to stdout instead of a summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub input: Box<super::inputs::InputArgs>,
    #[command(flatten)]
    pub progress: super::ProgressArgs,
    #[command(flatten)]
    pub usd: super::usd::UsdArgs,
}

impl Args {
    pub fn options(&self) -> Result<SegmentOptions> {
        if self.step == 0 {
            return Err(Error::msg("--step 0: the step must be at least 1"));
        }
        if let Some(t) = self.threads {
            pipeline::check_threads(t)?;
        }
        let range = self
            .frames
            .as_deref()
            .map(FrameSelection::parse_range)
            .transpose()?;
        Ok(SegmentOptions {
            threads: self.threads.unwrap_or_else(pipeline::default_threads),
            selection: FrameSelection {
                range,
                step: self.step,
            },
            progress: ProgressMode::detect(self.progress.quiet),
            ..self.thresholds.options()?
        })
    }
}

pub fn run(args: Args) -> Result<()> {
    let opts = args.options()?;
    crate::io::output::claim_output(&args.output)?;
    if args.usd.applies(&args.inputs) {
        let results = super::usd::run(
            &args.usd,
            &args.inputs,
            args.mesh.as_deref(),
            &args.output,
            &opts,
        )?;
        if args.json {
            let reports: Vec<_> = results.iter().map(|r| r.run.report()).collect();
            let value = if reports.len() == 1 {
                reports[0].clone()
            } else {
                serde_json::Value::Array(reports)
            };
            println!(
                "{}",
                serde_json::to_string_pretty(&value).unwrap_or_default()
            );
        } else if !args.progress.quiet {
            for r in &results {
                summarise(&r.run, &args.output.join(&r.subdir));
            }
        }
        return Ok(());
    }
    let mut input = args.input.options()?;
    let mesh_path = match &args.mesh {
        Some(m) => m.clone(),
        None => source::open::require_obj_for_mesh(&args.inputs, &input)?,
    };
    let mesh = crate::io::obj::read_mesh(&mesh_path)?;
    // RIGIDSEG_BENCH_NO_FACE_CHECK: only for measuring the check's cost (README, Reliability).
    let check_faces = std::env::var_os("RIGIDSEG_BENCH_NO_FACE_CHECK").is_none();
    input.faces = check_faces.then(|| {
        std::sync::Arc::new(crate::io::obj::Faces {
            face_starts: mesh.face_starts.clone(),
            face_vertices: mesh.face_vertices.clone(),
        })
    });
    let source = source::open_inputs_with(&args.inputs, &input, mesh.vertex_count())?;
    let run = pipeline::segment(&mesh, source, &opts)?;
    run.write(&args.output, &mesh)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&run.report()).unwrap_or_default()
        );
    } else if !args.progress.quiet {
        summarise(&run, &args.output);
    }
    Ok(())
}

fn summarise(run: &pipeline::SegmentRun, outdir: &std::path::Path) {
    let s = &run.segmentation;
    println!(
        "rigidseg: {} faces, {} frames: t1 = {:.4} rad cut {} segments, t2 = {:.1} faces merged to {}; wrote {}",
        s.face_count,
        run.stream.frames.len(),
        s.t1,
        s.d1,
        s.t2,
        s.d2,
        outdir.display()
    );
}
