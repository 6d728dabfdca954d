//! Quality research probe: runs the rigidity method on OBJ poses and writes its merge costs and
//! the vertex labels at every count up to 64, for exploring stopping rules offline.
//!
//!   cargo run --release --example quality_probe -- OUTDIR REST.obj POSE.obj...
//!   cargo run --release --example quality_probe -- OUTDIR limbs:DETAIL      (Articulated::limbs)
//!   cargo run --release --example quality_probe -- export limbs:DETAIL DIR  (a gt-style set:
//!       rest.obj, poses/NNN.obj, gt_vertex_labels.txt, for scripts/quality.py)

use rigidseg::hierarchy;
use rigidseg::method::labels::vertex_labels;
use rigidseg::method::rigid_segment::rigid_segmentation;
use rigidseg::pipeline::{prepare, SegmentOptions};
use std::fmt::Write;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if args[0].to_str() == Some("export") {
        return export(&args[1], &args[2]);
    }
    let out = &args[0];
    let synth = args[1]
        .to_str()
        .and_then(|a| a.strip_prefix("limbs:"))
        .map(|d| d.parse::<usize>());
    let (mesh, source): (_, Box<dyn rigidseg::source::FrameSource>) = match synth {
        Some(d) => {
            let anim = std::sync::Arc::new(rigidseg::synth::Articulated::limbs(d?));
            let truth: Vec<String> = anim.vertex_part.iter().map(|p| p.to_string()).collect();
            std::fs::create_dir_all(out)?;
            std::fs::write(out.join("truth.txt"), truth.join("\n") + "\n")?;
            (
                anim.mesh.clone(),
                Box::new(rigidseg::synth::SynthSource::new(anim, 16)),
            )
        }
        None => {
            let mesh = rigidseg::io::obj::read_mesh(&args[1])?;
            let source = rigidseg::source::open_inputs(&args[1..], mesh.vertex_count())?;
            (mesh, source)
        }
    };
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
    let bridges = rigidseg::method::bridges::bridge_arcs(&mesh, &prepared.graph);
    let run = rigid_segmentation(
        &mesh,
        &prepared.graph,
        &acc.weights(1e-4),
        &bridges,
        &sample,
        None,
        2,
    );
    eprintln!(
        "merge {:.3} s, pieces {}",
        t.elapsed().as_secs_f64(),
        run.pieces
    );
    std::fs::create_dir_all(out)?;
    let mut text = String::new();
    for j in &run.joins {
        writeln!(
            text,
            "{:e} {:e} {:e} {:e}",
            j.cost, j.weights[0], j.weights[1], j.residual
        )?;
    }
    std::fs::write(out.join("costs.txt"), text)?;
    let seg = &run.segmentation;
    let t1 = hierarchy::t1_labels(seg);
    let mut text = String::new();
    for k in seg.min_segments()..=64.min(seg.face_count) {
        let faces = hierarchy::labels_at(seg, &t1, k)?;
        let v = vertex_labels(
            &mesh.face_starts,
            &mesh.face_vertices,
            mesh.vertex_count(),
            &faces,
        );
        let line: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        writeln!(text, "{k} {}", line.join(" "))?;
    }
    std::fs::write(out.join("levels.txt"), text)?;
    println!(
        "auto {} faces {} pieces {}",
        seg.d2, seg.face_count, run.pieces
    );
    Ok(())
}

fn export(spec: &std::path::Path, dir: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let detail: usize = spec
        .to_str()
        .and_then(|s| s.strip_prefix("limbs:"))
        .ok_or("limbs:D")?
        .parse()?;
    let anim = rigidseg::synth::Articulated::limbs(detail);
    std::fs::create_dir_all(dir.join("poses"))?;
    std::fs::write(dir.join("rest.obj"), anim.obj_text(&anim.mesh.positions))?;
    for t in 0..16 {
        std::fs::write(
            dir.join(format!("poses/{t:03}.obj")),
            anim.obj_text(&anim.frame(t)),
        )?;
    }
    let truth: Vec<String> = anim.vertex_part.iter().map(|p| p.to_string()).collect();
    std::fs::write(dir.join("gt_vertex_labels.txt"), truth.join("\n") + "\n")?;
    Ok(())
}
