//! `rigidseg motion OUTDIR SOURCE...`: the rigid motion of every segment OUTDIR holds, over the
//! frames of SOURCE (the inputs `segment` takes), and optionally the cache as a UsdSkel layer.

use crate::error::{Error, Result};
use crate::io::output::{npy_f32, npy_i32, AtomicFiles};
use crate::motion::{self, Labelled, MotionOptions, MotionRun};
use crate::pipeline::{self, SegmentOptions};
use crate::progress::ProgressMode;
use crate::source::dump::{self, DumpSource, DumpStream};
use crate::source::{self, FrameSelection};
use crate::usd::{self, Helper, StageJob};
use serde_json::json;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

pub const SKELETON_SCRIPT: &str = "usd_write_skeleton.py";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A directory `rigidseg segment` wrote (labels, state.rsg, report.json); motion.npy,
    /// frames.npy and report.json's "motion" are written into it.
    pub outdir: PathBuf,
    /// The frames: pose OBJ files, one cache (PC2, MDD, EXR) or a USD stage, as for `segment`.
    #[arg(required_unless_present = "dump")]
    pub inputs: Vec<PathBuf>,
    /// OBJ with the segmented mesh's connectivity whose positions are the rest pose (default:
    /// the rest pose kept in OUTDIR's state).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Only frames START-END (inclusive, in the cache's own numbering).
    #[arg(long, allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Read every Nth selected frame.
    #[arg(long, default_value_t = 1)]
    pub step: usize,
    /// Print report.json's "motion" to stdout instead of a summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub input: Box<super::inputs::InputArgs>,
    /// Read a dump stream written by scripts/usd_dump.py from FILE, or from stdin with "-".
    #[arg(long, value_name = "FILE|-")]
    pub dump: Option<PathBuf>,
    /// USD stage input: the Mesh prim that was segmented.
    #[arg(long, value_name = "PATH")]
    pub prim: Option<String>,
    /// Write the motion as a UsdSkel layer (.usda or .usdc): over the stage for a USD source,
    /// else a stage of its own holding the mesh, its time codes the cache's frame numbers at the
    /// rate the file states (an Alembic's time sampling; an MDD's stored times, seconds apart).
    /// PC2 (start and rate in frames), EXR and OBJ poses state no rate: the stage then authors
    /// none and USD's default of 24 per second applies (set timeCodesPerSecond in the layer).
    #[arg(long, value_name = "LAYER")]
    pub usd_out: Option<PathBuf>,
    /// Python with usd-core for the helper scripts (default: $RIGIDSEG_PYTHON, else python3).
    #[arg(long, value_name = "PY")]
    pub python: Option<PathBuf>,
    #[command(flatten)]
    pub progress: super::ProgressArgs,
}

