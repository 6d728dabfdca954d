//! USD through the Python helpers: scripts/usd_dump.py streams a stage's mesh into the reader
//! thread, the pipeline segments it, scripts/usd_write_labels.py writes the labels layer.
//!
//! usd-core lives in Python, so the helpers run as child processes; their one-line errors
//! ("usd_dump.py: error: FILE: problem") become ours.

use crate::error::{Error, Result};
use crate::io::fingerprint::topology_fingerprint;
use crate::io::owned::{Previous, SEGMENT_FILES};
use crate::mesh::Mesh;
use crate::pipeline::{self, SegmentOptions, SegmentRun};
use crate::source::dump::{
    self, DumpSource, DumpStream, FLAG_ALL_MESHES, FLAG_TOGETHER, FLAG_X_UP, FLAG_Z_UP,
};
use crate::source::{FrameSource, Peeked};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

pub const DUMP_SCRIPT: &str = "usd_dump.py";
pub const WRITE_SCRIPT: &str = "usd_write_labels.py";
/// Written in OUTDIR for a multi-mesh dump: which prim's labels are in which subdirectory.
pub const MESH_INDEX: &str = "meshes.json";
const PIP_HINT: &str = "pip install usd-core numpy";

/// The interpreter: `--python`, else RIGIDSEG_PYTHON, else python3.
pub fn python(flag: Option<&Path>) -> PathBuf {
    if let Some(p) = flag {
        return p.to_path_buf();
    }
    match std::env::var_os("RIGIDSEG_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => PathBuf::from("python3"),
    }
}

/// The folder holding the helper scripts: RIGIDSEG_SCRIPTS, else next to the executable (a
/// clone's target/<profile>/, or an install's ../share/rigidseg/scripts), else the crate this
/// binary was built from.
pub fn scripts_dir() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("RIGIDSEG_SCRIPTS").filter(|d| !d.is_empty()) {
        let dir = PathBuf::from(dir);
        if !dir.join(DUMP_SCRIPT).is_file() {
            return Err(Error::file(
                &dir,
                format!("RIGIDSEG_SCRIPTS names a folder without {DUMP_SCRIPT}"),
            ));
        }
        return Ok(dir);
    }
    let mut candidates = Vec::new();
    if let Some(exe_dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        candidates.push(exe_dir.join("scripts"));
        candidates.push(exe_dir.join("../share/rigidseg/scripts"));
        for up in ["..", "../..", "../../.."] {
            candidates.push(exe_dir.join(up).join("scripts"));
        }
    }
    candidates.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts"));
    candidates
        .into_iter()
        .find(|d| d.join(DUMP_SCRIPT).is_file() && d.join(WRITE_SCRIPT).is_file())
        .ok_or_else(|| Error::msg(format!("cannot find {DUMP_SCRIPT}; set RIGIDSEG_SCRIPTS to the scripts/ folder of a rigidseg clone")))
}

/// A helper script running as a child, its stderr watched on a thread: lines it marks as its
/// error are kept, lines saying it skipped a mesh are kept and shown, everything else (usd-core
/// warnings) is passed through.
pub struct Helper {
    child: Child,
    script: &'static str,
    errors: Option<JoinHandle<(Vec<String>, Vec<Skipped>)>>,
}

/// A mesh of the stage that `--all-meshes` left out, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub prim: String,
    pub why: String,
}

