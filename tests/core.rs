//! The method end to end on synthetic articulated shapes with known rigid parts.

mod common;

use common::*;
use rigidseg::method::segmentation::T1Fit;
use rigidseg::method::weld;
use rigidseg::method::Method;
use rigidseg::pipeline::{self, SegmentOptions};
use rigidseg::synth::{part_agreement, Articulated, TubeChain};
use rigidseg::Mesh;

#[test]
fn every_link_of_a_tube_chain_is_one_segment() {
    for links in 2..=6 {
        let anim = chain(links);
        let run = segment_frames(&anim.mesh, frames(&anim, 20), &SegmentOptions::paper());
        let seg = &run.segmentation;
        assert_eq!(seg.d2, links, "{links} links: sizes {:?}", seg.sizes);
        let (worst, one_to_one) = part_agreement(&anim, &seg.face_labels);
        assert!(
            one_to_one && worst == 1.0,
            "{links} links: worst part agreement {worst}"
        );
        // Boundaries fall at the joints: a joint face belongs to one of the two links it spans.
        let link_segment: Vec<u32> = (0..links)
            .map(|l| {
                seg.face_labels[anim
                    .face_part
                    .iter()
                    .zip(&anim.face_in_joint)
                    .position(|(p, j)| *p == l as u32 && !j)
                    .unwrap()]
            })
            .collect();
        for f in 0..anim.mesh.face_count() {
            let part = anim.face_part[f] as usize;
            let near: Vec<u32> = [part.saturating_sub(1), part, (part + 1).min(links - 1)]
                .iter()
                .map(|&l| link_segment[l])
                .collect();
            assert!(
                near.contains(&seg.face_labels[f]),
                "face {f} of link {part} labelled away from its joint"
            );
        }
        assert!(
            seg.d1 > seg.d2,
            "the t1 cut shatters the joints before the merge"
        );
    }
}

#[test]
fn quads_give_the_same_parts() {
    let anim = Articulated::new(
        vec![TubeChain {
            links: 4,
            quads: true,
            ..Default::default()
        }],
        20,
    );
    let run = segment_frames(&anim.mesh, frames(&anim, 20), &SegmentOptions::paper());
    assert_eq!(run.segmentation.d2, 4);
    assert_eq!(
        part_agreement(&anim, &run.segmentation.face_labels),
        (1.0, true)
    );
}

#[test]
fn one_pose_or_a_rigid_motion_gives_one_segment_per_component() {
    let anim = Articulated::creature();
    // One pose is refused by default (it cannot show motion); allowed, every arc weighs 0.
    let source = rigidseg::source::MemoryFrames::new(frames(&anim, 1), anim.mesh.vertex_count())
        .expect("frames fit");
    let refused = pipeline::segment(&anim.mesh, Box::new(source), &SegmentOptions::default());
    assert!(refused
        .expect_err("refused")
        .to_string()
        .contains("one pose"));
    let allow = SegmentOptions {
        allow_one_pose: true,
        ..SegmentOptions::paper()
    };
    let one = segment_frames(&anim.mesh, frames(&anim, 1), &allow);
    assert_eq!(one.segmentation.d2, 5);
    assert_eq!(one.segmentation.components, 5);
    let mut rigid = Articulated::creature();
    for c in &mut rigid.chains {
        c.amplitude = 0.0;
    }
    let rigid = Articulated::new(rigid.chains, 24);
    let run = segment_frames(&rigid.mesh, frames(&rigid, 24), &SegmentOptions::paper());
    assert_eq!(
        run.segmentation.d1, 5,
        "float noise must not split a rigidly moving mesh"
    );
    assert_eq!(run.segmentation.d2, 5);
    assert!(run.weights.iter().all(|&w| w == 0.0));
    // Without the noise floor the same motion does show float noise.
    let noisy = segment_frames(
        &rigid.mesh,
        frames(&rigid, 24),
        &SegmentOptions {
            noise_floor: 0.0,
            ..SegmentOptions::paper()
        },
    );
    assert!(noisy.weights.iter().any(|&w| w > 0.0));
}

