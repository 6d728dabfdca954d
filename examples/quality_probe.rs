//! Quality research probe: runs the rigidity method on OBJ poses and writes its merge costs and
//! the vertex labels at every count up to 64, for exploring stopping rules offline.
//!
//!   cargo run --release --example quality_probe -- OUTDIR REST.obj POSE.obj...

use rigidseg::hierarchy;
use rigidseg::method::labels::vertex_labels;
use rigidseg::method::rigid_segment::rigid_segmentation;
use rigidseg::pipeline::{prepare, SegmentOptions};
use std::fmt::Write;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let out = &args[0];
    let mesh = rigidseg::io::obj::read_mesh(&args[1])?;
    let source = rigidseg::source::open_inputs(&args[1..], mesh.vertex_count())?;
    let prepared = prepare(&mesh);
    let opts = SegmentOptions::default();
    let (acc, _, sample) = rigidseg::stream::accumulate_sampled(
        &prepared.table,
        source,
        &opts.selection,
        2,
        opts.progress,
        rigidseg::method::frame_sample::FRAME_BUDGET,
    )?;
    let t = std::time::Instant::now();
    let run = rigid_segmentation(&mesh, &prepared.graph, &acc.weights(1e-4), &sample, 2);
    eprintln!("merge {:.3} s, pieces {}", t.elapsed().as_secs_f64(), run.pieces);
    std::fs::create_dir_all(out)?;
    let mut text = String::new();
    for j in &run.joins {
        writeln!(text, "{:e} {:e} {:e} {:e}", j.cost, j.weights[0], j.weights[1], j.residual)?;
    }
    std::fs::write(out.join("costs.txt"), text)?;
    let seg = &run.segmentation;
    let t1 = hierarchy::t1_labels(seg);
    let mut text = String::new();
    for k in seg.min_segments()..=64.min(seg.face_count) {
        let faces = hierarchy::labels_at(seg, &t1, k)?;
        let v = vertex_labels(&mesh.face_starts, &mesh.face_vertices, mesh.vertex_count(), &faces);
        let line: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        writeln!(text, "{k} {}", line.join(" "))?;
    }
    std::fs::write(out.join("levels.txt"), text)?;
    println!("auto {} faces {} pieces {}", seg.d2, seg.face_count, run.pieces);
    Ok(())
}