impl Helper {
    /// Starts `python script args...` with stdout piped (`capture_stdout`) or inherited.
    pub fn spawn(
        python: &Path,
        script: &'static str,
        args: &[std::ffi::OsString],
        capture_stdout: bool,
    ) -> Result<Helper> {
        let path = scripts_dir()?.join(script);
        let mut cmd = Command::new(python);
        cmd.arg(&path)
            .args(args)
            .stdin(Stdio::null())
            .stderr(Stdio::piped());
        // Our stdout is for what a pipeline reads (`--json`): a helper's own lines (its
        // "wrote LAYER" summary) go to stderr with the progress.
        cmd.stdout(if capture_stdout {
            Stdio::piped()
        } else {
            Stdio::from(std::io::stderr())
        });
        let mut child = cmd.spawn().map_err(|e| {
            Error::file(
                python,
                format!(
                    "cannot run this Python ({}); pass --python or set RIGIDSEG_PYTHON to a Python with usd-core ({PIP_HINT})",
                    match e.kind() {
                        std::io::ErrorKind::NotFound => "no such file".to_string(),
                        _ => e.to_string(),
                    }
                ),
            )
        })?;
        let stderr = child.stderr.take().map(BufReader::new);
        let prefix = format!("{script}: error: ");
        let skip_prefix = format!("{script}: skipped ");
        let errors = crate::threads::spawn(move || {
            let (mut kept, mut skipped) = (Vec::new(), Vec::new());
            for line in stderr
                .into_iter()
                .flat_map(|r| r.lines().map_while(|l| l.ok()))
            {
                if let Some(problem) = line.strip_prefix(&prefix) {
                    kept.push(problem.to_string());
                    continue;
                }
                if let Some((prim, why)) = line
                    .strip_prefix(&skip_prefix)
                    .and_then(|rest| rest.split_once(": "))
                {
                    skipped.push(Skipped {
                        prim: prim.to_string(),
                        why: why.to_string(),
                    });
                }
                eprintln!("{line}");
            }
            (kept, skipped)
        });
        let errors = match errors {
            Ok(errors) => errors,
            Err(e) => {
                // No one would read its stderr: stop it rather than leave it running.
                let _ = child.kill();
                let _ = child.wait();
                return Err(e);
            }
        };
        Ok(Helper {
            child,
            script,
            errors: Some(errors),
        })
    }

    pub fn take_stdout(&mut self) -> Option<std::process::ChildStdout> {
        self.child.stdout.take()
    }

    /// Waits for the child; a failure becomes its own error line, or a note of its exit status.
    /// Returns the meshes it said it skipped.
    pub fn wait(mut self) -> Result<Vec<Skipped>> {
        let status = self
            .child
            .wait()
            .map_err(|e| Error::msg(format!("{}: {e}", self.script)))?;
        let (errors, skipped) = self
            .errors
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if status.success() {
            return Ok(skipped);
        }
        match errors.last() {
            Some(problem) => Err(Error::msg(problem.clone())),
            None => Err(Error::msg(format!(
                "{} failed ({status}) without saying why; see the lines above",
                self.script
            ))),
        }
    }

    /// Ends a child we no longer need (we hit an error of our own).
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if let Some(h) = self.errors.take() {
            let _ = h.join();
        }
    }
}

/// One mesh of a dump, segmented.
pub struct MeshResult {
    pub prim: String,
    pub mesh: Mesh,
    pub run: SegmentRun,
    /// Where its labels go, relative to OUTDIR ("" for a single-mesh dump).
    pub subdir: PathBuf,
    /// report.json's `usd`: the stage (absolute; null for a dump stream), the prim and the
    /// topology fingerprint of the mesh as stored, which usd_write_labels.py checks.
    pub usd: Value,
    /// report.json's `alembic` (Alembic meshes read together: their members), or null.
    pub alembic: Value,
}

impl MeshResult {
    /// The run's report with the `usd` block (none for an Alembic mesh).
    pub fn report(&self) -> Value {
        let mut report = self.run.report();
        if !self.usd.is_null() {
            report["usd"] = self.usd.clone();
        }
        if !self.alembic.is_null() {
            report["alembic"] = self.alembic.clone();
        }
        report
    }
}

/// What a stage or dump gave: the meshes segmented, and those `--all-meshes` skipped.
#[derive(Default)]
pub struct UsdRun {
    pub results: Vec<MeshResult>,
    pub skipped: Vec<Skipped>,
}

