use crate::error::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A directory `rigidseg segment` wrote (state.rsg gives the mesh and the hierarchy).
    pub outdir: PathBuf,
    /// The HTML file to write (self-contained: open it from disk).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Where the slider starts (default: the level the folder was written at by `segment
    /// --segments` or `relabel --segments`, else the automatic count, d2).
    #[arg(long)]
    pub segments: Option<usize>,
    /// OBJ to show instead of the state's rest mesh (same faces in the same order).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Poses to play: pose OBJ files or one animation cache (PC2, MDD, EXR), same vertices.
    #[arg(long, num_args = 1..)]
    pub animation: Vec<PathBuf>,
    /// On a rigid run, the levels within this many of the written count (and of --segments)
    /// show the labels `relabel --segments` writes (faces following fitted vertices; a fit per
    /// level, about as long as a relabel each); further away the hierarchy's cut. 0: cuts only.
    #[arg(long, default_value_t = 12)]
    pub fitted_levels: usize,
    /// The axis the page turns about, drawn upright: x, y or z, or -x, -y, -z (default: a USD
    /// run's stage upAxis, else the mesh's principal axis nearest +Y; as `preview --up`).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<String>,
    /// How many frames of --animation to embed, evenly spaced (at most 32).
    #[arg(long, default_value_t = 8)]
    pub play_frames: usize,
    #[command(flatten)]
    pub input: Box<super::inputs::InputArgs>,
    /// No summary line.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    super::preview::check_output(&args.output)?;
    super::preview::check_not_an_input(
        &args.output,
        &args.outdir,
        args.mesh.iter().chain(&args.animation),
    )?;
    let up = args
        .up
        .as_deref()
        .map(crate::view::preview::parse_up)
        .transpose()?;
    let mut scene = crate::view::load_scene(&args.outdir, args.mesh.as_deref(), None)?;
    scene.up = up;
    let name = super::preview::display_name(&args.outdir);
    let frames = if args.animation.is_empty() {
        Vec::new()
    } else {
        if let Some(stage) = args.animation.iter().find(|p| super::usd::is_stage(p)) {
            return Err(crate::Error::file(
                stage,
                "--animation does not read USD stages (it plays OBJ poses or one PC2, MDD, EXR or Alembic cache of the mesh); to see the parts move, write a labels layer over the stage (`rigidseg segment STAGE --prim PATH -o OUT --usd-out labels.usda`) and play it in usdview, or export the frames as an Alembic cache or OBJ poses and give those",
            ));
        }
        let input = args.input.options()?;
        let source =
            crate::source::open_inputs_with(&args.animation, &input, scene.mesh.vertex_count())?;
        crate::view::html::sample_frames(source, args.play_frames)?
    };
    let page = crate::view::html::page(
        &scene,
        &name,
        args.segments,
        &frames,
        args.fitted_levels,
        crate::progress::ProgressMode::detect(args.quiet),
    )?;
    crate::io::output::write_atomic(&args.output, page.html.as_bytes())?;
    if !args.quiet {
        let fitted = match page.fitted_levels {
            0 => String::new(),
            n => format!("; {n} levels as relabel writes them, the others as the hierarchy's cut"),
        };
        outln!(
            "rigidseg: viewer for {} faces ({:.1} MB{fitted}); wrote {}",
            scene.mesh.face_count(),
            page.html.len() as f64 / 1e6,
            args.output.display()
        );
    }
    Ok(())
}