#[test]
fn labels_do_not_depend_on_thread_count() {
    let anim = Articulated::creature();
    let fr = frames(&anim, 24);
    let base = segment_frames(
        &anim.mesh,
        fr.clone(),
        &SegmentOptions {
            threads: 1,
            ..SegmentOptions::paper()
        },
    );
    for threads in [2, 3, 8] {
        let run = segment_frames(
            &anim.mesh,
            fr.clone(),
            &SegmentOptions {
                threads,
                ..SegmentOptions::paper()
            },
        );
        assert_eq!(run.weights, base.weights, "{threads} threads");
        assert_eq!(run.segmentation, base.segmentation, "{threads} threads");
        assert_eq!(run.vertex_labels, base.vertex_labels);
    }
}

#[test]
fn relabelling_faces_and_vertices_gives_the_same_partition() {
    let anim = chain(4);
    let fr = frames(&anim, 20);
    let base = segment_frames(&anim.mesh, fr.clone(), &SegmentOptions::paper());
    let (nv, nf) = (anim.mesh.vertex_count(), anim.mesh.face_count());
    let mut rng = rigidseg::synth::Lcg(7);
    let mut vperm: Vec<usize> = (0..nv).collect(); // new index -> old index
    let mut fperm: Vec<usize> = (0..nf).collect();
    for p in [&mut vperm, &mut fperm] {
        for i in (1..p.len()).rev() {
            p.swap(i, (rng.next() * (i + 1) as f64) as usize);
        }
    }
    let mut new_of_old = vec![0u32; nv];
    for (new, &old) in vperm.iter().enumerate() {
        new_of_old[old] = new as u32;
    }
    let polys: Vec<Vec<u32>> = fperm
        .iter()
        .map(|&f| {
            let mut p: Vec<u32> = anim
                .mesh
                .face(f)
                .iter()
                .map(|&v| new_of_old[v as usize])
                .collect();
            p.rotate_left(f % 3); // also start each polygon at another corner
            p
        })
        .collect();
    let permute = |pos: &[f32]| -> Vec<f32> {
        vperm
            .iter()
            .flat_map(|&old| pos[3 * old..3 * old + 3].to_vec())
            .collect()
    };
    let mesh = Mesh::from_polygons(permute(&anim.mesh.positions), &polys).unwrap();
    let run = segment_frames(
        &mesh,
        fr.iter().map(|f| permute(f)).collect(),
        &SegmentOptions::paper(),
    );
    let back: Vec<u32> = {
        let mut b = vec![0; nf];
        for (new, &old) in fperm.iter().enumerate() {
            b[old] = run.segmentation.face_labels[new];
        }
        b
    };
    assert!(same_partition(&back, &base.segmentation.face_labels));
    // Corners taken in another order round differently in the last bits: t1 agrees to float precision.
    assert!((run.segmentation.t1 - base.segmentation.t1).abs() < 1e-6 * base.segmentation.t1);
    // Vertex labels follow the face partition; only a vertex whose faces tie between two
    // segments may go either way (ties go to the lower label, and label numbers follow face order).
    let to_base: std::collections::HashMap<u32, u32> = back
        .iter()
        .copied()
        .zip(base.segmentation.face_labels.iter().copied())
        .collect();
    let mut incident = vec![Vec::new(); nv];
    for f in 0..nf {
        for &v in anim.mesh.face(f) {
            incident[v as usize].push(base.segmentation.face_labels[f]);
        }
    }
    for old in 0..nv {
        let got = to_base[&(run.vertex_labels[new_of_old[old] as usize] as u32)];
        let want = base.vertex_labels[old] as u32;
        if got != want {
            let count = |l: u32| incident[old].iter().filter(|&&x| x == l).count();
            assert_eq!(
                count(got),
                count(want),
                "vertex {old}: {got} vs {want} is not a tie"
            );
        }
    }
}

