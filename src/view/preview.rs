//! The preview PNG: the mesh flat-shaded in its segment colours from a few views turning about
//! its upright principal axis, with a caption.

use super::font;
use super::palette::shade;
use super::raster::{Canvas, Rect, MIN_INTENSITY};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::DVec3;

pub const BACKGROUND: [u8; 3] = [255, 255, 255];
pub const TEXT: [u8; 3] = [0x30, 0x30, 0x30];
/// How far the views look down on the mesh.
const ELEVATION_DEGREES: f64 = 20.0;
/// Share of a panel the mesh may fill.
const FILL: f64 = 0.92;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub width: usize,
    pub height: usize,
    pub views: usize,
    /// The axis drawn upright, when the mesh's own convention is known (`--up z` for a
    /// Blender or 3ds Max export left Z-up); `None` takes the principal axis nearest +Y.
    pub up: Option<DVec3>,
}

impl Layout {
    /// Checks the flags: 1–12 views, each panel at least 16 × 16 pixels, at most 4096 × 4096.
    pub fn new(width: usize, height: usize, views: usize) -> Result<Layout> {
        if !(1..=12).contains(&views) {
            return Err(Error::msg(format!("--views {views}: give 1 to 12 views")));
        }
        if !(16..=4096).contains(&width) || !(16..=4096).contains(&height) {
            return Err(Error::msg(format!(
                "--size {width}x{height}: width and height must be 16 to 4096 pixels"
            )));
        }
        let layout = Layout {
            width,
            height,
            views,
            up: None,
        };
        if width / views < 16 || layout.panel_height() < 16 {
            return Err(Error::msg(format!(
                "--size {width}x{height}: too small for {views} views and the caption"
            )));
        }
        Ok(layout)
    }

    /// `--up AXIS` ([`parse_up`]), drawn upright.
    pub fn with_up(self, axis: Option<&str>) -> Result<Layout> {
        let up = axis.map(parse_up).transpose()?;
        Ok(Layout { up, ..self })
    }

    /// Parses `WIDTHxHEIGHT`.
    pub fn parse_size(text: &str) -> Result<(usize, usize)> {
        let bad = || {
            Error::msg(format!(
                "--size {text}: expected WIDTHxHEIGHT, e.g. 1600x600"
            ))
        };
        let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
        Ok((
            w.trim().parse().map_err(|_| bad())?,
            h.trim().parse().map_err(|_| bad())?,
        ))
    }

    /// Caption text scale: 2 (14-pixel letters) unless the image is small.
    pub fn text_scale(&self) -> usize {
        if self.height >= 200 {
            2
        } else {
            1
        }
    }

    pub fn caption_height(&self) -> usize {
        font::HEIGHT * self.text_scale() + 10
    }

    pub fn panel_height(&self) -> usize {
        self.height.saturating_sub(self.caption_height())
    }

    /// The pixels of view `k`; the last takes the width left over.
    pub fn panel(&self, k: usize) -> Rect {
        let w = self.width / self.views;
        let x1 = if k + 1 == self.views {
            self.width
        } else {
            (k + 1) * w
        };
        Rect {
            x0: k * w,
            y0: 0,
            x1,
            y1: self.panel_height(),
        }
    }
}

/// An orthographic camera: world point → pixel x, y and depth (smaller is nearer).
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub right: DVec3,
    pub up: DVec3,
    /// The direction the camera looks in.
    pub forward: DVec3,
    /// Pixels per world unit.
    pub scale: f64,
    /// The world point drawn at the panel's centre (in the right/up plane).
    pub centre: DVec3,
    pub panel: Rect,
}

impl Camera {
    pub fn project(&self, p: DVec3) -> [f32; 3] {
        let d = p - self.centre;
        let cx = (self.panel.x0 + self.panel.x1) as f64 / 2.0;
        let cy = (self.panel.y0 + self.panel.y1) as f64 / 2.0;
        [
            (cx + d.dot(self.right) * self.scale) as f32,
            (cy - d.dot(self.up) * self.scale) as f32,
            d.dot(self.forward) as f32,
        ]
    }
}

