//! Fault injection against the CLI: kill -9 at random moments of every writing command, a full
//! filesystem, a cache truncated while it is read. OUTDIR must hold the old complete set or the
//! new complete set, nothing else.
//!
//! Debug builds honour RIGIDSEG_TEST_PAUSE_MS, a sleep before each write step, so that kills at
//! random times land all over the commit rather than only in the (much longer) reading.

mod cache_writers;
mod common;

use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const PAUSE_MS: &str = "15";

fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

/// Every file under `dir` (relative path → bytes); hidden entries included.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    walk(dir, dir, &mut out);
    out
}

/// The files that identify a set (report.json holds timings, so it is compared by its labels).
fn same_set(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>) -> bool {
    if a.keys().ne(b.keys()) {
        return false;
    }
    a.iter().all(|(k, v)| {
        if k.ends_with("report.json") {
            let (x, y): (serde_json::Value, serde_json::Value) =
                match (serde_json::from_slice(v), serde_json::from_slice(&b[k])) {
                    (Ok(x), Ok(y)) => (x, y),
                    _ => return false,
                };
            x["segments"] == y["segments"] && x["faces"] == y["faces"] && x["t1"] == y["t1"]
        } else if k.ends_with("state.rsg") {
            // The state stores the report, timings and all: compare what it segments.
            use rigidseg::io::state::State;
            match (State::from_bytes(v), State::from_bytes(&b[k])) {
                (Ok(x), Ok(y)) => x.segmentation.face_labels == y.segmentation.face_labels,
                _ => false,
            }
        } else {
            v == &b[k]
        }
    })
}

fn run(args: &[String]) {
    let r = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .env("RIGIDSEG_TEST_PAUSE_MS", PAUSE_MS)
        .output()
        .unwrap();
    assert!(
        r.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&r.stderr)
    );
}

/// Kills `args` at `kills` moments spread over its run time; after each kill `check` sees OUTDIR.
/// `reset` restores the old state before each attempt.
fn kill_at_random(args: &[String], kills: usize, reset: &dyn Fn(), check: &dyn Fn(usize)) {
    // How long one run takes, to spread the kills over it.
    reset();
    let start = Instant::now();
    run(args);
    let span = start.elapsed();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    for k in 0..kills {
        reset();
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let at = span.mul_f64((rng % 1000) as f64 / 1000.0 * 1.1);
        let mut child = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
            .args(args)
            .env("RIGIDSEG_TEST_PAUSE_MS", PAUSE_MS)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(at);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        check(k);
    }
}

struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
    poses: Vec<PathBuf>,
    other: Vec<PathBuf>,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let a = chain(3);
    let pa = root.join("a");
    std::fs::create_dir(&pa).unwrap();
    let poses = write_poses(&pa, &a, &frames(&a, 8));
    // Another animation of the same mesh: different labels, so sets can be told apart.
    let b = chain(3);
    let pb = root.join("b");
    std::fs::create_dir(&pb).unwrap();
    let fb: Vec<Vec<f32>> = frames(&b, 8).into_iter().take(3).collect();
    let other = write_poses(&pb, &b, &fb);
    Fixture {
        _dir: dir,
        root,
        poses,
        other,
    }
}

fn segment_args(poses: &[PathBuf], out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = vec!["segment".into(), "-o".into(), s(out), "-q".into()];
    args.extend(poses.iter().map(|p| s(p)));
    args.extend(extra.iter().map(|x| x.to_string()));
    args
}

fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for (rel, bytes) in snapshot(from) {
        let p = to.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
}

/// No hidden staging or lock entries are left beside OUTDIR once a later run has finished.
fn assert_clean_parent(parent: &Path) {
    let hidden: Vec<String> = std::fs::read_dir(parent)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "left beside OUTDIR: {hidden:?}");
}

