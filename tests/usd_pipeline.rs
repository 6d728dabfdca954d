//! USD end to end with real usd-core: stages built here, segmented through usd_dump.py's pipe,
//! the labels layer reopened and checked.

mod usd_support;

use rigidseg::synth::part_agreement;
use std::process::{Command, Stdio};
use usd_support::*;

#[test]
fn quad_mesh_stage_to_labels_layer() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(dir.path(), "anim.usdc", &anim, &polygons(&anim), &[], &[]);
    let before = std::fs::read(&stage).unwrap();
    let (out, layer) = (dir.path().join("out"), dir.path().join("labels.usda"));
    let run = rigidseg(args![
        &stage,
        "--prim",
        BODY,
        "-o",
        &out,
        "--usd-out",
        &layer,
        "--subsets",
        "-q"
    ]);
    ok(&run);

    let faces: Vec<u32> = labels(&out, "face_labels.npy")
        .iter()
        .map(|&l| l as u32)
        .collect();
    let (worst, one_to_one) = part_agreement(&anim, &faces);
    assert!(
        one_to_one && worst > 0.95,
        "parts recovered: {worst} {one_to_one}"
    );
    let rep = report(&out);
    assert_eq!(rep["source"]["format"], "usd-dump");
    assert_eq!(
        rep["source"]["frames"][0]["first"], FIRST_TIME,
        "frames are numbered by time code"
    );
    assert_eq!(rep["source"]["frames"][0]["count"], FRAMES);
    assert_layer_matches(&inspect(&layer, &[BODY])[BODY], &out, true);
    let text = std::fs::read_to_string(&layer).unwrap();
    assert!(
        text.contains("subLayers = [") && text.contains("@./anim.usdc@"),
        "sublayers the source by relative path"
    );
    assert_eq!(
        std::fs::read(&stage).unwrap(),
        before,
        "the source is never modified"
    );
}

/// `python scripts/usd_dump.py ... | rigidseg segment --dump -` gives the labels of the same
/// frames given as OBJ files, also for a time-code range.
#[test]
fn dump_pipe_matches_the_same_frames_as_obj() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(dir.path(), "anim.usda", &anim, &polygons(&anim), &[], &[]);
    let objs: Vec<_> = (0..FRAMES)
        .map(|t| {
            let p = dir.path().join(format!("pose{t:02}.obj"));
            std::fs::write(&p, anim.obj_text(&anim.frame(t))).unwrap();
            p
        })
        .collect();
    for (frames, first, last) in [(None, 0, FRAMES - 1), (Some("103-110"), 2, 9)] {
        let usd_out = dir.path().join(format!("usd-{first}"));
        let mut dump = Command::new(python());
        dump.arg(crate_dir().join("scripts/usd_dump.py"))
            .arg(&stage)
            .args(["--prim", BODY])
            .stdout(Stdio::piped());
        if let Some(f) = frames {
            dump.args(["--frames", f]);
        }
        let mut dump = dump.spawn().unwrap();
        let seg = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
            .args(["segment", "--dump", "-", "-q", "-o"])
            .arg(&usd_out)
            .stdin(dump.stdout.take().unwrap())
            .output()
            .unwrap();
        assert!(dump.wait().unwrap().success());
        ok(&seg);

        let obj_out = dir.path().join(format!("obj-{first}"));
        let mut obj_args = vec![
            "segment".into(),
            "-q".into(),
            "-o".into(),
            obj_out.clone().into_os_string(),
        ];
        obj_args.extend(
            objs[first..=last]
                .iter()
                .map(|p| p.clone().into_os_string()),
        );
        ok(&Command::new(env!("CARGO_BIN_EXE_rigidseg"))
            .args(&obj_args)
            .output()
            .unwrap());

        assert_eq!(
            labels(&usd_out, "face_labels.npy"),
            labels(&obj_out, "face_labels.npy")
        );
        assert_eq!(
            labels(&usd_out, "vertex_labels.npy"),
            labels(&obj_out, "vertex_labels.npy")
        );
        let frames = &report(&usd_out)["source"]["frames"][0];
        assert_eq!(
            (frames["first"].as_f64(), frames["count"].as_u64()),
            (
                Some(FIRST_TIME + first as f64),
                Some((last - first + 1) as u64)
            )
        );
    }
}