fn vertex(positions: &[f32], v: u32) -> DVec3 {
    let i = 3 * v as usize;
    DVec3::new(
        positions[i] as f64,
        positions[i + 1] as f64,
        positions[i + 2] as f64,
    )
}

/// Eigenvalues and unit eigenvectors of a symmetric 3 × 3 matrix (cyclic Jacobi, a fixed
/// number of sweeps, so the result is the same everywhere).
fn symmetric_eigen(mut a: [[f64; 3]; 3]) -> [(f64, DVec3); 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    [0, 1, 2].map(|i| (a[i][i], DVec3::new(v[0][i], v[1][i], v[2][i])))
}

/// `--up AXIS`: `x`, `y` or `z`; `-x`, `-y` or `-z` for a mesh standing on its head in its own
/// coordinates.
pub fn parse_up(axis: &str) -> Result<DVec3> {
    match axis {
        "x" => Ok(DVec3::X),
        "y" => Ok(DVec3::Y),
        "z" => Ok(DVec3::Z),
        "-x" => Ok(DVec3::NEG_X),
        "-y" => Ok(DVec3::NEG_Y),
        "-z" => Ok(DVec3::NEG_Z),
        other => Err(Error::msg(format!(
            "--up {other}: give x, y or z (or -x, -y, -z for a mesh upside down)"
        ))),
    }
}

/// The mesh's principal axes, snapped to coordinate axes, as (up, front): up is the one nearest
/// world +Y (turned to point up), front the remaining one of least spread, so the first view
/// sees the broadest side.
pub fn principal_axes(positions: &[f32]) -> (DVec3, DVec3) {
    upright_axes(positions, None)
}

/// [`principal_axes`] with the up axis given (`Some`), or found (`None`).
pub fn upright_axes(positions: &[f32], given: Option<DVec3>) -> (DVec3, DVec3) {
    let n = (positions.len() / 3).max(1) as f64;
    let points = (0..positions.len() as u32 / 3).map(|v| vertex(positions, v));
    let mean = points.clone().fold(DVec3::ZERO, |s, p| s + p) / n;
    let mut c = [[0.0; 3]; 3];
    for p in points {
        let d = (p - mean).to_array();
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] += d[i] * d[j] / n;
            }
        }
    }
    // Snapped to coordinate axes: meshes are modelled upright along them, and a pose's slight
    // tilt of the principal axes would tilt every view.
    let axes = symmetric_eigen(c);
    let up_i = (0..3)
        .max_by(|&i, &j| {
            axes[i]
                .1
                .y
                .abs()
                .total_cmp(&axes[j].1.y.abs())
                .then(j.cmp(&i))
        })
        .unwrap_or(1);
    let up = snap(axes[up_i].1);
    let up = if up.y < 0.0 || up.x < 0.0 || up.z < 0.0 {
        -up
    } else {
        up
    };
    let up = given.unwrap_or(up);
    // Front: of the other two coordinate axes, the one the mesh spreads least along.
    let k = (0..3).find(|&k| up[k] != 0.0).unwrap_or(1);
    let (a, b) = ((k + 1) % 3, (k + 2) % 3);
    let fi = if c[b][b] < c[a][a] { b } else { a };
    let mut front = [0.0; 3];
    front[fi] = 1.0;
    (up, DVec3::from_array(front))
}

/// The coordinate axis (with sign) nearest `v`; ties go to the lower axis.
fn snap(v: DVec3) -> DVec3 {
    let a = v.abs();
    let i = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let mut out = [0.0; 3];
    out[i] = v[i].signum();
    DVec3::from_array(out)
}

