//! The farm commands end to end: map + reduce against segment, faults, and job files.

mod common;

use common::rigidseg;
use rigidseg::farm::{self, Engine, JobSpec};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

struct Poses {
    _dir: tempfile::TempDir,
    root: PathBuf,
    poses: Vec<String>,
    mesh: String,
}

/// A three-link chain over `frames` frames as OBJ files, plus its rest mesh.
fn poses(frames: usize) -> Poses {
    let dir = tempfile::tempdir().expect("temp dir");
    let anim = common::chain(3);
    let root = dir.path().to_path_buf();
    let poses_dir = root.join("poses");
    std::fs::create_dir(&poses_dir).expect("mkdir");
    let paths = common::write_poses(&poses_dir, &anim, &common::frames(&anim, frames));
    let mesh = root.join("rest.obj");
    std::fs::write(&mesh, anim.obj_text(&anim.mesh.positions)).expect("write rest");
    Poses {
        root,
        poses: paths.iter().map(|p| s(p)).collect(),
        mesh: s(&mesh),
        _dir: dir,
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn run_ok(args: &[&str]) -> String {
    let out = rigidseg(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "rigidseg {args:?} failed: {err}");
    err
}

fn run_err(args: &[&str]) -> String {
    let out = rigidseg(args);
    assert!(!out.status.success(), "rigidseg {args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.trim().lines().count(), 1, "one line of error: {err}");
    err
}

fn map(p: &Poses, frames: &str, out: &Path, extra: &[&str]) {
    let mut args = vec!["map"];
    args.extend(p.poses.iter().map(String::as_str));
    let out = s(out);
    args.extend(["--mesh", &p.mesh, "--frames", frames, "-o", &out, "-q"]);
    args.extend(extra);
    run_ok(&args);
}

fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("report.json")).expect("report")).expect("json")
}

#[test]
fn map_then_reduce_equals_segment() {
    let p = poses(16);
    let seg = p.root.join("seg");
    let mut args = vec!["segment"];
    args.extend(p.poses.iter().map(String::as_str));
    let seg_s = s(&seg);
    args.extend(["--mesh", &p.mesh, "-o", &seg_s, "-q"]);
    run_ok(&args);
    let parts = p.root.join("parts");
    map(&p, "9-16", &parts.join("b.rsp"), &["--threads", "1"]);
    map(&p, "1-10", &parts.join("a.rsp"), &[]);
    let red = p.root.join("red");
    let err = run_ok(&[
        "reduce",
        &s(&parts),
        "--mesh",
        &p.mesh,
        "--frames",
        "1-16",
        "-o",
        &s(&red),
        "-q",
    ]);
    assert!(
        err.contains("frames 9-10 were read by more than one partial"),
        "overlap reported: {err}"
    );
    for f in ["face_labels.npy", "vertex_labels.npy"] {
        assert_eq!(
            std::fs::read(seg.join(f)).unwrap(),
            std::fs::read(red.join(f)).unwrap(),
            "{f}"
        );
    }
    let (a, b) = (report(&seg), report(&red));
    for k in ["t1", "t2", "d1", "d2", "poses", "segment_sizes"] {
        assert_eq!(a[k], b[k], "{k}");
    }
    let cov: serde_json::Value =
        serde_json::from_slice(&std::fs::read(red.join("coverage.json")).unwrap()).unwrap();
    assert_eq!(cov["covered"], serde_json::json!([[1.0, 16.0]]));
    assert_eq!(cov["overlaps"], serde_json::json!([[9.0, 10.0]]));
    assert_eq!(cov["partials"].as_array().map(Vec::len), Some(2));
    // A count no level has is refused before anything is read or written.
    let refused = p.root.join("refused");
    let err = run_err(&[
        "reduce",
        &s(&parts),
        "--mesh",
        &p.mesh,
        "-o",
        &s(&refused),
        "--segments",
        "99999",
    ]);
    assert!(err.contains("--segments 99999: the mesh has"), "{err}");
    assert!(!refused.exists());
    // The summary says what each method fitted, as segment's does (the rigid method has no
    // t1 in radians).
    for (method, says) in [("rigid", "rigid method, "), ("paper", " rad cut ")] {
        let out = rigidseg(&[
            "reduce",
            &s(&parts),
            "--mesh",
            &p.mesh,
            "-o",
            &s(&p.root.join(format!("summary-{method}"))),
            "--method",
            method,
        ]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && text.contains(says),
            "{method}: {text}"
        );
        assert_eq!(
            method == "paper",
            text.contains(" rad "),
            "{method}: {text}"
        );
    }
}

