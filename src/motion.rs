//! The `motion` job: a segmented OUTDIR + the frames once more → the least-squares rigid motion
//! of every segment in every frame, how far each part is from rigid, and the joint tree.
//!
//! Memory is O(segments × frames) for the transforms (the output) plus O(vertices) for the rest
//! pose; frames stream through [`crate::stream::map_frames`] as for `segment`.

use crate::error::{Error, Result};
use crate::io::output::{npy_f32, npy_f64, npy_i32, read_npy_ints, AtomicFiles};
use crate::io::state::State;
use crate::mesh::Mesh;
use crate::method::joint_links::joint_links;
use crate::method::motion::Parts;
use crate::method::skeleton::{border_lengths, joint_pivots, joint_tree};
use crate::pipeline::frame_list;
use crate::progress::ProgressMode;
use crate::source::{FrameSelection, FrameSource};
use crate::stream::{self, StreamReport};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

pub const MOTION_FILE: &str = "motion.npy";
pub const FRAMES_FILE: &str = "frames.npy";
/// int32 per vertex: the segment (joint) whose motion the vertex follows.
pub const BINDING_FILE: &str = "motion_labels.npy";

/// A part whose largest residual is below this share of its size moves rigidly (f32 rounding).
pub const RIGID_FRACTION: f64 = 1e-4;
/// Below this share it is near-rigid (safe to bind to one joint); above it, it deforms.
pub const NEAR_RIGID_FRACTION: f64 = 1e-2;

/// What `segment` left in OUTDIR: the rest mesh (from state.rsg), the current labels and report.
#[derive(Debug, Clone)]
pub struct Labelled {
    pub mesh: Mesh,
    pub face_labels: Vec<u32>,
    pub vertex_labels: Vec<i32>,
    pub segments: usize,
    pub report: Value,
    /// Each vertex's weld group (its lowest welded copy; itself when not welded), from the
    /// state: an unwelded export's copies share their group's joint and its borders.
    pub groups: Vec<u32>,
}

/// Reads OUTDIR's state, labels and report, checking they describe one mesh.
pub fn load_outdir(outdir: &Path) -> Result<Labelled> {
    let state = State::load_dir(outdir)?;
    let mesh = state.mesh();
    let groups = state.vertex_groups();
    let labels = |name: &str| -> Result<Vec<i64>> {
        let path = outdir.join(name);
        if !path.exists() {
            return Err(Error::file(
                &path,
                "no such file; run `rigidseg segment -o` into this directory first",
            ));
        }
        read_npy_ints(&path)
    };
    let faces = labels("face_labels.npy")?;
    let vertices = labels("vertex_labels.npy")?;
    let mismatch = |name: &str, what: &str, got: usize, want: usize| {
        Error::file(
            outdir.join(name),
            format!("{got} labels but the segmented mesh has {want} {what}; the labels are for another mesh"),
        )
    };
    if faces.len() != mesh.face_count() {
        return Err(mismatch(
            "face_labels.npy",
            "faces",
            faces.len(),
            mesh.face_count(),
        ));
    }
    if vertices.len() != mesh.vertex_count() {
        return Err(mismatch(
            "vertex_labels.npy",
            "vertices",
            vertices.len(),
            mesh.vertex_count(),
        ));
    }
    let segments = faces.iter().max().map_or(0, |&m| m + 1);
    if faces.iter().any(|&l| l < 0) || segments > mesh.face_count() as i64 {
        return Err(Error::file(
            outdir.join("face_labels.npy"),
            "labels must lie in 0..faces",
        ));
    }
    if vertices.iter().any(|&l| l < -1 || l >= segments) {
        return Err(Error::file(
            outdir.join("vertex_labels.npy"),
            format!("labels must lie in -1..{segments} (the face labels' segments)"),
        ));
    }
    let report_path = outdir.join("report.json");
    let text = String::from_utf8_lossy(&crate::io::read_input(&report_path)?).into_owned();
    let report: Value = serde_json::from_str(&text)
        .map_err(|e| Error::file(&report_path, format!("not JSON: {e}")))?;
    Ok(Labelled {
        mesh,
        face_labels: faces.iter().map(|&l| l as u32).collect(),
        vertex_labels: vertices.iter().map(|&l| l as i32).collect(),
        segments: segments as usize,
        report,
        groups,
    })
}

impl Labelled {
    /// The vertex fitted for `v`: its weld group's lowest copy.
    fn group_of(&self, v: usize) -> usize {
        self.groups.get(v).map_or(v, |&g| g as usize)
    }