pub fn run(args: Args) -> Result<()> {
    if args.step == 0 {
        return Err(Error::msg("--step 0: the step must be at least 1"));
    }
    if let Some(t) = args.threads {
        pipeline::check_threads(t)?;
    }
    let range = args
        .frames
        .as_deref()
        .map(FrameSelection::parse_range)
        .transpose()?;
    let opts = MotionOptions {
        threads: args.threads.unwrap_or_else(pipeline::default_threads),
        selection: FrameSelection {
            range,
            step: args.step,
        },
        progress: ProgressMode::detect(args.progress.quiet),
    };
    let mut lab = motion::load_outdir(&args.outdir)?;
    if let Some(layer) = &args.usd_out {
        check_layer_path(layer)?;
    }
    let python = usd::python(args.python.as_deref());
    let usd_run = args.dump.is_some()
        || args.prim.is_some()
        || args.inputs.iter().any(|p| super::usd::is_stage(p));
    if args.usd_out.is_some() && !usd_run {
        // A cache's frames are read here, not by a helper: that the layer can be written
        // (usd-core there) is known before they are.
        Helper::spawn(&python, SKELETON_SCRIPT, &["--check".into()], false)?.wait()?;
    }
    // The frame rate a cache states, for the time metadata of a stage of its own.
    let mut fps = None;
    let (run, stage) = if usd_run {
        if args.mesh.is_some() {
            return Err(Error::msg(
                "--mesh: USD input carries its own topology; drop --mesh",
            ));
        }
        usd_motion(&args, &lab, &opts, &python)?
    } else {
        let input = args.input.options()?;
        if let Some(m) = &args.mesh {
            let mesh = crate::io::obj::read_mesh(m)?;
            lab.check_topology(&m.display().to_string(), &mesh)?;
            lab.mesh.positions = mesh.positions;
        } else if let Ok(first) = source::open::require_obj_for_mesh(&args.inputs, &input) {
            let mesh = crate::io::obj::read_mesh(&first)?;
            lab.check_topology(&first.display().to_string(), &mesh)?;
        }
        let alembic = super::alembic::applies(&args.inputs, &input)?;
        let src: Box<dyn source::FrameSource> =
            if alembic && lab.report["alembic"]["members"].is_array() {
                // Labels of `segment --together`: the archive's moving meshes together again.
                together_source(&args.inputs[0], &lab)?
            } else {
                if alembic {
                    check_alembic_faces(&args.inputs[0], &input, &lab)?;
                }
                source::open_inputs_with(&args.inputs, &input, lab.mesh.vertex_count())?
            };
        fps = src.frames_per_second();
        (motion::fit(&lab, src, &opts)?, None)
    };
    let layer_bytes = match &args.usd_out {
        Some(layer) => Some(write_layer(
            &args,
            &lab,
            &run,
            stage.as_ref(),
            fps,
            layer,
            &python,
        )?),
        None => None,
    };
    let report = run.write(&args.outdir, &lab.report, layer_bytes)?;
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&report["motion"]).unwrap_or_default()
        );
    } else if !args.progress.quiet {
        let m = &report["motion"];
        outln!(
            "rigidseg: {} segments over {} frames: rigid-proxy error rms {:.3e}, max {:.3e} ({:.2} % of the mesh size, frame {}, segment {}); {} rigid, {} near-rigid, {} deforming; wrote {}",
            run.segments.len(),
            run.frames.len(),
            run.rms,
            run.max,
            100.0 * m["overall"]["max_fraction"].as_f64().unwrap_or(0.0),
            run.worst_frame,
            run.worst_segment,
            m["kinds"]["rigid"],
            m["kinds"]["near-rigid"],
            m["kinds"]["deforming"],
            args.outdir.display()
        );
    }
    Ok(())
}

/// The frames of an archive's moving meshes read together, which must be the members and the
/// faces segmented in OUTDIR.
fn together_source(archive: &Path, lab: &Labelled) -> Result<Box<dyn source::FrameSource>> {
    let file = std::sync::Arc::new(crate::source::alembic::AlembicFile::open(archive)?);
    let together = file.open_together()?;
    let recorded: Vec<&str> = lab.report["alembic"]["members"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m["object"].as_str())
        .collect();
    let now: Vec<&str> = together.members.iter().map(|m| m.path.as_str()).collect();
    if recorded != now {
        let some = |paths: &[&str]| {
            let mut text = paths[..paths.len().min(3)].join(", ");
            if paths.len() > 3 {
                text.push_str(&format!(" and {} more", paths.len() - 3));
            }
            text
        };
        return Err(Error::file(
            archive,
            format!(
                "its moving meshes ({}) are not the ones segmented together in OUTDIR ({})",
                some(&now),
                some(&recorded)
            ),
        ));
    }
    lab.check_topology(&archive.display().to_string(), &together.mesh)?;
    Ok(Box::new(together.source))
}

/// An Alembic archive's mesh must have the faces segmented in OUTDIR, each either way round (as
/// `segment --mesh` takes an OBJ for an archive: Blender winds the two the other way round).
fn check_alembic_faces(archive: &Path, input: &source::InputOptions, lab: &Labelled) -> Result<()> {
    let file = crate::source::alembic::AlembicFile::open(archive)?;
    let m = file.choose(input.object.as_deref())?;
    let own = file.mesh(m)?;
    let (a, b) = (&lab.mesh, &own);
    if a.vertex_count() != b.vertex_count() || a.face_count() != b.face_count() {
        return Err(Error::file(
            archive,
            format!(
                "{}: {} vertices and {} faces, but the mesh segmented in OUTDIR has {} and {}",
                m.path,
                b.vertex_count(),
                b.face_count(),
                a.vertex_count(),
                a.face_count()
            ),
        ));
    }
    source::open::same_mesh(a, b).map_err(|p| {
        Error::file(
            archive,
            format!(
                "{}: its faces differ from the mesh segmented in OUTDIR ({p})",
                m.path
            ),
        )
    })
}