/// Segments every mesh of a dump stream read from `stage` (None: a dump file or stdin).
/// Nothing is written here: the caller writes all results once every mesh has been read, so a
/// bad stream leaves no output.
pub fn segment_stream(
    stream: Arc<Mutex<DumpStream>>,
    opts: &SegmentOptions,
    stage: Option<&Path>,
) -> Result<Vec<MeshResult>> {
    let mut results = Vec::new();
    let stage = stage.map(|s| s.canonicalize().unwrap_or_else(|_| s.to_path_buf()));
    loop {
        let header = match dump::lock(&stream).next_header()? {
            Some(h) => h,
            None => return Ok(results),
        };
        let name = dump::lock(&stream).name().to_string();
        if header.flags & FLAG_ALL_MESHES == 0 && header.mesh_count > 1 {
            return Err(Error::file(
                &name,
                "the dump holds several meshes but is not flagged --all-meshes",
            ));
        }
        let mut mesh = header
            .mesh()
            .map_err(|e| Error::file(&name, format!("{}: {e}", header.prim)))?;
        // Of the connectivity as stored, before anything (welding) derives another from it.
        let topology = topology_fingerprint(
            header.vertex_count,
            &header.face_vertex_counts,
            &header.face_vertex_indices,
        );
        let source: Box<dyn FrameSource> = Box::new(DumpSource::new(stream.clone(), &header));
        // The rest pose is the stream's (a skinned mesh's bind pose), else the first frame read:
        // for welding, the fits, and the one the state keeps (face areas for `eval`). A single
        // pose is refused before it is read.
        pipeline::check_pose_count(source.as_ref(), opts)?;
        let of_mesh = |e: Error| naming_the_mesh(e, &name, &header.prim, header.mesh_count);
        let source: Box<dyn FrameSource> = if header.rest.is_some() {
            source
        } else {
            let (source, first) = Peeked::new(source, &opts.selection).map_err(of_mesh)?;
            mesh.positions = first;
            Box::new(source)
        };
        let run = pipeline::segment(&mesh, source, opts).map_err(of_mesh)?;
        dump::lock(&stream).finish_mesh()?;
        let subdir = if header.flags & FLAG_ALL_MESHES != 0 {
            prim_dir(&header.prim)
        } else {
            PathBuf::new()
        };
        let mut usd = json!({
            "stage": stage.as_ref().map(|s| s.to_string_lossy().into_owned()),
            "prim": header.prim,
            "topology": topology,
            "up_axis": if header.flags & FLAG_Z_UP != 0 {
                "Z"
            } else if header.flags & FLAG_X_UP != 0 {
                "X"
            } else {
                "Y"
            },
        });
        if header.flags & FLAG_TOGETHER != 0 {
            usd["members"] = members_json(&header);
        }
        results.push(MeshResult {
            prim: header.prim,
            mesh,
            run,
            subdir,
            usd,
            alembic: Value::Null,
        });
    }
}

/// report.json's `usd.members` of a record of several meshes: each prim with the range of its
/// points and faces in the labels and the fingerprint of its own connectivity, which
/// usd_write_labels.py --together checks before it writes that prim's slice.
fn members_json(header: &dump::DumpHeader) -> Value {
    let (mut first_vertex, mut first_face, mut first_index) = (0usize, 0usize, 0usize);
    let mut members = Vec::new();
    for m in &header.members {
        let counts = &header.face_vertex_counts[first_face..first_face + m.face_count];
        let index_count: usize = counts.iter().map(|&c| c as usize).sum();
        let indices: Vec<u32> = header.face_vertex_indices[first_index..first_index + index_count]
            .iter()
            .map(|&v| v - first_vertex as u32)
            .collect();
        members.push(json!({
            "prim": m.prim,
            "first_point": first_vertex,
            "points": m.vertex_count,
            "first_face": first_face,
            "faces": m.face_count,
            "topology": topology_fingerprint(m.vertex_count, counts, &indices),
        }));
        first_vertex += m.vertex_count;
        first_face += m.face_count;
        first_index += index_count;
    }
    Value::Array(members)
}

/// In a stream of several meshes, an error about the stream ("NAME: frame 8: vertex 54 has a
/// non-finite coordinate") also names the mesh it is about ("NAME: /World/Char/Twin: frame 8:
/// ..."), unless it already does.
fn naming_the_mesh(e: Error, name: &str, prim: &str, mesh_count: u32) -> Error {
    let prefix = format!("{name}: ");
    match e.message().strip_prefix(&prefix) {
        Some(rest) if mesh_count > 1 && !e.is_stdout_closed() && !rest.starts_with(prim) => {
            Error::file(name, format!("{prim}: {rest}"))
        }
        _ => e,
    }
}

/// OUTDIR subdirectory for a prim: its path's names as folders (/World/Body → World/Body).
pub fn prim_dir(prim: &str) -> PathBuf {
    prim.split('/').filter(|s| !s.is_empty()).collect()
}

/// Writes every mesh's labels, report and state (and the index of a multi-mesh dump) under
/// `outdir` as one set, then removes the outputs of an earlier run that this one did not write
/// ([`crate::io::owned`]).
pub fn write_results(outdir: &Path, run: &UsdRun, preview: bool) -> Result<()> {
    let previous = Previous::scan(outdir);
    let written = write_files(outdir, run, true, preview)?;
    previous.remove_stale(outdir, &written)?;
    Ok(())
}

