//! Issue 13, defects found by fault injection and odd flags: each test failed before its fix.

mod common;

use common::*;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn err_line(args: &[&str]) -> String {
    let r = rigidseg(args);
    assert!(!r.status.success(), "should fail: {args:?}");
    let err = String::from_utf8_lossy(&r.stderr).into_owned();
    let lines: Vec<&str> = err.lines().filter(|l| !l.is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected: {err}");
    lines[0].to_string()
}

/// A chain's rest pose and poses in `dir`; returns the pose paths.
fn poses(dir: &Path, links: usize, count: usize) -> Vec<PathBuf> {
    let anim = chain(links);
    write_poses(dir, &anim, &frames(&anim, count))
}

fn segment_args<'a>(poses: &'a [PathBuf], out: &'a Path) -> Vec<&'a str> {
    let mut args = vec!["segment", "-o", s(out), "-q"];
    args.extend(poses.iter().map(|p| s(p)));
    args
}

#[test]
fn demo_with_too_few_frames_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    for n in ["0", "1"] {
        let e = err_line(&["demo", "-o", s(&out), "--frames", n, "-q"]);
        assert!(e.contains("2 to"), "{e}");
        assert!(!out.exists(), "--frames {n} left {:?}", names(&out));
    }
    let e = err_line(&["demo", "-o", s(&out), "--frames", "100000000", "-q"]);
    assert!(e.contains("at most") || e.contains("2 to"), "{e}");
}

#[test]
fn huge_thread_counts_and_chunk_counts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    let mut args = segment_args(&p, &out);
    args.extend(["--threads", "4294967296"]);
    let e = err_line(&args);
    assert!(e.contains("--threads 4294967296: at most"), "{e}");
    assert!(!out.exists());
    let e = err_line(&[
        "farm",
        "openjd",
        "--cache",
        s(&p[0]),
        "--mesh",
        s(&p[0]),
        "--frames",
        "1-1000000000",
        "--chunk",
        "1",
        "--out",
        s(&dir.path().join("job")),
    ]);
    assert!(e.contains("map tasks; a job may have at most"), "{e}");
}

#[test]
fn bad_output_paths_fail_before_reading_frames() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let dangling = dir.path().join("dangling");
    std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
    // A pose that does not exist: if the output check came after reading, this would be the error.
    let missing = dir.path().join("missing.obj");
    for (out, want) in [
        (file.as_path(), "not a directory"),
        (Path::new("/dev/null"), "not a directory"),
        (dangling.as_path(), "missing target"),
    ] {
        let e = err_line(&["segment", "-o", s(out), "-q", s(&p[0]), s(&missing)]);
        assert!(
            e.contains(want) && e.starts_with(&format!("rigidseg: error: {}", s(out))),
            "{e}"
        );
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
}

#[test]
fn a_second_writer_of_one_outdir_fails_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    // Hold the lock as a running rigidseg does.
    rigidseg::io::output::claim_output(&out).unwrap();
    let e = err_line(&segment_args(&p, &out));
    assert!(e.contains("is writing this output directory"), "{e}");
    rigidseg::io::output::release_all();
    let r = rigidseg(&segment_args(&p, &out));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(
        names(dir.path())
            .iter()
            .filter(|n| n.starts_with('.'))
            .count(),
        0
    );
}

#[test]
fn a_failed_run_removes_the_directories_it_created() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("new/deeper/out");
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\n").unwrap();
    let r = rigidseg(&["segment", "-o", s(&out), "-q", s(&p[0]), s(&bad)]);
    assert!(!r.status.success());
    assert!(!dir.path().join("new").exists(), "{:?}", names(dir.path()));
}

#[test]
fn stale_temporary_files_of_killed_runs_are_removed() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    // What a kill -9 of the old scheme left behind (pid that cannot exist).
    std::fs::write(out.join(".face_labels.npy.tmp-999999999"), "half").unwrap();
    std::fs::create_dir(dir.path().join(".out.rigidseg-new-999999999-0")).unwrap();
    let r = rigidseg(&segment_args(&p, &out));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(
        names(&out),
        [
            "face_labels.npy",
            "report.json",
            "state.rsg",
            "vertex_labels.npy"
        ]
    );
    assert_eq!(
        names(dir.path())
            .iter()
            .filter(|n| n.starts_with('.'))
            .count(),
        0
    );
}

