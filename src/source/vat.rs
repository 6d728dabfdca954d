//! OpenEXR vertex-animation textures (VAT), the SideFX Labs soft-body layout.
//!
//! One texel per vertex along a row (R, G, B = x, y, z), a frame wrapping onto
//! ceil(vertices / width) rows, frames stacked top to bottom. Blocks are decoded one at a time in
//! file order, so memory holds a block and the frames it touches, not the whole texture.

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use exr::block::reader::{ChunksReader, FilteredChunksReader, SequentialBlockDecompressor};
use exr::block::UncompressedBlock;
use exr::meta::attribute::{AttributeValue, ChannelList, SampleType, Text};
use exr::meta::header::Header;
use exr::prelude::f16;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

pub const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Header attributes that describe the layout (integers, or floats for the bounds).
pub const ATTR_FRAMES: &str = "vatFrameCount";
pub const ATTR_ROWS_PER_FRAME: &str = "vatRowsPerFrame";
pub const ATTR_VERTICES: &str = "vatVertexCount";
pub const ATTR_BOUNDS_MIN: &str = "vatBoundsMin";
pub const ATTR_BOUNDS_MAX: &str = "vatBoundsMax";

/// How to read a texture when its header does not say (flags of `rigidseg segment`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VatOptions {
    /// Layer name; default "P", else the first layer with R, G and B channels.
    pub layer: Option<String>,
    /// Texels hold (position − min) / (max − min) in 0..1.
    pub bounds: Option<(f32, f32)>,
    pub frames: Option<usize>,
    pub rows_per_frame: Option<usize>,
}

type Blocks = SequentialBlockDecompressor<FilteredChunksReader<BufReader<Counting>>>;

pub struct Vat {
    name: String,
    blocks: Blocks,
    channels: ChannelList,
    /// Index in `channels` of R, G and B.
    rgb: [usize; 3],
    width: usize,
    rows_per_frame: usize,
    vertices: usize,
    numbers: Vec<f64>,
    /// (offset, scale) applied to every texel.
    decode: (f32, f32),
    /// Frames some decoded block has touched: positions and how many values are filled.
    pending: BTreeMap<usize, (Vec<f32>, usize)>,
    spare: Vec<Vec<f32>>,
    scratch: Vec<f32>,
    scratch_half: Vec<f16>,
    bytes: Arc<AtomicU64>,
    notes: Vec<String>,
}

/// A layer candidate: a part of the file and the channel-name prefix of its R, G, B.
struct Candidate {
    name: String,
    part: usize,
    rgb: [usize; 3],
}