#[test]
fn kill_9_during_segment_leaves_the_old_or_the_new_set() {
    let f = fixture();
    let out = f.root.join("out");
    let old_dir = f.root.join("old");
    let new_dir = f.root.join("new");
    run(&segment_args(
        &f.other,
        &old_dir,
        &["--method", "paper", "--t1", "0.2"],
    ));
    run(&segment_args(&f.poses, &new_dir, &[]));
    let (old, new) = (snapshot(&old_dir), snapshot(&new_dir));
    assert!(!same_set(&old, &new));
    let args = segment_args(&f.poses, &out, &[]);
    let seen = std::cell::Cell::new((0, 0));
    kill_at_random(&args, 30, &|| copy_dir(&old_dir, &out), &|k| {
        let now = snapshot(&out);
        let (o, n) = seen.get();
        if same_set(&now, &old) {
            seen.set((o + 1, n));
        } else if same_set(&now, &new) {
            seen.set((o, n + 1));
        } else {
            panic!("kill {k}: OUTDIR holds a mixed set: {:?}", now.keys());
        }
    });
    let (saw_old, saw_new) = seen.get();
    eprintln!("segment: {saw_old} kills left the old set, {saw_new} the new one");
    // A fresh OUTDIR: killed runs leave nothing or the whole set.
    let fresh = f.root.join("fresh/out");
    kill_at_random(
        &args_with_out(&args, &fresh),
        12,
        &|| {
            let _ = std::fs::remove_dir_all(f.root.join("fresh"));
        },
        &|k| {
            let now = snapshot(&fresh);
            assert!(
                now.is_empty() || same_set(&now, &new),
                "kill {k}: {:?}",
                now.keys()
            );
        },
    );
    run(&args);
    assert_clean_parent(&f.root);
}

fn args_with_out(args: &[String], out: &Path) -> Vec<String> {
    let mut a = args.to_vec();
    a[2] = s(out);
    a
}

#[test]
fn kill_9_during_relabel_in_place_and_to_a_new_dir() {
    let f = fixture();
    let base = f.root.join("base");
    run(&segment_args(&f.poses, &base, &[]));
    let expected = f.root.join("expected");
    copy_dir(&base, &expected);
    run(&[
        "relabel".into(),
        s(&expected),
        "--segments".into(),
        "5".into(),
        "-q".into(),
    ]);
    let (old, new) = (snapshot(&base), snapshot(&expected));
    let work = f.root.join("work");
    let args = vec![
        "relabel".into(),
        s(&work),
        "--segments".into(),
        "5".into(),
        "-q".into(),
    ];
    kill_at_random(&args, 30, &|| copy_dir(&base, &work), &|k| {
        let now = snapshot(&work);
        assert!(
            same_set(&now, &old) || same_set(&now, &new),
            "relabel in place, kill {k}: mixed set {:?}",
            now.keys()
        );
    });
    // -o NEW over an older relabel there.
    let target = f.root.join("target");
    let mut args = args.clone();
    args[1] = s(&base);
    args.extend(["-o".into(), s(&target)]);
    let older = f.root.join("older");
    copy_dir(&base, &older);
    run(&[
        "relabel".into(),
        s(&older),
        "--segments".into(),
        "3".into(),
        "-q".into(),
    ]);
    let older_set = snapshot(&older);
    kill_at_random(&args, 20, &|| copy_dir(&older, &target), &|k| {
        let now = snapshot(&target);
        assert!(
            same_set(&now, &older_set) || same_set(&now, &new),
            "relabel -o, kill {k}: mixed set {:?}",
            now.keys()
        );
    });
    run(&args);
    let mut again = args.clone();
    again.truncate(5);
    again[1] = s(&work);
    run(&again);
    assert_clean_parent(&f.root);
}

