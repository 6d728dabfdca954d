//! Writing results: NPY arrays, and (from [`super::atomic`]) atomic output sets and files.

use crate::error::{Error, Result};
use std::path::Path;

/// An NPY (format 1.0) file holding a 1-D little-endian int32 array, as numpy.save writes it.
pub fn npy_i32(values: impl ExactSizeIterator<Item = i32>) -> Vec<u8> {
    let header = format!(
        "{{'descr': '<i4', 'fortran_order': False, 'shape': ({},), }}",
        values.len()
    );
    // Magic (6) + version (2) + header length (2) + header + padding + '\n', a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let mut out = Vec::with_capacity(unpadded + padding + 4 * values.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&((header.len() + padding + 1) as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// An NPY (format 1.0) file of little-endian float32 values in C order with the given shape.
pub fn npy_f32(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let mut out = npy_header("<f4", shape, 4 * values.len());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// An NPY (format 1.0) file of little-endian float64 values in C order with the given shape.
pub fn npy_f64(shape: &[usize], values: &[f64]) -> Vec<u8> {
    let mut out = npy_header("<f8", shape, 8 * values.len());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Magic, version, header dict padded so the data starts at a multiple of 64.
fn npy_header(descr: &str, shape: &[usize], data_len: usize) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    let unpadded = 10 + header.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let mut out = Vec::with_capacity(unpadded + padding + data_len);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&((header.len() + padding + 1) as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');
    out
}

/// Reads a 1-D integer NPY array (int32 or int64, either byte order) as i64.
pub fn read_npy_ints(path: &Path) -> Result<Vec<i64>> {
    let bytes = crate::io::read_input(path)?;
    parse_npy_ints(&bytes).map_err(|e| Error::file(path, e))
}

pub fn parse_npy_ints(bytes: &[u8]) -> std::result::Result<Vec<i64>, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not an NPY file (bad magic)".into());
    }
    let (header_len, header_start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported NPY version {v}")),
    };
    let data_start = header_start + header_len;
    let header = bytes
        .get(header_start..data_start)
        .ok_or("truncated NPY header")?;
    let header = String::from_utf8_lossy(header);
    let header = header.trim();
    let descr = dict_value(header, "descr")
        .and_then(|v| v.strip_prefix('\'')?.split('\'').next())
        .unwrap_or("");
    let (order, kind, size) = match descr.as_bytes() {
        [o @ (b'<' | b'>' | b'|' | b'='), k @ (b'i' | b'u'), n @ (b'1' | b'2' | b'4' | b'8')] => {
            (*o, *k, (n - b'0') as usize)
        }
        _ => {
            return Err(format!(
                "NPY dtype {} is not an integer type (int8 to int64, uint8 to uint64); header is {header}",
                crate::error::quoted(descr.as_bytes())
            ))
        }
    };
    if header.contains("'fortran_order': True") {
        return Err("Fortran-ordered NPY arrays are not supported".into());
    }
    let shape = dict_value(header, "shape").unwrap_or("");
    let shape = shape.find(')').map_or(shape, |end| &shape[..=end]);
    let dims: Vec<&str> = shape
        .trim_start_matches('(')
        .split(')')
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .collect();
    let count = match dims.as_slice() {
        [n] => n.parse::<u64>().ok(),
        _ => None,
    }
    .ok_or_else(|| format!("NPY shape {shape} is not one-dimensional (one label per element)"))?;
    let data = &bytes[data_start..];
    if count.checked_mul(size as u64) != Some(data.len() as u64) {
        return Err(format!(
            "NPY data is {} bytes but the header's shape ({count},) of {descr} needs {}",
            data.len(),
            count as u128 * size as u128
        ));
    }
    let big = order == b'>';
    let signed = kind == b'i';
    data.chunks_exact(size)
        .enumerate()
        .map(|(i, c)| {
            let mut b = [0u8; 8];
            if big {
                for (i, &x) in c.iter().rev().enumerate() {
                    b[i] = x;
                }
            } else {
                b[..size].copy_from_slice(c);
            }
            let neg = signed && b[size - 1] & 0x80 != 0;
            if neg {
                for x in b.iter_mut().skip(size) {
                    *x = 0xff;
                }
            }
            let v = i64::from_le_bytes(b);
            if !signed && v < 0 {
                return Err(format!(
                    "label {} at position {i} is too large",
                    u64::from_le_bytes(b)
                ));
            }
            Ok(v)
        })
        .collect()
}

/// The text after `'key':` in an NPY header dict, up to the end of the dict.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let at = header.find(&format!("'{key}'"))?;
    let rest = header[at + key.len() + 2..].trim_start();
    Some(rest.strip_prefix(':')?.trim_start())
}

pub use super::atomic::{
    check_output_file, check_output_not_input, claim_output, release_all, write_atomic, AtomicFiles,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_64_aligned_and_round_trips() {
        let bytes = npy_i32([1, -2, 3].into_iter());
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        assert_eq!(bytes[10 + header_len - 1], b'\n');
        assert_eq!(parse_npy_ints(&bytes).unwrap(), vec![1, -2, 3]);
    }
}