impl Vat {
    pub fn open(path: &Path, opts: &VatOptions, mesh_vertices: usize) -> Result<Vat> {
        let err = |m: String| Error::file(path, m);
        let (mut file, size) = crate::io::open_regular(path)?;
        let mut magic = [0u8; 4];
        let is_exr = file.read_exact(&mut magic).is_ok() && magic == MAGIC;
        if !is_exr {
            return Err(err(
                "not an OpenEXR file (it does not start with the EXR magic number 76 2f 31 01)"
                    .into(),
            ));
        }
        file.seek(SeekFrom::Start(0))
            .map_err(|e| Error::io(path, &e))?;
        super::exr_check::check_header(&mut BufReader::new(&mut file), size, mesh_vertices)
            .map_err(err)?;
        file.seek(SeekFrom::Start(0))
            .map_err(|e| Error::io(path, &e))?;
        let bytes = Arc::new(AtomicU64::new(0));
        let reader = BufReader::new(Counting {
            file,
            bytes: bytes.clone(),
        });
        let reader = exr::block::read(reader, true)
            .map_err(|e| err(format!("not a readable EXR file: {e}")))?;
        let headers = reader.headers();
        let candidates = candidates(headers);
        let wanted = opts.layer.as_deref();
        let chosen = match wanted {
            Some(name) => candidates.iter().find(|c| c.name == name),
            None => candidates
                .iter()
                .find(|c| c.name == "P")
                .or(candidates.first()),
        };
        let Some(chosen) = chosen else {
            let all: Vec<String> = headers
                .iter()
                .flat_map(|h| h.channels.list.iter().map(|c| c.name.to_string()))
                .collect();
            let what = match wanted {
                Some(name) => format!("has no layer {name:?} with R, G and B channels"),
                None => "has no layer with R, G and B channels".to_string(),
            };
            return Err(err(format!("{what} (channels: {})", all.join(", "))));
        };
        let (part, rgb, layer_name) = (chosen.part, chosen.rgb, chosen.name.clone());
        let header = &headers[part];
        if header.deep {
            return Err(err("deep EXR images are not vertex textures".into()));
        }
        for &c in &rgb {
            let ch = &header.channels.list[c];
            if ch.sample_type == SampleType::U32 {
                return Err(err(format!(
                    "channel {} holds u32 samples; positions need half or float",
                    ch.name
                )));
            }
            if ch.sampling.x() != 1 || ch.sampling.y() != 1 {
                return Err(err(format!(
                    "channel {} is subsampled; a vertex texture needs one sample per texel",
                    ch.name
                )));
            }
        }
        let (width, height) = (header.layer_size.x(), header.layer_size.y());
        let layout = Layout::resolve(header, opts, mesh_vertices, width, height).map_err(err)?;
        let decode = match layout.bounds {
            Some((lo, hi)) => (lo, hi - lo),
            None => (0.0, 1.0),
        };
        let channels = header.channels.clone();
        let blocks = reader
            .filter_chunks(true, |_, tile, block| {
                block.layer == part && tile.is_largest_resolution_level()
            })
            .map_err(|e| err(format!("EXR offset table: {e}")))?
            .sequential_decompressor(true);
        let mut notes = vec![format!(
            "layer {layer_name:?}, {width}×{height} texels, {} rows per frame",
            layout.rows_per_frame
        )];
        if let Some((lo, hi)) = layout.bounds {
            notes.push(format!("texels normalised to bounds {lo}..{hi}"));
        }
        Ok(Vat {
            name: path.display().to_string(),
            blocks,
            channels,
            rgb,
            width,
            rows_per_frame: layout.rows_per_frame,
            vertices: layout.vertices,
            numbers: (1..=layout.frames).map(|i| i as f64).collect(),
            decode,
            pending: BTreeMap::new(),
            spare: Vec::new(),
            scratch: Vec::new(),
            scratch_half: Vec::new(),
            bytes,
            notes,
        })
    }

    /// Scatters one decoded block into the frames it covers (frames before `first` are done).
    fn take_block(
        &mut self,
        block: &UncompressedBlock,
        first: usize,
    ) -> std::result::Result<(), String> {
        let n = self.vertices;
        for line in block.lines(&self.channels) {
            let Some(k) = self.rgb.iter().position(|&c| c == line.location.channel) else {
                continue;
            };
            let (x0, y) = (line.location.position.x(), line.location.position.y());
            let frame = y / self.rows_per_frame;
            let v0 = (y % self.rows_per_frame) * self.width + x0;
            if frame < first || frame >= self.numbers.len() || v0 >= n {
                continue;
            }
            let count = line.location.sample_count.min(n - v0);
            let values = &mut self.scratch;
            values.resize(line.location.sample_count, 0.0);
            match self.channels.list[line.location.channel].sample_type {
                SampleType::F16 => {
                    self.scratch_half.resize(values.len(), f16::ZERO);
                    line.read_samples_into_slice(&mut self.scratch_half)
                        .map_err(|e| e.to_string())?;
                    for (v, h) in values.iter_mut().zip(&self.scratch_half) {
                        *v = h.to_f32();
                    }
                }
                SampleType::F32 => line
                    .read_samples_into_slice(values.as_mut_slice())
                    .map_err(|e| e.to_string())?,
                SampleType::U32 => return Err("u32 samples".into()),
            }
            let spare = &mut self.spare;
            let (data, filled) = self.pending.entry(frame).or_insert_with(|| {
                let mut v = spare.pop().unwrap_or_default();
                v.clear();
                v.resize(3 * n, 0.0);
                (v, 0)
            });
            let (offset, scale) = self.decode;
            for (i, &t) in values[..count].iter().enumerate() {
                data[3 * (v0 + i) + k] = offset + t * scale;
            }
            *filled += count;
        }
        Ok(())
    }
}