/// Three segments, and each joint's faces exactly one of them (the test rig is bound rigidly,
/// ring by ring).
fn assert_one_segment_per_joint(out: &std::path::Path, face_joint: &[u32]) {
    let faces = labels(out, "face_labels.npy");
    assert_eq!(report(out)["segments"], 3, "three joints, three parts");
    for j in 0..3 {
        let mut segs: Vec<i64> = (0..faces.len())
            .filter(|&f| face_joint[f] == j)
            .map(|f| faces[f])
            .collect();
        segs.dedup();
        assert_eq!(segs.len(), 1, "joint {j} spans segments {segs:?}");
    }
}

#[test]
fn skinned_character_is_baked_and_split_at_its_joints() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, face_joint) = skel_stage(dir.path());
    let before = std::fs::read(&stage).unwrap();
    let (out, layer) = (dir.path().join("out"), dir.path().join("labels.usdc"));
    ok(&rigidseg(args![
        &stage,
        "--prim",
        "/World/Rig/Body",
        "-o",
        &out,
        "--usd-out",
        &layer,
        "-q"
    ]));
    assert_one_segment_per_joint(&out, &face_joint);
    assert_layer_matches(
        &inspect(&layer, &["/World/Rig/Body"])["/World/Rig/Body"],
        &out,
        false,
    );
    assert_eq!(
        std::fs::read(&stage).unwrap(),
        before,
        "baking went to the session layer, not the source"
    );
}

#[test]
fn a_level_asked_for_is_the_layers_labels() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, _) = skel_stage(dir.path());
    let (out, layer) = (dir.path().join("out"), dir.path().join("labels.usda"));
    let prim = "/World/Rig/Body";
    ok(&rigidseg(args![
        &stage,
        "--prim",
        prim,
        "-o",
        &out,
        "--segments",
        "5",
        "--usd-out",
        &layer,
        "-q"
    ]));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["level"]["segments"], 5);
    assert_layer_matches(&inspect(&layer, &[prim])[prim], &out, false);
    // The same labels as relabelling the automatic run.
    let plain = dir.path().join("plain");
    ok(&rigidseg(args![&stage, "--prim", prim, "-o", &plain, "-q"]));
    ok(&Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(["relabel", "--segments", "5", "-q"])
        .arg(&plain)
        .output()
        .unwrap());
    for name in ["face_labels.npy", "vertex_labels.npy"] {
        assert_eq!(
            std::fs::read(out.join(name)).unwrap(),
            std::fs::read(plain.join(name)).unwrap(),
            "{name}"
        );
    }
}

/// Tube caps as n-gons, some faces marked as holes: one label per USD face, holes included.
#[test]
fn ngons_and_holes_get_one_label_per_usd_face() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let mut polys = polygons(&anim);
    let sides = 10u32;
    let last_ring = anim.mesh.vertex_count() as u32 - sides;
    polys.push((0..sides).rev().collect());
    polys.push((last_ring..last_ring + sides).collect());
    let holes = [3, 40, polys.len() as i32 - 1];
    let stage = mesh_stage(dir.path(), "holes.usda", &anim, &polys, &holes, &[]);
    let (out, layer) = (dir.path().join("out"), dir.path().join("labels.usda"));
    ok(&rigidseg(args![
        &stage,
        "--prim",
        BODY,
        "-o",
        &out,
        "--usd-out",
        &layer,
        "--subsets",
        "-q"
    ]));
    let info = &inspect(&layer, &[BODY])[BODY];
    assert_eq!(ints(&info["holes"]), holes.map(i64::from).to_vec());
    assert_eq!(info["faces"].as_u64().unwrap() as usize, polys.len());
    assert_layer_matches(info, &out, true);
    let notes = report(&out)["source"]["notes"].to_string();
    assert!(notes.contains("3 hole faces"), "{notes}");
    // The caps move with the end links: each shares a segment with the quads beside it.
    let faces = labels(&out, "face_labels.npy");
    assert_eq!(faces[polys.len() - 2], faces[0]);
    assert_eq!(faces[polys.len() - 1], faces[anim.mesh.face_count() - 1]);
}

#[test]
fn all_meshes_writes_one_folder_and_one_over_per_animated_prim() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "two.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second", "--static-prop"],
    );
    let (out, layer) = (dir.path().join("out"), dir.path().join("labels.usda"));
    ok(&rigidseg(args![
        &stage,
        "--all-meshes",
        "-o",
        &out,
        "--usd-out",
        &layer,
        "--reference",
        "--subsets",
        "-q"
    ]));
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    let prims: Vec<&str> = index["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["prim"].as_str().unwrap())
        .collect();
    assert_eq!(
        prims,
        vec![BODY, TWIN],
        "the unanimated /World/Prop is skipped"
    );
    let (body, twin) = (out.join("World/Char/Body"), out.join("World/Char/Twin"));
    assert_eq!(
        labels(&body, "face_labels.npy"),
        labels(&twin, "face_labels.npy"),
        "same motion, same parts"
    );
    let info = inspect(&layer, &[BODY, TWIN]);
    assert_layer_matches(&info[BODY], &body, true);
    assert_layer_matches(&info[TWIN], &twin, true);
    let text = std::fs::read_to_string(&layer).unwrap();
    assert!(
        text.contains("references = @./two.usda@</World>") && !text.contains("subLayers"),
        "references the source"
    );
}

