//! Issue 13, readers: caches changed under the reader, untrusted counts, bad states and poses.
//! Each test failed (or crashed the test process) before its fix.

mod cache_writers;
mod common;

use cache_writers as w;
use common::*;
use rigidseg::source::{open_inputs, FrameBuf};
use std::path::Path;

fn cache_frames(count: usize) -> (rigidseg::synth::Articulated, Vec<Vec<f32>>) {
    let anim = chain(3);
    let f = frames(&anim, count);
    (anim, f)
}

fn truncate(path: &Path, len: u64) {
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .unwrap()
        .set_len(len)
        .unwrap();
}

#[test]
fn a_pc2_truncated_while_read_is_an_error_not_sigbus() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(40);
    let path = dir.path().join("anim.pc2");
    for cut in [0u64, 100, 5000] {
        w::pc2(&path, &f, 1.0, 1.0);
        let mut src = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count()).unwrap();
        let mut buf = FrameBuf::default();
        src.read_frame(0, &mut buf).unwrap();
        assert_eq!(buf.as_slice().len(), 3 * anim.mesh.vertex_count());
        truncate(&path, cut);
        // Before the fix the frames were mapped: touching them after the cut raised SIGBUS.
        let err = src
            .read_frame(30, &mut buf)
            .map(|_| buf.as_slice().iter().sum::<f32>())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("anim.pc2: changed while being read: frame 31 of 40")
                && err.contains(&format!("truncated to {cut} bytes")),
            "{err}"
        );
    }
}

#[test]
fn an_alembic_truncated_while_read_is_an_error_not_sigbus() {
    // The Ogawa reader maps the archive: it checks the file's size before every frame.
    let dir = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/alembic/tube.abc");
    let path = dir.path().join("anim.abc");
    for cut in [0u64, 100, 15000] {
        std::fs::copy(&fixture, &path).unwrap();
        let file =
            std::sync::Arc::new(rigidseg::source::alembic::AlembicFile::open(&path).unwrap());
        let mesh = file.animated()[0].clone();
        let (_, mut src) = file.open_mesh(&mesh).unwrap();
        let mut buf = FrameBuf::default();
        rigidseg::source::FrameSource::read_frame(&mut src, 0, &mut buf).unwrap();
        truncate(&path, cut);
        let err = rigidseg::source::FrameSource::read_frame(&mut src, 1, &mut buf)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("anim.abc: changed while being read")
                && err.contains(&format!("now {cut} bytes")),
            "{err}"
        );
    }
}

#[test]
fn a_truncated_mdd_names_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(20);
    let path = dir.path().join("anim.mdd");
    w::mdd(&path, &f, None);
    let mut src = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count()).unwrap();
    let mut buf = FrameBuf::default();
    src.read_frame(0, &mut buf).unwrap();
    truncate(&path, 1000);
    let err = src.read_frame(10, &mut buf).unwrap_err().to_string();
    assert!(
        err.contains("changed while being read: frame 11 of 20") && err.contains("truncated"),
        "{err}"
    );
}

