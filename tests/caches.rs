//! Animation caches (PC2, MDD, EXR vertex textures) through `rigidseg segment`: each format read
//! back gives the same labels as the same frames given as OBJ poses; bad caches fail cleanly.

mod cache_writers;
mod common;

use cache_writers as w;
use common::*;
use exr::prelude::{AttributeValue, Blocks, Compression, Encoding, LineOrder, Vec2};
use rigidseg::synth::Articulated;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

struct Fixture {
    dir: tempfile::TempDir,
    anim: Articulated,
    rest: PathBuf,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let anim = chain(3);
        let rest = dir.path().join("rest.obj");
        std::fs::write(&rest, anim.obj_text(&anim.mesh.positions)).unwrap();
        Fixture { dir, anim, rest }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Runs `segment` on OBJ poses of `frames`; returns the face labels.
    fn obj_labels(&self, frames: &[Vec<f32>]) -> Vec<i64> {
        let dir = self.path(&format!("poses-{}", rand_name()));
        std::fs::create_dir_all(&dir).unwrap();
        let poses = write_poses(&dir, &self.anim, frames);
        let out = dir.join("out");
        let mut args = vec!["segment", "--mesh", s(&self.rest), "-o", s(&out), "-q"];
        args.extend(poses.iter().map(|p| s(p)));
        let r = rigidseg(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        read_labels(&out.join("face_labels.npy"))
    }

    /// Runs `segment CACHE --mesh rest.obj` with extra flags; returns face labels and report.
    fn cache_labels(&self, cache: &Path, flags: &[&str]) -> (Vec<i64>, Value) {
        let out = self.path(&format!("out-{}", rand_name()));
        let mut args = vec![
            "segment",
            s(cache),
            "--mesh",
            s(&self.rest),
            "-o",
            s(&out),
            "-q",
        ];
        args.extend_from_slice(flags);
        let r = rigidseg(&args);
        assert!(
            r.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        let report: Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        (read_labels(&out.join("face_labels.npy")), report)
    }
}

fn rand_name() -> String {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    N.fetch_add(1, Ordering::Relaxed).to_string()
}

fn assert_read(report: &Value, format: &str, frames: usize) {
    let src = &report["source"];
    assert_eq!(src["format"], format, "{src}");
    assert_eq!(src["frames_read"], frames, "{src}");
    assert!(src["bytes_read"].as_u64().unwrap() > 0, "{src}");
    assert!(src["frames_per_second"].as_f64().unwrap() > 0.0, "{src}");
    assert!(
        src["arc_updates_per_second"].as_f64().unwrap() > 0.0,
        "{src}"
    );
}

#[test]
fn pc2_and_mdd_give_the_same_labels_as_obj() {
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 12);
    let truth = fx.obj_labels(&frames);
    assert_eq!(truth.iter().max(), Some(&2), "the fixture has three parts");

    let pc2 = fx.path("anim.pc2");
    w::pc2(&pc2, &frames, 1.0, 1.0);
    let (labels, report) = fx.cache_labels(&pc2, &[]);
    assert_eq!(labels, truth);
    assert_read(&report, "pc2", 12);
    let header = 32 + 12 * fx.anim.mesh.vertex_count() * 12;
    assert_eq!(report["source"]["bytes_read"], header);

    let mdd = fx.path("anim.mdd");
    w::mdd(&mdd, &frames, None);
    let (labels, report) = fx.cache_labels(&mdd, &[]);
    assert_eq!(labels, truth);
    assert_read(&report, "mdd", 12);
    let notes = report["source"]["notes"].to_string();
    assert!(
        notes.contains("from the stored times") && notes.contains("0-11"),
        "{notes}"
    );

    // Older Blender: one uncounted rest frame first. A far-off rest pose would wreck the
    // labels if it were read as a frame.
    let mdd = fx.path("rest.mdd");
    let wild: Vec<f32> = fx
        .anim
        .mesh
        .positions
        .iter()
        .enumerate()
        .map(|(i, x)| x * (1.0 + (i % 7) as f32))
        .collect();
    w::mdd(&mdd, &frames, Some(&wild));
    let (labels, report) = fx.cache_labels(&mdd, &[]);
    assert_eq!(labels, truth);
    assert_read(&report, "mdd", 12);
    let notes = report["source"]["notes"].to_string();
    assert!(notes.contains("rest frame"), "{notes}");

    // --format agrees with detection.
    let (labels, _) = fx.cache_labels(&mdd, &["--format", "mdd"]);
    assert_eq!(labels, truth);
}

#[test]
fn exr_textures_give_the_same_labels_as_obj() {
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 10);
    let n = fx.anim.mesh.vertex_count();
    let truth = fx.obj_labels(&frames);

