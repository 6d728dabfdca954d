use crate::error::{Error, Result};
use crate::pipeline::{self, SegmentOptions};
use crate::progress::ProgressMode;
use crate::segmentation::T1Fit;
use crate::source::{self, FrameSelection};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose OBJ files (same vertices in the same order), or one animation cache or USD stage.
    #[arg(required_unless_present = "dump")]
    pub inputs: Vec<PathBuf>,
    /// Output directory for report.json, face_labels.npy, vertex_labels.npy and state.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Mesh giving the connectivity (default: the first pose).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Override t1 (radians): tree arcs heavier than this are cut.
    #[arg(long, allow_negative_numbers = true)]
    pub t1: Option<f64>,
    /// Override t2 (faces): segments smaller than this are merged.
    #[arg(long, allow_negative_numbers = true)]
    pub t2: Option<f64>,
    /// Arc weights the exponential fit for t1 sees.
    #[arg(long, value_enum, default_value = "tree")]
    pub t1_fit: T1FitArg,
    /// Weights below this (radians) count as zero: float noise on rigid parts.
    #[arg(long, default_value_t = pipeline::DEFAULT_NOISE_FLOOR)]
    pub noise_floor: f32,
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
    pub progress: super::ProgressArgs,
    #[command(flatten)]
    pub usd: super::usd::UsdArgs,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum T1FitArg {
    Tree,
    Dual,
}

impl Args {
    pub fn options(&self) -> Result<SegmentOptions> {
        if self.step == 0 {
            return Err(Error::msg("--step 0: the step must be at least 1"));
        }
        if self.threads == Some(0) {
            return Err(Error::msg("--threads 0: need at least one thread"));
        }
        for (flag, v) in [("--t1", self.t1), ("--t2", self.t2)] {
            if v.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
                return Err(Error::msg(format!(
                    "{flag} {}: must be a finite number ≥ 0",
                    v.unwrap_or_default()
                )));
            }
        }
        if !(self.noise_floor.is_finite() && self.noise_floor >= 0.0) {
            return Err(Error::msg("--noise-floor must be a finite number ≥ 0"));
        }
        let range = self
            .frames
            .as_deref()
            .map(FrameSelection::parse_range)
            .transpose()?;
        Ok(SegmentOptions {
            t1: self.t1,
            t2: self.t2,
            t1_fit: match self.t1_fit {
                T1FitArg::Tree => T1Fit::Tree,
                T1FitArg::Dual => T1Fit::Dual,
            },
            noise_floor: self.noise_floor,
            threads: self.threads.unwrap_or_else(pipeline::default_threads),
            selection: FrameSelection {
                range,
                step: self.step,
            },
            progress: ProgressMode::detect(self.progress.quiet),
        })
    }
}

pub fn run(args: Args) -> Result<()> {
    let opts = args.options()?;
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
    let mesh_path = args.mesh.clone().unwrap_or_else(|| args.inputs[0].clone());
    let mesh = crate::obj::read_mesh(&mesh_path)?;
    let source = source::open_inputs(&args.inputs, mesh.vertex_count())?;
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
