//! Shared by the USD tests: the Python with usd-core, stage building, running rigidseg.
#![allow(dead_code)] // each test file uses its own share of these

use rigidseg::io::output::{npy_i32, read_npy_ints};
use rigidseg::synth::{Articulated, TubeChain};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub const BODY: &str = "/World/Char/Body";
pub const TWIN: &str = "/World/Char/Twin";
pub const FIRST_TIME: f64 = 101.0;
pub const FRAMES: usize = 12;

pub fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Python with usd-core: RIGIDSEG_PYTHON (scripts/test.sh sets it), else the crate's .venv.
pub fn python() -> PathBuf {
    let py = match std::env::var_os("RIGIDSEG_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => crate_dir().join(".venv/bin/python"),
    };
    let ok = Command::new(&py)
        .args(["-c", "import pxr, numpy"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "{}: no usd-core; run `bash scripts/test.sh` (it installs usd-core into .venv)",
        py.display()
    );
    py
}

/// A three-link quad tube chain: 3 rigid parts, quads only.
pub fn quad_anim() -> Articulated {
    let chain = TubeChain {
        links: 3,
        rings_per_link: 8,
        sides: 10,
        quads: true,
        ..Default::default()
    };
    Articulated::new(vec![chain], FRAMES)
}

pub fn write_npy_f32(path: &Path, shape: &[usize], values: &[f32]) {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    let pad = (64 - (10 + header.len() + 1) % 64) % 64;
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&((header.len() + pad + 1) as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
    values
        .iter()
        .for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    std::fs::write(path, out).unwrap();
}

/// Topology (counts, indices) of polygons.
pub fn topology(polys: &[Vec<u32>]) -> (Vec<i32>, Vec<i32>) {
    let counts = polys.iter().map(|p| p.len() as i32).collect();
    let indices = polys.iter().flatten().map(|&v| v as i32).collect();
    (counts, indices)
}

pub fn polygons(anim: &Articulated) -> Vec<Vec<u32>> {
    (0..anim.mesh.face_count())
        .map(|f| anim.mesh.face(f).to_vec())
        .collect()
}

/// Builds a points-animated stage of `polys` over the frames of `anim`; `extra` are build_stage.py flags.
pub fn mesh_stage(
    dir: &Path,
    name: &str,
    anim: &Articulated,
    polys: &[Vec<u32>],
    holes: &[i32],
    extra: &[&str],
) -> PathBuf {
    let frames: Vec<Vec<f32>> = (0..FRAMES).map(|t| anim.frame(t)).collect();
    mesh_stage_frames(dir, name, &frames, polys, holes, extra)
}

/// [`mesh_stage`] over given frames (FRAMES of them, xyz per vertex).
pub fn mesh_stage_frames(
    dir: &Path,
    name: &str,
    frames: &[Vec<f32>],
    polys: &[Vec<u32>],
    holes: &[i32],
    extra: &[&str],
) -> PathBuf {
    let (counts, indices) = topology(polys);
    let npy = |n: &str, v: &[i32]| {
        let p = dir.join(n);
        std::fs::write(&p, npy_i32(v.iter().copied())).unwrap();
        p
    };
    let vertices = frames[0].len() / 3;
    let frames: Vec<f32> = frames.concat();
    let frames_path = dir.join(format!("{name}-frames.npy"));
    write_npy_f32(
        &frames_path,
        &[frames.len() / (3 * vertices), vertices, 3],
        &frames,
    );
    let stage = dir.join(name);
    let mut cmd = Command::new(python());
    cmd.arg(crate_dir().join("tests/usd/build_stage.py"))
        .arg("mesh")
        .arg(&stage);
    cmd.arg("--counts")
        .arg(npy(&format!("{name}-counts.npy"), &counts));
    cmd.arg("--indices")
        .arg(npy(&format!("{name}-indices.npy"), &indices));
    cmd.arg("--frames")
        .arg(&frames_path)
        .args(["--start", &FIRST_TIME.to_string()]);
    if !holes.is_empty() {
        cmd.arg("--holes")
            .arg(npy(&format!("{name}-holes.npy"), holes));
    }
    cmd.args(extra);
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "build_stage.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    stage
}

/// Builds the UsdSkel character; returns the stage and the joint each face is bound to.
pub fn skel_stage(dir: &Path) -> (PathBuf, Vec<u32>) {
    skel_stage_with(dir, "skel.usda", &[])
}

/// [`skel_stage`] named `name`, with build_stage.py's skel `flags` (`--held`, `--placed`).
pub fn skel_stage_with(dir: &Path, name: &str, flags: &[&str]) -> (PathBuf, Vec<u32>) {
    let stage = dir.join(name);
    let out = Command::new(python())
        .arg(crate_dir().join("tests/usd/build_stage.py"))
        .arg("skel")
        .arg(&stage)
        .args(flags)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "build_stage.py skel: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let joints = v["face_joint"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_u64().unwrap() as u32)
        .collect();
    (stage, joints)
}

/// Runs `rigidseg segment ARGS` with the test Python.
pub fn rigidseg(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .arg("segment")
        .args(args)
        .env("RIGIDSEG_PYTHON", python())
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

#[macro_export]
macro_rules! args {
    ($($a:expr),* $(,)?) => { &[$(std::ffi::OsStr::new($a)),*] };
}

pub fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "rigidseg failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The failure's message: exactly one `rigidseg: error:` line.
pub fn error_line(out: &Output) -> String {
    assert!(
        !out.status.success(),
        "expected a failure; stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let text = String::from_utf8_lossy(&out.stderr);
    let errors: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("rigidseg: error:"))
        .collect();
    assert_eq!(errors.len(), 1, "want one error line, got: {text}");
    errors[0].to_string()
}

pub fn labels(dir: &Path, file: &str) -> Vec<i64> {
    read_npy_ints(&dir.join(file)).unwrap()
}

pub fn report(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap()
}

/// What `layer` composes to for `prims` (tests/usd/inspect_layer.py).
pub fn inspect(layer: &Path, prims: &[&str]) -> Value {
    let out = Command::new(python())
        .arg(crate_dir().join("tests/usd/inspect_layer.py"))
        .arg(layer)
        .args(prims)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "inspect_layer.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

pub fn ints(v: &Value) -> Vec<i64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_i64().unwrap())
        .collect()
}

/// Asserts the composed prim carries the labels in `outdir` as issue 4 specifies.
pub fn assert_layer_matches(info: &Value, outdir: &Path, subsets: bool) {
    let faces = labels(outdir, "face_labels.npy");
    let vertices = labels(outdir, "vertex_labels.npy");
    assert_eq!(info["faces"].as_u64().unwrap() as usize, faces.len());
    assert_eq!(info["points"].as_u64().unwrap() as usize, vertices.len());
    assert_eq!(info["face"]["interpolation"], "uniform");
    assert_eq!(ints(&info["face"]["values"]), faces);
    assert_eq!(info["vertex"]["interpolation"], "vertex");
    assert_eq!(ints(&info["vertex"]["values"]), vertices);
    let segments = report(outdir)["segments"].as_u64().unwrap() as usize;
    assert_eq!(info["colour_interpolation"], "uniform");
    assert_eq!(
        info["colours"].as_array().unwrap().len(),
        segments,
        "one distinct colour per segment"
    );
    assert_eq!(
        info["custom"]["segments"].as_u64().unwrap() as usize,
        segments
    );
    assert_eq!(
        info["custom"]["t1"].as_f64().unwrap(),
        report(outdir)["t1"].as_f64().unwrap()
    );
    if subsets {
        assert!(
            info["subsets_valid"].as_bool().unwrap(),
            "{}",
            info["subsets_reason"]
        );
        assert_eq!(info["family_type"], "partition");
        let subsets = info["subsets"].as_array().unwrap();
        assert_eq!(subsets.len(), segments);
        for (k, s) in subsets.iter().enumerate() {
            let want: Vec<i64> = (0..faces.len() as i64)
                .filter(|&f| faces[f as usize] == k as i64)
                .collect();
            assert_eq!(
                ints(s),
                want,
                "subset {k} holds exactly the faces labelled {k}"
            );
        }
    }
}

/// Nothing at all was written to `dir`.
pub fn assert_nothing_written(dir: &Path) {
    let entries = std::fs::read_dir(dir).map(|d| d.count()).unwrap_or(0);
    assert_eq!(entries, 0, "{} should hold nothing", dir.display());
}