/// A joint the clip never moves (a game character's planted leg while it looks around) is a part
/// by the bind pose, the rest pose of a UsdSkel mesh; with the first frame as the rest pose
/// (`usd_dump.py --no-bind-pose`) it moves with its parent.
#[test]
fn all_meshes_skips_a_mesh_whose_topology_changes_and_segments_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "three.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second", "--static-prop", "--changing-topology"],
    );
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--all-meshes", "-o", &out, "-q"]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains(&format!(
            "usd_dump.py: skipped {BODY}: topology changes over time (faceVertexCounts at time 112 differs from time 101)"
        )),
        "{err}"
    );
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    let prims: Vec<&str> = index["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["prim"].as_str().unwrap())
        .collect();
    assert_eq!(prims, vec![TWIN]);
    let skipped: Vec<(&str, &str)> = index["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m["prim"].as_str().unwrap(), m["why"].as_str().unwrap()))
        .collect();
    assert_eq!(
        skipped,
        vec![
            (
                BODY,
                "topology changes over time (faceVertexCounts at time 112 differs from time 101)"
            ),
            (
                "/World/Prop",
                "not animated (its points have no time samples)"
            ),
        ]
    );
    assert!(out.join("World/Char/Twin/face_labels.npy").is_file());
    assert!(!out.join("World/Char/Body").exists());
}

/// A mesh whose point count changes part-way (a cache that grows a vertex at the last frame)
/// is skipped by `--all-meshes` like one whose faces change, before a byte of it is streamed;
/// on its own it fails with one line and nothing written.
#[test]
fn all_meshes_skips_a_mesh_whose_point_count_changes_and_segments_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "points.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second", "--changing-points"],
    );
    let vertices = anim.mesh.vertex_count();
    let why = format!(
        "topology changes over time ({} points at time 112, {vertices} at time 101)",
        vertices + 1
    );
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--all-meshes", "-o", &out, "-q"]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains(&format!("usd_dump.py: skipped {BODY}: {why}")),
        "{err}"
    );
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    assert_eq!(index["meshes"].as_array().unwrap().len(), 1, "{index}");
    assert_eq!(index["meshes"][0]["prim"], TWIN, "{index}");
    assert_eq!(
        index["skipped"],
        serde_json::json!([{ "prim": BODY, "why": why }]),
        "{index}"
    );
    assert!(out.join("World/Char/Twin/face_labels.npy").is_file());
    assert!(!out.join("World/Char/Body").exists());

    // The mesh on its own: one line naming the stage, the mesh and the change; nothing written.
    let alone = dir.path().join("alone");
    let run = rigidseg(args![&stage, "--prim", BODY, "-o", &alone, "-q"]);
    let line = error_line(&run);
    for want in [stage.to_str().unwrap(), BODY, why.as_str()] {
        assert!(line.contains(want), "{line:?} should mention {want:?}");
    }
    assert_nothing_written(&alone);
}