/// The layer's name and folder are checked before any frame is read.
fn check_layer_path(layer: &Path) -> Result<()> {
    let ext = layer
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("usda" | "usdc" | "usd")) {
        return Err(Error::file(
            layer,
            "the layer must end in .usda, .usdc or .usd",
        ));
    }
    let dir = match layer.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(Error::file(layer, "its folder does not exist"));
    }
    let probe = dir.join(format!(".rigidseg-probe-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::file(
            layer,
            format!(
                "cannot write into its folder ({})",
                Error::io(&dir, &e).message()
            ),
        )),
    }
}

/// Streams a USD stage (through usd_dump.py) or a dump; the stage is returned for the layer.
fn usd_motion(
    args: &Args,
    lab: &Labelled,
    opts: &MotionOptions,
    python: &Path,
) -> Result<(MotionRun, Option<StageJob>)> {
    if let Some(d) = &args.dump {
        if !args.inputs.is_empty() || args.prim.is_some() {
            return Err(Error::msg(
                "--dump reads the whole input; give no stage and no --prim",
            ));
        }
        if args.usd_out.is_some() {
            return Err(Error::msg(
                "--usd-out needs the stage itself: give STAGE --prim PATH instead of --dump",
            ));
        }
        let stream = Arc::new(Mutex::new(usd::open_dump(d)?));
        return Ok((stream_motion(stream, lab, opts, None)?, None));
    }
    let stage = match args.inputs.as_slice() {
        [one] if super::usd::is_stage(one) => one.clone(),
        _ => {
            return Err(Error::msg(
                "a USD run reads one stage; give exactly one .usd/.usda/.usdc/.usdz input",
            ))
        }
    };
    crate::io::check_regular(&stage)?;
    // Labels of `segment --together`: the same meshes, together, again.
    let together = args.prim.is_none() && lab.report["usd"]["members"].is_array();
    let prim = match &args.prim {
        Some(p) => Some(p.clone()),
        None if together => None,
        None => Some(usd::only_animated_mesh(python, &stage, false)?),
    };
    let job = StageJob {
        stage: stage.clone(),
        prim: prim.clone(),
        together,
        python: python.to_path_buf(),
    };
    let seg_opts = SegmentOptions {
        selection: opts.selection,
        ..SegmentOptions::default()
    };
    let no_subsets = usd::LayerOptions::default();
    let mut helper = Helper::spawn(
        python,
        usd::DUMP_SCRIPT,
        // With --usd-out, the stage-side checks of the layer (an instance's mesh cannot take
        // one) run before the frames are read.
        &job.dump_args(
            &seg_opts,
            args.usd_out.as_deref().map(|layer| (layer, &no_subsets)),
        ),
        true,
    )?;
    let stdout = helper
        .take_stdout()
        .ok_or_else(|| Error::msg("internal: no stdout from usd_dump.py"))?;
    let name = format!("{} (via {})", stage.display(), usd::DUMP_SCRIPT);
    let reader: Box<dyn Read + Send> = Box::new(BufReader::with_capacity(1 << 20, stdout));
    let stream = Arc::new(Mutex::new(DumpStream::new(&name, reader)));
    match stream_motion(stream.clone(), lab, opts, prim.as_deref()) {
        Ok(run) => {
            helper.wait()?;
            Ok((run, Some(job)))
        }
        Err(e) => {
            if dump::lock(&stream).hit_eof() {
                helper.wait()?;
            } else {
                helper.kill();
            }
            Err(e)
        }
    }
}