    /// A source mesh must have the segmented mesh's connectivity.
    pub fn check_topology(&self, name: &str, other: &Mesh) -> Result<()> {
        if other.vertex_count() != self.mesh.vertex_count() {
            return Err(Error::file(
                name,
                format!(
                    "has {} vertices but the mesh segmented in OUTDIR has {}",
                    other.vertex_count(),
                    self.mesh.vertex_count()
                ),
            ));
        }
        if other.topology_hash() != self.mesh.topology_hash() {
            return Err(Error::file(
                name,
                format!(
                    "its faces differ from the mesh segmented in OUTDIR ({} faces there, {} here)",
                    self.mesh.face_count(),
                    other.face_count()
                ),
            ));
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
pub struct MotionOptions {
    pub threads: usize,
    pub selection: FrameSelection,
    pub progress: ProgressMode,
}

/// One segment's rigid motion over all frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentMotion {
    pub faces: usize,
    pub vertices: usize,
    /// Rest bounding-box diagonal of the segment's vertices.
    pub size: f64,
    /// RMS and max over vertices and frames of |R p + t − q|.
    pub rms: f64,
    pub max: f64,
    /// The frame number where `max` is reached (the first such frame).
    pub worst_frame: f64,
    /// The joint tree: parent segment (−1 for the root).
    pub parent: i32,
    /// Where the joint sits in the rest pose ([`joint_pivots`]).
    pub pivot: [f64; 3],
}

impl SegmentMotion {
    fn fraction(&self, x: f64) -> f64 {
        if self.size > 0.0 {
            x / self.size
        } else {
            0.0
        }
    }

    /// "rigid", "near-rigid" or "deforming", from max / size.
    pub fn kind(&self) -> &'static str {
        classify(self.fraction(self.max))
    }
}

pub fn classify(max_fraction: f64) -> &'static str {
    if max_fraction <= RIGID_FRACTION {
        "rigid"
    } else if max_fraction <= NEAR_RIGID_FRACTION {
        "near-rigid"
    } else {
        "deforming"
    }
}

/// Everything a motion run produced.
#[derive(Debug, Clone)]
pub struct MotionRun {
    pub frames: Vec<f64>,
    /// frames × segments × 4 × 4, row-major matrices M with q = M [p; 1].
    pub transforms: Vec<f32>,
    pub segments: Vec<SegmentMotion>,
    /// Joint order: every segment once, parents first.
    pub order: Vec<u32>,
    /// The segment whose motion each vertex follows: its vertex label, except at borders (see
    /// [`fit`]); −1 for a vertex on no face.
    pub binding: Vec<i32>,
    /// Vertices whose faces lie in more than one segment, and how many of them follow another
    /// segment than their vertex label.
    pub border_vertices: usize,
    pub rebound: usize,
    pub vertex_count: usize,
    /// Whole mesh: RMS and max over all labelled vertices and frames, the rest bounding-box
    /// diagonal, and where the max is.
    pub rms: f64,
    pub max: f64,
    pub size: f64,
    pub worst_frame: f64,
    pub worst_segment: usize,
    pub stream: StreamReport,
    pub seconds: f64,
}