#[test]
fn a_joint_the_clip_holds_still_is_a_part_by_the_bind_pose() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, face_joint) = skel_stage_with(dir.path(), "held.usda", &["--held"]);
    let out = dir.path().join("out");
    ok(&rigidseg(args![
        &stage,
        "--prim",
        "/World/Rig/Body",
        "-o",
        &out,
        "-q"
    ]));
    assert_one_segment_per_joint(&out, &face_joint);
    let notes = report(&out)["source"]["notes"].to_string();
    assert!(notes.contains("bind pose"), "{notes}");
    assert_eq!(report(&out)["usd"]["up_axis"], "Y");

    let first = dir.path().join("first");
    let mut dump = Command::new(python())
        .arg(crate_dir().join("scripts/usd_dump.py"))
        .arg(&stage)
        .args(["--prim", "/World/Rig/Body", "--no-bind-pose"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    ok(&Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(["segment", "--dump", "-", "-q", "-o"])
        .arg(&first)
        .stdin(dump.stdout.take().unwrap())
        .output()
        .unwrap());
    assert!(dump.wait().unwrap().success());
    assert_eq!(report(&first)["segments"], 2, "the held joint rides along");
    assert!(!report(&first)["source"]["notes"]
        .to_string()
        .contains("bind pose"));
}

/// The bind pose is in the space UsdSkel.BakeSkinning writes the frames in: with the skeleton
/// moved, turned and scaled, the mesh moved and a geomBindTransform, the stream's rest pose is
/// the baked frame at the time code whose pose is the bind pose.
#[test]
fn the_bind_pose_is_in_the_baked_frames_space() {
    use rigidseg::source::dump::{lock, DumpSource, DumpStream};
    use rigidseg::source::{FrameBuf, FrameSource};
    use std::sync::{Arc, Mutex};
    let dir = tempfile::tempdir().unwrap();
    let (stage, _) = skel_stage_with(dir.path(), "placed.usda", &["--placed"]);
    let dump = Command::new(python())
        .arg(crate_dir().join("scripts/usd_dump.py"))
        .arg(&stage)
        .args(["--prim", "/World/Rig/Body"])
        .output()
        .unwrap();
    ok(&dump);
    let stream = Arc::new(Mutex::new(DumpStream::new(
        "placed.dump",
        Box::new(std::io::Cursor::new(dump.stdout)),
    )));
    let header = lock(&stream).next_header().unwrap().unwrap();
    let rest = header.rest.clone().expect("a bind pose");
    let mut source = DumpSource::new(stream.clone(), &header);
    let mut buf = FrameBuf::default();
    source.read_frame(0, &mut buf).unwrap();
    let at_bind = buf.as_slice();
    assert_eq!(header.time_codes[0], 1.0);
    let extent = at_bind.iter().fold(0f32, |m, p| m.max(p.abs()));
    assert!(extent > 3.0, "the skeleton's transform moved the points");
    let worst = rest
        .iter()
        .zip(at_bind)
        .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        worst <= 1e-5 * extent,
        "rest against baked bind frame: {worst}"
    );
    // The next frame bends away from it.
    source.read_frame(1, &mut buf).unwrap();
    let moved = rest
        .iter()
        .zip(buf.as_slice())
        .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(moved > 0.1, "{moved}");
}

/// Blender's "convert orientation" export keeps the points Z-up and turns a parent Y-up: the
/// mesh's own Z axis is the one drawn upright (it was drawn lying on its side).
#[test]
fn a_z_up_mesh_under_a_parent_turned_y_up_is_drawn_upright() {
    let dir = tempfile::tempdir().unwrap();
    let up_axis = |name: &str, flags: &[&str]| {
        let (stage, _) = skel_stage_with(dir.path(), &format!("{name}.usda"), flags);
        let out = dir.path().join(name);
        ok(&rigidseg(args![
            &stage,
            "--prim",
            "/World/Rig/Body",
            "-o",
            &out,
            "-q"
        ]));
        report(&out)["usd"]["up_axis"].clone()
    };
    assert_eq!(up_axis("turned", &["--turned-up"]), "Z");
    assert_eq!(up_axis("plain", &[]), "Y");
}

/// A Z-up stage (Blender's exports) is drawn Z-up by `preview` and `view` without `--up`: the
/// report names the mesh's axis that points up in the stage.
#[test]
fn a_z_up_stage_is_drawn_z_up() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, _) = skel_stage_with(dir.path(), "z.usda", &["--z-up"]);
    let out = dir.path().join("out");
    ok(&rigidseg(args![
        &stage,
        "--prim",
        "/World/Rig/Body",
        "-o",
        &out,
        "-q"
    ]));
    assert_eq!(report(&out)["usd"]["up_axis"], "Z");
    let picture = |name: &str, up: Option<&str>| {
        let png = dir.path().join(name);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_rigidseg"));
        cmd.args(["preview", "-q", "--size", "300x120", "-o"])
            .arg(&png)
            .arg(&out);
        if let Some(axis) = up {
            cmd.args(["--up", axis]);
        }
        ok(&cmd.output().unwrap());
        std::fs::read(png).unwrap()
    };
    let default = picture("default.png", None);
    assert_eq!(default, picture("z.png", Some("z")));
    assert_ne!(default, picture("y.png", Some("y")));
    let page = dir.path().join("view.html");
    ok(&Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(["view", "-q", "-o"])
        .arg(&page)
        .arg(&out)
        .output()
        .unwrap());
    let html = std::fs::read_to_string(page).unwrap();
    assert!(
        html.contains("\"up\":[0.0,0.0,1.0]"),
        "the page turns about z"
    );
}

