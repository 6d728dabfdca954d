//! Alembic (Ogawa) archives written by Blender 4.5 (tests/fixtures/alembic, made by
//! make_fixtures.py there): meshes, frames, repeated samples, several meshes, and bad archives
//! (truncated, flipped, HDF5, changing topology, unknown objects) failing with one line.

mod common;

use common::rigidseg;
use rigidseg::source::alembic::AlembicFile;
use rigidseg::source::{FrameBuf, FrameSource};
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/alembic")
        .join(name)
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A failed run: non-zero exit, one line on stderr that names `name`, nothing in `outdir`.
fn assert_clean_failure(out: &std::process::Output, name: &str, outdir: &Path, want: &str) {
    let err = stderr(out);
    assert!(!out.status.success(), "succeeded: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(name) && err.contains(want), "{err}");
    assert!(!outdir.exists(), "{} was written", outdir.display());
}

/// Reads every frame of the archive's only animated mesh, in process.
fn read_all(name: &str, bytes: &[u8]) -> rigidseg::Result<usize> {
    let file = Arc::new(AlembicFile::from_bytes(name, bytes)?);
    let m = file.choose(None)?.clone();
    let (_, mut source) = file.open_mesh(&m)?;
    let mut buf = FrameBuf::default();
    for i in 0..source.frame_numbers().len() {
        source.read_frame(i, &mut buf)?;
    }
    Ok(source.frame_numbers().len())
}

#[test]
fn tube_frames_are_blender_frames_and_segments_follow_the_bones() {
    let file = Arc::new(AlembicFile::open(&fixture("tube.abc")).unwrap());
    let m = file.choose(None).unwrap().clone();
    assert_eq!(
        (m.path.as_str(), m.schema, m.vertices, m.faces, m.samples),
        ("/TubeRig/Tube/Tube", "PolyMesh", 156, 146, 12)
    );
    let (mesh, source) = file.open_mesh(&m).unwrap();
    let expected: Vec<f64> = (1..=12).map(f64::from).collect();
    assert_eq!(source.frame_numbers(), expected.as_slice());
    // Quads and two 12-gon caps, in stored order.
    let sizes: Vec<usize> = (0..mesh.face_count()).map(|f| mesh.face(f).len()).collect();
    assert_eq!(sizes.iter().filter(|&&n| n == 12).count(), 2);
    assert_eq!(sizes.iter().filter(|&&n| n == 4).count(), 144);

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(&[
        "segment",
        fixture("tube.abc").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let eval = rigidseg(&[
        "eval",
        out.to_str().unwrap(),
        "--truth",
        fixture("tube-gt.txt").to_str().unwrap(),
        "--on",
        "vertex",
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    assert_eq!(report["segments"]["predicted"], 2, "{report}");
    assert!(report["rand_index"].as_f64().unwrap() > 0.85, "{report}");
}

#[test]
fn repeated_samples_read_as_the_frames_they_repeat() {
    // Frames 1-3 and 10-12 hold still: Blender stores them once.
    let file = Arc::new(AlembicFile::open(&fixture("tube.abc")).unwrap());
    let m = file.choose(None).unwrap().clone();
    assert!(
        m.stored_samples() < m.samples,
        "{} stored",
        m.stored_samples()
    );
    let (mesh, mut source) = file.open_mesh(&m).unwrap();
    let mut frames = Vec::new();
    for i in 0..12 {
        let mut buf = FrameBuf::default();
        source.read_frame(i, &mut buf).unwrap();
        frames.push(buf.as_slice().to_vec());
    }
    assert_eq!(frames[0], mesh.positions);
    assert_eq!(frames[0], frames[2]);
    assert_ne!(frames[2], frames[3]);
    assert_ne!(frames[8], frames[9]);
    assert_eq!(frames[9], frames[11]);
    // Skipping ahead (--step) reads the same values.
    let (_, mut again) = file.open_mesh(&m).unwrap();
    let mut buf = FrameBuf::default();
    again.read_frame(11, &mut buf).unwrap();
    assert_eq!(buf.as_slice(), frames[11].as_slice());
}

#[test]
fn several_meshes_are_listed_chosen_or_all_segmented() {
    let abc = fixture("several.abc");
    let abc = abc.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let run = rigidseg(&["segment", abc, "-o", o]);
    assert_clean_failure(&run, abc, &out, "2 animated meshes");
    let err = stderr(&run);
    assert!(
        err.contains("/TubeRig/Tube/Tube (SubD, 56 vertices, 50 faces, 8 samples)"),
        "{err}"
    );
    assert!(
        err.contains("/BarRig/Bar/Bar (PolyMesh, 30 vertices, 26 faces, 8 samples)"),
        "{err}"
    );
    assert!(
        err.contains("--prim") && err.contains("--all-meshes"),
        "{err}"
    );

    let run = rigidseg(&["segment", abc, "--prim", "/Nope", "-o", o]);
    assert_clean_failure(
        &run,
        abc,
        &out,
        "no mesh /Nope in the archive; its meshes: /Box/Box",
    );
    let run = rigidseg(&["segment", abc, "--object", "/Box/Box", "-o", o]);
    assert_clean_failure(&run, abc, &out, "not animated");

    // One folder per animated mesh, as for USD, each the same as a single-mesh run.
    let run = rigidseg(&["segment", abc, "--all-meshes", "-o", o, "-q"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    let prims: Vec<&str> = index["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["prim"].as_str().unwrap())
        .collect();
    assert_eq!(prims, ["/BarRig/Bar/Bar", "/TubeRig/Tube/Tube"]);
    for (prim, sub) in [
        ("/TubeRig/Tube/Tube", "TubeRig/Tube/Tube"),
        ("/BarRig/Bar/Bar", "BarRig/Bar/Bar"),
    ] {
        let one = dir.path().join(sub.replace('/', "_"));
        let run = rigidseg(&[
            "segment",
            abc,
            "--object",
            prim,
            "-o",
            one.to_str().unwrap(),
            "-q",
        ]);
        assert!(run.status.success(), "{}", stderr(&run));
        let a = std::fs::read(one.join("face_labels.npy")).unwrap();
        let b = std::fs::read(out.join(sub).join("face_labels.npy")).unwrap();
        assert_eq!(a, b, "{prim}");
    }
}

#[test]
fn subd_is_read_as_its_control_cage() {
    let file = AlembicFile::open(&fixture("several.abc")).unwrap();
    let m = file.choose(Some("/TubeRig/Tube/Tube")).unwrap();
    // The 8-sided tube with 5 cuts: 8 × 7 vertices, 8 × 6 quads + 2 caps (not subdivided).
    assert_eq!((m.schema, m.vertices, m.faces), ("SubD", 56, 50));
}

#[test]
fn changing_topology_names_the_first_sample_that_changes() {
    let abc = fixture("growing.abc");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(&run, "growing.abc", &out, "the topology changes over time");
    assert!(
        stderr(&run).contains("frame 2 (sample 1)"),
        "{}",
        stderr(&run)
    );
}

#[test]
fn hdf5_and_foreign_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let hdf5 = dir.path().join("old.abc");
    let mut bytes = b"\x89HDF\r\n\x1a\n".to_vec();
    bytes.extend([0u8; 600]);
    std::fs::write(&hdf5, &bytes).unwrap();
    let run = rigidseg(&[
        "segment",
        hdf5.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(&run, "old.abc", &out, "HDF5-based Alembic");
    assert!(stderr(&run).contains("re-export it as Ogawa"));

    let text = dir.path().join("notes.abc");
    std::fs::write(&text, vec![7u8; 300]).unwrap();
    let run = rigidseg(&[
        "segment",
        text.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(&run, "notes.abc", &out, "not an Alembic archive");
}

#[test]
fn a_mesh_flag_must_agree_with_the_archive() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let file = AlembicFile::open(&fixture("tube.abc")).unwrap();
    let mesh = file.mesh(file.choose(None).unwrap()).unwrap();
    // The same faces wound the other way (as Blender's OBJ has them) agree ...
    let mut obj = String::new();
    for v in mesh.positions.chunks(3) {
        obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    let faces: Vec<String> = (0..mesh.face_count())
        .map(|f| {
            mesh.face(f)
                .iter()
                .rev()
                .map(|v| (v + 1).to_string())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    let same = dir.path().join("same.obj");
    std::fs::write(&same, format!("{obj}f {}\n", faces.join("\nf "))).unwrap();
    let abc = fixture("tube.abc");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--mesh",
        same.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    // The mesh given is the rest pose (a bind pose the clip need not hold), as for a cache: here
    // the archive's points turned a quarter about x and moved.
    let mut moved_obj = String::new();
    let mut moved = Vec::new();
    for v in mesh.positions.chunks(3) {
        let p = [v[0] + 1.5, -v[2], v[1] - 0.25];
        moved_obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        moved.extend(p);
    }
    let moved_path = dir.path().join("moved.obj");
    std::fs::write(
        &moved_path,
        format!("{moved_obj}f {}\n", faces.join("\nf ")),
    )
    .unwrap();
    let out_moved = dir.path().join("out-moved");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--mesh",
        moved_path.to_str().unwrap(),
        "-o",
        out_moved.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let state = rigidseg::io::state::State::load_dir(&out_moved).unwrap();
    assert_eq!(state.positions, moved);
    assert_eq!(
        state.face_vertices, mesh.face_vertices,
        "the archive's faces"
    );
    let state = rigidseg::io::state::State::load_dir(&out).unwrap();
    assert_eq!(state.positions, mesh.positions);
    // report.json says where the rest pose came from.
    let notes = |dir: &Path| -> String {
        let text = std::fs::read_to_string(dir.join("report.json")).unwrap();
        let report: serde_json::Value = serde_json::from_str(&text).unwrap();
        report["source"]["notes"].to_string()
    };
    assert!(notes(&out_moved).contains("rest pose: ") && notes(&out_moved).contains("moved.obj"));
    let plain = dir.path().join("plain");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "-o",
        plain.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        notes(&plain).contains("rest pose: the archive's first sample"),
        "{}",
        notes(&plain)
    );
    // ... other faces do not.
    let other = dir.path().join("other.obj");
    std::fs::write(&other, format!("{obj}f {}\n", faces[1..].join("\nf "))).unwrap();
    let out2 = dir.path().join("out2");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--mesh",
        other.to_str().unwrap(),
        "-o",
        out2.to_str().unwrap(),
    ]);
    assert_clean_failure(
        &run,
        "other.obj",
        &out2,
        "--mesh disagrees with /TubeRig/Tube/Tube",
    );
    // --object without any Alembic file is a mistake, not ignored.
    let o2 = out2.to_str().unwrap();
    let run = rigidseg(&[
        "segment",
        same.to_str().unwrap(),
        "--object",
        "/Tube",
        "-o",
        o2,
    ]);
    assert_clean_failure(
        &run,
        "--object /Tube",
        &out2,
        "neither the input nor --mesh is one",
    );
}

/// `map` over `ranges` of `abc` into partials, `reduce` them and `segment` the whole archive,
/// each with `mesh` as `--mesh` when given; the reduced and the whole run's folders under `dir`.
fn map_reduce_and_segment(
    abc: &str,
    mesh: Option<&str>,
    ranges: &[&str],
    dir: &Path,
) -> (PathBuf, PathBuf) {
    let run_ok = |args: &[&str]| {
        let mut args = args.to_vec();
        args.extend(mesh.iter().flat_map(|m| ["--mesh", *m]));
        let run = rigidseg(&args);
        assert!(run.status.success(), "{}", stderr(&run));
    };
    let parts = dir.join("parts");
    std::fs::create_dir(&parts).unwrap();
    for (i, range) in ranges.iter().enumerate() {
        let p = parts.join(format!("{i}.rsp"));
        run_ok(&[
            "map",
            abc,
            "--frames",
            range,
            "-q",
            "-o",
            p.to_str().unwrap(),
        ]);
    }
    let reduced = dir.join("reduced");
    let run = rigidseg(&[
        "reduce",
        parts.to_str().unwrap(),
        "--mesh",
        mesh.unwrap_or(abc),
        "-o",
        reduced.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let whole = dir.join("whole");
    run_ok(&["segment", abc, "-q", "-o", whole.to_str().unwrap()]);
    (reduced, whole)
}

/// With a rest pose given (`--mesh`, here the archive's points moved), map on the archive and
/// reduce with that mesh give what segment gives, whether the OBJ is wound as the archive or the
/// other way round (as Blender writes it: reduce takes the archive's winding then).
#[test]
fn map_and_reduce_with_a_rest_pose_are_segment() {
    let dir = tempfile::tempdir().unwrap();
    let abc = fixture("tube.abc");
    let abc = abc.to_str().unwrap();
    let file = AlembicFile::open(&fixture("tube.abc")).unwrap();
    let mesh = file.mesh(file.choose(None).unwrap()).unwrap();
    for reversed in [false, true] {
        let mut obj = String::new();
        for v in mesh.positions.chunks(3) {
            obj += &format!("v {} {} {}\n", v[0] * 1.01, v[1] + 0.1, v[2]);
        }
        for f in 0..mesh.face_count() {
            let mut face: Vec<String> = mesh.face(f).iter().map(|v| (v + 1).to_string()).collect();
            if reversed {
                face.reverse();
            }
            obj += &format!("f {}\n", face.join(" "));
        }
        let case = dir.path().join(format!("case-{reversed}"));
        std::fs::create_dir(&case).unwrap();
        let rest = case.join("rest.obj");
        std::fs::write(&rest, obj).unwrap();
        let (reduced, whole) =
            map_reduce_and_segment(abc, Some(rest.to_str().unwrap()), &["1-6", "7-12"], &case);
        for f in ["face_labels.npy", "vertex_labels.npy"] {
            assert_eq!(
                std::fs::read(reduced.join(f)).unwrap(),
                std::fs::read(whole.join(f)).unwrap(),
                "{f}, reversed {reversed}"
            );
        }
    }
}

#[test]
fn map_and_reduce_read_alembic_like_segment() {
    let dir = tempfile::tempdir().unwrap();
    let abc = fixture("tube.abc");
    let abc = abc.to_str().unwrap();
    let (reduced, whole) = map_reduce_and_segment(abc, None, &["1-6", "5-12"], dir.path());
    assert_eq!(
        std::fs::read(reduced.join("face_labels.npy")).unwrap(),
        std::fs::read(whole.join("face_labels.npy")).unwrap()
    );
    // --frames and --step count in Blender's frame numbers.
    let sel = dir.path().join("sel");
    let run = rigidseg(&[
        "segment",
        abc,
        "--frames",
        "4-10",
        "--step",
        "3",
        "-o",
        sel.to_str().unwrap(),
        "-q",
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(report["source"]["frames"][0]["first"], 4.0);
    assert_eq!(report["source"]["frames"][0]["last"], 10.0);
    assert_eq!(report["source"]["frames_read"], 3);
}

#[test]
fn truncated_archives_fail_with_one_line_everywhere() {
    for name in ["tube.abc", "several.abc"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let n = bytes.len();
        let mut cuts: Vec<usize> = (0..64)
            .chain((64..n).step_by(61))
            .chain(n - 64..n)
            .collect();
        cuts.dedup();
        for cut in cuts {
            let res = std::panic::catch_unwind(|| read_all(name, &bytes[..cut]));
            let res = res.unwrap_or_else(|_| panic!("{name} cut at {cut}: panicked"));
            // Ogawa writes the root group last: any cut loses it or what it points to.
            let err = res.expect_err(&format!("{name} cut at {cut} was read"));
            let msg = err.to_string();
            assert!(
                msg.starts_with(name) && !msg.contains('\n'),
                "cut at {cut}: {msg}"
            );
        }
    }
    // Through the CLI: exit status, one line, nothing written.
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(fixture("tube.abc")).unwrap();
    let cut = dir.path().join("cut.abc");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(&[
        "segment",
        cut.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(
        &run,
        "cut.abc",
        &out,
        "truncated or corrupt Alembic archive",
    );
}

/// xorshift64*: a fixed sequence of mutations.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn mutated_archives_never_panic_and_fail_with_one_line() {
    let bytes = std::fs::read(fixture("several.abc")).unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut failed, mut read) = (0, 0);
    for round in 0..400 {
        let mut m = bytes.clone();
        match round % 4 {
            // A flipped bit anywhere.
            0 => {
                let i = rng.below(m.len());
                m[i] ^= 1 << rng.below(8);
            }
            // A word at an 8-aligned place (offsets, counts, sizes) replaced.
            1 => {
                let i = rng.below(m.len() / 8) * 8;
                let v = match rng.below(3) {
                    0 => rng.next(),
                    1 => rng.next() & 0xffff,
                    _ => u64::MAX - rng.next() % 16,
                };
                let end = (i + 8).min(m.len());
                m[i..end].copy_from_slice(&v.to_le_bytes()[..end - i]);
            }
            // A run of bytes zeroed or set.
            2 => {
                let i = rng.below(m.len());
                let end = (i + 1 + rng.below(64)).min(m.len());
                let v = if rng.below(2) == 0 { 0 } else { 0xff };
                m[i..end].iter_mut().for_each(|b| *b = v);
            }
            // Truncated and mutated.
            _ => {
                let i = rng.below(m.len());
                m[i] = m[i].wrapping_add(1 + rng.below(255) as u8);
                m.truncate(rng.below(m.len()));
            }
        }
        // Any of the meshes, by name, and the whole listing.
        let res = std::panic::catch_unwind(|| -> rigidseg::Result<()> {
            let file = Arc::new(AlembicFile::from_bytes("m.abc", &m)?);
            for info in file.animated().into_iter().cloned().collect::<Vec<_>>() {
                let (_, mut source) = file.open_mesh(&info)?;
                let mut buf = FrameBuf::default();
                for i in 0..source.frame_numbers().len() {
                    source.read_frame(i, &mut buf)?;
                }
            }
            Ok(())
        });
        match res {
            Err(_) => panic!("mutation {round} panicked"),
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(
                    msg.starts_with("m.abc: ") && !msg.contains('\n'),
                    "mutation {round}: {msg}"
                );
                failed += 1;
            }
            Ok(Ok(())) => read += 1,
        }
    }
    eprintln!("{failed} mutations refused, {read} read");
    // Most mutations are caught; flips inside float data are still valid archives.
    assert!(failed > 100 && read > 10, "{failed} failed, {read} read");
}

#[test]
fn points_that_change_size_midway_are_named_by_frame() {
    // Shrink the last stored P sample (16-byte digest + 156 xyz) by one point: the faces still
    // agree, so the archive opens, and the stream stops at the first frame reading that sample.
    let mut bytes = std::fs::read(fixture("tube.abc")).unwrap();
    let size = (16u64 + 12 * 156).to_le_bytes();
    let at = bytes.windows(8).rposition(|w| w == size).unwrap();
    bytes[at..at + 8].copy_from_slice(&(16u64 + 12 * 155).to_le_bytes());
    let dir = tempfile::tempdir().unwrap();
    let abc = dir.path().join("shrunk.abc");
    std::fs::write(&abc, &bytes).unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(
        &run,
        "shrunk.abc: /TubeRig/Tube/Tube",
        &out,
        "the topology changes over time: frame 10 (sample 9)",
    );
}

#[test]
fn farm_jobs_pass_the_object_to_every_task() {
    let dir = tempfile::tempdir().unwrap();
    let abc = fixture("several.abc");
    let spec = rigidseg::farm::JobSpec {
        name: "bar".into(),
        rigidseg: env!("CARGO_BIN_EXE_rigidseg").into(),
        cache: vec![abc.clone()],
        mesh: abc.clone(),
        object: Some("/BarRig/Bar/Bar".into()),
        together: false,
        paper: false,
        no_weld: false,
        segments: None,
        frames: (1, 8),
        chunk: 3,
        jobdir: dir.path().to_path_buf(),
        threads: Some(1),
        show: "testing".into(),
        shot: "default".into(),
        user: "render".into(),
    };
    std::fs::create_dir_all(spec.partials_dir()).unwrap();
    for (a, b) in spec.chunks() {
        let args = spec.map_args(&a.to_string(), &b.to_string(), true);
        assert!(
            args.contains(&"--object=/BarRig/Bar/Bar".to_string()),
            "{args:?}"
        );
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let run = rigidseg(&refs);
        assert!(run.status.success(), "{}", stderr(&run));
    }
    let args = spec.reduce_args();
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = rigidseg(&refs);
    assert!(run.status.success(), "{}", stderr(&run));
    let whole = dir.path().join("whole");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--prim",
        "/BarRig/Bar/Bar",
        "-o",
        whole.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(
        std::fs::read(spec.result_dir().join("face_labels.npy")).unwrap(),
        std::fs::read(whole.join("face_labels.npy")).unwrap()
    );
}

#[test]
fn subframe_samples_keep_the_scenes_frame_numbers() {
    // Frames 101-104 at 30 fps, two geometry samples per frame.
    let file = Arc::new(AlembicFile::open(&fixture("subframes.abc")).unwrap());
    let m = file.choose(None).unwrap().clone();
    let (_, source) = file.open_mesh(&m).unwrap();
    let expected: Vec<f64> = (0..8).map(|i| 101.0 + 0.5 * i as f64).collect();
    assert_eq!(source.frame_numbers(), expected.as_slice());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let abc = fixture("subframes.abc");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--frames",
        "102-103",
        "-o",
        out.to_str().unwrap(),
        "-q",
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let frames = &report["source"]["frames"][0];
    assert_eq!(
        (
            frames["first"].as_f64(),
            frames["last"].as_f64(),
            frames["step"].as_f64()
        ),
        (Some(102.0), Some(103.0), Some(0.5))
    );
}

#[test]
fn all_meshes_skips_static_meshes_and_changing_topology() {
    let abc = fixture("mixed.abc");
    let abc = abc.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(&[
        "segment",
        abc,
        "--all-meshes",
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let grow =
        "topology changes over time (.faceCounts differs from frame 1 at frame 2 (sample 1))";
    assert!(
        stderr(&run).contains(&format!("rigidseg: skipped /Grow/Grow: {grow}")),
        "{}",
        stderr(&run)
    );
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    assert_eq!(index["meshes"].as_array().unwrap().len(), 1, "{index}");
    assert_eq!(index["meshes"][0]["prim"], "/BarRig/Bar/Bar");
    assert!(out.join("BarRig/Bar/Bar/face_labels.npy").is_file());
    let skipped: Vec<(&str, &str)> = index["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["prim"].as_str().unwrap(), s["why"].as_str().unwrap()))
        .collect();
    assert_eq!(
        skipped,
        [
            ("/Box/Box", "not animated (its points have one sample)"),
            ("/Grow/Grow", grow),
        ]
    );
    // No mesh left: one line, nothing written.
    let growing = fixture("growing.abc");
    let out2 = dir.path().join("out2");
    let run = rigidseg(&[
        "segment",
        growing.to_str().unwrap(),
        "--all-meshes",
        "-o",
        out2.to_str().unwrap(),
    ]);
    assert_clean_failure(
        &run,
        "growing.abc",
        &out2,
        "no mesh left to segment: /Grow/Grow: topology changes over time",
    );
}

/// Writes the archive's mesh as OBJ poses, one per sample, with `faces` as the face records.
fn poses_of(archive: &Path, dir: &Path, faces: &[Vec<u32>]) -> Vec<String> {
    let file = Arc::new(AlembicFile::open(archive).unwrap());
    let m = file.choose(None).unwrap().clone();
    let (_, mut source) = file.open_mesh(&m).unwrap();
    let mut buf = FrameBuf::default();
    let records: String = faces
        .iter()
        .map(|f| {
            let f: Vec<String> = f.iter().map(|v| (v + 1).to_string()).collect();
            format!("f {}\n", f.join(" "))
        })
        .collect();
    std::fs::create_dir_all(dir).unwrap();
    (0..source.frame_numbers().len())
        .map(|i| {
            source.read_frame(i, &mut buf).unwrap();
            let mut obj = String::new();
            for v in buf.as_slice().chunks(3) {
                obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
            }
            let p = dir.join(format!("pose-{i:02}.obj"));
            std::fs::write(&p, obj + &records).unwrap();
            p.to_str().unwrap().to_string()
        })
        .collect()
}

#[test]
fn motion_checks_an_archives_faces_against_outdir() {
    let abc = fixture("tube.abc");
    let dir = tempfile::tempdir().unwrap();
    let file = AlembicFile::open(&abc).unwrap();
    let mesh = file.mesh(file.choose(None).unwrap()).unwrap();
    let faces: Vec<Vec<u32>> = (0..mesh.face_count())
        .map(|f| mesh.face(f).to_vec())
        .collect();
    let motion = |poses: &[String], name: &str| {
        let out = dir.path().join(name);
        let mut args = vec!["segment".to_string()];
        args.extend(poses.iter().cloned());
        args.extend(["-o".into(), out.to_str().unwrap().into(), "-q".into()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let run = rigidseg(&args);
        assert!(run.status.success(), "{}", stderr(&run));
        let run = rigidseg(&["motion", out.to_str().unwrap(), abc.to_str().unwrap(), "-q"]);
        (out, run)
    };
    // The same faces wound the other way (Blender's OBJ of its Alembic): accepted.
    let reversed: Vec<Vec<u32>> = faces
        .iter()
        .map(|f| f.iter().rev().copied().collect())
        .collect();
    let (out, run) = motion(
        &poses_of(&abc, &dir.path().join("rev"), &reversed),
        "rev-out",
    );
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(out.join("motion.npy").is_file());
    // Two faces in the other order: the labels would land on other faces; refused, one line.
    let mut swapped = faces.clone();
    swapped.swap(0, 1);
    let (out, run) = motion(
        &poses_of(&abc, &dir.path().join("swap"), &swapped),
        "swap-out",
    );
    let err = stderr(&run);
    assert!(!run.status.success(), "succeeded: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("tube.abc: /TubeRig/Tube/Tube: its faces differ from the mesh segmented in OUTDIR (face 0 has other vertices)"),
        "{err}"
    );
    assert!(!out.join("motion.npy").exists());
}

/// `segment --preview` on an archive writes the picture `preview` draws from the folder (was
/// refused: "not with USD stages or Alembic archives").
#[test]
fn segment_preview_of_an_archive_is_the_folders_preview() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (o, again) = (out.to_str().unwrap(), dir.path().join("again.png"));
    let abc = fixture("tube.abc");
    let run = rigidseg(&["segment", abc.to_str().unwrap(), "-o", o, "-q", "--preview"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let run = rigidseg(&["preview", o, "-o", again.to_str().unwrap(), "-q"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let pixels = |path: &Path| {
        let bytes = std::fs::read(path).unwrap();
        let mut reader = png::Decoder::new(&bytes[..]).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    };
    let (w, h, written) = pixels(&out.join("preview.png"));
    assert_eq!((w, h), (1600, 600));
    let panels = 3
        * 1600
        * rigidseg::view::preview::Layout::new(1600, 600, 3)
            .unwrap()
            .panel_height();
    assert_eq!(written[..panels], pixels(&again).2[..panels]);
}

/// `--usd-out` and `--dump` on an archive say what to do instead, in one line, before anything
/// is read or written.
#[test]
fn usd_flags_on_an_archive_say_what_to_do() {
    let abc = fixture("tube.abc");
    let abc = abc.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let layer = dir.path().join("labels.usda");
    let run = rigidseg(&[
        "segment",
        abc,
        "-o",
        o,
        "--usd-out",
        layer.to_str().unwrap(),
    ]);
    assert_clean_failure(&run, abc, &out, "segment it without --usd-out");
    assert!(
        stderr(&run).contains("bpy.ops.wm.usd_export"),
        "{}",
        stderr(&run)
    );
    assert!(!layer.exists());
    let run = rigidseg(&["segment", abc, "-o", o, "--dump", "-"]);
    assert_clean_failure(&run, abc, &out, "drop --dump");
}