/// Streams `source` and fits every segment of `lab` in every selected frame.
pub fn fit(
    lab: &Labelled,
    source: Box<dyn FrameSource>,
    opts: &MotionOptions,
) -> Result<MotionRun> {
    let start = Instant::now();
    let n = lab.segments;
    // On the welded topology: a seam-split export (every glTF through Blender) shares no edge
    // otherwise, so no vertex would be on a border and every segment would hang off the root.
    // Each group is fitted once, by its lowest copy; the other copies follow it.
    // Groups of another length (none, for a `Labelled` built in code) leave the faces as they are.
    let groups = (lab.groups.len() == lab.mesh.vertex_count()).then_some(&lab.groups[..]);
    let welded = crate::method::reassign::label_mesh(&lab.mesh, groups);
    let group_labels: Vec<i32> = lab
        .vertex_labels
        .iter()
        .enumerate()
        .map(|(v, &l)| if lab.group_of(v) == v { l } else { -1 })
        .collect();
    let parts = Parts::new(&welded, &lab.face_labels, &group_labels, n);
    let candidates = parts.candidate_count();
    let numbers = selected_numbers(&*source, &opts.selection);
    let mut transforms = Vec::new();
    let (mut sum_sq, mut max) = (vec![0.0f64; n], vec![0.0f64; n]);
    let mut worst = vec![numbers.first().copied().unwrap_or(0.0); n];
    let (mut border_sum, mut border_max) = (vec![0.0f64; candidates], vec![0.0f64; candidates]);
    let mut border_worst = vec![0.0f64; candidates];
    let stream = stream::fold_frames(
        source,
        lab.mesh.vertex_count(),
        &opts.selection,
        opts.threads,
        opts.progress,
        |frame| {
            let m = parts.fit_frame(frame);
            let mut matrices = Vec::with_capacity(16 * n);
            for f in &m.fits {
                // glam is column-major; numpy readers want rows.
                matrices.extend(f.matrix().transpose().to_cols_array().map(|x| x as f32));
            }
            (matrices, m)
        },
        |position, (matrices, m)| {
            let frame = numbers.get(position).copied().unwrap_or(position as f64);
            transforms.extend(matrices);
            for s in 0..n {
                sum_sq[s] += m.sum_sq[s];
                if m.max[s] > max[s] {
                    max[s] = m.max[s];
                    worst[s] = frame;
                }
            }
            for (c, &d) in m.border_sq.iter().enumerate() {
                border_sum[c] += d;
                let d = d.sqrt();
                if d > border_max[c] || position == 0 {
                    border_max[c] = d;
                    border_worst[c] = frame;
                }
            }
        },
    )?;
    // Each border vertex follows the segment whose motion fits it best over all frames (ties to
    // the lower label); its residual counts towards that segment.
    let mut binding = lab.vertex_labels.clone();
    let mut counts: Vec<usize> = (0..n).map(|s| parts.core_vertices(s)).collect();
    let mut rebound = 0;
    for (b, &v) in parts.border().iter().enumerate() {
        let (range, labels) = parts.candidates(b);
        let best = range.clone().fold(range.start, |best, c| {
            if border_sum[c] < border_sum[best] {
                c
            } else {
                best
            }
        });
        let s = labels[best - range.start] as usize;
        rebound += usize::from(binding[v as usize] != s as i32);
        binding[v as usize] = s as i32;
        counts[s] += 1;
        sum_sq[s] += border_sum[best];
        if border_max[best] > max[s] {
            max[s] = border_max[best];
            worst[s] = border_worst[best];
        }
    }
    for v in 0..binding.len() {
        binding[v] = binding[lab.group_of(v)];
    }
    let mut face_counts = vec![0usize; n];
    for &l in &lab.face_labels {
        face_counts[l as usize] += 1;
    }
    let borders = border_lengths(&welded, &lab.face_labels);
    let (links, joints) = joint_links(&welded, &lab.face_labels, n, &borders, &transforms);
    let (parents, order) = joint_tree(&face_counts, &links);
    let pivots = joint_pivots(&welded, &lab.face_labels, &parents, &joints);
    let frames = stream.frames.clone();
    let count = frames.len() as f64;
    let segments: Vec<SegmentMotion> = (0..n)
        .map(|s| SegmentMotion {
            faces: face_counts[s],
            vertices: counts[s],
            size: parts.size(s),
            rms: if counts[s] > 0 {
                (sum_sq[s] / (counts[s] as f64 * count)).sqrt()
            } else {
                0.0
            },
            max: max[s],
            worst_frame: worst[s],
            parent: parents[s],
            pivot: pivots[s].to_array(),
        })
        .collect();
    let bound: usize = counts.iter().sum();
    let worst_segment = (0..n).fold(0, |b, s| if max[s] > max[b] { s } else { b });
    Ok(MotionRun {
        rms: (sum_sq.iter().sum::<f64>() / (bound.max(1) as f64 * count)).sqrt(),
        max: max.get(worst_segment).copied().unwrap_or(0.0),
        worst_frame: worst.get(worst_segment).copied().unwrap_or(0.0),
        worst_segment,
        size: crate::method::weld::bbox_diagonal(&lab.mesh.positions),
        frames,
        transforms,
        segments,
        order,
        binding,
        border_vertices: parts.border().len(),
        rebound,
        vertex_count: lab.mesh.vertex_count(),
        stream,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The frame numbers a selection picks (empty when it picks none: the stream reports that).
fn selected_numbers(source: &dyn FrameSource, selection: &FrameSelection) -> Vec<f64> {
    selection
        .select(source.name(), source.frame_numbers())
        .map(|c| c.iter().map(|&i| source.frame_numbers()[i]).collect())
        .unwrap_or_default()
}

/// Bytes per frame per joint in a SkelAnimation: float3 translation + quatf rotation (scales
/// are constant, authored once).
pub const ANIMATION_BYTES_PER_JOINT: usize = 12 + 16;
/// Bytes per vertex of the binding: rest point (float3), joint index (int), weight (float).
pub const BINDING_BYTES_PER_VERTEX: usize = 12 + 4 + 4;

impl MotionRun {
    /// The "motion" object of report.json. `layer_bytes`: the size of the USD layer, if written.
    pub fn report(&self, layer_bytes: Option<u64>) -> Value {
        let frames = self.frames.len();
        let n = self.segments.len();
        let segments: Vec<Value> = self
            .segments
            .iter()
            .enumerate()
            .map(|(label, s)| {
                json!({
                    "label": label,
                    "faces": s.faces,
                    "vertices": s.vertices,
                    "size": s.size,
                    "rms": s.rms,
                    "max": s.max,
                    "rms_fraction": s.fraction(s.rms),
                    "max_fraction": s.fraction(s.max),
                    "worst_frame": s.worst_frame,
                    "kind": s.kind(),
                    "parent": s.parent,
                    "pivot": s.pivot,
                })
            })
            .collect();
        let kinds = ["rigid", "near-rigid", "deforming"]
            .map(|k| (k, self.segments.iter().filter(|s| s.kind() == k).count()));
        let point_cache = (frames * self.vertex_count * 12) as u64;
        let animation = (frames * n * ANIMATION_BYTES_PER_JOINT) as u64;
        let binding = (self.vertex_count * BINDING_BYTES_PER_VERTEX) as u64;
        let fraction = |x: f64| if self.size > 0.0 { x / self.size } else { 0.0 };
        let secs = self.stream.seconds.max(1e-9);
        json!({
            "frames_read": frames,
            "frames": frame_list(&self.frames),
            "rest_pose": "the mesh segment kept in state.rsg (--mesh, the first OBJ, a UsdSkel mesh's bind pose, or a USD run's first frame read)",
            "size": "rest bounding-box diagonal of the part's vertices (of the whole mesh for overall)",
            "matrices": "motion.npy: float32 frames x segments x 4 x 4, row-major M with q = M [p; 1], rest p to frame q",
            "thresholds": {"rigid": RIGID_FRACTION, "near_rigid": NEAR_RIGID_FRACTION},
            "segments": segments,
            "kinds": {"rigid": kinds[0].1, "near-rigid": kinds[1].1, "deforming": kinds[2].1},
            "overall": {
                "rms": self.rms,
                "max": self.max,
                "size": self.size,
                "rms_fraction": fraction(self.rms),
                "max_fraction": fraction(self.max),
                "worst_frame": self.worst_frame,
                "worst_segment": self.worst_segment,
            },
            "binding": {
                "file": BINDING_FILE,
                "rule": "a vertex follows its vertex label; a border vertex (faces in several segments) follows whichever of those segments' motion fits it best over all frames (least squares)",
                "border_vertices": self.border_vertices,
                "rebound": self.rebound,
            },
            "skeleton": {
                "root": self.order.first(),
                "order": self.order,
                "parents": self.segments.iter().map(|s| s.parent).collect::<Vec<_>>(),
            },
            "compression": {
                "point_cache_bytes": point_cache,
                "skeleton_animation_bytes": animation,
                "binding_bytes": binding,
                "ratio": point_cache as f64 / (animation + binding).max(1) as f64,
                "layer_bytes": layer_bytes,
                "source_bytes_read": self.stream.bytes_read,
            },
            "source": {
                "format": self.stream.format,
                "name": self.stream.source,
                "bytes_read": self.stream.bytes_read,
                "frames_per_second": frames as f64 / secs,
                "notes": self.stream.notes,
            },
            "seconds": {"frames": self.stream.seconds, "total": self.seconds},
        })
    }

    pub fn motion_npy(&self) -> Vec<u8> {
        npy_f32(
            &[self.frames.len(), self.segments.len(), 4, 4],
            &self.transforms,
        )
    }

    pub fn frames_npy(&self) -> Vec<u8> {
        npy_f64(&[self.frames.len()], &self.frames)
    }

    /// The OUTDIR files: motion.npy, frames.npy and report.json with "motion" set, atomically.
    pub fn write(
        &self,
        outdir: &Path,
        base_report: &Value,
        layer_bytes: Option<u64>,
    ) -> Result<Value> {
        let mut report = base_report.clone();
        let motion = self.report(layer_bytes);
        match report.as_object_mut() {
            Some(map) => {
                map.insert("motion".into(), motion);
            }
            None => return Err(Error::file(outdir.join("report.json"), "not a JSON object")),
        }
        let mut files = AtomicFiles::new(outdir)?;
        files.add(MOTION_FILE, &self.motion_npy())?;
        files.add(FRAMES_FILE, &self.frames_npy())?;
        files.add(BINDING_FILE, &npy_i32(self.binding.iter().copied()))?;
        let mut text =
            serde_json::to_string_pretty(&report).map_err(|e| Error::msg(e.to_string()))?;
        text.push('\n');
        files.add("report.json", text.as_bytes())?;
        files.commit()?;
        Ok(report)
    }
}