#[test]
fn rerunning_a_map_writes_identical_bytes() {
    let p = poses(8);
    let (a, b) = (p.root.join("a.rsp"), p.root.join("b.rsp"));
    map(&p, "2-7", &a, &["--threads", "1"]);
    map(&p, "2-7", &b, &["--threads", "3"]);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let within = p.root.join("w.rsp");
    map(&p, "2-20", &within, &["--within", "1-7"]);
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&within).unwrap(),
        "--within clips the chunk"
    );
}

#[test]
fn a_map_killed_before_its_rename_leaves_no_partial() {
    let p = poses(6);
    let parts = p.root.join("parts");
    map(&p, "1-3", &parts.join("chunk-1.rsp"), &[]);
    let target = parts.join("chunk-4.rsp");
    let mut args: Vec<String> = vec!["map".into()];
    args.extend(p.poses.iter().cloned());
    args.extend([
        "--mesh".into(),
        p.mesh.clone(),
        "--frames".into(),
        "4-6".into(),
        "-o".into(),
        s(&target),
        "-q".into(),
    ]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(&args)
        .env("RIGIDSEG_FAILPOINT", "partial-before-rename")
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn map");
    let mut line = String::new();
    BufReader::new(child.stderr.take().expect("stderr"))
        .read_line(&mut line)
        .expect("read stderr");
    assert!(
        line.contains("failpoint partial-before-rename"),
        "map reached the failpoint: {line}"
    );
    let temps: Vec<_> = std::fs::read_dir(&parts)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .collect();
    assert_eq!(temps.len(), 2, "the temporary file is written: {temps:?}");
    child.kill().expect("kill map");
    child.wait().expect("reap map");
    assert!(!target.exists(), "no partial under the final name");
    let err = run_err(&[
        "reduce",
        &s(&parts),
        "--mesh",
        &p.mesh,
        "--frames",
        "1-6",
        "-o",
        &s(&p.root.join("out")),
    ]);
    assert!(err.contains("frames 4-6 are missing"), "{err}");
    assert!(!p.root.join("out").exists(), "no output on error");
}

#[test]
fn damaged_partials_and_other_meshes_are_refused_naming_the_file() {
    let p = poses(6);
    let parts = p.root.join("parts");
    map(&p, "1-3", &parts.join("a.rsp"), &[]);
    map(&p, "4-6", &parts.join("b.rsp"), &[]);
    let good = std::fs::read(parts.join("b.rsp")).unwrap();
    let out = s(&p.root.join("out"));
    let reduce = |paths: &[&Path]| {
        let mut args = vec!["reduce".to_string()];
        args.extend(paths.iter().map(|p| s(p)));
        args.extend(["--mesh".into(), p.mesh.clone(), "-o".into(), out.clone()]);
        run_err(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let b = parts.join("b.rsp");
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x40;
    std::fs::write(&b, &flipped).unwrap();
    let err = reduce(&[&parts]);
    assert!(
        err.contains("b.rsp: damaged partial (checksum mismatch)"),
        "{err}"
    );
    std::fs::write(&b, &good[..good.len() - 100]).unwrap();
    let err = reduce(&[&parts]);
    assert!(
        err.contains(&format!(
            "b.rsp: truncated partial ({} of {} bytes)",
            good.len() - 100,
            good.len()
        )),
        "{err}"
    );
    std::fs::write(&b, b"not a partial at all").unwrap();
    assert!(reduce(&[&b]).contains("b.rsp: not a rigidseg partial (bad magic)"));
    let mut future = good.clone();
    future[8] = 9;
    std::fs::write(&b, &future).unwrap();
    assert!(reduce(&[&b]).contains("b.rsp: partial format version 9"));
    std::fs::write(&b, &good).unwrap();

    // A partial mapped against another mesh (a two-link chain).
    let other = common::chain(2);
    let other_mesh = p.root.join("other.obj");
    std::fs::write(&other_mesh, other.obj_text(&other.mesh.positions)).unwrap();
    let other_pose = p.root.join("other-pose.obj");
    std::fs::write(&other_pose, other.obj_text(&other.frame(3))).unwrap();
    let odd = parts.join("odd.rsp");
    run_ok(&[
        "map",
        &s(&other_pose),
        "--mesh",
        &s(&other_mesh),
        "-o",
        &s(&odd),
        "-q",
    ]);
    let err = reduce(&[&parts.join("a.rsp"), &odd, &b]);
    assert!(
        err.contains("odd.rsp: partial is for another mesh"),
        "{err}"
    );
    assert!(!p.root.join("out").exists(), "no output after any refusal");
}

#[test]
fn missing_chunks_are_listed_and_allow_gaps_proceeds() {
    let p = poses(12);
    let parts = p.root.join("parts");
    map(&p, "1-3", &parts.join("a.rsp"), &[]);
    map(&p, "7-9", &parts.join("c.rsp"), &[]);
    let out = p.root.join("out");
    let err = run_err(&[
        "reduce",
        &s(&parts),
        "--mesh",
        &p.mesh,
        "--frames",
        "1-12",
        "-o",
        &s(&out),
    ]);
    assert!(err.contains("frames 4-6, 10-12 are missing"), "{err}");
    let err = run_ok(&[
        "reduce",
        &s(&parts),
        "--mesh",
        &p.mesh,
        "--frames",
        "1-12",
        "-o",
        &s(&out),
        "--allow-gaps",
        "-q",
    ]);
    assert!(
        err.contains("frames 4-6, 10-12 are missing; segmenting without them"),
        "{err}"
    );
    assert_eq!(report(&out)["poses"], 6);
    // A job range past the cache's own ends (before: accepted, and the report said nothing of
    // frames 13-20) is refused as segment and map refuse it.
    map(&p, "10-12", &parts.join("d.rsp"), &[]);
    map(&p, "4-6", &parts.join("b.rsp"), &[]);
    for (frames, end) in [("1-20", "ends at frame 12"), ("0-12", "starts at frame 1")] {
        let err = run_err(&[
            "reduce",
            &s(&parts),
            "--mesh",
            &p.mesh,
            "--frames",
            frames,
            "-o",
            &s(&p.root.join("past")),
        ]);
        assert!(
            err.contains(&format!(
                "--frames {frames} runs past the cache, which {end}"
            )),
            "{err}"
        );
        assert!(!p.root.join("past").exists());
    }
    // A folder with no partials in it is named (before: "no partials given (directories hold
    // no .rsp files)", which did not say which folder).
    let empty = p.root.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "x").unwrap();
    let err = run_err(&[
        "reduce",
        &s(&empty),
        "--mesh",
        &p.mesh,
        "--frames",
        "1-12",
        "-o",
        &s(&p.root.join("none")),
    ]);
    assert!(
        err.contains(&format!("{}: no partials there (no .rsp files;", s(&empty)))
            && err.contains("frames 1-12 are missing"),
        "{err}"
    );
    assert!(!p.root.join("none").exists());
}

fn golden_spec() -> JobSpec {
    JobSpec {
        name: "rigidseg-cat".into(),
        rigidseg: "/opt/rigidseg/bin/rigidseg".into(),
        cache: vec!["/shots/cat/cat walk.pc2".into()],
        mesh: "/shots/cat/cat-reference.obj".into(),
        object: None,
        together: false,
        frames: (1, 100),
        chunk: 30,
        jobdir: "/farm/jobs/cat".into(),
        threads: Some(2),
        paper: false,
        no_weld: false,
        segments: None,
        show: "testing".into(),
        shot: "default".into(),
        user: "render".into(),
    }
}

/// Compares job files with tests/golden/<engine>/; RIGIDSEG_BLESS=1 rewrites the golden files.
fn check_golden(engine: Engine, dir: &str) {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(dir);
    for f in farm::job_files(engine, &golden_spec()).expect("job files") {
        let path = golden.join(f.name);
        if std::env::var_os("RIGIDSEG_BLESS").is_some() {
            std::fs::create_dir_all(&golden).unwrap();
            std::fs::write(&path, &f.text).unwrap();
        }
        let want =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            f.text,
            want,
            "{} differs from the golden file",
            path.display()
        );
    }
}

#[test]
fn opencue_job_matches_golden() {
    check_golden(Engine::Opencue, "opencue");
}

#[test]
fn deadline_job_matches_golden() {
    check_golden(Engine::Deadline, "deadline");
}

#[test]
fn farm_command_writes_the_job_for_its_spec() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("job");
    // The golden spec's job, into `jobdir`, with `extra` flags.
    let farm = |jobdir: &Path, extra: &[&str]| {
        let jobdir = s(jobdir);
        let mut args = vec![
            "farm",
            "slurm",
            "--cache",
            "/shots/cat/cat walk.pc2",
            "--mesh",
            "/shots/cat/cat-reference.obj",
            "--frames",
            "1-100",
            "--chunk",
            "30",
            "--out",
            &jobdir,
            "--rigidseg",
            "/opt/rigidseg/bin/rigidseg",
            "--name",
            "rigidseg-cat",
            "--threads",
            "2",
        ];
        args.extend_from_slice(extra);
        rigidseg(&args)
    };
    let out = farm(&job, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("not on this machine"));
    let spec = JobSpec {
        jobdir: job.clone(),
        ..golden_spec()
    };
    for f in farm::job_files(Engine::Slurm, &spec).unwrap() {
        assert_eq!(
            std::fs::read_to_string(job.join(f.name)).unwrap(),
            f.text,
            "{}",
            f.name
        );
    }
    assert!(job.join("partials").is_dir() && job.join("logs").is_dir());
    // --no-weld reaches the spec, so every map and the reduce run it.
    let raw = dir.path().join("raw");
    let out = farm(&raw, &["--no-weld"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let spec = JobSpec {
        jobdir: raw.clone(),
        no_weld: true,
        ..golden_spec()
    };
    for f in farm::job_files(Engine::Slurm, &spec).unwrap() {
        let text = std::fs::read_to_string(raw.join(f.name)).unwrap();
        assert_eq!(text, f.text, "{}", f.name);
    }
    let all: String = farm::job_files(Engine::Slurm, &spec)
        .unwrap()
        .iter()
        .map(|f| f.text.clone())
        .collect();
    assert!(all.matches("--no-weld").count() >= 2, "{all}");
    // --segments reaches the reduce, which writes that level.
    let level = dir.path().join("level");
    let out = farm(&level, &["--segments", "21"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let spec = JobSpec {
        jobdir: level.clone(),
        segments: Some(21),
        ..golden_spec()
    };
    for f in farm::job_files(Engine::Slurm, &spec).unwrap() {
        let text = std::fs::read_to_string(level.join(f.name)).unwrap();
        assert_eq!(text, f.text, "{}", f.name);
        let reduce = text.lines().any(|l| l.contains("rigidseg reduce "));
        assert_eq!(text.contains("--segments 21"), reduce, "{}", f.name);
    }
    let err = String::from_utf8_lossy(
        &rigidseg(&[
            "farm", "openjd", "--cache", "c", "--mesh", "m", "--frames", "1-10", "--chunk", "0",
            "--out", "x",
        ])
        .stderr,
    )
    .to_string();
    assert!(err.contains("--chunk 0"), "{err}");
    let err = String::from_utf8_lossy(
        &rigidseg(&[
            "farm",
            "openjd",
            "--cache",
            "c",
            "--mesh",
            "m",
            "--frames",
            "1-10",
            "--chunk",
            "5",
            "--out",
            "x",
            "--segments",
            "0",
        ])
        .stderr,
    )
    .to_string();
    assert!(err.contains("--segments 0"), "{err}");
}

/// A directory name holding what a shell or a job file could misread: blanks, `$(...)`,
/// backticks, both quotes, a `#` and a `%`. A command it injected would create `marker`.
fn awkward_dir(root: &Path, marker: &Path) -> PathBuf {
    let m = s(marker);
    root.join(format!("we ird $(touch {m}) `touch {m}` \"dq\" 'sq' #1 %a"))
}

/// Copies the poses and rest mesh into `dir`, returning (poses, mesh).
fn copy_poses(p: &Poses, dir: &Path) -> (Vec<String>, String) {
    std::fs::create_dir_all(dir).unwrap();
    let poses = p
        .poses
        .iter()
        .map(|f| {
            let to = dir.join(Path::new(f).file_name().unwrap());
            std::fs::copy(f, &to).unwrap();
            s(&to)
        })
        .collect();
    let mesh = dir.join("rest.obj");
    std::fs::copy(&p.mesh, &mesh).unwrap();
    (poses, s(&mesh))
}

fn farm_args<'a>(
    engine: &'a str,
    poses: &'a [String],
    mesh: &'a str,
    out: &'a str,
) -> Vec<&'a str> {
    let mut args = vec!["farm", engine, "--cache"];
    args.extend(poses.iter().map(String::as_str));
    args.extend([
        "--mesh",
        mesh,
        "--frames",
        "1-6",
        "--chunk",
        "4",
        "--out",
        out,
        "--rigidseg",
        env!("CARGO_BIN_EXE_rigidseg"),
    ]);
    args
}

#[test]
fn slurm_scripts_quote_awkward_paths_and_run() {
    let p = poses(6);
    let marker = p.root.join("PWNED");
    let dir = awkward_dir(&p.root, &marker);
    let (poses, mesh) = copy_poses(&p, &dir.join("in put"));
    let job = dir.join("job");
    let job_s = s(&job);
    let mut args = farm_args("slurm", &poses, &mesh, &job_s);
    args.extend(["--name", "cat \"walk\" #2 'x' $(touch y)"]);
    run_ok(&args);
    let map = std::fs::read_to_string(job.join("map.sbatch")).unwrap();
    assert!(
        map.contains(r#"#SBATCH --job-name="cat \"walk\" #2 'x' $(touch y)-map""#),
        "{map}"
    );
    for f in ["map.sbatch", "reduce.sbatch", "submit.sh"] {
        let text = std::fs::read_to_string(job.join(f)).unwrap();
        for line in text.lines().filter(|l| l.starts_with("#SBATCH")) {
            assert!(
                !line.contains("we ird"),
                "no path in an #SBATCH line: {line}"
            );
        }
        let check = Command::new("bash")
            .arg("-n")
            .arg(job.join(f))
            .status()
            .unwrap();
        assert!(check.success(), "{f} parses");
    }
    // The script bodies as a node runs them, from another directory.
    for task in ["0", "1"] {
        let st = Command::new("bash")
            .arg(job.join("map.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", task)
            .current_dir(&p.root)
            .status()
            .unwrap();
        assert!(st.success(), "map task {task}");
    }
    let mut parts: Vec<_> = std::fs::read_dir(job.join("partials"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    parts.sort();
    assert_eq!(parts, ["chunk-1.rsp", "chunk-5.rsp"]);
    let st = Command::new("bash")
        .arg(job.join("reduce.sbatch"))
        .current_dir(&p.root)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success(), "reduce");
    assert!(job.join("result/face_labels.npy").is_file());
    assert!(!marker.exists(), "no injected command ran");
    assert!(!p.root.join("y").exists(), "no injected command ran");
    let mut top: Vec<_> = std::fs::read_dir(&p.root)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    top.sort();
    assert_eq!(top.len(), 3, "nothing written beside the job: {top:?}");
}

#[test]
fn opencue_and_openjd_commands_keep_awkward_paths_whole() {
    let p = poses(6);
    let marker = p.root.join("PWNED");
    let dir = awkward_dir(&p.root, &marker);
    let (poses, mesh) = copy_poses(&p, &dir.join("in put"));
    // OpenCue: the command is run by a shell, chunk by chunk, with the tokens replaced.
    let cue = dir.join("cue");
    let cue_s = s(&cue);
    run_ok(&farm_args("opencue", &poses, &mesh, &cue_s));
    let xml = std::fs::read_to_string(cue.join("job.cjsl.xml")).unwrap();
    let cmds: Vec<String> = xml
        .lines()
        .filter_map(|l| l.trim().strip_prefix("<cmd>")?.strip_suffix("</cmd>"))
        .map(|c| {
            c.replace("&quot;", "\"")
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&amp;", "&")
        })
        .collect();
    assert_eq!(cmds.len(), 2, "{xml}");
    for (a, b) in [("1", "4"), ("5", "8")] {
        let cmd = cmds[0]
            .replace("#FRAME_START#", a)
            .replace("#FRAME_END#", b);
        let st = Command::new("sh")
            .args(["-c", &cmd])
            .current_dir(&p.root)
            .status()
            .unwrap();
        assert!(st.success(), "{cmd}");
    }
    let st = Command::new("sh")
        .args(["-c", &format!("{} -q", cmds[1])])
        .current_dir(&p.root)
        .status()
        .unwrap();
    assert!(st.success(), "{}", cmds[1]);
    assert!(cue.join("partials/chunk-5.rsp").is_file());
    assert!(cue.join("result/face_labels.npy").is_file());
    assert!(!marker.exists(), "no injected command ran");
    // Open Job Description passes arguments without a shell: each is one JSON string.
    let jd = dir.join("openjd");
    let jd_s = s(&jd);
    run_ok(&farm_args("openjd", &poses, &mesh, &jd_s));
    let yaml = std::fs::read_to_string(jd.join("job.template.yaml")).unwrap();
    let args: Vec<String> = yaml
        .lines()
        .filter_map(|l| l.trim().strip_prefix("args: "))
        .map(|a| serde_json::from_str::<Vec<String>>(a).unwrap().join("\n"))
        .collect();
    assert!(args[0].lines().any(|a| a == poses[0]), "{}", args[0]);
    let result = s(&jd.join("result"));
    assert!(args[1].lines().any(|a| a == result), "{}", args[1]);
}

#[test]
fn values_a_job_file_cannot_hold_are_refused_with_nothing_written() {
    let p = poses(6);
    let out = p.root.join("job");
    let out_s = s(&out);
    for engine in ["slurm", "openjd", "opencue", "deadline"] {
        let mut args = farm_args(engine, &p.poses, &p.mesh, &out_s);
        args.extend(["--name", "n\ntouch /tmp/x"]);
        let err = run_err(&args);
        assert!(
            err.contains(r#"--name "n\ntouch /tmp/x": a newline cannot go into a farm job file"#),
            "{engine}: {err}"
        );
        let tab = s(&p.root.join("a\tb"));
        let err = run_err(&farm_args(engine, &p.poses, &p.mesh, &tab));
        assert!(
            err.contains("--out ") && err.contains("a tab"),
            "{engine}: {err}"
        );
        assert!(
            !out.exists() && !p.root.join("a\tb").exists(),
            "{engine}: nothing written"
        );
    }
    // Deadline's CommandLine plugin has no way to pass a `"` inside a quoted argument.
    let quoted = s(&p.root.join("job \"q\""));
    let err = run_err(&farm_args("deadline", &p.poses, &p.mesh, &quoted));
    assert!(
        err.contains("--out ") && err.contains("the character `\"`"),
        "{err}"
    );
    assert!(!Path::new(&quoted).exists());
    // A path with a blank is one <QUOTE>d argument.
    let spaced = p.root.join("dead line");
    run_ok(&farm_args("deadline", &p.poses, &p.mesh, &s(&spaced)));
    let plugin = std::fs::read_to_string(spaced.join("reduce.plugin_info.job")).unwrap();
    assert!(
        plugin.contains(&format!("<QUOTE>{}<QUOTE>", s(&spaced.join("result")))),
        "{plugin}"
    );
    // OpenCue would replace a #TOKEN# in a path.
    let token = s(&p.root.join("#JOB#"));
    let err = run_err(&farm_args("opencue", &p.poses, &p.mesh, &token));
    assert!(err.contains("the token #JOB#"), "{err}");
}