#[test]
fn thresholds_can_be_overridden_or_refitted() {
    let anim = chain(3);
    let fr = frames(&anim, 20);
    let auto = segment_frames(&anim.mesh, fr.clone(), &SegmentOptions::paper());
    let tree_mean = auto
        .segmentation
        .tree
        .iter()
        .map(|a| a.weight as f64)
        .sum::<f64>()
        / auto.segmentation.tree.len() as f64;
    assert!((auto.segmentation.t1 - 4f64.ln() * tree_mean).abs() < 1e-9);
    let dual = segment_frames(
        &anim.mesh,
        fr.clone(),
        &SegmentOptions {
            t1_fit: T1Fit::Dual,
            ..SegmentOptions::paper()
        },
    );
    let dual_mean = dual.weights.iter().map(|&w| w as f64).sum::<f64>() / dual.weights.len() as f64;
    assert!((dual.segmentation.t1 - 4f64.ln() * dual_mean).abs() < 1e-9);
    // Cutting nothing leaves one segment per component; t2 = 1 merges nothing.
    let none = segment_frames(
        &anim.mesh,
        fr.clone(),
        &SegmentOptions {
            t1: Some(10.0),
            ..SegmentOptions::paper()
        },
    );
    assert_eq!((none.segmentation.d1, none.segmentation.d2), (1, 1));
    let no_merge = segment_frames(
        &anim.mesh,
        fr,
        &SegmentOptions {
            t2: Some(1.0),
            ..SegmentOptions::paper()
        },
    );
    assert_eq!(no_merge.segmentation.d2, no_merge.segmentation.d1);
    assert_eq!(no_merge.segmentation.t2, 1.0);
}

#[test]
fn nonmanifold_fins_and_degenerate_faces_are_counted_and_harmless() {
    let anim = chain(3);
    let mut polys: Vec<Vec<u32>> = (0..anim.mesh.face_count())
        .map(|f| anim.mesh.face(f).to_vec())
        .collect();
    // A fin on an interior edge of link 0, reusing a link-0 vertex: rigid with its link.
    let f0 = anim.mesh.face(5).to_vec();
    polys.push(vec![f0[0], f0[1], f0[2] + 3]);
    // A face that is a sliver in every pose: a new vertex at the midpoint of an edge.
    let nv = anim.mesh.vertex_count() as u32;
    let (a, b) = (f0[1], f0[2]);
    polys.push(vec![a, nv, b]);
    let with_mid = |pos: &[f32]| -> Vec<f32> {
        let mut p = pos.to_vec();
        for k in 0..3 {
            p.push((pos[3 * a as usize + k] + pos[3 * b as usize + k]) * 0.5);
        }
        p
    };
    let fr: Vec<Vec<f32>> = frames(&anim, 20).iter().map(|f| with_mid(f)).collect();
    let mesh = Mesh::from_polygons(with_mid(&anim.mesh.positions), &polys).unwrap();
    let run = segment_frames(&mesh, fr, &SegmentOptions::paper());
    assert_eq!(
        run.nonmanifold_edges, 2,
        "the fin's edge and the sliver's edge"
    );
    assert_eq!(run.segmentation.d2, 3);
    let mut labels = run.segmentation.face_labels.clone();
    labels.truncate(anim.mesh.face_count());
    assert_eq!(part_agreement(&anim, &labels), (1.0, true));
    assert!(run.boundary_edges > 0);
}

