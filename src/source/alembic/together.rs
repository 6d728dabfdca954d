//! Every moving mesh of an archive as one mesh (`segment anim.abc --together`): a mesh whose
//! points are sampled, or one moved only by its Xforms (a robot's rigid pieces under its
//! joints), concatenated in stored order, points in world space through the Xforms above each,
//! at the union of the times any of them changes (each mesh and Xform at its nearest sample).

use super::abc::{Archive, Property};
use super::mesh::MAX_SAMPLES;
use super::xform::{ancestors, nearest_sample, xform_track, XformTrack};
use super::{AlembicFile, MeshInfo};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::source::{FrameBuf, FrameSource};
use glam::{DMat4, DVec3};
use std::sync::Arc;

/// One mesh of the record: where its points and faces lie in the whole.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub path: String,
    pub first_point: usize,
    pub points: usize,
    pub first_face: usize,
    pub faces: usize,
}

struct Track {
    path: String,
    p: Property,
    vertices: usize,
    xforms: Vec<XformTrack>,
    /// Its faces, as stored (read once, when it is chosen).
    faces: Mesh,
}

/// The frames of the meshes together.
pub struct TogetherSource {
    file: Arc<AlembicFile>,
    name: String,
    tracks: Vec<Track>,
    times: Vec<f64>,
    frames: Vec<f64>,
    fps: f64,
    vertices: usize,
    bytes_read: u64,
}

/// What `open_together` gives: the mesh (the first frame as its rest pose), its frames, the
/// members in order and the meshes left out with why.
pub struct Together {
    pub mesh: Mesh,
    pub source: TogetherSource,
    pub members: Vec<Member>,
    pub skipped: Vec<(String, String)>,
}

impl AlembicFile {
    pub fn open_together(self: &Arc<Self>) -> Result<Together> {
        let fail = |p: String| Error::file(&self.name, p);
        let a = &self.archive;
        let mut all_xforms = Vec::new();
        for o in a.objects().map_err(fail)? {
            if let Some(t) = xform_track(a, &o).map_err(fail)? {
                all_xforms.push(t);
            }
        }
        let by_path: std::collections::HashMap<&str, &XformTrack> =
            all_xforms.iter().map(|t| (t.path.as_str(), t)).collect();
        let mut tracks = Vec::new();
        let mut skipped = Vec::new();
        for m in &self.meshes {
            let xforms: Vec<XformTrack> =
                ancestors(&by_path, &m.path).into_iter().cloned().collect();
            if !m.is_animated() && !xforms.iter().any(|x| x.is_animated()) {
                skipped.push((
                    m.path.clone(),
                    "not animated (its points have one sample and no transform above it moves)"
                        .to_string(),
                ));
                continue;
            }
            if let Some(change) = self.size_change(m).map_err(fail)? {
                skipped.push((
                    m.path.clone(),
                    format!("topology changes over time ({change})"),
                ));
                continue;
            }
            // As `--all-meshes` does, a mesh whose faces change is left out, not the run.
            let faces = match self.mesh(m) {
                Ok(faces) => faces,
                Err(e) => match e.topology_change() {
                    Some(why) => {
                        skipped.push((m.path.clone(), why.to_string()));
                        continue;
                    }
                    None => return Err(e),
                },
            };
            tracks.push(Track {
                path: m.path.clone(),
                p: m.p.clone(),
                vertices: m.vertices,
                xforms,
                faces,
            });
        }
        if tracks.is_empty() {
            let all: Vec<&MeshInfo> = self.meshes.iter().collect();
            return Err(fail(if all.is_empty() {
                "no animated mesh: the archive holds no PolyMesh or SubD".to_string()
            } else {
                format!(
                    "no mesh moves: the points of every mesh have one sample and no transform above one moves ({})",
                    Self::listing(&all)
                )
            }));
        }
        let (times, fps) = self.union_times(&tracks)?;
        let frames: Vec<f64> = times.iter().map(|&t| snap(t * fps)).collect();
        if let Some(problem) = crate::source::frame_number_problem(&frames) {
            return Err(fail(format!(
                "the meshes' samples give {} (re-export the archive with one frame rate)",
                problem.describe(frames.len())
            )));
        }
        let (mut face_starts, mut face_vertices) = (vec![0u32], Vec::new());
        let mut members = Vec::new();
        let (mut first_point, mut first_face) = (0usize, 0usize);
        let too_many = || fail("the meshes together hold more than 2^32 corners".to_string());
        for t in &tracks {
            let own = &t.faces;
            let start = u32::try_from(face_vertices.len()).map_err(|_| too_many())?;
            let offset = u32::try_from(first_point).map_err(|_| too_many())?;
            face_vertices.extend(own.face_vertices.iter().map(|&v| v + offset));
            face_starts.extend(own.face_starts[1..].iter().map(|&s| s + start));
            members.push(Member {
                path: t.path.clone(),
                first_point,
                points: t.vertices,
                first_face,
                faces: own.face_count(),
            });
            first_point += t.vertices;
            first_face += own.face_count();
        }
        let vertices = first_point;
        let mut source = TogetherSource {
            file: self.clone(),
            name: format!("{} (meshes together)", self.name),
            tracks,
            times,
            frames,
            fps,
            vertices,
            bytes_read: 0,
        };
        let mut first = FrameBuf::default();
        source.read_frame(0, &mut first)?;
        let mesh = Mesh {
            positions: first.as_slice().to_vec(),
            face_starts,
            face_vertices,
        };
        mesh.validate()
            .map_err(|e| fail(format!("the meshes together: {e}")))?;
        source.bytes_read = 0;
        Ok(Together {
            mesh,
            source,
            members,
            skipped,
        })
    }