/// The files of [`write_results`] (the state only `with_state`; `preview`: each mesh's
/// preview.png, upright along its stage's up axis), as one set; returns their paths relative
/// to `outdir`.
fn write_files(
    outdir: &Path,
    run: &UsdRun,
    with_state: bool,
    preview: bool,
) -> Result<Vec<PathBuf>> {
    let mut files = crate::io::output::AtomicFiles::new(outdir)?;
    let mut written = Vec::new();
    for r in &run.results {
        let mut prefix = r.subdir.to_string_lossy().into_owned();
        if !prefix.is_empty() {
            prefix.push('/');
        }
        let report = r.report();
        if with_state {
            r.run.add_outputs(&mut files, &prefix, &r.mesh, &report)?;
        } else {
            pipeline::add_labels(
                &mut files,
                &prefix,
                &report,
                r.run.face_labels(),
                r.run.written_vertex_labels(),
                None,
            )?;
        }
        let count = if with_state { 4 } else { 3 };
        written.extend(SEGMENT_FILES[..count].iter().map(|f| r.subdir.join(f)));
        if preview {
            let up = r.usd["up_axis"].as_str().and_then(crate::view::up_vector);
            let png = crate::view::preview::run_preview(&r.mesh, &r.run, up);
            files.add(&format!("{prefix}preview.png"), &png)?;
            written.push(r.subdir.join("preview.png"));
        }
    }
    if run.results.iter().any(|r| !r.subdir.as_os_str().is_empty()) {
        let meshes: Vec<_> = run
            .results
            .iter()
            .map(|r| json!({"prim": r.prim, "dir": r.subdir.to_string_lossy(), "segments": r.run.segmentation.d2}))
            .collect();
        let skipped: Vec<_> = run
            .skipped
            .iter()
            .map(|s| json!({"prim": s.prim, "why": s.why}))
            .collect();
        let mut text =
            serde_json::to_string_pretty(&json!({ "meshes": meshes, "skipped": skipped }))
                .map_err(|e| Error::msg(e.to_string()))?;
        text.push('\n');
        files.add(MESH_INDEX, text.as_bytes())?;
        written.push(PathBuf::from(MESH_INDEX));
    }
    files.commit()?;
    Ok(written)
}

/// Reads a dump from a file, or stdin for "-".
pub fn open_dump(path: &Path) -> Result<DumpStream> {
    if path.as_os_str() == "-" {
        return Ok(DumpStream::new("stdin", Box::new(std::io::stdin())));
    }
    let (file, _) = crate::io::open_regular(path)?;
    Ok(DumpStream::new(
        &path.display().to_string(),
        Box::new(BufReader::with_capacity(1 << 20, file)),
    ))
}

/// What to take from a stage.
#[derive(Debug, Clone)]
pub struct StageJob {
    pub stage: PathBuf,
    /// `None`: every animated mesh (--all-meshes), or with `together` every moving mesh as one.
    pub prim: Option<String>,
    pub together: bool,
    pub python: PathBuf,
}

impl StageJob {
    /// The helpers' flag choosing the meshes.
    fn mesh_args(&self) -> Vec<std::ffi::OsString> {
        match (&self.prim, self.together) {
            (Some(p), _) => vec!["--prim".into(), p.into()],
            (None, true) => vec!["--together".into()],
            (None, false) => vec!["--all-meshes".into()],
        }
    }
}

/// The prim to read when the user named none: the stage's only animated mesh. With several,
/// the error lists them (the first ten), so the user can pick one without opening the stage.
pub fn only_animated_mesh(python: &Path, stage: &Path, all_meshes_hint: bool) -> Result<String> {
    let args: Vec<std::ffi::OsString> = vec![stage.into(), "--list".into()];
    let mut helper = Helper::spawn(python, DUMP_SCRIPT, &args, true)?;
    let mut text = String::new();
    if let Some(mut out) = helper.take_stdout() {
        use std::io::Read;
        // A listing is a few paths; cap it so a runaway helper cannot fill memory.
        let _ = (&mut out).take(1 << 20).read_to_string(&mut text);
    }
    helper.wait()?;
    let meshes: Vec<&str> = text.lines().filter(|l| !l.is_empty()).collect();
    match meshes.as_slice() {
        [one] => Ok(one.to_string()),
        [] => Err(Error::file(
            stage,
            "no Mesh with animated points in the stage",
        )),
        many => {
            let mut list = many[..many.len().min(10)].join(", ");
            if many.len() > 10 {
                list.push_str(&format!(" and {} more", many.len() - 10));
            }
            let also = if all_meshes_hint {
                ", --all-meshes (each on its own) or --together (as one character)"
            } else {
                ""
            };
            Err(Error::file(
                stage,
                format!(
                    "{} animated meshes ({list}): which one? give --prim PATH{also}",
                    many.len()
                ),
            ))
        }
    }
}