#[test]
fn stacked_copies_of_a_face_are_chained_not_paired() {
    // 5,000 copies of one face on its own vertices (a duplicated export): every pair of faces
    // on those three edges would be 37.5 million arcs.
    let anim = chain(3);
    let copies = 5_000;
    let mut polys: Vec<Vec<u32>> = (0..anim.mesh.face_count())
        .map(|f| anim.mesh.face(f).to_vec())
        .collect();
    let stacked = anim.mesh.face(5).to_vec();
    polys.extend(std::iter::repeat_n(stacked, copies));
    let mesh = Mesh::from_polygons(anim.mesh.positions.clone(), &polys).unwrap();
    for opts in [SegmentOptions::paper(), SegmentOptions::default()] {
        let run = segment_frames(&mesh, frames(&anim, 12), &opts);
        assert_eq!(run.crowded_edges, 3);
        assert!(
            run.arc_count <= 3 * mesh.face_count(),
            "{} arcs for {} faces",
            run.arc_count,
            mesh.face_count()
        );
        assert!(
            run.warnings
                .iter()
                .any(|w| w.contains("shared by more than")),
            "{:?}",
            run.warnings
        );
        if opts.method == Method::Rigid {
            // The copies move with link 0: the parts are still the chain's.
            let mut labels = run.segmentation.face_labels.clone();
            labels.truncate(anim.mesh.face_count());
            assert_eq!(part_agreement(&anim, &labels), (1.0, true));
        }
    }
}

#[test]
fn a_piece_parked_far_away_leaves_the_parts_alone_and_is_warned_about() {
    // The chain plus one still triangle (a stray prop), its sides the chain's median side, at
    // `away` median sides from the chain's first vertex.
    let anim = chain(3);
    let m = &anim.mesh;
    let side = weld::median_side(&m.positions, &m.face_starts, &m.face_vertices).unwrap();
    let with_far_triangle = |away: f32| {
        let mut positions = m.positions.clone();
        let first = m.vertex_count() as u32;
        let x = positions[0] + away * side;
        positions.extend([x, 0.0, 0.0, x + side, 0.0, 0.0, x, side, 0.0]);
        let mut polys: Vec<Vec<u32>> = (0..m.face_count()).map(|f| m.face(f).to_vec()).collect();
        polys.push(vec![first, first + 1, first + 2]);
        let mesh = Mesh::from_polygons(positions.clone(), &polys).unwrap();
        let poses: Vec<Vec<f32>> = frames(&anim, 12)
            .into_iter()
            .map(|mut f| {
                f.extend_from_slice(&positions[3 * first as usize..]);
                f
            })
            .collect();
        segment_frames(&mesh, poses, &SegmentOptions::default())
    };
    let far_warning =
        |run: &pipeline::SegmentRun| run.warnings.iter().any(|w| w.contains("empty gap"));
    let near = with_far_triangle(10.0);
    assert!(!far_warning(&near), "{:?}", near.warnings);
    // Parked far away, the triangle is left out of the boxes: the chain keeps its parts.
    for away in [1e6, 1e9] {
        let far = with_far_triangle(away);
        assert!(far_warning(&far), "{:?}", far.warnings);
        assert_eq!(far.rigid.as_ref().map(|r| r.far_vertices), Some(3));
        let mut labels = far.segmentation.face_labels.clone();
        labels.truncate(m.face_count());
        assert_eq!(part_agreement(&anim, &labels), (1.0, true), "{away}");
    }
    let near = with_far_triangle(100.0);
    let mut labels = near.segmentation.face_labels.clone();
    labels.truncate(m.face_count());
    assert_eq!(part_agreement(&anim, &labels), (1.0, true));
}