    /// Whether a stored sample of the mesh's points holds another point count than the first.
    fn size_change(&self, m: &MeshInfo) -> std::result::Result<Option<String>, String> {
        for s in 0..m.p.stored_samples() {
            let r = self.archive.stored_values(&m.p, s)?;
            // Only the block's size was read: drop the page it faulted in (memory stays flat
            // however long the shot).
            self.release(r.start.saturating_sub(24)..r.start + 4096);
            let bytes = r.len();
            if bytes != 12 * m.vertices {
                return Ok(Some(format!(
                    "sample {} has {} bytes of points, not the {} of the {} vertices at the first",
                    m.p.sample_of_stored(s),
                    bytes,
                    12 * m.vertices,
                    m.vertices
                )));
            }
        }
        Ok(None)
    }

    /// Seconds of every sample that moves a member (its points, or a transform above it),
    /// ascending, and the one frame rate they share.
    fn union_times(&self, tracks: &[Track]) -> Result<(Vec<f64>, f64)> {
        let a = &self.archive;
        let mut props: Vec<(&str, &Property)> = Vec::new();
        for t in tracks {
            if t.p.next_sample > 1 && !t.p.is_constant() {
                props.push((&t.path, &t.p));
            }
            for x in &t.xforms {
                props.extend(x.sampled().map(|p| (x.path.as_str(), p)));
            }
        }
        let mut fps: Option<f64> = None;
        let mut times = Vec::new();
        for (path, p) in props {
            let ts = &a.time_samplings[p.time_sampling as usize];
            let Some(rate) = ts.fps() else {
                return Err(Error::file(
                    &self.name,
                    format!("{path}: acyclic time sampling (no frame rate): --together needs every mesh and transform sampled at one frame rate"),
                ));
            };
            match fps {
                Some(f) if (f - rate).abs() > 1e-9 * f => {
                    return Err(Error::file(
                        &self.name,
                        format!("{path}: sampled at {rate} fps, another mesh or transform at {f}: --together needs one frame rate"),
                    ))
                }
                _ => fps = Some(rate),
            }
            if p.next_sample > MAX_SAMPLES {
                return Err(Error::file(
                    &self.name,
                    format!(
                        "truncated or corrupt Alembic archive: {path}: {} samples is not plausible",
                        p.next_sample
                    ),
                ));
            }
            times.extend((0..p.next_sample as usize).filter_map(|i| ts.time(i)));
            times.sort_by(f64::total_cmp);
            times.dedup_by(|b, a| ((*b - *a) * rate).abs() < 1e-6);
            if times.len() > MAX_SAMPLES as usize {
                return Err(Error::file(
                    &self.name,
                    format!("truncated or corrupt Alembic archive: the meshes together change at more than {MAX_SAMPLES} times"),
                ));
            }
        }
        Ok((times, fps.unwrap_or(24.0)))
    }
}

/// Frame numbers within 1e-6 of a whole frame are that frame.
fn snap(f: f64) -> f64 {
    if (f - f.round()).abs() < 1e-6 {
        f.round()
    } else {
        (f * 1e6).round() / 1e6
    }
}

impl TogetherSource {
    fn world(&self, a: &Archive, t: &Track, time: f64) -> Result<DMat4> {
        let mut m = DMat4::IDENTITY;
        for x in &t.xforms {
            let (local, inherits) = x
                .local_at(a, time)
                .map_err(|e| Error::file(&self.file.name, e))?;
            m = local * m;
            if !inherits {
                break;
            }
        }
        Ok(m)
    }
}

impl FrameSource for TogetherSource {
    fn name(&self) -> &str {
        &self.name
    }
    fn format(&self) -> &'static str {
        "abc"
    }
    fn vertex_count(&self) -> usize {
        self.vertices
    }
    fn frame_numbers(&self) -> &[f64] {
        &self.frames
    }
    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        self.file.check_unchanged()?;
        let a = &self.file.archive;
        let time = self.times[index];
        let out = buf.owned();
        out.clear();
        for t in &self.tracks {
            let fail = |p: String| Error::file(&self.file.name, format!("{}: {p}", t.path));
            let s = t.p.stored_index(nearest_sample(a, &t.p, time));
            let r = a.stored_values(&t.p, s).map_err(fail)?;
            if r.len() != 12 * t.vertices {
                return Err(fail(format!(
                    "the topology changes over time: a sample has {} bytes of points, not {}",
                    r.len(),
                    12 * t.vertices
                )));
            }
            let m = self.world(a, t, time)?;
            let bytes = a.container.bytes(r.clone());
            out.extend(bytes.chunks_exact(12).flat_map(|c| {
                let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]) as f64;
                let p = m.transform_point3(DVec3::new(f(0), f(4), f(8)));
                [p.x as f32, p.y as f32, p.z as f32]
            }));
            self.bytes_read += r.len() as u64;
            // Memory stays flat however long the shot, as for one mesh.
            self.file.release(r);
        }
        Ok(())
    }
    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
    fn notes(&self) -> Vec<String> {
        vec![format!(
            "{} meshes together, in world space through their transforms",
            self.tracks.len()
        )]
    }
    fn frames_per_second(&self) -> Option<f64> {
        Some(self.fps)
    }
}