impl StageJob {
    pub fn dump_args(
        &self,
        opts: &SegmentOptions,
        layer: Option<(&Path, &LayerOptions)>,
    ) -> Vec<std::ffi::OsString> {
        let mut args: Vec<std::ffi::OsString> = vec![self.stage.clone().into()];
        args.extend(self.mesh_args());
        if let Some((layer, layer_opts)) = layer {
            // The checks of the labels layer that need the stage, before a frame is read.
            args.extend(["--check-layer".into(), layer.into()]);
            if layer_opts.subsets {
                args.push("--subsets".into());
            }
        }
        if let Some((a, b)) = opts.selection.range {
            // The script reads only these samples; the reader's own selection is then a no-op.
            args.extend(["--frames".into(), format!("{a}-{b}").into()]);
        }
        args
    }
}

/// Runs usd_dump.py on the stage and segments what it streams. With `layer`, the script first
/// checks that the labels layer can be written over this stage (not one of its layers, subset
/// names free), so that failure comes before the frames are read.
pub fn segment_stage(
    job: &StageJob,
    opts: &SegmentOptions,
    layer: Option<(&Path, &LayerOptions)>,
) -> Result<UsdRun> {
    let args = job.dump_args(opts, layer);
    let mut helper = Helper::spawn(&job.python, DUMP_SCRIPT, &args, true)?;
    let stdout = helper
        .take_stdout()
        .ok_or_else(|| Error::msg("internal: no stdout from usd_dump.py"))?;
    let name = format!("{} (via {DUMP_SCRIPT})", job.stage.display());
    let reader: Box<dyn Read + Send> = Box::new(BufReader::with_capacity(1 << 20, stdout));
    let stream = Arc::new(Mutex::new(DumpStream::new(&name, reader)));
    match segment_stream(stream.clone(), opts, Some(&job.stage)) {
        Ok(results) => {
            let skipped = helper.wait()?;
            Ok(UsdRun { results, skipped })
        }
        Err(e) => {
            // A stream cut short usually means the script failed: its message says why.
            if dump::lock(&stream).hit_eof() {
                helper.wait()?;
            } else {
                helper.kill();
            }
            Err(e)
        }
    }
}

/// The stage and prim a run's labels belong to, from its report.json `usd` block (for
/// `relabel --usd-out`).
pub fn job_from_report(report: &Value, outdir: &Path, python: PathBuf) -> Result<StageJob> {
    let usd = &report["usd"];
    let prim = usd["prim"].as_str().ok_or_else(|| {
        Error::file(
            outdir,
            "these labels are not from a USD stage (report.json has no usd.prim); --usd-out needs a `rigidseg segment STAGE --prim PATH` run",
        )
    })?;
    let together = usd["members"].is_array();
    let meshes = if together {
        "--together".to_string()
    } else {
        format!("--prim {prim}")
    };
    let stage = usd["stage"].as_str().ok_or_else(|| {
        Error::file(
            outdir,
            format!("the segment run read a dump stream, so the stage is not known; write the layer with scripts/usd_write_labels.py {} --source STAGE {meshes} -o LAYER", outdir.display()),
        )
    })?;
    let stage = PathBuf::from(stage);
    if stage.exists() {
        crate::io::check_regular(&stage)?;
    } else {
        return Err(Error::file(
            &stage,
            format!(
                "the stage {}'s labels were computed from is gone (recorded in report.json as usd.stage)",
                outdir.display()
            ),
        ));
    }
    Ok(StageJob {
        stage,
        prim: (!together).then(|| prim.to_string()),
        together,
        python,
    })
}

/// Options of the labels layer.
#[derive(Debug, Clone, Default)]
pub struct LayerOptions {
    pub subsets: bool,
    pub reference: bool,
    /// No summary line from the helper.
    pub quiet: bool,
}

/// Runs usd_write_labels.py: the layer at `layer` over `job.stage`, from the labels in
/// `labels`, recording `record` as where they live (the folder they are committed to).
pub fn write_layer(
    job: &StageJob,
    labels: &Path,
    record: &Path,
    layer: &Path,
    opts: &LayerOptions,
) -> Result<()> {
    let mut args: Vec<std::ffi::OsString> = vec![
        labels.into(),
        "--source".into(),
        job.stage.clone().into(),
        "--labels-dir".into(),
        record.into(),
    ];
    args.extend(job.mesh_args());
    args.extend(["-o".into(), layer.into()]);
    if opts.subsets {
        args.push("--subsets".into());
    }
    if opts.reference {
        args.push("--reference".into());
    }
    if opts.quiet {
        args.push("--quiet".into());
    }
    Helper::spawn(&job.python, WRITE_SCRIPT, &args, false)?
        .wait()
        .map(|_| ())
}