#[test]
fn negative_flag_values_reach_the_tools_own_checks() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    let mut args = segment_args(&p, &out);
    args.extend(["--t1", "-1"]);
    assert!(err_line(&args).contains("--t1 -1: must be"));
    let mut args = segment_args(&p, &out);
    args.extend(["--noise-floor", "-1"]);
    assert!(err_line(&args).contains("--noise-floor"));
    let e = err_line(&["relabel", s(&out), "--segments", "-1"]);
    assert!(!e.contains("'-- -1'") && e.contains("-1"), "{e}");
}

#[test]
fn flag_wording_says_the_real_problem() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    let mut args = segment_args(&p, &out);
    args.extend(["--frames", "6-1"]);
    assert!(err_line(&args).contains("is before the start"));
    let mut args = segment_args(&p, &out);
    args.extend(["--noise-floor", "1e308"]);
    let e = err_line(&args);
    assert!(e.contains("between 0 and 2π"), "{e}");
    let e = err_line(&["levels", s(&p[0])]);
    assert!(e.contains("not a directory"), "{e}");
}

#[test]
fn a_reader_that_goes_away_ends_the_run_quietly_and_a_full_disk_is_one_line() {
    // `rigidseg levels run | head -1`: the reader is gone before the first line is written
    // (its end of the pipe closed before the run starts), so every write fails with EPIPE.
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    assert!(rigidseg(&segment_args(&p, &out)).status.success());
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(["levels", s(&out)])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        r.status.success() && err.is_empty(),
        "{:?}: {err}",
        r.status
    );
    // Standard output on a full disk is an error naming standard output, not a panic.
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let r = std::process::Command::new(env!("CARGO_BIN_EXE_rigidseg"))
            .args(["levels", s(&out)])
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(1), "{err}");
        assert_eq!(
            err.trim(),
            "rigidseg: error: standard output: no space left on the device"
        );
    }
}

/// A folded grid of `n` × `n` quads (2n² triangles) as OBJ text, hinged at x = 0.5 by `angle`.
fn folded_grid(n: usize, angle: f64) -> String {
    use std::fmt::Write;
    let mut text = String::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
            let (x, z) = if x > 0.5 {
                (0.5 + (x - 0.5) * angle.cos(), (x - 0.5) * angle.sin())
            } else {
                (x, 0.0)
            };
            writeln!(text, "v {x:.6} {y:.6} {z:.6}").unwrap();
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let (b, c) = (a + 1, a + n + 1);
            writeln!(text, "f {a} {b} {c}\nf {b} {} {c}", c + 1).unwrap();
        }
    }
    text
}

#[test]
fn out_of_memory_is_one_line_and_exit_1_not_sigabrt() {
    let dir = tempfile::tempdir().unwrap();
    // 320,000 triangles: about 150 MB to segment, against a 100 MB address space (the binary
    // itself runs a small job in 40 MB).
    let poses: Vec<PathBuf> = [0.0, 0.5]
        .iter()
        .enumerate()
        .map(|(k, &a)| {
            let p = dir.path().join(format!("pose-{k}.obj"));
            std::fs::write(&p, folded_grid(400, a)).unwrap();
            p
        })
        .collect();
    let out = dir.path().join("out");
    let r = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 100000 && exec \"$0\" segment \"$1\" \"$2\" -o \"$3\" -q --threads 1")
        .arg(env!("CARGO_BIN_EXE_rigidseg"))
        .args([&poses[0], &poses[1], &out])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "no signal, exit 1: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("rigidseg: error: out of memory (")
            && lines[0].contains(" bytes more were needed); give the job more memory"),
        "{err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    assert!(
        names(&out).is_empty(),
        "nothing in OUTDIR: {:?}",
        names(&out)
    );
}
