//! Alembic Xform objects (AbcGeom's `.xform` schema): each one's local matrix at a time, and a
//! mesh's world matrix up through its parents, for reading several meshes in one space
//! (`segment --together`).
//!
//! `.ops` (uint8 × ops) encodes each operation as type << 4 | hint: scale (3 channels),
//! translate (3), rotate about an axis (x, y, z, degrees), matrix (16, row-major, row vectors),
//! rotate X / Y / Z (degrees). `.vals` (float64 × channels; an array property past 255) holds
//! every channel per sample; `.inherits` (bool) false makes the object ignore its parents.
//! Without `.vals` the transform is the identity. As Alembic's XformSample::getMatrix, the last
//! operation applies to points first.

use super::abc::{self, Archive, Object, Property, PropertyKind};
use glam::{DMat4, DVec3};

const POD_BOOL: u8 = 0;
const POD_UINT8: u8 = 1;
const POD_FLOAT64: u8 = 11;

/// One Xform object's operations and sampled properties.
#[derive(Debug, Clone)]
pub struct XformTrack {
    pub path: String,
    ops: Vec<u8>,
    channels: usize,
    vals: Option<Property>,
    inherits: Option<Property>,
}

/// Channels of an encoded operation, or None for an unknown type.
fn op_channels(op: u8) -> Option<usize> {
    match op >> 4 {
        0 | 1 => Some(3),
        2 => Some(4),
        3 => Some(16),
        4..=6 => Some(1),
        _ => None,
    }
}

/// The Xform behind an object, if it is one.
pub fn xform_track(a: &Archive, o: &Object) -> Result<Option<XformTrack>, String> {
    match abc::metadata_value(&o.meta, "schema") {
        Some(s) if s.starts_with("AbcGeom_Xform_") => {}
        _ => return Ok(None),
    }
    let props = a.object_properties(o)?;
    let Some(xform) = abc::find(&props, ".xform").filter(|p| p.kind == PropertyKind::Compound)
    else {
        return Ok(Some(XformTrack::identity(&o.path)));
    };
    let props = a.properties(xform.group)?;
    let bad = |what: &str| format!("{}: {what}", o.path);
    let mut track = XformTrack::identity(&o.path);
    if let Some(ops) = abc::find(&props, ".ops").filter(|p| p.next_sample > 0) {
        if ops.kind != PropertyKind::Scalar || ops.pod != POD_UINT8 {
            return Err(bad(
                "the transform's .ops is not the uint8 scalar Alembic writes",
            ));
        }
        let r = a.scalar_values(ops, 0)?;
        track.ops = a.container.bytes(r).to_vec();
        if track.ops.len() != ops.extent as usize {
            return Err(bad(
                "the transform's .ops holds another count than its header",
            ));
        }
        track.channels = track
            .ops
            .iter()
            .map(|&op| op_channels(op))
            .sum::<Option<usize>>()
            .ok_or_else(|| bad("the transform has an operation of unknown type"))?;
    }
    if let Some(vals) = abc::find(&props, ".vals").filter(|p| p.next_sample > 0) {
        let extent_ok = vals.kind == PropertyKind::Array || vals.extent as usize == track.channels;
        if vals.kind == PropertyKind::Compound || vals.pod != POD_FLOAT64 || !extent_ok {
            return Err(bad(
                "the transform's .vals is not float64 values, one per channel of its .ops",
            ));
        }
        track.vals = Some(vals.clone());
    }
    if let Some(inherits) = abc::find(&props, ".inherits").filter(|p| p.next_sample > 0) {
        if inherits.kind != PropertyKind::Scalar || inherits.pod != POD_BOOL {
            return Err(bad("the transform's .inherits is not a bool"));
        }
        track.inherits = Some(inherits.clone());
    }
    Ok(Some(track))
}

impl XformTrack {
    fn identity(path: &str) -> XformTrack {
        XformTrack {
            path: path.to_string(),
            ops: Vec::new(),
            channels: 0,
            vals: None,
            inherits: None,
        }
    }

    /// Whether the matrix or the inherits flag changes over the samples.
    pub fn is_animated(&self) -> bool {
        [&self.vals, &self.inherits]
            .into_iter()
            .flatten()
            .any(|p| p.next_sample > 1 && !p.is_constant())
    }

    /// The sampled properties whose samples are times the transform changes at.
    pub fn sampled(&self) -> impl Iterator<Item = &Property> {
        [&self.vals, &self.inherits]
            .into_iter()
            .flatten()
            .filter(|p| p.next_sample > 1 && !p.is_constant())
    }

