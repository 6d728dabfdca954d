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
    // motion had no cap: 100000 threads were started until the machine said no ("cannot start
    // a thread (out of memory or processes)"); now the cap segment and map have.
    assert!(rigidseg(&segment_args(&p, &out)).status.success());
    let before = std::fs::read(out.join("report.json")).unwrap();
    let mut args = vec!["motion", s(&out), "-q", "--threads", "100000"];
    args.extend(p.iter().map(|x| s(x)));
    let e = err_line(&args);
    assert!(e.contains("--threads 100000: at most 1024"), "{e}");
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), before);
}

/// A single-file output that is one of the command's inputs is refused before anything is
/// read: before, `map anim.pc2 -o anim.pc2` replaced the cache with the partial, and `preview
/// OUT -o OUT/state.rsg` the state with a PNG (every later command then failed on the folder).
#[test]
fn an_output_that_is_one_of_the_inputs_is_refused_and_left_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    assert!(rigidseg(&segment_args(&p, &out)).status.success());
    let state = out.join("state.rsg");
    let labels = out.join("face_labels.npy");
    // Spelt another way (through a link to OUTDIR), the same file.
    let link = dir.path().join("link");
    std::os::unix::fs::symlink(&out, &link).unwrap();
    let also_state = link.join("state.rsg");
    let pose = s(&p[1]);
    let cases: Vec<(Vec<&str>, &Path)> = vec![
        (vec!["map", s(&p[0]), pose, "-o", pose, "-q"], &p[1]),
        (
            vec!["map", pose, "--mesh", s(&p[0]), "-o", s(&p[0]), "-q"],
            &p[0],
        ),
        (vec!["preview", s(&out), "-o", s(&state), "-q"], &state),
        (vec!["preview", s(&out), "-o", s(&also_state), "-q"], &state),
        (vec!["preview", s(&out), "-o", s(&labels), "-q"], &labels),
        (
            vec!["preview", s(&out), "--mesh", pose, "-o", pose, "-q"],
            &p[1],
        ),
        (vec!["view", s(&out), "-o", s(&state), "-q"], &state),
        (
            vec!["view", s(&out), "--mesh", pose, "-o", pose, "-q"],
            &p[1],
        ),
        (
            vec![
                "view",
                s(&out),
                "--animation",
                s(&p[0]),
                pose,
                "-o",
                pose,
                "-q",
            ],
            &p[1],
        ),
    ];
    for (args, input) in cases {
        let before = std::fs::read(input).unwrap();
        let e = err_line(&args);
        assert!(
            e.contains("is one of this command's inputs")
                && e.contains("give the output another name"),
            "{args:?}: {e}"
        );
        assert_eq!(
            std::fs::read(input).unwrap(),
            before,
            "{args:?} changed {input:?}"
        );
    }
    let e = err_line(&["preview", s(&out), "-o", s(&also_state), "-q"]);
    assert!(e.contains(&format!("(as {})", state.display())), "{e}");
    // Their own files beside the inputs are still written.
    for args in [
        vec!["preview", s(&out), "-o", s(&out.join("preview.png")), "-q"],
        vec!["view", s(&out), "-o", s(&out.join("view.html")), "-q"],
    ] {
        let r = rigidseg(&args);
        assert!(
            r.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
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
    // A farm job folder under a file: plain words, not "Not a directory (os error 20)".
    let e = err_line(&[
        "farm",
        "slurm",
        "--cache",
        s(&p[1]),
        "--mesh",
        s(&p[0]),
        "--frames",
        "1-4",
        "--chunk",
        "2",
        "--out",
        s(&p[0]),
    ]);
    assert!(
        e.contains("not a directory (a part of the path is a file)") && !e.contains("os error"),
        "{e}"
    );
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

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// A FIFO, and when root a private character device (1, 3: what /dev/null is), in `dir`.
fn special_files(dir: &Path) -> Vec<PathBuf> {
    use std::os::unix::ffi::OsStrExt;
    let fifo = dir.join("fifo");
    let c = std::ffi::CString::new(fifo.as_os_str().as_bytes()).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o666) }, 0);
    let mut v = vec![fifo];
    if is_root() {
        let dev = dir.join("null");
        let c = std::ffi::CString::new(dev.as_os_str().as_bytes()).unwrap();
        // SAFETY: a NUL-terminated path; makedev(1, 3).
        let rc = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
        assert_eq!(rc, 0, "mknod as root");
        v.push(dev);
    } else {
        eprintln!("skipping the character-device case: needs root for mknod");
    }
    v
}

fn still_special(p: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    let t = std::fs::symlink_metadata(p).unwrap().file_type();
    t.is_fifo() || t.is_char_device()
}

