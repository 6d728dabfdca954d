//! USD through the Python helpers: scripts/usd_dump.py streams a stage's mesh into the reader
//! thread, the pipeline segments it, scripts/usd_write_labels.py writes the labels layer.
//!
//! usd-core lives in Python, so the helpers run as child processes; their one-line errors
//! ("usd_dump.py: error: FILE: problem") become ours.

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::pipeline::{self, SegmentOptions, SegmentRun};
use crate::source::dump::{self, DumpSource, DumpStream, FLAG_ALL_MESHES};
use serde_json::json;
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
/// error are kept, everything else (usd-core warnings) is passed through.
pub struct Helper {
    child: Child,
    script: &'static str,
    errors: Option<JoinHandle<Vec<String>>>,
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
        cmd.stdout(if capture_stdout {
            Stdio::piped()
        } else {
            Stdio::inherit()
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
        let errors = std::thread::spawn(move || {
            let mut kept = Vec::new();
            for line in stderr
                .into_iter()
                .flat_map(|r| r.lines().map_while(|l| l.ok()))
            {
                match line.strip_prefix(&prefix) {
                    Some(problem) => kept.push(problem.to_string()),
                    None => eprintln!("{line}"),
                }
            }
            kept
        });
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
    pub fn wait(mut self) -> Result<()> {
        let status = self
            .child
            .wait()
            .map_err(|e| Error::msg(format!("{}: {e}", self.script)))?;
        let errors = self
            .errors
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if status.success() {
            return Ok(());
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
}

/// Segments every mesh of a dump stream. Nothing is written here: the caller writes all
/// results once every mesh has been read, so a bad stream leaves no output.
pub fn segment_stream(
    stream: Arc<Mutex<DumpStream>>,
    opts: &SegmentOptions,
) -> Result<Vec<MeshResult>> {
    let mut results = Vec::new();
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
        let source = Box::new(DumpSource::new(stream.clone(), &header));
        let first_frame = source.first_frame();
        let run = pipeline::segment(&mesh, source, opts)?;
        // The first frame read is the rest pose the state keeps (face areas for `eval`).
        mesh.positions =
            std::mem::take(&mut *first_frame.lock().unwrap_or_else(|e| e.into_inner()));
        dump::lock(&stream).finish_mesh()?;
        let subdir = if header.flags & FLAG_ALL_MESHES != 0 {
            prim_dir(&header.prim)
        } else {
            PathBuf::new()
        };
        results.push(MeshResult {
            prim: header.prim,
            mesh,
            run,
            subdir,
        });
    }
}

/// OUTDIR subdirectory for a prim: its path's names as folders (/World/Body → World/Body).
pub fn prim_dir(prim: &str) -> PathBuf {
    prim.split('/').filter(|s| !s.is_empty()).collect()
}

/// Writes every mesh's labels (and the index of a multi-mesh dump) under `outdir`, as one set.
pub fn write_results(outdir: &Path, results: &[MeshResult]) -> Result<()> {
    let mut files = crate::io::output::AtomicFiles::new(outdir)?;
    for r in results {
        let mut prefix = r.subdir.to_string_lossy().into_owned();
        if !prefix.is_empty() {
            prefix.push('/');
        }
        r.run.add_outputs(&mut files, &prefix, &r.mesh)?;
    }
    if results.iter().any(|r| !r.subdir.as_os_str().is_empty()) {
        let meshes: Vec<_> = results
            .iter()
            .map(|r| json!({"prim": r.prim, "dir": r.subdir.to_string_lossy(), "segments": r.run.segmentation.d2}))
            .collect();
        let mut text = serde_json::to_string_pretty(&json!({ "meshes": meshes }))
            .map_err(|e| Error::msg(e.to_string()))?;
        text.push('\n');
        files.add(MESH_INDEX, text.as_bytes())?;
    }
    files.commit()
}

/// Reads a dump from a file, or stdin for "-".
pub fn open_dump(path: &Path) -> Result<DumpStream> {
    if path.as_os_str() == "-" {
        return Ok(DumpStream::new("stdin", Box::new(std::io::stdin())));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
    Ok(DumpStream::new(
        &path.display().to_string(),
        Box::new(BufReader::with_capacity(1 << 20, file)),
    ))
}

/// What to take from a stage.
#[derive(Debug, Clone)]
pub struct StageJob {
    pub stage: PathBuf,
    /// `None`: every animated mesh (--all-meshes).
    pub prim: Option<String>,
    pub python: PathBuf,
}

impl StageJob {
    fn dump_args(&self, opts: &SegmentOptions) -> Vec<std::ffi::OsString> {
        let mut args: Vec<std::ffi::OsString> = vec![self.stage.clone().into()];
        match &self.prim {
            Some(p) => args.extend(["--prim".into(), p.into()]),
            None => args.push("--all-meshes".into()),
        }
        if let Some((a, b)) = opts.selection.range {
            // The script reads only these samples; the reader's own selection is then a no-op.
            args.extend(["--frames".into(), format!("{a}-{b}").into()]);
        }
        args
    }
}

/// Runs usd_dump.py on the stage and segments what it streams.
pub fn segment_stage(job: &StageJob, opts: &SegmentOptions) -> Result<Vec<MeshResult>> {
    let mut helper = Helper::spawn(&job.python, DUMP_SCRIPT, &job.dump_args(opts), true)?;
    let stdout = helper
        .take_stdout()
        .ok_or_else(|| Error::msg("internal: no stdout from usd_dump.py"))?;
    let name = format!("{} (via {DUMP_SCRIPT})", job.stage.display());
    let reader: Box<dyn Read + Send> = Box::new(BufReader::with_capacity(1 << 20, stdout));
    let stream = Arc::new(Mutex::new(DumpStream::new(&name, reader)));
    match segment_stream(stream.clone(), opts) {
        Ok(results) => {
            helper.wait()?;
            Ok(results)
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

/// Options of the labels layer.
#[derive(Debug, Clone, Default)]
pub struct LayerOptions {
    pub subsets: bool,
    pub reference: bool,
    /// No summary line from the helper.
    pub quiet: bool,
}

/// Runs usd_write_labels.py: the layer at `layer` over `job.stage`, from the labels in `outdir`.
pub fn write_layer(job: &StageJob, outdir: &Path, layer: &Path, opts: &LayerOptions) -> Result<()> {
    let mut args: Vec<std::ffi::OsString> =
        vec![outdir.into(), "--source".into(), job.stage.clone().into()];
    match &job.prim {
        Some(p) => args.extend(["--prim".into(), p.into()]),
        None => args.push("--all-meshes".into()),
    }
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
    Helper::spawn(&job.python, WRITE_SCRIPT, &args, false)?.wait()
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