impl FrameSource for Vat {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> &'static str {
        "exr"
    }

    fn vertex_count(&self) -> usize {
        self.vertices
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        // Frames passed over (by --step or --frames) are dropped as soon as they are behind us.
        while let Some(entry) = self.pending.first_entry() {
            if *entry.key() >= index {
                break;
            }
            self.spare.push(entry.remove().0);
        }
        loop {
            if let Some((_, filled)) = self.pending.get(&index) {
                if *filled == 3 * self.vertices {
                    let (data, _) = self.pending.remove(&index).unwrap_or_default();
                    let old = std::mem::replace(buf.owned(), data);
                    self.spare.push(old);
                    return Ok(());
                }
            }
            let frame = self.numbers[index];
            let block = match self.blocks.next() {
                Some(Ok(block)) => block,
                Some(Err(e)) => {
                    return Err(Error::file(
                        &self.name,
                        format!("frame {frame}: EXR data unreadable: {e}"),
                    ))
                }
                None => {
                    return Err(Error::file(
                        &self.name,
                        format!("frame {frame}: the EXR data ends before the frame is complete"),
                    ))
                }
            };
            self.take_block(&block, index)
                .map_err(|e| Error::file(&self.name, format!("frame {frame}: {e}")))?;
        }
    }

    fn bytes_read(&self) -> u64 {
        self.bytes.load(Ordering::Relaxed)
    }

    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }
}

/// Where every vertex of every frame sits, from header attributes, flags and the image size.
struct Layout {
    vertices: usize,
    rows_per_frame: usize,
    frames: usize,
    bounds: Option<(f32, f32)>,
}

impl Layout {
    fn resolve(
        h: &Header,
        opts: &VatOptions,
        mesh_vertices: usize,
        width: usize,
        height: usize,
    ) -> std::result::Result<Layout, String> {
        let vertices =
            pick(int_attr(h, ATTR_VERTICES)?, None, "", ATTR_VERTICES)?.unwrap_or(mesh_vertices);
        if vertices == 0 || width == 0 {
            return Err(format!(
                "{width}×{height} texels for {vertices} vertices: nothing to read"
            ));
        }
        let rows = pick(
            int_attr(h, ATTR_ROWS_PER_FRAME)?,
            opts.rows_per_frame,
            "--vat-rows-per-frame",
            ATTR_ROWS_PER_FRAME,
        )?
        .unwrap_or(vertices.div_ceil(width));
        if rows == 0 || rows.saturating_mul(width) < vertices {
            return Err(format!(
                "{rows} rows of {width} texels per frame cannot hold {vertices} vertices"
            ));
        }
        let frames = match pick(int_attr(h, ATTR_FRAMES)?, opts.frames, "--vat-frames", ATTR_FRAMES)? {
            Some(f) => f,
            None if height.is_multiple_of(rows) => height / rows,
            None => {
                return Err(format!(
                    "{height} rows are not a whole number of frames of {rows} rows; give --vat-frames or --vat-rows-per-frame"
                ))
            }
        };
        if frames.saturating_mul(rows) > height {
            return Err(format!(
                "{frames} frames of {rows} rows need {} rows but the texture has {height}",
                frames.saturating_mul(rows)
            ));
        }
        let header_bounds = match (
            float_attr(h, ATTR_BOUNDS_MIN)?,
            float_attr(h, ATTR_BOUNDS_MAX)?,
        ) {
            (Some(lo), Some(hi)) => Some((lo, hi)),
            (None, None) => None,
            _ => {
                return Err(format!(
                    "the header gives only one of {ATTR_BOUNDS_MIN} and {ATTR_BOUNDS_MAX}"
                ))
            }
        };
        let bounds = match (header_bounds, opts.bounds) {
            (Some(a), Some(b)) if a != b => {
                return Err(format!(
                    "--vat-bounds {} {} disagrees with the header's bounds {} {}",
                    b.0, b.1, a.0, a.1
                ))
            }
            (a, b) => a.or(b),
        };
        if let Some((lo, hi)) = bounds {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(format!("bounds {lo} {hi}: need finite MIN < MAX"));
            }
            // Positions are MIN + texel × (MAX − MIN) in f32: a span that overflows would make
            // every texel NaN, reported as a bad frame instead of bad bounds.
            if !(hi - lo).is_finite() {
                return Err(format!(
                    "bounds {} {}: MAX − MIN overflows float32 (at most about 3.4e38); give bounds that enclose the mesh",
                    super::short_number(lo as f64),
                    super::short_number(hi as f64)
                ));
            }
        }
        Ok(Layout {
            vertices,
            rows_per_frame: rows,
            frames,
            bounds,
        })
    }
}