/// The one mesh of a dump stream, checked against OUTDIR's mesh, fitted.
fn stream_motion(
    stream: Arc<Mutex<DumpStream>>,
    lab: &Labelled,
    opts: &MotionOptions,
    prim: Option<&str>,
) -> Result<MotionRun> {
    let name = dump::lock(&stream).name().to_string();
    let header = dump::lock(&stream)
        .next_header()?
        .ok_or_else(|| Error::file(&name, "the dump holds no mesh"))?;
    if header.mesh_count > 1 {
        return Err(Error::file(
            &name,
            "the dump holds several meshes; motion reads one (give --prim)",
        ));
    }
    let recorded = lab.report["source"]["notes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|n| n.as_str()?.strip_prefix("USD prim "))
        .next();
    if let Some(r) = recorded {
        if r != header.prim {
            return Err(Error::file(
                &name,
                format!(
                    "{} is not the prim segmented in OUTDIR ({r})",
                    prim.unwrap_or(&header.prim)
                ),
            ));
        }
    }
    let mesh = header
        .mesh()
        .map_err(|e| Error::file(&name, format!("{}: {e}", header.prim)))?;
    lab.check_topology(&format!("{name}: {}", header.prim), &mesh)?;
    let source = Box::new(DumpSource::new(stream.clone(), &header));
    let run = motion::fit(lab, source, opts)?;
    dump::lock(&stream).finish_mesh()?;
    Ok(run)
}

/// Writes the UsdSkel layer through usd_write_skeleton.py; returns its size in bytes. The
/// script's inputs go to a hidden folder in OUTDIR, removed whatever happens.
fn write_layer(
    args: &Args,
    lab: &Labelled,
    run: &MotionRun,
    stage: Option<&StageJob>,
    fps: Option<f64>,
    layer: &Path,
    python: &Path,
) -> Result<u64> {
    let dir = args
        .outdir
        .join(format!(".motion-usd-{}", std::process::id()));
    let _cleanup = RemoveDir(dir.clone());
    let mut files = AtomicFiles::new(&dir)?;
    files.add(motion::MOTION_FILE, &run.motion_npy())?;
    files.add(motion::FRAMES_FILE, &run.frames_npy())?;
    files.add("vertex_labels.npy", &npy_i32(run.binding.iter().copied()))?;
    files.add(
        "rest.npy",
        &npy_f32(&[lab.mesh.vertex_count(), 3], &lab.mesh.positions),
    )?;
    let counts = lab
        .mesh
        .face_starts
        .windows(2)
        .map(|w| (w[1] - w[0]) as i32);
    files.add(
        "counts.npy",
        &npy_i32(counts.collect::<Vec<_>>().into_iter()),
    )?;
    files.add(
        "indices.npy",
        &npy_i32(lab.mesh.face_vertices.iter().map(|&v| v as i32)),
    )?;
    let skeleton = json!({
        "parents": run.segments.iter().map(|s| s.parent).collect::<Vec<_>>(),
        "pivots": run.segments.iter().map(|s| s.pivot).collect::<Vec<_>>(),
        "order": run.order,
        "max_residual": run.max,
        "stage": standalone_metadata(&lab.report, fps),
        // Meshes segmented together: each one's slice of the points, and the rest pose's time.
        "members": lab.report["usd"]["members"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|m| json!({"prim": m["prim"], "first_point": m["first_point"], "points": m["points"]}))
            .collect::<Vec<_>>(),
        "rest_time": lab.report["source"]["frames"][0]["first"],
    });
    files.add("skeleton.json", skeleton.to_string().as_bytes())?;
    files.commit()?;
    let mut script_args: Vec<std::ffi::OsString> =
        vec![dir.clone().into(), "-o".into(), layer.into()];
    match stage {
        // Meshes together: each bound to one skeleton in world space (skeleton.json's members).
        Some(job) if job.together => {
            script_args.extend([
                "--source".into(),
                job.stage.clone().into(),
                "--together".into(),
            ]);
        }
        Some(job) => {
            script_args.extend(["--source".into(), job.stage.clone().into()]);
            if let Some(p) = &job.prim {
                script_args.extend(["--prim".into(), p.into()]);
            }
        }
        None => {}
    }
    if args.progress.quiet {
        script_args.push("--quiet".into());
    }
    Helper::spawn(python, SKELETON_SCRIPT, &script_args, false)?.wait()?;
    std::fs::metadata(layer)
        .map(|m| m.len())
        .map_err(|e| Error::io(layer, &e))
}

/// What a stage of its own (a source that is not USD) says about its mesh: the winding of the
/// segmented faces (an Alembic's are clockwise, as stored: `leftHanded`), the up axis and units
/// (Y-up and metres, the convention of Alembic and of Blender's OBJ export), and the cache's frame
/// rate when it states one (time codes are its frame numbers).
fn standalone_metadata(report: &serde_json::Value, fps: Option<f64>) -> serde_json::Value {
    let alembic = report["source"]["format"].as_str() == Some("abc");
    json!({
        "orientation": if alembic { "leftHanded" } else { "rightHanded" },
        "up_axis": "Y",
        "meters_per_unit": 1.0,
        "frames_per_second": fps,
    })
}

struct RemoveDir(PathBuf);

impl Drop for RemoveDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
