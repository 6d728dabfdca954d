use crate::error::{Error, Result};
use crate::view::preview::{caption, render, Layout};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A directory `rigidseg segment` wrote: the rest mesh comes from its state.rsg, the labels
    /// from face_labels.npy (or the hierarchy, with --segments).
    pub outdir: PathBuf,
    /// The PNG to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Views around the mesh's upright principal axis.
    #[arg(long, default_value_t = 3)]
    pub views: usize,
    /// Image size, WIDTHxHEIGHT pixels (the caption takes a strip at the bottom).
    #[arg(long, default_value = "1600x600")]
    pub size: String,
    /// The axis drawn upright: x, y or z (default: a USD run's stage upAxis, else the mesh's
    /// principal axis nearest +Y; give z for a Z-up export such as Blender's world coordinates,
    /// -x, -y or -z for a mesh upside down in its own).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<String>,
    /// Show the hierarchy's level with this many segments instead of face_labels.npy.
    #[arg(long)]
    pub segments: Option<usize>,
    /// OBJ to draw instead of the state's rest mesh (same faces in the same order).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// No summary line.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// The folder's name, for captions and titles.
pub fn display_name(outdir: &Path) -> String {
    outdir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| outdir.display().to_string())
}

/// Refuses an output whose folder does not exist, or that is a directory, a device or a FIFO,
/// before any work.
pub fn check_output(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::file(
            path,
            "the folder to write it in does not exist",
        ));
    }
    crate::io::output::check_output_file(path)
}

/// Refuses an output that is a file the picture is drawn from: OUTDIR's state, labels or report,
/// or one of `others` (--mesh, --animation).
pub fn check_not_an_input<'a>(
    path: &Path,
    outdir: &Path,
    others: impl IntoIterator<Item = &'a PathBuf>,
) -> Result<()> {
    let mut read: Vec<PathBuf> = crate::io::owned::SEGMENT_FILES
        .iter()
        .map(|f| outdir.join(f))
        .collect();
    read.extend(others.into_iter().cloned());
    crate::io::output::check_output_not_input(path, read.iter().map(PathBuf::as_path))
}

/// The preview PNG of a scene.
pub fn png(
    scene: &crate::view::Scene,
    name: &str,
    layout: &Layout,
    requested: Option<usize>,
) -> Vec<u8> {
    let colours = scene.colours();
    let text = caption(name, scene, requested);
    render(&scene.mesh, &scene.face_labels, &colours, layout, &text).png()
}

pub fn run(args: Args) -> Result<()> {
    let (w, h) = Layout::parse_size(&args.size)?;
    let layout = Layout::new(w, h, args.views)?.with_up(args.up.as_deref())?;
    check_output(&args.output)?;
    check_not_an_input(&args.output, &args.outdir, args.mesh.iter())?;
    let scene = crate::view::load_scene(&args.outdir, args.mesh.as_deref(), args.segments)?;
    let layout = Layout {
        up: layout.up.or_else(|| scene.up_axis()),
        ..layout
    };
    let bytes = png(&scene, &display_name(&args.outdir), &layout, args.segments);
    crate::io::output::write_atomic(&args.output, &bytes)?;
    if !args.quiet {
        outln!(
            "rigidseg: {} segments, {} views; wrote {}",
            scene.segments,
            layout.views,
            args.output.display()
        );
    }
    Ok(())
}