/// The header's value if present (a flag must agree with it), else the flag's.
fn pick(
    header: Option<usize>,
    flag: Option<usize>,
    flag_name: &str,
    attr: &str,
) -> std::result::Result<Option<usize>, String> {
    match (header, flag) {
        (Some(h), Some(f)) if h != f => Err(format!(
            "{flag_name} {f} disagrees with the header's {attr} = {h}"
        )),
        (h, f) => Ok(h.or(f)),
    }
}

fn attr<'h>(h: &'h Header, name: &str) -> Option<&'h AttributeValue> {
    let find = |m: &'h std::collections::HashMap<Text, AttributeValue>| {
        m.iter().find(|(k, _)| Text::eq(k, name)).map(|(_, v)| v)
    };
    find(&h.own_attributes.other).or_else(|| find(&h.shared_attributes.other))
}

fn int_attr(h: &Header, name: &str) -> std::result::Result<Option<usize>, String> {
    match attr(h, name) {
        None => Ok(None),
        Some(AttributeValue::I32(v)) if *v >= 0 => Ok(Some(*v as usize)),
        Some(AttributeValue::F32(v)) if *v >= 0.0 && v.fract() == 0.0 => Ok(Some(*v as usize)),
        Some(v) => Err(format!(
            "header attribute {name} must be a whole number ≥ 0, not {}",
            describe(v)
        )),
    }
}

/// An attribute value in words, for messages (not Rust's Debug text).
fn describe(v: &AttributeValue) -> String {
    match v {
        AttributeValue::I32(x) => format!("the int {x}"),
        AttributeValue::F32(x) => format!("the float {x}"),
        AttributeValue::F64(x) => format!("the double {x}"),
        AttributeValue::Text(t) => format!("the text {:?}", t.to_string()),
        AttributeValue::Custom { kind, bytes } => format!(
            "an attribute of type {:?} ({} bytes)",
            kind.to_string(),
            bytes.len()
        ),
        _ => "an attribute of another type".to_string(),
    }
}

fn float_attr(h: &Header, name: &str) -> std::result::Result<Option<f32>, String> {
    match attr(h, name) {
        None => Ok(None),
        Some(AttributeValue::F32(v)) => Ok(Some(*v)),
        Some(AttributeValue::F64(v)) => Ok(Some(*v as f32)),
        Some(AttributeValue::I32(v)) => Ok(Some(*v as f32)),
        Some(v) => Err(format!(
            "header attribute {name} must be a number, not {}",
            describe(v)
        )),
    }
}

/// Every (part, channel prefix) holding R, G and B, named as `--layer` matches them: the prefix
/// ("P" for P.R, P.G, P.B), else the part's name, joined by '.' when both are present.
fn candidates(headers: &[Header]) -> Vec<Candidate> {
    let mut out = Vec::new();
    for (part, h) in headers.iter().enumerate() {
        let names: Vec<String> = h.channels.list.iter().map(|c| c.name.to_string()).collect();
        let mut prefixes: Vec<&str> = names
            .iter()
            .map(|n| n.rsplit_once('.').map_or("", |(p, _)| p))
            .collect();
        prefixes.dedup();
        for prefix in prefixes {
            let find = |s: &str| {
                let full = if prefix.is_empty() {
                    s.to_string()
                } else {
                    format!("{prefix}.{s}")
                };
                names.iter().position(|n| *n == full)
            };
            let (Some(r), Some(g), Some(b)) = (find("R"), find("G"), find("B")) else {
                continue;
            };
            let part_name = h
                .own_attributes
                .layer_name
                .as_ref()
                .map(|t| t.to_string())
                .unwrap_or_default();
            let name = match (part_name.is_empty(), prefix.is_empty()) {
                (true, _) => prefix.to_string(),
                (false, true) => part_name,
                (false, false) => format!("{part_name}.{prefix}"),
            };
            if out.iter().all(|c: &Candidate| c.name != name) {
                out.push(Candidate {
                    name,
                    part,
                    rgb: [r, g, b],
                });
            }
        }
    }
    out
}

/// A file that counts the bytes read from it (the report's "bytes read").
struct Counting {
    file: File,
    bytes: Arc<AtomicU64>,
}

impl Read for Counting {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.file.read(buf)?;
        self.bytes.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

impl Seek for Counting {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}
