//! Property: however the frames are chunked (overlaps, single frames, any order of partials,
//! any thread count), reduce gives bitwise the labels, t1 and t2 of one segment run.

mod common;

use rigidseg::farm::mapreduce::{self, ReduceOptions};
use rigidseg::io::partial::Partial;
use rigidseg::pipeline::{self, Prepared, SegmentOptions, SegmentRun};
use rigidseg::progress::ProgressMode;
use rigidseg::source::MemoryFrames;
use rigidseg::synth::{Articulated, Lcg, TubeChain};
use std::path::Path;

fn map_chunk(
    anim: &Articulated,
    prepared: &Prepared,
    frames: &[Vec<f32>],
    chunk: (usize, usize),
    threads: usize,
) -> Partial {
    let source = MemoryFrames::new(frames.to_vec(), anim.mesh.vertex_count()).expect("frames fit");
    let range = Some((chunk.0 as f64, chunk.1 as f64));
    mapreduce::map_source(
        &anim.mesh,
        prepared,
        Box::new(source),
        0,
        range,
        threads,
        ProgressMode::Quiet,
    )
    .expect("map runs")
}

fn reduce_dir(anim: &Articulated, prepared: &Prepared, dir: &Path, frames: usize) -> SegmentRun {
    reduce_dir_with(anim, prepared, dir, frames, SegmentOptions::default())
}

fn reduce_dir_with(
    anim: &Articulated,
    prepared: &Prepared,
    dir: &Path,
    frames: usize,
    segment: SegmentOptions,
) -> SegmentRun {
    let opts = ReduceOptions {
        segment,
        expected: Some((1.0, frames as f64)),
        allow_gaps: false,
    };
    mapreduce::reduce(&anim.mesh, prepared, &[dir.to_path_buf()], &opts)
        .expect("reduce runs")
        .run
}

fn assert_same(a: &SegmentRun, b: &SegmentRun, what: &str) {
    let (s, t) = (&a.segmentation, &b.segmentation);
    assert_eq!(s.face_labels, t.face_labels, "{what}: face labels");
    assert_eq!(a.vertex_labels, b.vertex_labels, "{what}: vertex labels");
    assert_eq!(s.t1.to_bits(), t.t1.to_bits(), "{what}: t1");
    assert_eq!(s.t2.to_bits(), t.t2.to_bits(), "{what}: t2");
    assert_eq!((s.d1, s.d2), (t.d1, t.d2), "{what}: segment counts");
    let bits = |w: &[f32]| w.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.weights), bits(&b.weights), "{what}: arc weights");
    assert_eq!(
        a.degenerate_faces, b.degenerate_faces,
        "{what}: degenerate faces"
    );
}

/// Random chunks covering 1..=n: random lengths (often 1), each start pulled back at random
/// so that chunks overlap, plus now and then a repeated chunk.
fn random_chunks(rng: &mut Lcg, n: usize) -> Vec<(usize, usize)> {
    let mut chunks = Vec::new();
    let mut start = 1;
    while start <= n {
        let len = if rng.next() < 0.3 {
            1
        } else {
            1 + (rng.next() * 9.0) as usize
        };
        let end = (start + len - 1).min(n);
        let back = if rng.next() < 0.3 {
            (rng.next() * 4.0) as usize
        } else {
            0
        };
        chunks.push((start.saturating_sub(back).max(1), end));
        if rng.next() < 0.1 {
            chunks.push((start, end));
        }
        start = end + 1;
    }
    chunks
}

/// Two tube chains side by side (3 links and 2, the second of quads when `quads`).
fn two_chains(quads: bool) -> Articulated {
    let chains = vec![
        TubeChain {
            links: 3,
            ..Default::default()
        },
        TubeChain {
            links: 2,
            quads,
            placement: glam::DAffine3::from_translation(glam::DVec3::new(0.0, 1.5, 0.0)),
            ..Default::default()
        },
    ];
    Articulated::new(chains, 17)
}