    // Float, one row per frame.
    let wide = fx.path("wide.exr");
    w::vat(
        &wide,
        &frames,
        &w::Vat {
            width: n,
            ..Default::default()
        },
    );
    let (labels, report) = fx.cache_labels(&wide, &[]);
    assert_eq!(labels, truth);
    assert_read(&report, "exr", 10);

    // Float, wrapped onto several rows, ZIP-compressed in 16-line blocks spanning frames.
    let wrapped = fx.path("wrapped.exr");
    let zip = Encoding {
        compression: Compression::ZIP16,
        ..Encoding::UNCOMPRESSED
    };
    w::vat(
        &wrapped,
        &frames,
        &w::Vat {
            width: 100,
            encoding: zip,
            ..Default::default()
        },
    );
    let (labels, report) = fx.cache_labels(&wrapped, &[]);
    assert_eq!(labels, truth);
    assert!(report["source"]["notes"]
        .to_string()
        .contains(&format!("{} rows per frame", n.div_ceil(100))));

    // Tiled, decreasing line order: blocks arrive out of frame order.
    let tiled = fx.path("tiled.exr");
    let tiles = Encoding {
        compression: Compression::RLE,
        blocks: Blocks::Tiles(Vec2(16, 8)),
        line_order: LineOrder::Decreasing,
    };
    w::vat(
        &tiled,
        &frames,
        &w::Vat {
            width: 50,
            encoding: tiles,
            ..Default::default()
        },
    );
    assert_eq!(fx.cache_labels(&tiled, &[]).0, truth);

    // Half floats: compare against OBJ poses of the same rounded positions.
    let halves = w::to_half(&frames);
    let half_truth = fx.obj_labels(&halves);
    let half = fx.path("half.exr");
    w::vat(
        &half,
        &frames,
        &w::Vat {
            width: 128,
            half: true,
            ..Default::default()
        },
    );
    assert_eq!(fx.cache_labels(&half, &[]).0, half_truth);
}

