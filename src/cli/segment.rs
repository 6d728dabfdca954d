use crate::error::{Error, Result};
use crate::pipeline::{self, SegmentOptions};
use crate::progress::ProgressMode;
use crate::source::{self, FrameSelection};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose OBJ files (same vertices in the same order), or one animation cache (PC2, MDD, EXR,
    /// Alembic) or USD stage.
    #[arg(required_unless_present = "dump")]
    pub inputs: Vec<PathBuf>,
    /// Output directory for report.json, face_labels.npy, vertex_labels.npy and state.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Mesh giving the connectivity and the rest pose the frames are fitted from, e.g. the bind
    /// pose (default: the first pose; required for a cache; for an Alembic archive, the same
    /// faces, and only the rest pose is taken).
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
    /// Also write preview.png (3 views, 1600x600; see `rigidseg preview`) with the labels; for a
    /// USD stage or Alembic archive, one in each mesh's folder, upright along the stage's up axis.
    #[arg(long)]
    pub preview: bool,
    /// Segment a single pose (refused by default: one pose cannot show motion).
    #[arg(long)]
    pub allow_one_pose: bool,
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
            allow_one_pose: self.allow_one_pose,
            ..self.thresholds.options()?
        })
    }
}

pub fn run(args: Args) -> Result<()> {
    let opts = args.options()?;
    if args.usd.all_meshes && opts.segments.is_some() {
        return Err(Error::msg(
            "--segments with --all-meshes: every mesh has its own parts; give one mesh with --prim PATH, or relabel each mesh's folder afterwards (`rigidseg relabel OUTDIR/<mesh path> --segments N`)",
        ));
    }
    let input = args.input.options()?;
    if input.together && (args.usd.prim.is_some() || args.usd.all_meshes) {
        return Err(Error::msg(
            "--together reads every moving mesh as one: drop --prim/--all-meshes (or drop --together to read one mesh, or each on its own)",
        ));
    }
    crate::io::output::claim_output(&args.output)?;
    let usd_args = super::usd::UsdArgs {
        together: input.together,
        ..args.usd.clone()
    };
    let alembic = super::alembic::applies(&args.inputs, &input)?;
    if alembic || usd_args.applies(&args.inputs) {
        let usd_run = if alembic {
            let run = super::alembic::run(
                &args.inputs[0],
                &usd_args,
                &input,
                args.mesh.as_deref(),
                &opts,
            )?;
            crate::usd::write_results(&args.output, &run, args.preview)?;
            for s in &run.skipped {
                eprintln!("rigidseg: skipped {}: {}", s.prim, s.why);
            }
            run
        } else {
            super::usd::run(
                &usd_args,
                &args.inputs,
                args.mesh.as_deref(),
                &args.output,
                &opts,
                args.preview,
            )?
        };
        let results = &usd_run.results;
        for r in results {
            r.run.print_warnings();
        }
        if args.json {
            let reports: Vec<_> = results.iter().map(|r| r.report()).collect();
            let value = if reports.len() == 1 {
                reports[0].clone()
            } else {
                serde_json::Value::Array(reports)
            };
            outln!(
                "{}",
                serde_json::to_string_pretty(&value).unwrap_or_default()
            );
        } else if !args.progress.quiet {
            for r in results {
                summarise(&r.run, &args.output.join(&r.subdir))?;
            }
        }
        return Ok(());
    }
    // The mesh first: a --segments count it cannot have is refused before OBJ poses are read.
    let mesh = source::open::input_mesh(&args.inputs, &input, args.mesh.as_deref())?;
    pipeline::check_segments(&mesh, &opts)?;
    let faces = source::open::with_faces(&input, &mesh);
    let source = source::open::open_inputs_with(&args.inputs, &faces, mesh.vertex_count())?;
    let run = pipeline::segment(&mesh, source, &opts)?;
    let previous = crate::io::owned::Previous::scan(&args.output);
    let png;
    let extra: &[(&str, &[u8])] = if args.preview {
        // Captioned as `preview` captions a folder's labels.
        png = crate::view::preview::run_preview(&mesh, &run, None);
        &[("preview.png", &png)]
    } else {
        &[]
    };
    run.write_with(&args.output, &mesh, &run.report(), extra)?;
    let mut written = crate::io::owned::written_by_segment();
    written.extend(extra.iter().map(|(name, _)| std::path::PathBuf::from(name)));
    previous.remove_stale(&args.output, &written)?;
    run.print_warnings();
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&run.report()).unwrap_or_default()
        );
    } else if !args.progress.quiet {
        summarise(&run, &args.output)?;
    }
    Ok(())
}

fn summarise(run: &pipeline::SegmentRun, outdir: &std::path::Path) -> crate::Result<()> {
    let s = &run.segmentation;
    let how = run.how_segmented();
    outln!(
        "rigidseg: {} faces, {} frames: {how}; wrote {}",
        s.face_count,
        run.stream.frames.len(),
        outdir.display()
    );
    Ok(())
}
