use crate::error::{Error, Result};
use crate::hierarchy::relabel::{relabel, Request};
use crate::io::owned::{written_by_segment, Previous};
use crate::io::state::State;
use crate::pipeline::write_labels;
use crate::usd;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, clap::Args)]
#[command(group = clap::ArgGroup::new("how").required(true).multiple(true).args(["segments", "t1", "t2"]))]
pub struct Args {
    /// A directory `rigidseg segment` wrote (it holds state.rsg).
    pub outdir: PathBuf,
    /// The hierarchy level with exactly this many segments (see `rigidseg levels`).
    #[arg(long, conflicts_with_all = ["t1", "t2"])]
    pub segments: Option<usize>,
    /// Re-cut the tree at this t1 (radians) and re-run the merge.
    #[arg(long)]
    pub t1: Option<f64>,
    /// Re-run the merge of the t1 segments with this t2 (faces).
    #[arg(long)]
    pub t2: Option<f64>,
    /// Where to write the labels and report (default: OUTDIR, replaced atomically).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print report.json to stdout instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// No summary line.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Also write the new labels as a USD layer (.usda, .usdc or .usd) over the stage the
    /// segment run read; the stage and prim come from OUTDIR's report.json.
    #[arg(long, value_name = "LAYER")]
    pub usd_out: Option<PathBuf>,
    /// With --usd-out: also a UsdGeom.Subset per segment (family "rigidSegment", a partition).
    #[arg(long, requires = "usd_out")]
    pub subsets: bool,
    /// With --usd-out: the layer references the stage instead of sublayering it.
    #[arg(long, requires = "usd_out")]
    pub reference: bool,
    /// Python with usd-core for the layer (default: $RIGIDSEG_PYTHON, else python3).
    #[arg(long, value_name = "PY", requires = "usd_out")]
    pub python: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let start = Instant::now();
    // Locked before the state is read: a run replacing OUTDIR meanwhile would mix the sets.
    crate::io::output::claim_output(&args.outdir)?;
    if let Some(o) = &args.output {
        if !same_dir(&args.outdir, o) {
            crate::io::output::claim_output(o)?;
        }
    }
    let state = load_state(&args.outdir)?;
    let load_seconds = start.elapsed().as_secs_f64();
    // Where the layer goes and over which stage, checked before any label is computed.
    let layer_job = match &args.usd_out {
        Some(layer) => {
            let report: serde_json::Value = serde_json::from_str(&state.report).unwrap_or_default();
            let python = usd::python(args.python.as_deref());
            let job = usd::job_from_report(&report, &args.outdir, python)?;
            usd::check_layer_path(layer, Some(&job.stage))?;
            Some((job, layer))
        }
        None => None,
    };
    let request = match args.segments {
        Some(d) => Request::Segments(d),
        None => Request::Thresholds {
            t1: args.t1,
            t2: args.t2,
        },
    };
    let out = relabel(&state, request, &args.outdir, load_seconds)?;
    if let Some(note) = out.report["relabel"]["note"].as_str() {
        if !args.quiet {
            eprintln!("rigidseg: note: {note}");
        }
    }
    let newdir = args.output.clone().unwrap_or_else(|| args.outdir.clone());
    // A new directory gets the state too, so it can be relabelled in turn; the state itself
    // never changes (every relabel starts from the segment run).
    let in_place = same_dir(&args.outdir, &newdir);
    let state_copy = if in_place { None } else { Some(&state) };
    if let Some((job, layer)) = &layer_job {
        // The layer first, from a staged copy: if it fails, OUTDIR keeps its labels.
        let staging = usd::Staging::new()?;
        write_labels(
            staging.path(),
            &out.report,
            &out.face_labels,
            &out.vertex_labels,
            None,
        )?;
        let opts = usd::LayerOptions {
            subsets: args.subsets,
            reference: args.reference,
            quiet: args.quiet || args.json,
        };
        usd::write_layer(job, staging.path(), &newdir, layer, &opts)?;
    }
    let previous = (!in_place).then(|| Previous::scan(&newdir));
    write_labels(
        &newdir,
        &out.report,
        &out.face_labels,
        &out.vertex_labels,
        state_copy,
    )?;
    if let Some(previous) = previous {
        previous.remove_stale(&newdir, &written_by_segment())?;
    } else {
        for name in crate::io::owned::FROM_LABELS {
            match std::fs::remove_file(newdir.join(name)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Error::io(newdir.join(name), &e))
                }
                _ => {}
            }
        }
    }
    if args.json {
        let text =
            serde_json::to_string_pretty(&out.report).map_err(|e| Error::msg(e.to_string()))?;
        outln!("{text}");
    } else if !args.quiet {
        let detail = &out.report["relabel"];
        let how = detail["how"].as_str().unwrap_or_default();
        // A level written with fewer segments (a sliver without vertices) names its own count.
        let level = match detail["segments"].as_u64() {
            Some(d) if detail["note"].is_string() => format!("the level with {d}: "),
            _ => String::new(),
        };
        outln!(
            "rigidseg: {} segments ({level}{how}); wrote {}",
            out.report["segments"],
            newdir.display()
        );
    }
    Ok(())
}

/// The state of OUTDIR; an `--all-meshes` folder is pointed at its per-mesh folders.
fn load_state(outdir: &Path) -> Result<State> {
    if let Some(e) = crate::io::state::per_mesh_folders(outdir, "relabel one of them") {
        return Err(e);
    }
    State::load_dir(outdir)
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
