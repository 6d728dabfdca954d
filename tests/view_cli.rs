//! `rigidseg preview` and `rigidseg view` (the browser checks of the page are in tests/view/,
//! run by scripts/test.sh).
mod common;

use common::{assert_fails_cleanly, rigidseg};
use rigidseg::view::palette::shade;
use rigidseg::view::preview::{cameras, render, Layout, BACKGROUND, TEXT};
use rigidseg::view::raster::MIN_INTENSITY;
use rigidseg::Mesh;
use std::collections::{HashMap, HashSet};
use std::path::Path;

fn ok(args: &[&str]) {
    let r = rigidseg(args);
    assert!(
        r.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&r.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// (width, height, RGB bytes) of a PNG.
fn decode(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let mut reader = png::Decoder::new(bytes).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// Every shade a segment of colour `c` can take, mapped back to `c`.
fn shades(colours: &[[u8; 3]]) -> HashMap<[u8; 3], [u8; 3]> {
    let mut map = HashMap::new();
    for &c in colours {
        for k in MIN_INTENSITY..=255 {
            map.insert(shade(c, k), c);
        }
    }
    map
}

#[test]
fn preview_has_its_size_every_segment_colour_and_the_same_bytes_twice() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(&["demo", "-o", s(&out), "-q"]);
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    for p in [&a, &b] {
        ok(&["preview", s(&out), "-o", s(p), "--size", "900x320", "-q"]);
    }
    let bytes = std::fs::read(&a).unwrap();
    assert_eq!(
        bytes,
        std::fs::read(&b).unwrap(),
        "two runs, identical bytes"
    );
    let (w, h, rgb) = decode(&bytes);
    assert_eq!((w, h), (900, 320));

    let scene = rigidseg::view::load_scene(&out, None, None).unwrap();
    let colours = scene.colours();
    assert_eq!(scene.segments, 12, "the demo's 12 parts");
    let distinct: HashSet<_> = colours.iter().collect();
    assert_eq!(
        distinct.len(),
        12,
        "up to 14 segments, every one its own colour"
    );
    let shade_of = shades(&colours);
    let layout = Layout::new(w, h, 3).unwrap();
    let mut seen = HashSet::new();
    for y in 0..h {
        for x in 0..w {
            let i = 3 * (y * w + x);
            let px = [rgb[i], rgb[i + 1], rgb[i + 2]];
            if px == BACKGROUND {
                continue;
            }
            if y >= layout.panel_height() {
                assert_eq!(px, TEXT, "caption pixel ({x}, {y})");
            } else {
                let c = shade_of.get(&px);
                assert!(c.is_some(), "pixel ({x}, {y}) {px:?} is no segment's shade");
                seen.insert(*c.unwrap());
            }
        }
    }
    assert_eq!(seen.len(), 12, "every segment's colour appears");
    // --mesh: the same faces from an OBJ (here the demo's own mesh) give the same picture.
    ok(&[
        "preview",
        s(&out),
        "-o",
        s(&b),
        "--size",
        "900x320",
        "-q",
        "--mesh",
        s(&out.join("demo_mesh.obj")),
    ]);
    assert_eq!(decode(&std::fs::read(&b).unwrap()).2, rgb);
    // --segments: another level of the hierarchy, its count in the caption's place.
    ok(&[
        "preview",
        s(&out),
        "-o",
        s(&a),
        "--segments",
        "5",
        "--views",
        "2",
        "-q",
    ]);
    let (w, h, _) = decode(&std::fs::read(&a).unwrap());
    assert_eq!((w, h), (1600, 600), "the default size");
}

/// A UV sphere of radius 1 at `c`, its two hemispheres labelled 0 and 1.
fn sphere(c: [f32; 3], rings: usize, sides: usize) -> (Mesh, Vec<u32>) {
    let mut pos = vec![c[0], c[1] + 1.0, c[2]];
    for r in 1..rings {
        let th = std::f32::consts::PI * r as f32 / rings as f32;
        for k in 0..sides {
            let ph = std::f32::consts::TAU * k as f32 / sides as f32;
            pos.extend([
                c[0] + th.sin() * ph.cos(),
                c[1] + th.cos(),
                c[2] + th.sin() * ph.sin(),
            ]);
        }
    }
    pos.extend([c[0], c[1] - 1.0, c[2]]);
    let ring = |r: usize, k: usize| (1 + (r - 1) * sides + k % sides) as u32;
    let south = (1 + (rings - 1) * sides) as u32;
    let (mut faces, mut labels) = (Vec::new(), Vec::new());
    for k in 0..sides {
        faces.push(vec![0, ring(1, k + 1), ring(1, k)]);
        faces.push(vec![south, ring(rings - 1, k), ring(rings - 1, k + 1)]);
        labels.extend([0, 1]);
        for r in 1..rings - 1 {
            faces.push(vec![
                ring(r, k),
                ring(r, k + 1),
                ring(r + 1, k + 1),
                ring(r + 1, k),
            ]);
            labels.push(u32::from(r >= rings / 2));
        }
    }
    (Mesh::from_polygons(pos, &faces).unwrap(), labels)
}

#[test]
fn background_is_exactly_where_the_mesh_is_not() {
    let (mesh, labels) = sphere([3.0, -1.0, 0.5], 24, 48);
    let layout = Layout::new(900, 330, 3).unwrap();
    let colours = [[0xe6, 0x19, 0x4b], [0x43, 0x63, 0xd8]];
    let img = render(&mesh, &labels, &colours, &layout, "2 segments");
    let shade_of = shades(&colours);
    for cam in cameras(&mesh, &layout) {
        let c = cam.project(glam::DVec3::new(3.0, -1.0, 0.5));
        let r = (0..mesh.vertex_count())
            .map(|v| {
                let p = &mesh.positions[3 * v..3 * v + 3];
                let q = cam.project(glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                ((q[0] - c[0]).powi(2) + (q[1] - c[1]).powi(2)).sqrt()
            })
            .fold(0.0f32, f32::max);
        assert!(
            r > 50.0,
            "the sphere fills a good part of the panel: radius {r}"
        );
        let mut both = HashSet::new();
        for y in cam.panel.y0..cam.panel.y1 {
            for x in cam.panel.x0..cam.panel.x1 {
                let d = ((x as f32 + 0.5 - c[0]).powi(2) + (y as f32 + 0.5 - c[1]).powi(2)).sqrt();
                let px = img.pixel(x, y);
                if d > r + 1.0 {
                    assert_eq!(px, BACKGROUND, "({x}, {y}) outside the sphere");
                } else if d < 0.97 * r {
                    let c = shade_of.get(&px);
                    assert!(c.is_some(), "({x}, {y}) inside the sphere: {px:?}");
                    both.insert(*c.unwrap());
                }
            }
        }
        assert_eq!(both.len(), 2, "both hemispheres seen from 20° above");
    }
}

#[test]
fn segment_preview_is_written_with_the_labels() {
    let dir = tempfile::tempdir().unwrap();
    let anim = common::chain(3);
    let frames = common::frames(&anim, 6);
    let poses = common::write_poses(dir.path(), &anim, &frames);
    let out = dir.path().join("out");
    let mut args = vec!["segment"];
    args.extend(poses.iter().map(|p| s(p)));
    args.extend(["-o", s(&out), "-q", "--preview"]);
    ok(&args);
    let (w, h, _) = decode(&std::fs::read(out.join("preview.png")).unwrap());
    assert_eq!((w, h), (1600, 600));
    // The same image `preview` draws from the folder (caption aside: it names the folder).
    let again = dir.path().join("again.png");
    ok(&["preview", s(&out), "-o", s(&again), "-q"]);
    let (a, b) = (
        decode(&std::fs::read(out.join("preview.png")).unwrap()).2,
        decode(&std::fs::read(&again).unwrap()).2,
    );
    let panels = 3 * 1600 * Layout::new(1600, 600, 3).unwrap().panel_height();
    assert_eq!(a[..panels], b[..panels]);
    // With --segments, the level's labels, as `preview --segments` draws them.
    let level = dir.path().join("level");
    let mut args = vec!["segment"];
    args.extend(poses.iter().map(|p| s(p)));
    args.extend(["-o", s(&level), "-q", "--preview", "--segments", "5"]);
    ok(&args);
    ok(&["preview", s(&out), "-o", s(&again), "-q", "--segments", "5"]);
    let (c, d) = (
        decode(&std::fs::read(level.join("preview.png")).unwrap()).2,
        decode(&std::fs::read(&again).unwrap()).2,
    );
    assert_eq!(c[..panels], d[..panels]);
    assert_ne!(a[..panels], c[..panels]);
    // `preview` of that folder names the level it holds, not "automatic".
    let scene = rigidseg::view::load_scene(&level, None, None).unwrap();
    let text = rigidseg::view::preview::caption("level", &scene, None);
    assert!(text.contains("(--segments 5; automatic "), "{text}");
    let scene = rigidseg::view::load_scene(&out, None, None).unwrap();
    assert!(rigidseg::view::preview::caption("out", &scene, None).ends_with("(automatic)"));
    // A failed run writes no preview either.
    let bad = dir.path().join("bad");
    let missing = dir.path().join("missing.obj");
    assert_fails_cleanly(
        &[
            "segment",
            s(&poses[0]),
            s(&missing),
            "-o",
            s(&bad),
            "--preview",
        ],
        &bad,
        &["missing.obj"],
    );
}

#[test]
fn view_writes_one_self_contained_page() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(&["demo", "-o", s(&out), "-q"]);
    let page = dir.path().join("v.html");
    ok(&["view", s(&out), "-o", s(&page), "-q"]);
    let text = std::fs::read_to_string(&page).unwrap();
    assert!(text.starts_with("<!doctype html>"));
    for remote in ["http://", "https://", "src=\"", "<link"] {
        assert!(
            !text.contains(remote),
            "nothing loaded from elsewhere: {remote}"
        );
    }
    let open = "type=\"application/json\">";
    let start = text.find(open).unwrap() + open.len();
    let end = start + text[start..].find("</script>").unwrap();
    let data: serde_json::Value = serde_json::from_str(&text[start..end]).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(data["automatic"], report["d2"]);
    // A paper run's slider ends at d1; a rigid run's (d1 = its automatic count) goes finer.
    let finest = if report["method"] == "paper" {
        report["d1"].as_u64().unwrap()
    } else {
        report["faces"].as_u64().unwrap().min(256)
    };
    assert_eq!(data["max"].as_u64(), Some(finest));
    assert_eq!(
        data["residuals"],
        serde_json::Value::Null,
        "no motion section"
    );
    assert_eq!(data["faces"], report["faces"]);
    assert_eq!(data["initial"], report["d2"]);
    // The demo creature is modelled Y-up, found by itself; `--up -y` turns the page about -y.
    assert_eq!(data["up"], serde_json::json!([0.0, 1.0, 0.0]));
    let flipped = dir.path().join("flipped.html");
    ok(&["view", s(&out), "-o", s(&flipped), "--up", "-y", "-q"]);
    let flipped = std::fs::read_to_string(&flipped).unwrap();
    assert!(
        flipped.contains("\"up\":[0.0,-1.0,0.0]"),
        "the page turns about -y"
    );
    // A folder relabelled at another level opens at that level.
    let level = report["d2"].as_u64().unwrap() + 3;
    let relabelled = dir.path().join("relabelled");
    ok(&[
        "relabel",
        s(&out),
        "--segments",
        &level.to_string(),
        "-o",
        s(&relabelled),
        "-q",
    ]);
    let other = dir.path().join("other.html");
    ok(&["view", s(&relabelled), "-o", s(&other), "-q"]);
    let other = std::fs::read_to_string(&other).unwrap();
    let from = other.find(open).unwrap() + open.len();
    let to = from + other[from..].find("</script>").unwrap();
    let other: serde_json::Value = serde_json::from_str(&other[from..to]).unwrap();
    assert_eq!(other["initial"], level);
    assert_eq!(other["automatic"], report["d2"]);
    // The demo is a rigid run: its own level and those near it carry their written labels
    // (the browser test checks them face for face against relabel); with --fitted-levels 0
    // only its own.
    let count = report["segments"].as_u64().unwrap();
    let written = data["written"].as_array().unwrap();
    assert!(!written.is_empty());
    assert!(written.iter().all(|w| {
        let n = w["count"].as_u64().unwrap();
        n.abs_diff(count) <= 12 && w["segments"].as_u64().unwrap() <= n
    }));
    // Every count within 12 of the file's (its own among them) is fitted.
    let (min, max) = (data["min"].as_u64().unwrap(), data["max"].as_u64().unwrap());
    let fitted = (min..=max).filter(|n| n.abs_diff(count) <= 12).count();
    let told = rigidseg(&["view", s(&out), "-o", s(&page)]);
    let told = String::from_utf8_lossy(&told.stdout);
    assert!(
        told.contains(&format!("{} levels as relabel writes them", fitted)),
        "{told}"
    );
    let bare = dir.path().join("bare.html");
    ok(&[
        "view",
        s(&out),
        "-o",
        s(&bare),
        "-q",
        "--fitted-levels",
        "0",
    ]);
    let bare = std::fs::read_to_string(&bare).unwrap();
    let own = written.iter().filter(|w| w["count"] == count).count();
    let start = bare.find(open).unwrap() + open.len();
    let end = start + bare[start..].find("</script>").unwrap();
    let bare_data: serde_json::Value = serde_json::from_str(&bare[start..end]).unwrap();
    let bare_written = bare_data["written"].as_array().unwrap();
    assert_eq!(bare_written.len(), own);
    assert!(bare_written.iter().all(|w| w["count"] == count) && bare.len() < text.len());
}

#[test]
fn bad_requests_fail_cleanly_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(&["demo", "-o", s(&out), "-q"]);
    let pics = dir.path().join("pics");
    std::fs::create_dir(&pics).unwrap();
    let png = pics.join("p.png");
    let html = pics.join("v.html");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let mesh_obj = out.join("demo_mesh.obj");
    let tiny = dir.path().join("tiny.obj");
    std::fs::write(&tiny, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["preview", "/nonexistent/run", "-o", s(&png)],
            vec!["/nonexistent/run", "no such directory"],
        ),
        (
            vec!["preview", s(&empty), "-o", s(&png)],
            vec!["state.rsg", "--mesh"],
        ),
        (
            vec!["preview", s(&out), "-o", s(&png), "--size", "big"],
            vec!["--size big"],
        ),
        (
            vec!["preview", s(&out), "-o", s(&png), "--size", "20x20"],
            vec!["too small"],
        ),
        (
            vec!["preview", s(&out), "-o", s(&png), "--views", "0"],
            vec!["--views 0"],
        ),
        (
            vec!["preview", s(&out), "-o", s(&png), "--up", "w"],
            vec!["--up w", "x, y or z", "-y"],
        ),
        (
            vec!["preview", s(&out), "-o", s(&png), "--segments", "1"],
            vec!["--segments 1", "offers"],
        ),
        (
            vec!["preview", s(&out), "-o", "/nonexistent/p.png"],
            vec!["/nonexistent/p.png", "does not exist"],
        ),
        (
            vec!["view", s(&out), "-o", s(&html), "--segments", "100000"],
            vec!["--segments 100000"],
        ),
        (
            vec!["view", s(&out), "-o", s(&html), "--up", "up"],
            vec!["--up up", "x, y or z"],
        ),
        (vec!["view", s(&empty), "-o", s(&html)], vec!["state.rsg"]),
        (
            vec![
                "view",
                s(&out),
                "-o",
                s(&html),
                "--animation",
                s(&mesh_obj),
                "--play-frames",
                "33",
            ],
            vec!["--play-frames 33"],
        ),
        (
            vec!["view", s(&out), "-o", s(&html), "--animation", s(&tiny)],
            vec!["tiny.obj"],
        ),
        // A USD stage (need not exist): not read here, and the message says what to do.
        (
            vec!["view", s(&out), "-o", s(&html), "--animation", "anim.usdc"],
            vec![
                "anim.usdc",
                "does not read USD stages",
                "--usd-out",
                "Alembic",
            ],
        ),
    ];
    for (args, expect) in cases {
        assert_fails_cleanly(&args, &pics, &expect);
    }
    // Labels that do not fit the mesh.
    std::fs::copy(out.join("face_labels.npy"), empty.join("face_labels.npy")).unwrap();
    let other = dir.path().join("other.obj");
    std::fs::write(&other, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    assert_fails_cleanly(
        &["preview", s(&empty), "--mesh", s(&other), "-o", s(&png)],
        &pics,
        &["face_labels.npy", "1 faces"],
    );
}

#[test]
fn preview_draws_the_axis_it_is_given_upright() {
    // The demo creature is modelled Y-up: `--up y` is what the preview finds by itself, and
    // `--up z` (for a Z-up export) draws it otherwise.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(&["demo", "-o", s(&out), "-q"]);
    let png = |name: &str, up: Option<&str>| {
        let p = dir.path().join(name);
        let mut args = vec!["preview", s(&out), "-o", s(&p), "--size", "600x240", "-q"];
        if let Some(axis) = up {
            args.extend(["--up", axis]);
        }
        ok(&args);
        std::fs::read(&p).unwrap()
    };
    let found = png("found.png", None);
    assert_eq!(found, png("y.png", Some("y")));
    assert_ne!(found, png("z.png", Some("z")));
    // `--up -y` stands a mesh modelled upside down on its feet: the creature drawn head down,
    // its drawn pixels' centre about as far on the other side of the panel's middle.
    let panel_height = rigidseg::view::preview::Layout::new(600, 240, 3)
        .unwrap()
        .panel_height();
    let centre = |bytes: &[u8]| {
        let (w, _, rgb) = decode(bytes);
        let (mut sum, mut count) = (0.0, 0.0);
        for y in 0..panel_height {
            for x in 0..w / 3 {
                let i = 3 * (y * w + x);
                if rgb[i..i + 3] != [255, 255, 255] {
                    sum += y as f64;
                    count += 1.0;
                }
            }
        }
        sum / count - (panel_height as f64 - 1.0) / 2.0
    };
    let (upright, flipped) = (centre(&found), centre(&png("neg-y.png", Some("-y"))));
    assert!(upright.abs() > 2.0, "{upright}");
    assert!(
        upright * flipped < 0.0 && (upright + flipped).abs() < 0.25 * upright.abs(),
        "{upright} {flipped}"
    );
}
