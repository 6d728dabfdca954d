//! Writers for every cache format, written from the format descriptions (not from our readers),
//! so reading their files back checks the readers.
#![allow(dead_code)]

use exr::prelude::*;
use std::path::Path;

/// PC2: "POINTCACHE2\0", version 1, points, start frame, sample rate, samples; f32 LE xyz.
pub fn pc2(path: &Path, frames: &[Vec<f32>], start: f32, rate: f32) {
    let points = frames.first().map_or(0, |f| f.len() / 3);
    let mut out = b"POINTCACHE2\0".to_vec();
    out.extend(1i32.to_le_bytes());
    out.extend((points as i32).to_le_bytes());
    out.extend(start.to_le_bytes());
    out.extend(rate.to_le_bytes());
    out.extend((frames.len() as i32).to_le_bytes());
    for f in frames {
        out.extend(f.iter().flat_map(|x| x.to_le_bytes()));
    }
    std::fs::write(path, out).unwrap();
}

/// MDD: i32 BE frames, i32 BE points, f32 BE times, f32 BE xyz per frame; `rest` is written
/// before the first counted frame, uncounted, as older Blender exporters did.
pub fn mdd(path: &Path, frames: &[Vec<f32>], rest: Option<&[f32]>) {
    let points = frames.first().map_or(0, |f| f.len() / 3);
    let mut out = Vec::new();
    out.extend((frames.len() as i32).to_be_bytes());
    out.extend((points as i32).to_be_bytes());
    for i in 0..frames.len() {
        out.extend((i as f32 / 24.0).to_be_bytes());
    }
    for f in rest.into_iter().chain(frames.iter().map(Vec::as_slice)) {
        out.extend(f.iter().flat_map(|x| x.to_be_bytes()));
    }
    std::fs::write(path, out).unwrap();
}

/// How to lay out a vertex-animation texture.
#[derive(Clone)]
pub struct Vat {
    pub width: usize,
    pub half: bool,
    /// Channel prefix of the positions ("P" gives P.R, P.G, P.B); "" for plain R, G, B.
    pub prefix: &'static str,
    /// Another RGB layer written before the positions (e.g. normals), to test layer choice.
    pub decoy: Option<&'static str>,
    /// Store (p − min) / (max − min) instead of p.
    pub normalise: Option<(f32, f32)>,
    /// Header attributes (vatFrameCount, ...) to write.
    pub attributes: Vec<(&'static str, AttributeValue)>,
    pub encoding: Encoding,
    /// Extra blank rows at the bottom (a texture taller than its frames).
    pub padding_rows: usize,
}

impl Default for Vat {
    fn default() -> Self {
        Vat {
            width: 64,
            half: false,
            prefix: "P",
            decoy: None,
            normalise: None,
            attributes: Vec::new(),
            encoding: Encoding::UNCOMPRESSED,
            padding_rows: 0,
        }
    }
}

/// Rounds every coordinate through f16, as a half-float texture stores it.
pub fn to_half(frames: &[Vec<f32>]) -> Vec<Vec<f32>> {
    frames
        .iter()
        .map(|f| f.iter().map(|&x| f16::from_f32(x).to_f32()).collect())
        .collect()
}

/// The positions a reader decodes from a normalised float texture: min + t × (max − min).
pub fn denormalised(frames: &[Vec<f32>], (lo, hi): (f32, f32)) -> Vec<Vec<f32>> {
    frames
        .iter()
        .map(|f| {
            f.iter()
                .map(|&x| lo + ((x - lo) / (hi - lo)) * (hi - lo))
                .collect()
        })
        .collect()
}

/// Writes frames as a SideFX-style texture: texel (v mod width, frame × rows + v / width).
pub fn vat(path: &Path, frames: &[Vec<f32>], layout: &Vat) {
    let vertices = frames[0].len() / 3;
    let rows = vertices.div_ceil(layout.width);
    let (w, h) = (layout.width, rows * frames.len() + layout.padding_rows);
    let mut planes = vec![vec![0f32; w * h]; 3];
    for (f, frame) in frames.iter().enumerate() {
        for v in 0..vertices {
            let texel = (f * rows + v / w) * w + v % w;
            for k in 0..3 {
                let x = frame[3 * v + k];
                planes[k][texel] = match layout.normalise {
                    Some((lo, hi)) => (x - lo) / (hi - lo),
                    None => x,
                };
            }
        }
    }
    let samples = |p: &[f32]| {
        if layout.half {
            FlatSamples::F16(p.iter().map(|&x| f16::from_f32(x)).collect())
        } else {
            FlatSamples::F32(p.to_vec())
        }
    };
    let name = |c: &str| {
        if layout.prefix.is_empty() {
            c.to_string()
        } else {
            format!("{}.{c}", layout.prefix)
        }
    };
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    for (k, c) in ["R", "G", "B"].into_iter().enumerate() {
        list.push(AnyChannel::new(name(c).as_str(), samples(&planes[k])));
    }
    if let Some(decoy) = layout.decoy {
        // Same size, garbage values: reading it instead of the positions would change labels.
        for c in ["R", "G", "B"] {
            let junk: Vec<f32> = (0..w * h)
                .map(|i| ((i * 7919) % 101) as f32 * 0.01)
                .collect();
            list.push(AnyChannel::new(
                format!("{decoy}.{c}").as_str(),
                samples(&junk),
            ));
        }
    }
    let mut layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        layout.encoding,
        AnyChannels::sort(list),
    );
    for (k, v) in &layout.attributes {
        layer.attributes.other.insert(Text::from(*k), v.clone());
    }
    let image = Image::from_layer(layer);
    image.write().non_parallel().to_file(path).unwrap();
}
