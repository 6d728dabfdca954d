//! A look at an OpenEXR header before the exr crate decodes it: the crate sizes its offset
//! tables and block buffers from the header, so a corrupt data window can ask for gigabytes.
//! Here every part's data window, tile size and chunk count is checked against the file's size
//! and the mesh (a vertex texture's row holds the mesh's vertices, not millions of texels).

use std::io::Read;

/// Header sizes as the file states them.
struct Part {
    window: Option<[i32; 4]>,
    compression: u8,
    tiles: Option<(u32, u32)>,
    chunk_count: Option<i32>,
}

/// Checks the header of `bytes` (the file's start, at most the header) against `file_size` and
/// the mesh's vertex count. Err is one line for the user.
pub fn check_header(reader: &mut impl Read, file_size: u64, vertices: usize) -> Result<(), String> {
    let mut r = Bytes { reader, read: 0 };
    r.take(4)?; // magic, checked by the caller
    let flags = u32::from_le_bytes(r.array()?);
    let multipart = flags & 0x1000 != 0;
    let single_tiled = flags & 0x200 != 0;
    let mut parts = Vec::new();
    loop {
        let mut part = Part {
            window: None,
            compression: 0,
            tiles: None,
            chunk_count: None,
        };
        let mut any = false;
        loop {
            let name = r.text()?;
            if name.is_empty() {
                break;
            }
            any = true;
            let ty = r.text()?;
            let size = i32::from_le_bytes(r.array()?);
            if size < 0 || size as u64 > file_size {
                return Err(format!(
                    "EXR header attribute {} claims {size} bytes; the file has {file_size}",
                    crate::error::quoted(name.as_bytes())
                ));
            }
            let value = r.take(size as usize)?;
            let int = |i: usize| {
                value
                    .get(4 * i..4 * i + 4)
                    .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            };
            match (name.as_str(), ty.as_str()) {
                ("dataWindow", "box2i") => {
                    part.window = match (int(0), int(1), int(2), int(3)) {
                        (Some(a), Some(b), Some(c), Some(d)) => Some([a, b, c, d]),
                        _ => return Err("EXR dataWindow attribute is too short".into()),
                    }
                }
                ("compression", _) => part.compression = value.first().copied().unwrap_or(0),
                ("tiles", "tiledesc") => {
                    if let (Some(x), Some(y)) = (int(0), int(1)) {
                        part.tiles = Some((x as u32, y as u32));
                    }
                }
                ("chunkCount", "int") => part.chunk_count = int(0),
                _ => {}
            }
        }
        if !any {
            break;
        }
        parts.push(part);
        if !multipart {
            break;
        }
    }
    if parts.is_empty() {
        return Err("EXR file has no header".into());
    }
    let width_limit = 4 * vertices as u64 + 4096;
    for (i, p) in parts.iter().enumerate() {
        let which = if parts.len() > 1 {
            format!("EXR part {i}")
        } else {
            "EXR".to_string()
        };
        let Some([x0, y0, x1, y1]) = p.window else {
            return Err(format!("{which} header has no dataWindow"));
        };
        const COORD: i64 = 1 << 30;
        if [x0, y0, x1, y1].iter().any(|&c| (c as i64).abs() > COORD) || x1 < x0 || y1 < y0 {
            return Err(format!(
                "{which} dataWindow ({x0}, {y0})-({x1}, {y1}) is not a plausible image"
            ));
        }
        let (w, h) = (
            (x1 as i64 - x0 as i64 + 1) as u64,
            (y1 as i64 - y0 as i64 + 1) as u64,
        );
        if w > width_limit {
            return Err(format!(
                "{which} image is {w} texels wide, but a vertex texture for {vertices} vertices needs at most a row per frame's vertices"
            ));
        }
        let chunks = match p.tiles {
            Some((tx, ty)) if single_tiled || multipart => {
                if tx == 0 || ty == 0 || tx as u64 > width_limit || ty as u64 > h.max(1) * 2 + 64 {
                    return Err(format!("{which} tile size {tx}×{ty} is not plausible"));
                }
                w.div_ceil(tx as u64) * h.div_ceil(ty as u64)
            }
            _ => h.div_ceil(lines_per_block(p.compression)),
        };
        if let Some(c) = p.chunk_count {
            if c < 0 || c as u64 > file_size / 8 {
                return Err(format!(
                    "{which} chunkCount {c} cannot fit in a file of {file_size} bytes"
                ));
            }
        }
        // Every chunk has an 8-byte offset, and at least a few bytes of data.
        if chunks.saturating_mul(8) > file_size.saturating_sub(r.read) {
            return Err(format!(
                "{which} image of {w}×{h} texels needs {chunks} blocks; the file ({file_size} bytes) is too short to hold them (truncated or corrupt)"
            ));
        }
    }
    Ok(())
}

fn lines_per_block(compression: u8) -> u64 {
    match compression {
        0..=2 => 1,      // none, RLE, ZIPS
        3 | 5 => 16,     // ZIP, PXR24
        4 | 6..=8 => 32, // PIZ, B44, B44A, DWAA
        9 => 256,        // DWAB
        _ => 1,
    }
}

struct Bytes<'a, R: Read> {
    reader: &'a mut R,
    read: u64,
}

impl<R: Read> Bytes<'_, R> {
    fn take(&mut self, n: usize) -> Result<Vec<u8>, String> {
        let mut v = Vec::new();
        (&mut *self.reader)
            .take(n as u64)
            .read_to_end(&mut v)
            .map_err(|e| e.to_string())?;
        if v.len() < n {
            return Err("EXR header is truncated".into());
        }
        self.read += n as u64;
        Ok(v)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let v = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(&v);
        Ok(a)
    }

    /// A NUL-terminated name (at most 255 bytes, as long names allow).
    fn text(&mut self) -> Result<String, String> {
        let mut out = Vec::new();
        loop {
            let [b] = self.array::<1>()?;
            if b == 0 {
                break;
            }
            out.push(b);
            if out.len() > 255 {
                return Err("EXR header holds an attribute name longer than 255 bytes".into());
            }
        }
        Ok(String::from_utf8_lossy(&out).into_owned())
    }
}