#[test]
fn exr_layout_comes_from_header_attributes_or_flags() {
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 8);
    let n = fx.anim.mesh.vertex_count();
    let truth = fx.obj_labels(&frames);

    // Normalised to 0..1: --vat-bounds decodes it; the header's bounds do the same.
    let bounds = (-3.0f32, 5.0f32);
    let decoded_truth = fx.obj_labels(&w::denormalised(&frames, bounds));
    let norm = fx.path("norm.exr");
    w::vat(
        &norm,
        &frames,
        &w::Vat {
            width: 90,
            normalise: Some(bounds),
            ..Default::default()
        },
    );
    let (labels, report) = fx.cache_labels(&norm, &["--vat-bounds", "-3", "5"]);
    assert_eq!(labels, decoded_truth);
    assert!(report["source"]["notes"].to_string().contains("bounds"));
    let tagged = fx.path("norm-tagged.exr");
    let attributes = vec![
        ("vatBoundsMin", AttributeValue::F32(bounds.0)),
        ("vatBoundsMax", AttributeValue::F32(bounds.1)),
    ];
    w::vat(
        &tagged,
        &frames,
        &w::Vat {
            width: 90,
            normalise: Some(bounds),
            attributes,
            ..Default::default()
        },
    );
    assert_eq!(fx.cache_labels(&tagged, &[]).0, decoded_truth);

    // Blank rows below the frames: the header's frame count, or --vat-frames, says where to stop.
    let padded = fx.path("padded.exr");
    let attributes = vec![
        ("vatFrameCount", AttributeValue::I32(8)),
        (
            "vatRowsPerFrame",
            AttributeValue::I32(n.div_ceil(60) as i32),
        ),
    ];
    w::vat(
        &padded,
        &frames,
        &w::Vat {
            width: 60,
            padding_rows: 3,
            attributes,
            ..Default::default()
        },
    );
    let (labels, report) = fx.cache_labels(&padded, &[]);
    assert_eq!(labels, truth);
    assert_eq!(report["source"]["frames_read"], 8);
    let untagged = fx.path("padded-untagged.exr");
    w::vat(
        &untagged,
        &frames,
        &w::Vat {
            width: 60,
            padding_rows: 3,
            ..Default::default()
        },
    );
    assert_eq!(fx.cache_labels(&untagged, &["--vat-frames", "8"]).0, truth);

    // Layers: "P" is found among others by default; any other by --layer.
    let layered = fx.path("layered.exr");
    w::vat(
        &layered,
        &frames,
        &w::Vat {
            width: 80,
            decoy: Some("N"),
            ..Default::default()
        },
    );
    assert_eq!(fx.cache_labels(&layered, &[]).0, truth);
    let named = fx.path("named.exr");
    w::vat(
        &named,
        &frames,
        &w::Vat {
            width: 80,
            prefix: "pos",
            decoy: Some("N"),
            ..Default::default()
        },
    );
    assert_eq!(fx.cache_labels(&named, &["--layer", "pos"]).0, truth);
    assert_ne!(
        fx.cache_labels(&named, &[]).0,
        truth,
        "without --layer the first layer (N) is read"
    );
}

#[test]
fn frames_are_numbered_as_the_cache_numbers_them() {
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 12);
    let pc2 = fx.path("anim.pc2");
    // Frames 10, 10.5, ..., 15.5.
    w::pc2(&pc2, &frames, 10.0, 0.5);
    let (_, report) = fx.cache_labels(&pc2, &["--frames", "11-14", "--step", "2"]);
    assert_eq!(report["source"]["frames_read"], 4);
    assert_eq!(
        report["source"]["frames"],
        serde_json::json!([{"first": 11.0, "last": 14.0, "step": 1.0, "count": 4}])
    );
    // The same subset as OBJ poses gives the same labels.
    let chosen: Vec<Vec<f32>> = [2, 4, 6, 8].iter().map(|&i| frames[i].clone()).collect();
    let (labels, _) = fx.cache_labels(&pc2, &["--frames", "11-14", "--step", "2"]);
    assert_eq!(labels, fx.obj_labels(&chosen));

    let mdd = fx.path("anim.mdd");
    w::mdd(&mdd, &frames, None);
    // Times i / 24 s, as Blender writes them: frames 0..11, as the DCC numbered them.
    let (_, report) = fx.cache_labels(&mdd, &["--frames", "2-11", "--step", "3"]);
    assert_eq!(
        report["source"]["frames"],
        serde_json::json!([{"first": 2.0, "last": 11.0, "step": 3.0, "count": 4}])
    );
}