#[test]
fn reduce_equals_segment_for_random_chunkings() {
    let anim = two_chains(true);
    let n = 40;
    let frames = common::frames(&anim, n);
    // The rigid method (the default; 40 frames > the 32-frame sample, so the partials' samples
    // must merge exactly) and the paper's, from the same partials.
    let whole = common::segment_frames(&anim.mesh, frames.clone(), &SegmentOptions::default());
    let whole_paper = common::segment_frames(&anim.mesh, frames.clone(), &SegmentOptions::paper());
    assert!(
        whole.segmentation.d2 >= 3 && whole_paper.segmentation.d2 >= 3,
        "the animation has parts to find"
    );
    let prepared = pipeline::prepare(&anim.mesh);
    let mut rng = Lcg(0x5eed_f4a3);
    for trial in 0..24 {
        let mut chunks = match trial {
            0 => vec![(1, n)],
            1 => (1..=n).map(|f| (f, f)).collect(),
            _ => random_chunks(&mut rng, n),
        };
        // Out of order: shuffle, then name the files so that directory order is the shuffle.
        for i in (1..chunks.len()).rev() {
            chunks.swap(i, (rng.next() * (i + 1) as f64) as usize);
        }
        let dir = tempfile::tempdir().expect("temp dir");
        for (k, &chunk) in chunks.iter().enumerate() {
            let threads = 1 + (rng.next() * 3.0) as usize;
            let p = map_chunk(&anim, &prepared, &frames, chunk, threads);
            p.write(
                &dir.path()
                    .join(format!("{k:03}-{}.rsp", rng.next().to_bits() % 1000)),
            )
            .expect("write partial");
        }
        let reduced = reduce_dir(&anim, &prepared, dir.path(), n);
        assert_same(
            &whole,
            &reduced,
            &format!("trial {trial}, chunks {chunks:?}"),
        );
        let reduced = reduce_dir_with(&anim, &prepared, dir.path(), n, SegmentOptions::paper());
        assert_same(
            &whole_paper,
            &reduced,
            &format!("paper, trial {trial}, chunks {chunks:?}"),
        );
    }
}

#[test]
fn a_chunk_rerun_with_other_threads_writes_identical_bytes() {
    let anim = common::chain(4);
    let frames = common::frames(&anim, 20);
    let prepared = pipeline::prepare(&anim.mesh);
    let one = map_chunk(&anim, &prepared, &frames, (3, 17), 1).to_bytes();
    for threads in [2, 3, 4] {
        assert_eq!(
            one,
            map_chunk(&anim, &prepared, &frames, (3, 17), threads).to_bytes(),
            "{threads} threads"
        );
    }
    let other = map_chunk(&anim, &prepared, &frames, (3, 16), 1).to_bytes();
    assert_ne!(one, other, "a different chunk gives a different partial");
}

