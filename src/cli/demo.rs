use crate::error::Result;
use crate::io::output::npy_i32;
use crate::pipeline::{self, SegmentOptions};
use crate::progress::ProgressMode;
use crate::synth::{part_agreement, Articulated, SynthSource};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory (labels, report, the demo mesh and its true parts).
    #[arg(short, long, default_value = "rigidseg-demo")]
    pub output: PathBuf,
    /// Frames of animation to generate.
    #[arg(long, default_value_t = 24)]
    pub frames: usize,
    #[command(flatten)]
    pub progress: super::ProgressArgs,
}

/// Demo frames at most: the creature's motion repeats long before, and the report lists frames.
pub const MAX_FRAMES: usize = 100_000;

pub fn run(args: Args) -> Result<()> {
    if args.frames < 2 || args.frames > MAX_FRAMES {
        return Err(crate::Error::msg(format!(
            "--frames {}: the demo needs 2 to {MAX_FRAMES} frames (parts only show by moving)",
            args.frames
        )));
    }
    crate::io::output::claim_output(&args.output)?;
    let anim = Arc::new(Articulated::creature());
    let opts = SegmentOptions {
        progress: ProgressMode::detect(args.progress.quiet),
        ..Default::default()
    };
    let source = Box::new(SynthSource::new(anim.clone(), args.frames));
    let run = pipeline::segment(&anim.mesh, source, &opts)?;
    let (worst, one_to_one) = part_agreement(&anim, &run.segmentation.face_labels);
    if !one_to_one {
        return Err(crate::Error::msg(format!(
            "demo segmentation did not recover the rigid parts ({:.1}% of a part in one segment at worst); nothing written",
            100.0 * worst
        )));
    }
    let mut extra = crate::io::output::AtomicFiles::new(&args.output)?;
    run.add_outputs(&mut extra, "", &anim.mesh, &run.report())?;
    extra.add(
        "demo_mesh.obj",
        anim.obj_text(&anim.mesh.positions).as_bytes(),
    )?;
    extra.add(
        "truth_face_parts.npy",
        &npy_i32(anim.face_part.iter().map(|&p| p as i32)),
    )?;
    extra.add(
        "truth_vertex_parts.npy",
        &npy_i32(anim.vertex_part.iter().map(|&p| p as i32)),
    )?;
    extra.commit()?;
    let s = &run.segmentation;
    outln!(
        "rigidseg demo: a creature of {} rigid parts, {} faces, {} frames",
        anim.part_count(),
        s.face_count,
        run.stream.frames.len()
    );
    outln!("  {}", run.how_segmented());
    outln!(
        "  one segment per rigid part: every part's faces (outside joints) at least {:.1}% in one segment",
        100.0 * worst
    );
    outln!(
        "  wrote {} (report.json, face_labels.npy, vertex_labels.npy, demo_mesh.obj)",
        args.output.display()
    );
    Ok(())
}