#[test]
fn kill_9_during_map_and_reduce() {
    let f = fixture();
    let a = chain(3);
    let cache = f.root.join("anim.pc2");
    cache_writers::pc2(&cache, &frames(&a, 12), 1.0, 1.0);
    let parts = f.root.join("parts");
    std::fs::create_dir(&parts).unwrap();
    let mesh = s(&f.poses[0]);
    let map = |range: &str, out: &Path| -> Vec<String> {
        vec![
            "map".into(),
            s(&cache),
            "--mesh".into(),
            mesh.clone(),
            format!("--frames={range}"),
            "-o".into(),
            s(out),
            "-q".into(),
        ]
    };
    run(&map("1-6", &parts.join("a.rsp")));
    let part = parts.join("b.rsp");
    let args = map("7-12", &part);
    run(&args);
    let whole = std::fs::read(&part).unwrap();
    kill_at_random(
        &args,
        16,
        &|| {
            let _ = std::fs::remove_file(&part);
        },
        &|k| {
            if let Ok(b) = std::fs::read(&part) {
                assert_eq!(b, whole, "map kill {k}: a partial partial");
            }
        },
    );
    run(&args);
    let result = f.root.join("result");
    let reduce: Vec<String> = vec![
        "reduce".into(),
        s(&parts),
        "--mesh".into(),
        mesh.clone(),
        "-o".into(),
        s(&result),
        "-q".into(),
    ];
    run(&reduce);
    let new = snapshot(&result);
    std::fs::remove_dir_all(&result).unwrap();
    kill_at_random(
        &reduce,
        16,
        &|| {
            let _ = std::fs::remove_dir_all(&result);
        },
        &|k| {
            let now = snapshot(&result);
            assert!(
                now.is_empty() || same_set(&now, &new),
                "reduce kill {k}: {:?}",
                now.keys()
            );
        },
    );
    run(&reduce);
    assert_clean_parent(&f.root);
    let temps: Vec<_> = std::fs::read_dir(&parts)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(temps.is_empty(), "stale partial temporaries: {temps:?}");
}

#[test]
fn a_full_filesystem_fails_clearly_and_leaves_nothing() {
    let f = fixture();
    let mnt = f.root.join("small");
    std::fs::create_dir(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=48k", "tmpfs", &s(&mnt)])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|st| st.success());
    if !mounted {
        eprintln!("skipped: cannot mount a small tmpfs here (needs root and CAP_SYS_ADMIN)");
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(mnt.clone());
    let out = mnt.join("deep/out");
    let r = rigidseg(
        &segment_args(&f.poses, &out, &[])
            .iter()
            .map(|x| x.as_str())
            .collect::<Vec<_>>(),
    );
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "{}: cannot write the outputs: no space left on the device",
            s(&out)
        )),
        "{err}"
    );
    assert!(snapshot(&mnt).is_empty() && std::fs::read_dir(&mnt).unwrap().count() == 0);
    // An old set there survives a run that does not fit.
    let old = mnt.join("old");
    std::fs::create_dir(&old).unwrap();
    std::fs::write(old.join("report.json"), "{}").unwrap();
    let before = snapshot(&old);
    let r = rigidseg(
        &segment_args(&f.poses, &old, &[])
            .iter()
            .map(|x| x.as_str())
            .collect::<Vec<_>>(),
    );
    assert_eq!(r.status.code(), Some(1));
    assert_eq!(snapshot(&old), before);
    let names: Vec<_> = std::fs::read_dir(&mnt)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names, ["old"]);
}

#[test]
fn a_cache_truncated_mid_run_is_an_error_not_a_signal() {
    let dir = tempfile::tempdir().unwrap();
    let a = chain(3);
    let rest = write_poses(dir.path(), &a, &frames(&a, 1)).remove(0);
    let cache = dir.path().join("anim.pc2");
    let out = dir.path().join("out");
    let mut frames_n = 4000;
    for attempt in 0..5 {
        let _ = std::fs::remove_dir_all(&out);
        let f: Vec<Vec<f32>> = (0..frames_n).map(|t| a.frame(t % 40)).collect();
        cache_writers::pc2(&cache, &f, 1.0, 1.0);
        let len = std::fs::metadata(&cache).unwrap().len();
        let child = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
            .args([
                "segment",
                &s(&cache),
                "--mesh",
                &s(&rest),
                "-o",
                &s(&out),
                "-q",
                "--threads",
                "1",
            ])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(60));
        std::fs::OpenOptions::new()
            .write(true)
            .open(&cache)
            .unwrap()
            .set_len(len / 2)
            .unwrap();
        let r = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(r.status.signal(), None, "killed by a signal: {err}");
        if r.status.success() {
            frames_n *= 2; // finished before the cut; try a longer cache
            eprintln!("attempt {attempt}: finished before the truncation");
            continue;
        }
        assert!(err.contains("anim.pc2: changed while being read"), "{err}");
        assert!(!out.exists());
        return;
    }
    panic!("every run finished before the cache was truncated");
}