#[test]
fn single_file_outputs_onto_a_device_or_fifo_are_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    assert!(rigidseg(&segment_args(&p, &out)).status.success());
    let missing = dir.path().join("missing");
    let link = dir.path().join("link-to-fifo");
    for target in special_files(dir.path()) {
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&target, &link).unwrap();
        for o in [&target, &link] {
            let o = s(o);
            // Inputs that do not exist: a check after the long work would report them instead.
            for args in [
                vec!["preview", s(&missing), "-o", o, "-q"],
                vec!["view", s(&missing), "-o", o, "-q"],
                vec!["map", s(&missing), "--mesh", s(&p[0]), "-o", o, "-q"],
            ] {
                let e = err_line(&args);
                assert!(
                    e.starts_with(&format!(
                        "rigidseg: error: {o}: exists and is not a regular file"
                    )),
                    "{args:?}: {e}"
                );
            }
            assert!(still_special(&target), "{o} was replaced");
        }
        // A farm job whose last file is one: refused, and its other files not written.
        let job = dir.path().join("job");
        std::fs::create_dir_all(&job).unwrap();
        let _ = std::fs::remove_file(job.join("submit.sh"));
        std::os::unix::fs::symlink(&target, job.join("submit.sh")).unwrap();
        let e = err_line(&[
            "farm",
            "slurm",
            "--cache",
            s(&p[0]),
            "--mesh",
            s(&p[0]),
            "--frames",
            "1-4",
            "--chunk",
            "2",
            "--out",
            s(&job),
        ]);
        assert!(
            e.contains("submit.sh: exists and is not a regular file"),
            "{e}"
        );
        assert_eq!(names(&job), ["submit.sh"]);
        assert!(still_special(&target));
    }
    // A symbolic link to a regular file is still written through (the link is replaced).
    std::fs::write(dir.path().join("old.png"), "x").unwrap();
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(dir.path().join("old.png"), &link).unwrap();
    let r = rigidseg(&["preview", s(&out), "-o", s(&link), "-q"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::MetadataExt;
    std::fs::symlink_metadata(p).unwrap().mode() & 0o7777
}

fn owner(p: &Path) -> (u32, u32) {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::symlink_metadata(p).unwrap();
    (m.uid(), m.gid())
}

fn chmod(p: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// Hidden entries beside OUTDIR: staging trees, locks.
fn hidden(dir: &Path) -> Vec<String> {
    names(dir)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect()
}

#[test]
fn rerunning_into_an_outdir_keeps_its_folders_modes_and_owners() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    for sub in ["secret", "pub", "shared", "pub/inner"] {
        std::fs::create_dir_all(out.join(sub)).unwrap();
    }
    std::fs::write(out.join("secret/key"), "s").unwrap();
    let modes = [
        ("", 0o750),
        ("secret", 0o700),
        ("pub", 0o1777),
        ("shared", 0o2770),
        ("pub/inner", 0o711),
    ];
    if is_root() {
        std::os::unix::fs::lchown(&out, Some(4321), Some(4322)).unwrap();
        std::os::unix::fs::lchown(out.join("pub/inner"), Some(1234), Some(1235)).unwrap();
    } else {
        eprintln!("skipping the owner case: needs root");
    }
    for (sub, m) in modes {
        chmod(&out.join(sub), m);
    }
    let r = rigidseg(&segment_args(&p, &out));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(out.join("face_labels.npy").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("secret/key")).unwrap(),
        "s"
    );
    for (sub, m) in modes {
        assert_eq!(
            mode(&out.join(sub)),
            m,
            "{sub:?}: {:o}",
            mode(&out.join(sub))
        );
    }
    if is_root() {
        assert_eq!(owner(&out), (4321, 4322));
        assert_eq!(owner(&out.join("pub/inner")), (1234, 1235));
    }
    assert!(hidden(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

#[test]
fn an_outdir_holding_a_mount_is_refused_before_reading_frames() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 2, 4);
    let out = dir.path().join("out");
    let data = out.join("data");
    std::fs::create_dir_all(&data).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&data)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("skipping: mount -t tmpfs is not permitted here");
        return;
    }
    std::fs::write(data.join("precious"), "p").unwrap();
    // A missing pose: a check after reading would report it instead.
    let missing = dir.path().join("missing.obj");
    let r = rigidseg(&["segment", "-o", s(&out), "-q", s(&p[0]), s(&missing)]);
    let kept = std::fs::read_to_string(data.join("precious"));
    let left = hidden(dir.path());
    let _ = std::process::Command::new("umount").arg(&data).status();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert_eq!(
        err.trim(),
        format!("rigidseg: error: {}: is a mount point inside the output directory; rigidseg replaces the output directory as a whole and would leave that filesystem behind: unmount it or move it out of the output directory, or give another -o", s(&data))
    );
    assert_eq!(kept.unwrap(), "p");
    assert!(left.is_empty(), "{left:?}");
}