#[test]
fn the_same_motion_at_any_scale_gives_the_same_parts() {
    // Dihedral terms are fifth powers of edge lengths: in f32 they vanish for edges below about
    // 1e-8 and overflow above 1e7, and the paper's method gave one segment there.
    let anim = chain(3);
    let base = frames(&anim, 12);
    let labels = |scale: f32, opts: &SegmentOptions| {
        let times = |p: &[f32]| p.iter().map(|x| x * scale).collect::<Vec<f32>>();
        let mut mesh = anim.mesh.clone();
        mesh.positions = times(&mesh.positions);
        let poses = base.iter().map(|f| times(f)).collect();
        segment_frames(&mesh, poses, opts).segmentation.face_labels
    };
    for opts in [SegmentOptions::paper(), SegmentOptions::default()] {
        let at_one = labels(1.0, &opts);
        assert!(at_one.iter().any(|&l| l != at_one[0]), "{:?}", opts.method);
        for scale in [2f32.powi(-60), 2f32.powi(40)] {
            assert_eq!(labels(scale, &opts), at_one, "{scale}, {:?}", opts.method);
        }
        for scale in [1e-12f32, 1e12] {
            assert!(
                same_partition(&labels(scale, &opts), &at_one),
                "{scale}, {:?}",
                opts.method
            );
        }
    }
}

#[test]
fn a_still_animation_is_one_part_with_a_warning() {
    // Every frame the rest pose, moved and turned as a whole: nothing bends.
    let anim = chain(3);
    let rest = &anim.mesh.positions;
    let poses: Vec<Vec<f32>> = (0..6)
        .map(|k| {
            let (c, s) = (0.3 * k as f32).sin_cos();
            rest.chunks_exact(3)
                .flat_map(|p| [c * p[0] - s * p[1] + k as f32, s * p[0] + c * p[1], p[2]])
                .collect()
        })
        .collect();
    for opts in [SegmentOptions::paper(), SegmentOptions::default()] {
        let run = segment_frames(&anim.mesh, poses.clone(), &opts);
        assert_eq!(run.segmentation.d2, 1, "{:?}", opts.method);
        assert!(
            run.warnings.iter().any(|w| w.starts_with("nothing bends")),
            "{:?}",
            run.warnings
        );
    }
    // The chain's own motion bends: no such warning.
    let moving = segment_frames(&anim.mesh, frames(&anim, 6), &SegmentOptions::default());
    assert!(!moving
        .warnings
        .iter()
        .any(|w| w.starts_with("nothing bends")));
}

#[test]
fn a_twist_that_bends_no_edge_points_the_paper_method_at_the_rigid_one() {
    // A strip of 40 quads along x whose rungs turn about x, more the farther along: each quad
    // twists, but no dihedral angle at a rung changes, so the paper's weights are all 0.
    let n = 41usize;
    let strip = |twist: f32| -> Vec<f32> {
        (0..n)
            .flat_map(|i| {
                let a = twist * i as f32 / n as f32;
                let x = 0.05 * i as f32;
                [x, 0.0, 0.0, x, a.cos(), a.sin()]
            })
            .collect()
    };
    let quads: Vec<Vec<u32>> = (0..n as u32 - 1)
        .map(|i| vec![2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1])
        .collect();
    let mesh = Mesh::from_polygons(strip(0.0), &quads).unwrap();
    let poses: Vec<Vec<f32>> = (0..4).map(|k| strip(0.8 * k as f32)).collect();
    let paper = segment_frames(&mesh, poses.clone(), &SegmentOptions::paper());
    assert_eq!(paper.segmentation.d2, 1);
    assert!(
        paper
            .warnings
            .iter()
            .any(|w| w.starts_with("nothing bends") && w.contains("--method rigid")),
        "{:?}",
        paper.warnings
    );
    let rigid = segment_frames(&mesh, poses, &SegmentOptions::default());
    assert!(rigid.segmentation.d2 > 1, "{}", rigid.segmentation.d2);
}

