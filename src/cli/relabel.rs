use crate::error::{Error, Result};
use crate::hierarchy::relabel::{relabel, Request};
use crate::io::state::State;
use crate::pipeline::write_labels;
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
    let state = State::load_dir(&args.outdir)?;
    let load_seconds = start.elapsed().as_secs_f64();
    let request = match args.segments {
        Some(d) => Request::Segments(d),
        None => Request::Thresholds {
            t1: args.t1,
            t2: args.t2,
        },
    };
    let out = relabel(&state, request, &args.outdir, load_seconds)?;
    let newdir = args.output.clone().unwrap_or_else(|| args.outdir.clone());
    // A new directory gets the state too, so it can be relabelled in turn; the state itself
    // never changes (every relabel starts from the segment run).
    let state_copy = if same_dir(&args.outdir, &newdir) {
        None
    } else {
        Some(&state)
    };
    write_labels(
        &newdir,
        &out.report,
        &out.face_labels,
        &out.vertex_labels,
        state_copy,
    )?;
    if args.json {
        let text =
            serde_json::to_string_pretty(&out.report).map_err(|e| Error::msg(e.to_string()))?;
        println!("{text}");
    } else if !args.quiet {
        let how = out.report["relabel"]["how"].as_str().unwrap_or_default();
        println!(
            "rigidseg: {} segments ({how}); wrote {}",
            out.report["segments"],
            newdir.display()
        );
    }
    Ok(())
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