/// Writes the labels layer of `run` before `run` is written to `outdir`: the helper reads a
/// staged copy of the labels (in the system's temporary folder), so a layer that fails leaves
/// OUTDIR untouched; the caller then writes OUTDIR.
pub fn write_layer_staged(
    job: &StageJob,
    run: &UsdRun,
    outdir: &Path,
    layer: &Path,
    opts: &LayerOptions,
) -> Result<()> {
    let staging = Staging::new()?;
    write_files(staging.path(), run, false, false)?;
    write_layer(job, staging.path(), outdir, layer, opts)
}

/// A fresh folder under the system's temporary folder, removed with everything in it on drop.
pub struct Staging(PathBuf);

impl Staging {
    pub fn new() -> Result<Staging> {
        let base = std::env::temp_dir();
        for attempt in 0..100u32 {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.subsec_nanos());
            let dir = base.join(format!(
                "rigidseg-labels-{}-{nanos}-{attempt}",
                std::process::id()
            ));
            match std::fs::create_dir(&dir) {
                Ok(()) => return Ok(Staging(dir)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(Error::io(&base, &e)),
            }
        }
        Err(Error::file(
            &base,
            "cannot make a temporary folder for the labels",
        ))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Layer endings usd_write_labels.py writes.
const LAYER_EXTENSIONS: [&str; 3] = ["usda", "usdc", "usd"];

/// Checks, before any frame is read, that `layer` can be written: a .usda/.usdc/.usd name, not
/// a folder, not the source stage itself, and a folder that exists (or can be made: usd-core
/// makes missing folders) and takes new files. The check against every layer of the stage
/// (sublayers, references) is usd_dump.py's `--check-layer` or the helper's own.
pub fn check_layer_path(layer: &Path, stage: Option<&Path>) -> Result<()> {
    let ext = layer
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !ext.is_some_and(|e| LAYER_EXTENSIONS.contains(&e.as_str())) {
        return Err(Error::file(
            layer,
            "the layer must end in .usda, .usdc or .usd",
        ));
    }
    if layer.is_dir() {
        return Err(Error::file(layer, "is a folder, not a layer file"));
    }
    if let Some(stage) = stage {
        if let (Ok(a), Ok(b)) = (layer.canonicalize(), stage.canonicalize()) {
            if a == b {
                return Err(Error::file(
                    layer,
                    "is a layer of the source stage; refusing to overwrite it",
                ));
            }
        }
    }
    let absolute = std::path::absolute(layer).map_err(|e| Error::io(layer, &e))?;
    let mut folder = absolute.parent().map(Path::to_path_buf);
    while let Some(dir) = folder.take() {
        match std::fs::metadata(&dir) {
            Ok(m) if m.is_dir() => return probe_writable(&dir, layer),
            Ok(_) => {
                return Err(Error::file(
                    layer,
                    format!(
                        "cannot write here: {} is a file, not a folder",
                        dir.display()
                    ),
                ))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                folder = dir.parent().map(Path::to_path_buf)
            }
            Err(e) => return Err(Error::io(&dir, &e)),
        }
    }
    Ok(())
}

/// Creates and removes a file in `dir`: the only sure test that it takes new files.
fn probe_writable(dir: &Path, layer: &Path) -> Result<()> {
    let probe = dir.join(format!(".rigidseg-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => {
            let why = match e.kind() {
                std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
                _ => e.to_string(),
            };
            Err(Error::file(
                layer,
                format!("cannot write a layer in {}: {why}", dir.display()),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prim_paths_become_nested_folders() {
        assert_eq!(
            prim_dir("/World/Char/Body"),
            PathBuf::from("World/Char/Body")
        );
        assert_eq!(prim_dir("/A"), PathBuf::from("A"));
    }

    #[test]
    fn the_python_flag_wins_over_the_environment() {
        assert_eq!(python(Some(Path::new("/opt/py"))), PathBuf::from("/opt/py"));
    }

    #[test]
    fn scripts_are_found_from_the_crate() {
        let dir = scripts_dir().unwrap();
        assert!(dir.join(DUMP_SCRIPT).is_file() && dir.join(WRITE_SCRIPT).is_file());
    }
}