/// One camera per view, turning about the up axis in equal steps from the front axis, looking
/// down by [`ELEVATION_DEGREES`]; one scale for all views, the mesh filling its panels.
pub fn cameras(mesh: &Mesh, layout: &Layout) -> Vec<Camera> {
    let (up_axis, front) = upright_axes(&mesh.positions, layout.up);
    let side = up_axis.cross(front);
    let el = ELEVATION_DEGREES.to_radians();
    let mut cams: Vec<Camera> = (0..layout.views)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / layout.views as f64;
            let forward = (front * a.cos() + side * a.sin()) * el.cos() - up_axis * el.sin();
            let right = forward.cross(up_axis).normalize();
            let up = right.cross(forward);
            Camera {
                right,
                up,
                forward,
                scale: 1.0,
                centre: DVec3::ZERO,
                panel: layout.panel(k),
            }
        })
        .collect();
    let mut scale = f64::INFINITY;
    for cam in &mut cams {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for v in 0..mesh.vertex_count() as u32 {
            let p = vertex(&mesh.positions, v);
            let q = DVec3::new(p.dot(cam.right), p.dot(cam.up), 0.0);
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let mid = (lo + hi) / 2.0;
        cam.centre = cam.right * mid.x + cam.up * mid.y;
        let (pw, ph) = (
            (cam.panel.x1 - cam.panel.x0) as f64,
            (cam.panel.y1 - cam.panel.y0) as f64,
        );
        let ext = (hi - lo).max(DVec3::splat(1e-12));
        scale = scale.min(pw * FILL / ext.x).min(ph * FILL / ext.y);
    }
    for cam in &mut cams {
        cam.scale = if scale.is_finite() { scale } else { 1.0 };
    }
    cams
}

/// Light from the upper left, slightly behind the viewer; faces are lit on both sides (their
/// winding may be inconsistent), `MIN_INTENSITY` at grazing angles.
fn intensity(normal: DVec3, cam: &Camera) -> u8 {
    let light = (cam.right * -0.45 + cam.up * 0.6 - cam.forward * 0.66).normalize();
    let n = normal.normalize_or_zero();
    let lit = MIN_INTENSITY as f64 + (255.0 - MIN_INTENSITY as f64) * n.dot(light).abs();
    lit.round().clamp(MIN_INTENSITY as f64, 255.0) as u8
}

/// Renders `mesh` with face `f` in `colours[labels[f]]`, one panel per view, `caption` below.
pub fn render(
    mesh: &Mesh,
    labels: &[u32],
    colours: &[[u8; 3]],
    layout: &Layout,
    caption: &str,
) -> Canvas {
    let mut canvas = Canvas::new(layout.width, layout.height, BACKGROUND);
    let normals: Vec<DVec3> = (0..mesh.face_count()).map(|f| newell(mesh, f)).collect();
    for cam in cameras(mesh, layout) {
        let projected: Vec<[f32; 3]> = (0..mesh.vertex_count() as u32)
            .map(|v| cam.project(vertex(&mesh.positions, v)))
            .collect();
        for f in 0..mesh.face_count() {
            let face = mesh.face(f);
            let colour = shade(colours[labels[f] as usize], intensity(normals[f], &cam));
            for i in 1..face.len().saturating_sub(1) {
                let tri = [face[0], face[i], face[i + 1]].map(|v| projected[v as usize]);
                canvas.triangle(tri, colour, cam.panel);
            }
        }
    }
    let scale = layout.text_scale();
    let y = layout.panel_height() + 5;
    let max_chars = (layout.width.saturating_sub(10) / (font::ADVANCE * scale)).max(1);
    let text: String = caption.chars().take(max_chars).collect();
    let (w, h) = (layout.width, layout.height);
    font::draw(&text, 5, y, scale, |x, y| {
        if x < w && y < h {
            canvas.set(x, y, TEXT);
        }
    });
    canvas
}

/// A face's normal by Newell's method (polygons need not be planar).
fn newell(mesh: &Mesh, f: usize) -> DVec3 {
    let face = mesh.face(f);
    let mut n = DVec3::ZERO;
    for i in 0..face.len() {
        let a = vertex(&mesh.positions, face[i]);
        let b = vertex(&mesh.positions, face[(i + 1) % face.len()]);
        n += DVec3::new(
            (a.y - b.y) * (a.z + b.z),
            (a.z - b.z) * (a.x + b.x),
            (a.x - b.x) * (a.y + b.y),
        );
    }
    n
}

/// Where the labels of a level asked for (`--segments d`) come from, for a caption.
pub fn level_source(d: usize, automatic: usize) -> String {
    format!("--segments {d}; automatic {automatic}")
}