/// Runs rigidseg as a user without privileges: this one when not root, else `nobody` through
/// setpriv; None (the test skips) when root and setpriv is missing.
fn rigidseg_unprivileged(args: &[&str]) -> Option<std::process::Output> {
    if !is_root() {
        return Some(rigidseg(args));
    }
    let r = std::process::Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
        .arg(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .output();
    match r {
        Ok(r) => Some(r),
        Err(_) => {
            eprintln!("skipping: running as root without setpriv to drop privileges");
            None
        }
    }
}

/// A directory the unprivileged user of [`rigidseg_unprivileged`] may use, with poses in it.
fn unprivileged_place() -> (tempfile::TempDir, Vec<PathBuf>) {
    let dir = tempfile::tempdir().unwrap();
    chmod(dir.path(), 0o777);
    let p = poses(dir.path(), 2, 4);
    (dir, p)
}

/// A directory made as the unprivileged user would have made it.
fn their_dir(p: &Path) {
    std::fs::create_dir_all(p).unwrap();
    if is_root() {
        std::os::unix::fs::lchown(p, Some(65534), Some(65534)).unwrap();
    }
}

#[test]
fn an_outdir_or_folder_in_it_the_user_cannot_write_is_refused_before_reading_frames() {
    let (dir, p) = unprivileged_place();
    let missing = dir.path().join("missing.obj");
    let out = dir.path().join("ro");
    their_dir(&out);
    their_dir(&out.join("sub"));
    std::fs::write(out.join("sub/notes.txt"), "keep").unwrap();
    for (read_only, shown) in [
        (out.join("sub"), out.join("sub")),
        (out.clone(), out.clone()),
    ] {
        chmod(&read_only, 0o555);
        let Some(r) =
            rigidseg_unprivileged(&["segment", "-o", s(&out), "-q", s(&p[0]), s(&missing)])
        else {
            return;
        };
        chmod(&read_only, 0o755);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success());
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.starts_with(&format!(
                "rigidseg: error: {}: is not writable (permission denied)",
                s(&shown)
            )) && err.contains("make it writable"),
            "{err}"
        );
        assert_eq!(names(&out), ["sub"]);
        assert!(hidden(dir.path()).is_empty(), "{:?}", names(dir.path()));
    }
}

#[test]
fn a_fifo_of_another_user_in_the_outdir_is_one_line_not_a_hang() {
    let (dir, p) = unprivileged_place();
    let out = dir.path().join("fo");
    their_dir(&out);
    let pipe = out.join("pipe");
    let fifo = std::process::Command::new("mkfifo").arg(&pipe).status();
    assert!(fifo.is_ok_and(|s| s.success()));
    if !is_root() {
        // Our own FIFO can be hard-linked; the case needs one owned by someone else.
        eprintln!("skipping: needs root to make a FIFO another user owns");
        return;
    }
    let mut args = segment_args(&p, &out);
    args.push("--threads");
    args.push("1");
    // Before the fix, fs::copy blocked in open() for ever: this test hung.
    let Some(r) = rigidseg_unprivileged(&args) else {
        return;
    };
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert_eq!(
        err.trim(),
        format!("rigidseg: error: {}: is a FIFO in the output directory that cannot be carried over into the new set (hard links to another user's files are not permitted here; only regular files are copied): move it out of the output directory", s(&pipe))
    );
    assert_eq!(names(&out), ["pipe"]);
    assert!(hidden(dir.path()).is_empty(), "{:?}", names(dir.path()));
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

#[test]
fn a_thread_the_system_refuses_is_one_line_and_exit_1_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = poses(dir.path(), 3, 4);
    // Each thread reserves 2 MiB+ of address space for its stack: a small job with --threads 8
    // starts in 10 MB but, below about 34 MB, cannot start all its threads (ulimit -u would be
    // the other way, but root ignores it). Just above, memory itself runs out at random points
    // (a line of its own, or an abort inside glibc, which no program can turn into a line), so
    // the limits stay below; a run that does get its threads must succeed.
    let mut refused = 0;
    for mb in (12..=32).step_by(4) {
        let out = dir.path().join(format!("out-{mb}"));
        let r = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "ulimit -v {} && exec \"$0\" segment \"$@\" -q --threads 8",
                mb * 1000
            ))
            .arg(env!("CARGO_BIN_EXE_rigidseg"))
            .args(&p)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            !err.contains("panicked") && !err.contains("backtrace"),
            "{mb} MB: {err}"
        );
        if r.status.success() {
            assert!(out.join("face_labels.npy").exists(), "{mb} MB: {err}");
            continue;
        }
        assert_eq!(
            r.status.code(),
            Some(1),
            "{mb} MB: no signal, exit 1: {err}"
        );
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{mb} MB: {err}");
        assert!(lines[0].starts_with("rigidseg: error: "), "{mb} MB: {err}");
        assert!(names(&out).is_empty(), "{mb} MB left {:?}", names(&out));
        if lines[0].starts_with("rigidseg: error: cannot start a thread (") {
            assert!(
                lines[0].ends_with(
                    "; give fewer --threads, or more memory (ulimit -v) or processes (ulimit -u)"
                ),
                "{err}"
            );
            refused += 1;
        }
    }
    assert!(refused > 0, "no limit made a thread fail to start");
}
