//! The USD flags of `rigidseg segment`: a stage (through usd_dump.py) or a dump stream in, and
//! optionally a labels layer out (through usd_write_labels.py).

use crate::error::{Error, Result};
use crate::pipeline::SegmentOptions;
use crate::usd::{self, LayerOptions, StageJob};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

#[derive(Debug, Clone, clap::Args)]
pub struct UsdArgs {
    /// Read a dump stream written by scripts/usd_dump.py from FILE, or from stdin with "-".
    #[arg(long, value_name = "FILE|-")]
    pub dump: Option<PathBuf>,
    /// The mesh to segment: a USD stage's Mesh prim or an Alembic object (e.g. /World/Char/Body).
    #[arg(long, value_name = "PATH")]
    pub prim: Option<String>,
    /// USD stage or Alembic archive: every mesh with animated points, each into OUTDIR/<path>/.
    #[arg(long, conflicts_with = "prim")]
    pub all_meshes: bool,
    /// `--together` (an input flag, shared with map, reduce and farm): set by `segment`.
    #[arg(skip)]
    pub together: bool,
    /// Write a layer over the stage holding the labels as primvars (.usda or .usdc).
    #[arg(long, value_name = "LAYER")]
    pub usd_out: Option<PathBuf>,
    /// With --usd-out: also a UsdGeom.Subset per segment (family "rigidSegment", a partition).
    #[arg(long, requires = "usd_out")]
    pub subsets: bool,
    /// With --usd-out: the layer references the stage instead of sublayering it.
    #[arg(long, requires = "usd_out")]
    pub reference: bool,
    /// Python with usd-core for the helper scripts (default: $RIGIDSEG_PYTHON, else python3).
    #[arg(long, value_name = "PY")]
    pub python: Option<PathBuf>,
}

/// File name endings usd-core opens as stages.
const STAGE_EXTENSIONS: [&str; 4] = ["usd", "usda", "usdc", "usdz"];

pub fn is_stage(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| STAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

impl UsdArgs {
    /// Whether these flags (or the inputs) make this a USD run.
    pub fn applies(&self, inputs: &[PathBuf]) -> bool {
        self.dump.is_some()
            || self.prim.is_some()
            || self.all_meshes
            || self.usd_out.is_some()
            || inputs.iter().any(|p| is_stage(p))
    }
}

/// Runs `rigidseg segment` for a stage or a dump stream. Everything that can be checked
/// before the frames are read is (the layer's path, and through usd_dump.py the layer against
/// the stage); the labels layer is written from a staged copy of the labels before OUTDIR, so
/// a failure at any step leaves OUTDIR and the layer path as they were.
pub fn run(
    usd_args: &UsdArgs,
    inputs: &[PathBuf],
    mesh: Option<&Path>,
    outdir: &Path,
    opts: &SegmentOptions,
    preview: bool,
) -> Result<usd::UsdRun> {
    if mesh.is_some() {
        return Err(Error::msg(
            "--mesh: USD input carries its own topology; drop --mesh",
        ));
    }
    if let Some(dump) = &usd_args.dump {
        if !inputs.is_empty() {
            return Err(Error::msg(
                "--dump reads the whole input; give no other input files",
            ));
        }
        if usd_args.usd_out.is_some() {
            return Err(Error::msg(
                "--usd-out needs the stage itself: give STAGE --prim PATH instead of --dump, or run scripts/usd_write_labels.py",
            ));
        }
        if usd_args.prim.is_some() || usd_args.all_meshes || usd_args.together {
            return Err(Error::msg(
                "--prim/--all-meshes/--together choose meshes in a stage; a dump already holds its meshes",
            ));
        }
        let stream = Arc::new(Mutex::new(usd::open_dump(dump)?));
        let run = usd::UsdRun {
            results: usd::segment_stream(stream, opts, None)?,
            skipped: Vec::new(),
        };
        usd::write_results(outdir, &run, preview)?;
        return Ok(run);
    }
    let job = stage_job(
        usd_args,
        inputs,
        opts.progress == crate::progress::ProgressMode::Quiet,
    )?;
    let layer_opts = LayerOptions {
        subsets: usd_args.subsets,
        reference: usd_args.reference,
        quiet: opts.progress == crate::progress::ProgressMode::Quiet,
    };
    let layer = usd_args.usd_out.as_deref();
    if let Some(layer) = layer {
        usd::check_layer_path(layer, Some(&job.stage))?;
    }
    let run = usd::segment_stage(&job, opts, layer.map(|l| (l, &layer_opts)))?;
    if let Some(layer) = layer {
        usd::write_layer_staged(&job, &run, outdir, layer, &layer_opts)?;
    }
    usd::write_results(outdir, &run, preview)?;
    Ok(run)
}

fn stage_job(usd_args: &UsdArgs, inputs: &[PathBuf], quiet: bool) -> Result<StageJob> {
    let stage = match inputs {
        [one] => one.clone(),
        [] => return Err(Error::msg("give a USD stage (or --dump FILE|-)")),
        _ => {
            return Err(Error::msg(
                "a USD run reads one stage; give exactly one input",
            ))
        }
    };
    if !is_stage(&stage) {
        return Err(Error::file(
            &stage,
            "not a USD stage (expected .usd, .usda, .usdc or .usdz)",
        ));
    }
    // The helper opens the stage: a FIFO there would hang it, so only a regular file goes on.
    crate::io::check_regular(&stage)?;
    let python = usd::python(usd_args.python.as_deref());
    let prim = match (&usd_args.prim, usd_args.all_meshes || usd_args.together) {
        (Some(p), false) => Some(p.clone()),
        (None, true) => None,
        (None, false) => {
            let prim = usd::only_animated_mesh(&python, &stage, true)?;
            if !quiet {
                eprintln!(
                    "rigidseg: {}: reading {prim}, the stage's only animated mesh",
                    stage.display()
                );
            }
            Some(prim)
        }
        (Some(_), true) => {
            return Err(Error::file(
                &stage,
                "--prim and --all-meshes: give one of them",
            ))
        }
    };
    Ok(StageJob {
        stage,
        prim,
        together: usd_args.together,
        python,
    })
}