/// The RGB pixels of a PNG and its size.
fn decode(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let mut reader = png::Decoder::new(bytes).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// `segment --preview` on a stage writes the picture `preview` draws from the folder, upright
/// along the stage's axis (was refused: "not with USD stages"); with --all-meshes one in each
/// mesh's folder, and a run without --preview removes them with the other stale outputs.
#[test]
fn segment_preview_of_a_stage_is_the_folders_preview() {
    let dir = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_rigidseg");
    let (stage, _) = skel_stage_with(dir.path(), "z.usda", &["--z-up"]);
    let out = dir.path().join("out");
    let prim = "/World/Rig/Body";
    ok(&rigidseg(args![
        &stage,
        "--prim",
        prim,
        "-o",
        &out,
        "-q",
        "--preview"
    ]));
    let picture = |name: &str, up: &[&str]| {
        let png = dir.path().join(name);
        let mut cmd = Command::new(exe);
        cmd.args(["preview", "-q", "-o"])
            .arg(&png)
            .arg(&out)
            .args(up);
        ok(&cmd.output().unwrap());
        decode(&std::fs::read(png).unwrap())
    };
    let (w, h, written) = decode(&std::fs::read(out.join("preview.png")).unwrap());
    assert_eq!((w, h), (1600, 600));
    let panels = 3
        * 1600
        * rigidseg::view::preview::Layout::new(1600, 600, 3)
            .unwrap()
            .panel_height();
    assert_eq!(written[..panels], picture("again.png", &[]).2[..panels]);
    assert_ne!(
        written[..panels],
        picture("y.png", &["--up", "y"]).2[..panels],
        "drawn Z-up, as the stage is"
    );

    let anim = quad_anim();
    let two = mesh_stage(
        dir.path(),
        "two.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second"],
    );
    let all = dir.path().join("all");
    ok(&rigidseg(args![
        &two,
        "--all-meshes",
        "-o",
        &all,
        "-q",
        "--preview"
    ]));
    for sub in ["World/Char/Body", "World/Char/Twin"] {
        let (w, h, _) = decode(&std::fs::read(all.join(sub).join("preview.png")).unwrap());
        assert_eq!((w, h), (1600, 600), "{sub}");
    }
    assert!(!all.join("preview.png").exists());
    ok(&rigidseg(args![&two, "--all-meshes", "-o", &all, "-q"]));
    for sub in ["World/Char/Body", "World/Char/Twin"] {
        assert!(!all.join(sub).join("preview.png").exists(), "stale {sub}");
        assert!(all.join(sub).join("face_labels.npy").exists());
    }
}

/// Two meshes skinned to one skeleton (a body and its hat) are segmented one by one with
/// `--all-meshes`, and usd_dump.py says so with the way to segment them together (`--together`).
#[test]
fn all_meshes_says_when_meshes_share_a_skeleton() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, _) = skel_stage_with(dir.path(), "hat.usda", &["--hat"]);
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--all-meshes", "-o", &out, "-q"]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("usd_dump.py: note: 2 meshes are skinned to /World/Rig/Skel (/World/Rig/Body, /World/Rig/Hat): each is segmented on its own")
            && err.contains("to segment the character as one, use --together instead"),
        "{err}"
    );
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    assert_eq!(
        index["meshes"].as_array().map(|m| m.len()),
        Some(2),
        "{index}"
    );
    // One mesh: no note.
    let (single, _) = skel_stage_with(dir.path(), "single.usda", &[]);
    let one = dir.path().join("one");
    let alone = rigidseg(args![&single, "--all-meshes", "-o", &one, "-q"]);
    ok(&alone);
    assert!(!String::from_utf8_lossy(&alone.stderr).contains("note:"));
}

/// A mesh moved only by its transforms (a robot's rigid piece under an animated Xform) is
/// skipped by `--all-meshes`, with the reason saying it moves as one rigid part.
#[test]
fn all_meshes_says_a_mesh_moved_by_its_transforms_is_one_rigid_part() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "held.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--moving-prop", "--static-prop"],
    );
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--all-meshes", "-o", &out, "-q"]);
    ok(&run);
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    let skipped: Vec<(&str, &str)> = index["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m["prim"].as_str().unwrap(), m["why"].as_str().unwrap()))
        .collect();
    assert!(
        skipped.contains(&(
            "/World/Holder/Prop",
            "not animated (its points have no time samples; it moves by its transforms, as one rigid part)"
        )),
        "{skipped:?}"
    );
    assert!(
        skipped.contains(&(
            "/World/Prop",
            "not animated (its points have no time samples)"
        )),
        "{skipped:?}"
    );
}