#[test]
fn gaps_are_refused_by_range_and_allowed_on_request() {
    let anim = common::chain(3);
    let frames = common::frames(&anim, 30);
    let prepared = pipeline::prepare(&anim.mesh);
    let dir = tempfile::tempdir().expect("temp dir");
    for chunk in [(3, 10), (16, 20), (21, 25)] {
        map_chunk(&anim, &prepared, &frames, chunk, 2)
            .write(&dir.path().join(format!("c{}.rsp", chunk.0)))
            .expect("write");
    }
    let paths = [dir.path().to_path_buf()];
    let mut opts = ReduceOptions {
        segment: SegmentOptions::default(),
        expected: Some((1.0, 30.0)),
        allow_gaps: false,
    };
    let err = mapreduce::reduce(&anim.mesh, &prepared, &paths, &opts)
        .err()
        .expect("gaps refused")
        .to_string();
    assert!(
        err.contains("frames 1-2, 11-15, 26-30 are missing"),
        "{err}"
    );
    opts.allow_gaps = true;
    let reduced = mapreduce::reduce(&anim.mesh, &prepared, &paths, &opts).expect("allowed");
    assert_eq!(
        reduced.coverage.gaps,
        vec![(1.0, 2.0), (11.0, 15.0), (26.0, 30.0)]
    );
    assert_eq!(reduced.run.stream.frames.len(), 18);
    // The same as segmenting just the frames that were read.
    let read: Vec<Vec<f32>> = reduced
        .run
        .stream
        .frames
        .iter()
        .map(|&f| frames[f as usize - 1].clone())
        .collect();
    assert_same(
        &common::segment_frames(&anim.mesh, read, &SegmentOptions::default()),
        &reduced.run,
        "with gaps",
    );
    // Without --frames only the hole between partials counts.
    opts = ReduceOptions {
        expected: None,
        allow_gaps: false,
        ..opts
    };
    let err = mapreduce::reduce(&anim.mesh, &prepared, &paths, &opts)
        .err()
        .expect("inner gap refused")
        .to_string();
    assert!(err.contains("frames 11-15 are missing"), "{err}");
}

#[test]
fn partials_outside_the_job_range_or_from_another_mesh_are_refused() {
    let anim = common::chain(3);
    let other = common::chain(2);
    let frames = common::frames(&anim, 12);
    let prepared = pipeline::prepare(&anim.mesh);
    let dir = tempfile::tempdir().expect("temp dir");
    map_chunk(&anim, &prepared, &frames, (1, 12), 1)
        .write(&dir.path().join("a.rsp"))
        .expect("write");
    let opts = ReduceOptions {
        segment: SegmentOptions::default(),
        expected: Some((1.0, 10.0)),
        allow_gaps: false,
    };
    let err = mapreduce::reduce(&anim.mesh, &prepared, &[dir.path().to_path_buf()], &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("a.rsp: holds frames 1-12, outside --frames 1-10"),
        "{err}"
    );
    let other_prepared = pipeline::prepare(&other.mesh);
    let err = mapreduce::reduce(
        &other.mesh,
        &other_prepared,
        &[dir.path().join("a.rsp")],
        &ReduceOptions {
            expected: None,
            ..opts
        },
    )
    .err()
    .expect("other mesh refused")
    .to_string();
    assert!(err.contains("a.rsp: partial is for another mesh"), "{err}");
}

#[test]
fn reduce_writes_the_level_asked_for_as_segment_does() {
    let anim = two_chains(false);
    let n = 40;
    let frames = common::frames(&anim, n);
    let prepared = pipeline::prepare(&anim.mesh);
    let dir = tempfile::tempdir().expect("temp dir");
    for (k, chunk) in [(1, 25), (20, 40)].into_iter().enumerate() {
        let p = map_chunk(&anim, &prepared, &frames, chunk, 2);
        p.write(&dir.path().join(format!("{k}.rsp")))
            .expect("write partial");
    }
    for base in [SegmentOptions::default(), SegmentOptions::paper()] {
        let automatic = common::segment_frames(&anim.mesh, frames.clone(), &base);
        let d = automatic.segmentation.d2 + 2;
        let opts = SegmentOptions {
            segments: Some(d),
            ..base
        };
        let whole = common::segment_frames(&anim.mesh, frames.clone(), &opts);
        let reduced = reduce_dir_with(&anim, &prepared, dir.path(), n, opts.clone());
        let what = format!("{:?} at {d}", opts.method);
        assert_same(&whole, &reduced, &what);
        assert_eq!(whole.face_labels(), reduced.face_labels(), "{what}");
        assert_eq!(
            whole.written_vertex_labels(),
            reduced.written_vertex_labels(),
            "{what}"
        );
        assert_ne!(whole.face_labels(), automatic.face_labels(), "{what}");
        assert_eq!(whole.report()["level"], reduced.report()["level"]);
    }
}