    /// The local matrix (column vectors: p' = M p) and the inherits flag at `time` seconds.
    pub fn local_at(&self, a: &Archive, time: f64) -> Result<(DMat4, bool), String> {
        let inherits = match &self.inherits {
            Some(p) => {
                let r = a.scalar_values(p, p.stored_index(nearest_sample(a, p, time)))?;
                a.container.bytes(r).first().is_none_or(|&b| b != 0)
            }
            None => true,
        };
        let Some(vals) = &self.vals else {
            return Ok((DMat4::IDENTITY, inherits));
        };
        let s = vals.stored_index(nearest_sample(a, vals, time));
        let r = if vals.kind == PropertyKind::Array {
            a.stored_values(vals, s)?
        } else {
            a.scalar_values(vals, s)?
        };
        let bytes = a.container.bytes(r);
        if bytes.len() != 8 * self.channels {
            return Err(format!(
                "{}: the transform's sample holds {} values for {} channels",
                self.path,
                bytes.len() / 8,
                self.channels
            ));
        }
        let v: Vec<f64> = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        let m = matrix_of(&self.ops, &v);
        if !m.is_finite() {
            return Err(format!("{}: the transform is not finite", self.path));
        }
        Ok((m, inherits))
    }
}

/// The matrix of encoded operations `ops` with their channel values `v` (as many as the ops
/// take), in column-vector form: the last operation applies to points first.
fn matrix_of(ops: &[u8], v: &[f64]) -> DMat4 {
    let mut m = DMat4::IDENTITY;
    let mut at = 0;
    for &op in ops {
        let n = op_channels(op).unwrap_or(0);
        let Some(c) = v.get(at..at + n) else {
            break;
        };
        at += n;
        let deg = |d: f64| d.to_radians();
        m *= match op >> 4 {
            0 => DMat4::from_scale(DVec3::new(c[0], c[1], c[2])),
            1 => DMat4::from_translation(DVec3::new(c[0], c[1], c[2])),
            2 => {
                let axis = DVec3::new(c[0], c[1], c[2]);
                if axis.length_squared() == 0.0 {
                    DMat4::IDENTITY
                } else {
                    DMat4::from_axis_angle(axis.normalize(), deg(c[3]))
                }
            }
            // Row-major for row vectors is column-major for column vectors.
            3 => DMat4::from_cols_slice(c),
            4 => DMat4::from_rotation_x(deg(c[0])),
            5 => DMat4::from_rotation_y(deg(c[0])),
            _ => DMat4::from_rotation_z(deg(c[0])),
        };
    }
    m
}

/// The sample of `p` nearest to `time` seconds (ties to the earlier), by bisection over its
/// sampling (the times ascend with the index).
pub fn nearest_sample(a: &Archive, p: &Property, time: f64) -> usize {
    let n = p.next_sample as usize;
    let ts = &a.time_samplings[p.time_sampling as usize];
    let t = |i: usize| ts.time(i).unwrap_or(f64::INFINITY);
    if n <= 1 {
        return 0;
    }
    // The first sample at or after `time`.
    let (mut lo, mut hi) = (0usize, n - 1);
    if t(hi) <= time {
        return hi;
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if t(mid) < time {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    if lo > 0 && time - t(lo - 1) <= t(lo) - time {
        lo - 1
    } else {
        lo
    }
}

/// The Xforms above a mesh, nearest first (`by_path`: every Xform of the archive by its path).
pub fn ancestors<'a>(
    by_path: &std::collections::HashMap<&str, &'a XformTrack>,
    mesh_path: &str,
) -> Vec<&'a XformTrack> {
    let mut out = Vec::new();
    let mut path = mesh_path;
    while let Some(cut) = path.rfind('/') {
        path = &path[..cut];
        if path.is_empty() {
            break;
        }
        if let Some(track) = by_path.get(path) {
            out.push(*track);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operations_compose_as_alembic_does() {
        // translate (5, 0, 0) then rotate Z 90°, in stored order: a point is rotated first,
        // as XformSample::getMatrix's `ret = m * ret` over row vectors does.
        let m = matrix_of(&[1 << 4, 6 << 4], &[5.0, 0.0, 0.0, 90.0]);
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::new(5.0, 1.0, 0.0)).length() < 1e-12, "{p}");
        // Scale, then an axis-angle rotation (x, y, z, degrees): rotated first, then scaled.
        let m = matrix_of(&[0, 2 << 4], &[2.0, 2.0, 2.0, 0.0, 0.0, 1.0, 90.0]);
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::new(0.0, 2.0, 0.0)).length() < 1e-12, "{p}");
        // A matrix op's 16 values are Alembic's rows (row vectors): the translation is 12..15.
        let mut rows = [0.0; 16];
        for i in 0..4 {
            rows[5 * i] = 1.0;
        }
        rows[12..15].copy_from_slice(&[1.0, 2.0, 3.0]);
        let q = matrix_of(&[3 << 4], &rows).transform_point3(DVec3::ZERO);
        assert_eq!(q, DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(op_channels(7 << 4), None);
        // Too few values for the ops: the rest is left out, never read past the end.
        assert_eq!(matrix_of(&[1 << 4], &[1.0]), DMat4::IDENTITY);
    }
}
