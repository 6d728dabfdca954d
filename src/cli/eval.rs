use crate::error::{Error, Result};
use crate::eval::{evaluate, Domain, EvalRequest};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A directory `rigidseg segment` (or `relabel`) wrote.
    pub outdir: PathBuf,
    /// Ground truth: one integer per face or vertex (text, one per line, or .npy); −1 = unlabelled.
    #[arg(long)]
    pub truth: PathBuf,
    /// Whether the truth labels faces or vertices (default: from its length).
    #[arg(long, value_enum)]
    pub on: Option<OnArg>,
    /// Evaluate the hierarchy level with as many segments as the truth has, not OUTDIR's labels.
    #[arg(long)]
    pub segments_from_truth: bool,
    /// Score these labels instead of OUTDIR's (one per face or vertex as the truth, text or .npy;
    /// e.g. a peer's output); OUTDIR then only gives the mesh.
    #[arg(long, conflicts_with = "segments_from_truth")]
    pub predicted: Option<PathBuf>,
    /// Print the metrics as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum OnArg {
    Vertex,
    Face,
}

pub fn run(args: Args) -> Result<()> {
    let on = args.on.map(|o| match o {
        OnArg::Vertex => Domain::Vertex,
        OnArg::Face => Domain::Face,
    });
    let req = EvalRequest {
        outdir: &args.outdir,
        truth_path: &args.truth,
        on,
        segments_from_truth: args.segments_from_truth,
        predicted: args.predicted.as_deref(),
    };
    let result = evaluate(&req)?;
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&result.to_json())
                .map_err(|e| Error::msg(e.to_string()))?
        );
    } else {
        outln!("{}", result.summary());
    }
    Ok(())
}