/// [`segment_preview`] of a run's written labels, captioned with the level it was asked for.
pub fn run_preview(mesh: &Mesh, run: &crate::pipeline::SegmentRun, up: Option<DVec3>) -> Vec<u8> {
    let asked = run
        .level
        .as_ref()
        .and_then(|l| l.detail["segments"].as_u64());
    let source = match asked {
        Some(d) => level_source(d as usize, run.segmentation.d2),
        None => "automatic".to_string(),
    };
    segment_preview(mesh, run.face_labels(), &source, up)
}

/// The count `segment --segments` wrote the scene's labels at (its report says so).
fn level_asked(scene: &super::Scene) -> Option<u64> {
    scene
        .report
        .as_ref()?
        .get("level")?
        .get("segments")?
        .as_u64()
}

/// Whether the scene's labels are the ones `segment` wrote (its report says so).
fn written_by_segment(scene: &super::Scene) -> bool {
    scene
        .report
        .as_ref()
        .and_then(|r| r.get("labels_from"))
        .and_then(|v| v.as_str())
        == Some("segment")
}

/// The caption: how many segments and where they come from.
pub fn caption(name: &str, scene: &super::Scene, requested: Option<usize>) -> String {
    let mut text = format!(
        "{name}: {} segments, {} faces",
        scene.segments,
        scene.mesh.face_count()
    );
    if let Some(s) = &scene.state {
        let seg = &s.segmentation;
        let how = match requested {
            Some(_) if scene.segments == seg.d2 => " (--segments, = automatic)".to_string(),
            Some(_) => format!(" (--segments; automatic {})", seg.d2),
            // A rigid run writes faces that follow its fitted vertices, not the cut itself.
            None if scene.face_labels == seg.face_labels || written_by_segment(scene) => {
                " (automatic)".to_string()
            }
            None => match level_asked(scene) {
                Some(d) => format!(" ({})", level_source(d as usize, seg.d2)),
                None => format!(" (face_labels.npy; automatic {})", seg.d2),
            },
        };
        text.push_str(&how);
    }
    text
}

/// `segment --preview`: the labels as written (`face_labels`), the caption saying where they
/// come from (`source`: "automatic", or the level asked for), the mesh's `up` axis (a USD
/// stage's, as report.json records it) drawn upright.
pub fn segment_preview(
    mesh: &Mesh,
    face_labels: &[u32],
    source: &str,
    up: Option<DVec3>,
) -> Vec<u8> {
    let layout = Layout {
        width: 1600,
        height: 600,
        views: 3,
        up,
    };
    let sizes = crate::method::labels::label_sizes(face_labels);
    let colours = super::segment_colours(mesh, face_labels, &sizes);
    let text = format!(
        "{} segments, {} faces ({source})",
        sizes.len(),
        face_labels.len()
    );
    render(mesh, face_labels, &colours, &layout, &text).png()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_finds_eigenpairs() {
        let a = [[4.0, 1.0, -2.0], [1.0, 2.0, 0.5], [-2.0, 0.5, 3.0]];
        for (l, v) in symmetric_eigen(a) {
            let av = DVec3::new(
                a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z,
                a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z,
                a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z,
            );
            assert!((av - v * l).length() < 1e-9 && (v.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn axes_are_upright_and_front_is_the_thin_side() {
        // A slab long in x, tall in y, thin in z: look along z first.
        let mut p = Vec::new();
        for (x, y, z) in [
            (-4.0, -1.0, -0.2),
            (4.0, 1.0, 0.2),
            (-4.0, 1.0, 0.2),
            (4.0, -1.0, -0.2),
        ] {
            p.extend([x, y, z]);
        }
        assert_eq!(principal_axes(&p), (DVec3::Y, DVec3::Z));
        // Told that z is up (a Z-up export), the front is the thinner of x and y.
        assert_eq!(upright_axes(&p, Some(DVec3::Z)), (DVec3::Z, DVec3::Y));
        assert_eq!(upright_axes(&p, Some(DVec3::X)), (DVec3::X, DVec3::Z));
    }
}