#[test]
fn a_shot_numbered_from_1001_gives_the_parts_it_gives_numbered_from_1() {
    // More frames than the rigidity sample holds, so which ones it takes matters.
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 80);
    let (from_one, from_1001) = (fx.path("from-1.pc2"), fx.path("from-1001.pc2"));
    w::pc2(&from_one, &frames, 1.0, 1.0);
    w::pc2(&from_1001, &frames, 1001.0, 1.0);
    let (one, one_report) = fx.cache_labels(&from_one, &[]);
    let (shot, shot_report) = fx.cache_labels(&from_1001, &[]);
    assert_eq!(shot, one);
    let runs = |r: &Value| -> Vec<(f64, f64, f64)> {
        let sampled = r["rigid"]["sampled_frames"].as_array().unwrap();
        sampled
            .iter()
            .map(|run| {
                let f = |k: &str| run[k].as_f64().unwrap();
                (f("first"), f("last"), f("count"))
            })
            .collect()
    };
    assert_eq!(one_report["rigid"]["frames_sampled"], 32);
    let shifted: Vec<(f64, f64, f64)> = runs(&shot_report)
        .into_iter()
        .map(|(a, b, n)| (a - 1000.0, b - 1000.0, n))
        .collect();
    assert_eq!(
        shifted,
        runs(&one_report),
        "the same frames of the shot are sampled"
    );

    // Farm chunks of the shot merge to the same sample and labels.
    let parts = fx.path("parts");
    std::fs::create_dir(&parts).unwrap();
    for (i, range) in ["1001-1030", "1031-1080"].iter().enumerate() {
        let p = parts.join(format!("{i}.rsp"));
        let r = rigidseg(&[
            "map",
            s(&from_1001),
            "--mesh",
            s(&fx.rest),
            "--frames",
            range,
            "-q",
            "-o",
            s(&p),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let reduced = fx.path("reduced");
    let r = rigidseg(&[
        "reduce",
        s(&parts),
        "--mesh",
        s(&fx.rest),
        "-o",
        s(&reduced),
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(read_labels(&reduced.join("face_labels.npy")), one);

    // A chunk of the cache numbered from 1 does not belong with them.
    let r = rigidseg(&[
        "map",
        s(&from_one),
        "--mesh",
        s(&fx.rest),
        "--frames",
        "1-30",
        "-q",
        "-o",
        s(&parts.join("0.rsp")),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let refused = fx.path("refused");
    assert_fails_cleanly(
        &[
            "reduce",
            s(&parts),
            "--mesh",
            s(&fx.rest),
            "-o",
            s(&refused),
            "-q",
        ],
        &refused,
        &["frames start at", "the same cache"],
    );
}

/// Runs a failing command; checks the one-line error and that OUTDIR holds nothing.
fn fails(fx: &Fixture, cache: &Path, flags: &[&str], expect: &[&str]) {
    let out = fx.path("never");
    let mut args = vec![
        "segment",
        s(cache),
        "--mesh",
        s(&fx.rest),
        "-o",
        s(&out),
        "-q",
    ];
    args.extend_from_slice(flags);
    assert_fails_cleanly(&args, &out, expect);
}

#[test]
fn bad_caches_fail_with_one_line_naming_file_and_problem() {
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 4);
    let n = fx.anim.mesh.vertex_count();

    let pc2 = fx.path("cut.pc2");
    w::pc2(&pc2, &frames, 1.0, 1.0);
    let bytes = std::fs::read(&pc2).unwrap();
    std::fs::write(&pc2, &bytes[..bytes.len() - 5]).unwrap();
    fails(&fx, &pc2, &[], &["cut.pc2", "truncated", "4 frames"]);

    let magic = fx.path("magic.pc2");
    let mut wrong = bytes.clone();
    wrong[..11].copy_from_slice(b"POINTCACHE3");
    std::fs::write(&magic, &wrong).unwrap();
    fails(
        &fx,
        &magic,
        &["--format", "pc2"],
        &["magic.pc2", "not a PC2 file"],
    );
    fails(&fx, &magic, &[], &["magic.pc2", "cannot tell the format"]);

    let fewer = fx.path("fewer.pc2");
    let short: Vec<Vec<f32>> = frames.iter().map(|f| f[..f.len() - 3].to_vec()).collect();
    w::pc2(&fewer, &short, 1.0, 1.0);
    fails(
        &fx,
        &fewer,
        &[],
        &[
            "fewer.pc2",
            &format!("{} points", n - 1),
            &format!("{n} vertices"),
        ],
    );

    let empty = fx.path("empty.pc2");
    w::pc2(&empty, &[], 1.0, 1.0);
    let mut header = std::fs::read(&empty).unwrap();
    header[16..20].copy_from_slice(&(n as i32).to_le_bytes());
    std::fs::write(&empty, header).unwrap();
    fails(&fx, &empty, &[], &["empty.pc2", "no frames"]);

    let nan = fx.path("nan.pc2");
    let mut bad = frames.clone();
    bad[2][3 * 17 + 1] = f32::NAN;
    w::pc2(&nan, &bad, 1.0, 1.0);
    fails(&fx, &nan, &[], &["nan.pc2", "frame 3", "vertex 17", "NaN"]);
    let inf = fx.path("inf.mdd");
    bad[2][3 * 17 + 1] = f32::INFINITY;
    w::mdd(&inf, &bad, None);
    // MDD frames are numbered from their stored times (i / 24 s: frames 0, 1, ...).
    fails(&fx, &inf, &[], &["inf.mdd", "frame 2", "vertex 17", "inf"]);

    let range = fx.path("range.pc2");
    w::pc2(&range, &frames, 1.0, 1.0);
    fails(
        &fx,
        &range,
        &["--frames", "2-9"],
        &["range.pc2", "outside the cache", "1-4"],
    );

    let mdd = fx.path("cut.mdd");
    w::mdd(&mdd, &frames, None);
    let bytes = std::fs::read(&mdd).unwrap();
    std::fs::write(&mdd, &bytes[..bytes.len() - 12]).unwrap();
    fails(&fx, &mdd, &["--format", "mdd"], &["cut.mdd", "truncated"]);
    fails(&fx, &mdd, &[], &["cut.mdd", "cannot tell the format"]);

    let exr = fx.path("anim.exr");
    w::vat(
        &exr,
        &frames,
        &w::Vat {
            width: 64,
            prefix: "",
            ..Default::default()
        },
    );
    fails(
        &fx,
        &exr,
        &["--layer", "P"],
        &["anim.exr", "no layer \"P\"", "channels: B, G, R"],
    );
    let odd = fx.path("odd.exr");
    w::vat(
        &odd,
        &frames,
        &w::Vat {
            width: 64,
            padding_rows: 1,
            ..Default::default()
        },
    );
    fails(
        &fx,
        &odd,
        &[],
        &["odd.exr", "not a whole number of frames", "--vat-frames"],
    );
    fails(
        &fx,
        &exr,
        &["--vat-frames", "9"],
        &["anim.exr", "9 frames", "rows"],
    );
    let cut = fx.path("cut.exr");
    let bytes = std::fs::read(&exr).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 40]).unwrap();
    fails(&fx, &cut, &[], &["cut.exr"]);

    // A cache carries no faces: without --mesh the user is told to give one.
    let r = rigidseg(&["segment", s(&range), "-o", s(&fx.path("never")), "-q"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && err.contains("range.pc2") && err.contains("--mesh"),
        "{err}"
    );
    fails(
        &fx,
        &range,
        &["--format", "fbx"],
        &["--format fbx", "unknown format"],
    );
}

/// Frame numbers the sampler cannot tell apart (closer than 1/1024 of a frame) or no animation
/// has were accepted: every frame got one number, one frame was sampled, 1 segment came out.
#[test]
fn header_frame_numbers_the_sampler_cannot_tell_apart_are_refused() {
    let fx = Fixture::new();
    let frames = frames(&fx.anim, 4);
    let pc2 = fx.path("anim.pc2");
    for (start, rate, expect) in [
        (
            1.0,
            1e-30,
            "sample rate 1e-30 gives frames closer than 1/1024 of a frame (frames 1 and 2 of 4: both 1)",
        ),
        (1.0, 1.0 / 2048.0, "sample rate 0.00048828125 gives frames closer than 1/1024 of a frame"),
        (3e38, 1.0, "start frame 3e38 and sample rate 1 give frame number 3e38 for frame 1 of 4, beyond ±1e9"),
        (-3e38, 1.0, "start frame -3e38 and sample rate 1 give"),
        (1.0, 1e38, "start frame 1 and sample rate 1e38 give frame number 1e38 for frame 2 of 4"),
    ] {
        w::pc2(&pc2, &frames, start, rate);
        fails(&fx, &pc2, &[], &["anim.pc2: ", expect, "re-export the cache"]);
    }
    // Still read: sub-frame samples down to 1/1024, and large but plausible start frames.
    for (start, rate) in [(-5.0, 1.0 / 1024.0), (1e8, 1.0), (0.5, 0.25)] {
        w::pc2(&pc2, &frames, start, rate);
        let (_, report) = fx.cache_labels(&pc2, &[]);
        assert_eq!(
            report["source"]["frames"][0]["first"], start as f64,
            "{report}"
        );
    }
}

#[test]
fn long_pc2_read_through_many_map_windows_equals_the_frames_in_memory() {
    use rigidseg::method::accumulate::ArcTable;
    use rigidseg::progress::ProgressMode;
    use rigidseg::source::{open_inputs, FrameSelection, MemoryFrames};
    let fx = Fixture::new();
    // 5 KiB frames: 300 of them span several 256 KiB map windows.
    let frames = frames(&fx.anim, 300);
    let pc2 = fx.path("long.pc2");
    w::pc2(&pc2, &frames, 1.0, 1.0);
    let mesh = &fx.anim.mesh;
    let table = ArcTable::new(mesh, &rigidseg::method::topology::dual_graph(mesh));
    for selection in [
        FrameSelection::default(),
        FrameSelection {
            range: Some((40.0, 260.0)),
            step: 7,
        },
    ] {
        let chosen = selection
            .select("x", &(1..=300).map(f64::from).collect::<Vec<_>>())
            .unwrap();
        let expect: Vec<Vec<f32>> = chosen.iter().map(|&i| frames[i].clone()).collect();
        let memory = MemoryFrames::new(expect, mesh.vertex_count()).unwrap();
        let (want, _) = rigidseg::stream::accumulate(
            &table,
            Box::new(memory),
            &FrameSelection::default(),
            1,
            ProgressMode::Quiet,
        )
        .unwrap();
        let source = open_inputs(std::slice::from_ref(&pc2), mesh.vertex_count()).unwrap();
        let (got, report) =
            rigidseg::stream::accumulate(&table, source, &selection, 2, ProgressMode::Quiet)
                .unwrap();
        assert_eq!(report.frames.len(), chosen.len());
        assert_eq!(got, want, "{selection:?}");
    }
}

#[test]
fn progress_goes_to_stderr_as_plain_lines_off_a_terminal() {
    let fx = Fixture::new();
    let pc2 = fx.path("anim.pc2");
    w::pc2(&pc2, &frames(&fx.anim, 6), 1.0, 1.0);
    let out = fx.path("out");
    let r = rigidseg(&["segment", s(&pc2), "--mesh", s(&fx.rest), "-o", s(&out)]);
    assert!(r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    let last = err
        .lines()
        .rev()
        .find(|l| l.contains("frames/s"))
        .unwrap_or_else(|| panic!("no progress line in {err:?}"));
    assert!(
        last.contains("6/6 frames") && last.contains("MB/s") && last.contains("ETA"),
        "{last}"
    );
    assert!(
        !err.contains('\r'),
        "no bar redraws when stderr is not a terminal"
    );
    let quiet = rigidseg(&[
        "segment",
        s(&pc2),
        "--mesh",
        s(&fx.rest),
        "-o",
        s(&out),
        "-q",
    ]);
    assert!(quiet.status.success() && quiet.stderr.is_empty());
}
