//! Per-stage timings of the core on one pose set (medians of repeated runs).
//!
//!     cargo bench --bench stages -- [DIR_WITH_OBJ_POSES]
//!
//! With no directory it uses ../shared/data/sumner/cat-poses when present, else the built-in
//! synthetic creature. Prints one line per stage: median, min and max milliseconds.

use rigidseg::method::accumulate::{Accumulator, ArcTable};
use rigidseg::method::labels::vertex_labels;
use rigidseg::method::segmentation::{auto_t1, Segmentation, T1Fit};
use rigidseg::method::topology::dual_graph;
use rigidseg::method::tree::minimum_spanning_forest;
use std::path::PathBuf;
use std::time::Instant;

fn median_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64, f64) {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(|a, b| a.total_cmp(b));
    (t[runs / 2], t[0], t[runs - 1])
}

fn main() {
    let arg = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let dir = arg.map(PathBuf::from).or_else(|| {
        let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/sumner/cat-poses");
        d.exists().then_some(d)
    });
    let (mesh, frames, label) = match &dir {
        Some(d) => {
            let mut paths: Vec<PathBuf> = std::fs::read_dir(d)
                .expect("pose directory")
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "obj"))
                .collect();
            paths.sort();
            let mesh = rigidseg::io::obj::read_mesh(&paths[0]).expect("mesh");
            let bytes: Vec<Vec<u8>> = paths
                .iter()
                .map(|p| std::fs::read(p).expect("pose"))
                .collect();
            let (ms, lo, hi) = median_ms(21, || {
                let mut out = Vec::new();
                rigidseg::io::obj::parse_positions(&bytes[1], &mut out).expect("parse");
            });
            println!(
                "obj parse positions (one {:.2} MB file)  median {ms:.3} ms  [{lo:.3}, {hi:.3}]",
                bytes[1].len() as f64 / 1e6
            );
            let (ms, lo, hi) = median_ms(11, || {
                rigidseg::io::obj::parse(&bytes[0], true).expect("parse");
            });
            println!(
                "obj parse mesh                           median {ms:.3} ms  [{lo:.3}, {hi:.3}]"
            );
            let frames: Vec<Vec<f32>> = bytes
                .iter()
                .map(|b| {
                    let mut out = Vec::new();
                    rigidseg::io::obj::parse_positions(b, &mut out).expect("parse");
                    out
                })
                .collect();
            (mesh, frames, d.display().to_string())
        }
        None => {
            let anim = rigidseg::synth::Articulated::creature();
            let frames = (0..24).map(|t| anim.frame(t)).collect();
            (anim.mesh, frames, "synthetic creature".to_string())
        }
    };
    println!(
        "# {label}: {} faces, {} vertices, {} frames",
        mesh.face_count(),
        mesh.vertex_count(),
        frames.len()
    );
    let report = |name: &str, (ms, lo, hi): (f64, f64, f64)| {
        println!("{name:40} median {ms:.3} ms  [{lo:.3}, {hi:.3}]")
    };
    report("dual graph", median_ms(11, || drop(dual_graph(&mesh))));
    let graph = dual_graph(&mesh);
    let table = ArcTable::new(&mesh, &graph);
    report(
        "accumulate one frame (1 thread)",
        median_ms(21, || {
            Accumulator::new(&table).add_frame(&table, &frames[0])
        }),
    );
    let mut acc = Accumulator::new(&table);
    for f in &frames {
        acc.add_frame(&table, f);
    }
    let weights = acc.weights(1e-4);
    let arc_faces: Vec<[u32; 2]> = graph.arcs.iter().map(|a| a.faces).collect();
    report(
        "minimum spanning tree",
        median_ms(11, || {
            drop(minimum_spanning_forest(
                mesh.face_count(),
                &arc_faces,
                &weights,
            ))
        }),
    );
    let tree = minimum_spanning_forest(mesh.face_count(), &arc_faces, &weights);
    let t1 = auto_t1(T1Fit::Tree, &tree, &weights);
    report(
        "t1 cut, t2 fit, merge, labels",
        median_ms(11, || {
            drop(Segmentation::from_tree(
                mesh.face_count(),
                graph.components,
                tree.clone(),
                t1,
                None,
            ))
        }),
    );
    let seg = Segmentation::from_tree(mesh.face_count(), graph.components, tree, t1, None);
    report(
        "vertex labels",
        median_ms(11, || {
            drop(vertex_labels(
                &mesh.face_starts,
                &mesh.face_vertices,
                mesh.vertex_count(),
                &seg.face_labels,
            ))
        }),
    );
}