#[test]
fn endless_and_special_inputs_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(4);
    let poses = write_poses(dir.path(), &anim, &f);
    let out = dir.path().join("out");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (mesh, pose) = (s(&poses[0]), s(&poses[1]));
    let outs = s(&out);
    for args in [
        vec!["segment", "-o", &outs, "-q", &mesh, "/dev/zero"],
        vec![
            "segment",
            "-o",
            &outs,
            "-q",
            "--mesh",
            "/dev/zero",
            &mesh,
            &pose,
        ],
    ] {
        let r = rigidseg(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success());
        assert!(err.contains("/dev/zero: is not a regular file"), "{err}");
    }
    // --truth /dev/zero, after a run that worked.
    let r = rigidseg(&["segment", "-o", &outs, "-q", &mesh, &pose]);
    assert!(r.status.success());
    let r = rigidseg(&["eval", &outs, "--truth", "/dev/zero"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("/dev/zero: is not a regular file"), "{err}");
    std::fs::remove_dir_all(&out).unwrap();
    // Two caches: say so, rather than "has 0 vertices".
    let (a, b) = (dir.path().join("a.pc2"), dir.path().join("b.pc2"));
    w::pc2(&a, &f, 1.0, 1.0);
    w::pc2(&b, &f, 1.0, 1.0);
    let r = rigidseg(&[
        "segment",
        "-o",
        &outs,
        "-q",
        "--mesh",
        &mesh,
        &s(&a),
        &s(&b),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("is a PC2 cache; caches are read one file at a time"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn pose_face_records_must_match_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(3);
    let poses = write_poses(dir.path(), &anim, &f);
    let text = std::fs::read_to_string(&poses[1]).unwrap();
    let first_face = text.lines().position(|l| l.starts_with("f ")).unwrap();
    let out = dir.path().join("out");
    for (replacement, want) in [
        ("f 1 x 3", "bad"),
        ("f 1 2 999999", "differs from the mesh's"),
        ("f 3 2 1", "differs from the mesh's"),
    ] {
        let mut lines: Vec<&str> = text.lines().collect();
        lines[first_face] = replacement;
        std::fs::write(&poses[1], lines.join("\n")).unwrap();
        let r = rigidseg(&[
            "segment",
            "-o",
            out.to_str().unwrap(),
            "-q",
            poses[0].to_str().unwrap(),
            poses[1].to_str().unwrap(),
            poses[2].to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{replacement} accepted");
        let at = format!("pose-001.obj: line {}", first_face + 1);
        assert!(
            err.contains(&at) && err.contains(want),
            "{replacement}: {err}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn exr_attribute_errors_are_words_not_debug_text() {
    use exr::prelude::{AttributeValue, Text};
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(3);
    let path = dir.path().join("anim.exr");
    let layout = w::Vat {
        attributes: vec![("vatFrameCount", AttributeValue::Text(Text::from("knt")))],
        ..Default::default()
    };
    w::vat(&path, &f, &layout);
    let err = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("vatFrameCount must be a whole number ≥ 0, not the text \"knt\""),
        "{err}"
    );
    assert!(!err.contains("Text(") && !err.contains('{'), "{err}");
}

/// EXR mistakes name what is wrong: bounds whose span overflows float32 (before: "frame 1:
/// vertex 0 has a non-finite coordinate (NaN)"), a file that is not EXR given `--format exr`
/// (before: an attribute of its bytes "claims 6815744 bytes"), and a damaged attribute name
/// quoted plainly (before: Rust escapes such as `\u{10}`).
#[test]
fn exr_mistakes_name_the_real_problem() {
    use exr::prelude::AttributeValue;
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(3);
    let path = dir.path().join("anim.exr");
    let layout = w::Vat {
        attributes: vec![
            ("vatBoundsMin", AttributeValue::F32(-3e38)),
            ("vatBoundsMax", AttributeValue::F32(3e38)),
        ],
        ..Default::default()
    };
    w::vat(&path, &f, &layout);
    let err = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("anim.exr: bounds -3e38 3e38: MAX − MIN overflows float32"),
        "{err}"
    );

    let rest = dir.path().join("rest.obj");
    std::fs::write(&rest, anim.obj_text(&anim.mesh.positions)).unwrap();
    let pc2 = dir.path().join("anim.pc2");
    w::pc2(&pc2, &f, 1.0, 1.0);
    let out = dir.path().join("out");
    let (p, r, o) = (
        pc2.to_str().unwrap(),
        rest.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let run = rigidseg(&["segment", p, "--mesh", r, "--format", "exr", "-o", o, "-q"]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && err.contains("anim.pc2: not an OpenEXR file"),
        "{err}"
    );
    assert!(!out.exists());

    let layout = w::Vat {
        attributes: vec![("vatFrameCount", AttributeValue::I32(3))],
        ..Default::default()
    };
    w::vat(&path, &f, &layout);
    let mut bytes = std::fs::read(&path).unwrap();
    let key = b"vatFrameCount\0int\0";
    let at = bytes.windows(key.len()).position(|w| w == key).unwrap();
    bytes[at] = 0x10;
    bytes[at + 1] = 0x1b;
    let size = at + key.len();
    bytes[size..size + 4].copy_from_slice(&i32::MAX.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let err = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("EXR header attribute \"??tFrameCount\" claims 2147483647 bytes"),
        "{err}"
    );
    assert!(!err.contains("\\u{"), "{err}");
}

/// A valid state whose bytes are changed at `at` and re-checksummed, as a tool that patched it
/// would leave it.
fn patched_state(dir: &Path, patch: impl Fn(&mut Vec<u8>)) -> std::path::PathBuf {
    let (anim, f) = cache_frames(6);
    let run = segment_frames(&anim.mesh, f, &rigidseg::pipeline::SegmentOptions::paper());
    let out = dir.join("seg");
    run.write(&out, &anim.mesh).unwrap();
    let path = out.join("state.rsg");
    let mut b = std::fs::read(&path).unwrap();
    patch(&mut b);
    let body = b.len() - 8;
    let sum = rigidseg::io::checksum::words64(&b[..body]);
    b[body..].copy_from_slice(&sum.to_le_bytes());
    std::fs::write(&path, b).unwrap();
    out
}

#[test]
fn a_state_with_an_out_of_range_or_cyclic_tree_is_refused_on_load() {
    let dir = tempfile::tempdir().unwrap();
    // Tree arcs start at byte 84 (state version 4: the method follows the version, eleven counts), 4 words each (arc, face, face, weight). levels panicked on
    // the first (found by tests/fuzz.rs); relabel and eval accepted them.
    type Patch = fn(&mut Vec<u8>);
    let cases: [(&str, Patch); 4] = [
        ("flip bit 6 @188", |b| b[188] ^= 1 << 6),
        ("second arc = first arc (a cycle)", |b| {
            let first: Vec<u8> = b[84..100].to_vec();
            b[100..116].copy_from_slice(&first);
        }),
        ("face out of range", |b| {
            b[88..92].copy_from_slice(&(1u32 << 30).to_le_bytes())
        }),
        ("arc out of range", |b| {
            b[84..88].copy_from_slice(&(1u32 << 30).to_le_bytes())
        }),
    ];
    for (at, patch) in cases {
        let out = patched_state(dir.path(), patch);
        for cmd in ["levels", "relabel"] {
            let mut args = vec![cmd, out.to_str().unwrap()];
            if cmd == "relabel" {
                args.extend(["--segments", "2"]);
            }
            let r = rigidseg(&args);
            let err = String::from_utf8_lossy(&r.stderr);
            assert_eq!(r.status.code(), Some(1), "{cmd} @{at}: {err}");
            assert!(err.contains("state.rsg: state file"), "{cmd} @{at}: {err}");
        }
    }
}

#[test]
fn a_state_whose_report_is_not_json_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(6);
    let run = segment_frames(&anim.mesh, f, &Default::default());
    let out = dir.path().join("seg");
    run.write(&out, &anim.mesh).unwrap();
    let path = out.join("state.rsg");
    let mut state = rigidseg::io::state::State::load(&path).unwrap();
    state.report = "not json".into();
    std::fs::write(&path, state.to_bytes()).unwrap();
    let r = rigidseg(&["relabel", out.to_str().unwrap(), "--segments", "2"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains(&format!(
            "{}: the state's stored report is not a JSON object",
            path.display()
        )),
        "{err}"
    );
}

/// Runs rigidseg with a deadline: a run still going after 20 s is killed and the test fails
/// (opening a FIFO blocked forever before the fix).
fn run_with_deadline(args: &[&str], stdin: Option<&[u8]>) -> std::process::Output {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    if let Some(bytes) = stdin {
        let _ = child.stdin.take().unwrap().write_all(bytes);
    }
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(20) {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("rigidseg {args:?} hung (killed after 20 s)");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
}

#[test]
fn fifo_inputs_are_refused_without_being_opened() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (anim, f) = cache_frames(4);
    let poses = write_poses(d, &anim, &f);
    let pc2 = d.join("anim.pc2");
    w::pc2(&pc2, &f, 1.0, 1.0);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (mesh, pose, cache) = (s(&poses[0]), s(&poses[1]), s(&pc2));
    let run = d.join("run");
    let runs = s(&run);
    let r = rigidseg(&["segment", &mesh, &pose, "-o", &runs, "-q"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // A run directory whose state file is a FIFO.
    let fifo_run = d.join("fifo-run");
    std::fs::create_dir(&fifo_run).unwrap();
    for name in ["face_labels.npy", "vertex_labels.npy", "report.json"] {
        std::fs::copy(run.join(name), fifo_run.join(name)).unwrap();
    }
    mkfifo(&fifo_run.join("state.rsg"));
    let fifo_state = s(&fifo_run);
    let fifo = d.join("pipe");
    mkfifo(&fifo);
    let stage = d.join("pipe.usda");
    mkfifo(&stage);
    let (fifo, stage) = (s(&fifo), s(&stage));
    let out = d.join("out");
    let outs = s(&out);
    let partial = s(&d.join("p.rsp"));
    for args in [
        vec!["segment", &fifo, &pose, "-o", &outs, "-q"],
        vec!["segment", &mesh, &fifo, "-o", &outs, "-q"],
        vec!["segment", &cache, "--mesh", &fifo, "-o", &outs, "-q"],
        vec!["segment", &fifo, "--mesh", &mesh, "-o", &outs, "-q"],
        vec!["segment", &stage, "-o", &outs, "-q"],
        vec!["segment", "--dump", &fifo, "-o", &outs, "-q"],
        vec!["map", &fifo, "--mesh", &mesh, "-o", &partial, "-q"],
        vec!["reduce", &fifo, "--mesh", &mesh, "-o", &outs, "-q"],
        vec!["eval", &runs, "--truth", &fifo],
        vec!["levels", &fifo_state],
        vec!["relabel", &fifo_state, "--segments", "2", "-o", &outs, "-q"],
    ] {
        let r = run_with_deadline(&args, None);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.contains("is not a regular file but a named pipe (FIFO)"),
            "{args:?}: {err}"
        );
        assert!(!out.exists() && !Path::new(&partial).exists(), "{args:?}");
    }
    // The documented exception: a dump on stdin is read (here, bytes that are not a dump).
    let r = run_with_deadline(
        &["segment", "--dump", "-", "-o", &outs, "-q"],
        Some(b"NOTADUMP and more bytes"),
    );
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("wrong magic"), "{err}");
}