#[test]
fn a_loose_vertex_far_away_changes_nothing() {
    // A point no face uses (a locator left in the export), 10⁶ median sides away: boxes, the
    // weld tolerance and the far-piece warning all follow the vertices faces use.
    let anim = chain(3);
    let m = &anim.mesh;
    let side = weld::median_side(&m.positions, &m.face_starts, &m.face_vertices).unwrap();
    let far = [m.positions[0] + 1e6 * side, 0.0, 0.0];
    let mut positions = m.positions.clone();
    positions.extend(far);
    let polys: Vec<Vec<u32>> = (0..m.face_count()).map(|f| m.face(f).to_vec()).collect();
    let mesh = Mesh::from_polygons(positions, &polys).unwrap();
    let poses: Vec<Vec<f32>> = frames(&anim, 12)
        .into_iter()
        .map(|mut f| {
            f.extend(far);
            f
        })
        .collect();
    let run = segment_frames(&mesh, poses.clone(), &SegmentOptions::default());
    let alone = segment_frames(m, frames(&anim, 12), &SegmentOptions::default());
    assert!(run.warnings.is_empty(), "{:?}", run.warnings);
    assert_eq!(run.segmentation.face_labels, alone.segmentation.face_labels);
    assert_eq!(
        part_agreement(&anim, &run.segmentation.face_labels),
        (1.0, true)
    );
    assert_eq!(run.weld.tolerance, alone.weld.tolerance);
    assert_eq!(run.vertex_labels.last(), Some(&-1));
    assert_eq!(
        run.vertex_labels[..m.vertex_count()],
        alone.vertex_labels[..]
    );
}

#[test]
fn a_face_with_zero_area_is_counted_as_degenerate() {
    // Two triangles hinged on an edge, plus a collapsed triangle on the hinge (all corners on a line).
    let pos = |angle: f32| -> Vec<f32> {
        let (c, s) = (angle.cos(), angle.sin());
        vec![
            0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, -c, 0.0, s, 0.0, 0.5, 0.0,
        ]
    };
    let mesh =
        Mesh::from_polygons(pos(0.0), &[vec![0, 2, 1], vec![0, 1, 3], vec![0, 4, 1]]).unwrap();
    let run = segment_frames(
        &mesh,
        vec![pos(0.0), pos(0.5), pos(1.0)],
        &SegmentOptions::paper(),
    );
    assert_eq!(run.degenerate_faces, 1);
    assert_eq!(run.arc_count, 3);
    // The hinge arc between the two real triangles measures the 1 radian swing.
    let hinge = run.weights.iter().cloned().fold(0.0f32, f32::max);
    assert!((hinge - 1.0).abs() < 1e-5, "hinge weight {hinge}");
}

#[test]
fn a_clip_that_barely_moves_is_split_with_a_warning() {
    // The chain bending by a tenth of a degree (a clip keyed on two nearly equal frames): the
    // rigid method still splits it, and says the motion is too small to trust.
    let barely = |amplitude: f64| {
        Articulated::new(
            vec![TubeChain {
                links: 3,
                amplitude,
                ..Default::default()
            }],
            20,
        )
    };
    let warned = |anim: &Articulated| {
        let run = segment_frames(&anim.mesh, frames(anim, 8), &SegmentOptions::default());
        let misfit = run.rigid.as_ref().map_or(f64::NAN, |r| r.misfit_as_one);
        let warned = run
            .warnings
            .iter()
            .any(|w| w.starts_with("the frames barely move"));
        (run.segmentation.d2, misfit, warned)
    };
    let (segments, misfit, warning) = warned(&barely(0.002));
    assert!(
        segments > 1 && misfit < 1e-3 && warning,
        "{segments} {misfit} {warning}"
    );
    let (segments, misfit, warning) = warned(&barely(0.7));
    assert!(
        segments > 1 && misfit > 1e-2 && !warning,
        "{segments} {misfit} {warning}"
    );
    // One small limb moving alone (a jaw, a finger) hardly moves the whole, but its joint bends.
    let mut finger_only = Articulated::limbs(6);
    for (i, c) in finger_only.chains.iter_mut().enumerate() {
        c.amplitude = if i == 2 { 0.3 } else { 0.0 };
    }
    let finger_only = Articulated::new(finger_only.chains, 16);
    let (segments, misfit, warning) = warned(&finger_only);
    assert!(
        segments > 1 && misfit < 1e-3 && !warning,
        "{segments} {misfit} {warning}"
    );
}
