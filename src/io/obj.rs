//! Wavefront OBJ as DCCs write it: `v` and `f` records, polygons of any size, `v/vt/vn` index
//! forms, negative (relative) indices; comments and every other record are ignored.

use crate::error::{quoted, Error, Result};
use crate::mesh::Mesh;
use std::path::Path;

/// What one OBJ file holds that we use.
#[derive(Debug, Default)]
pub struct ObjData {
    pub positions: Vec<f32>,
    pub face_starts: Vec<u32>,
    pub face_vertices: Vec<u32>,
}

/// Reads a whole mesh (vertices and faces) from an OBJ file.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let bytes = crate::io::read_input(path)?;
    let data = parse(&bytes, true).map_err(|e| Error::file(path, e))?;
    let mesh = Mesh {
        positions: data.positions,
        face_starts: data.face_starts,
        face_vertices: data.face_vertices,
    };
    if mesh.vertex_count() == 0 {
        return Err(Error::file(
            path,
            "no vertices (`v` records); is this an OBJ file?",
        ));
    }
    if mesh.face_count() == 0 {
        return Err(Error::file(
            path,
            "no faces (`f` records); a mesh needs at least one face",
        ));
    }
    Ok(mesh)
}

/// Reads only the vertex positions of an OBJ file into `out` (cleared first).
pub fn read_positions(path: &Path, out: &mut Vec<f32>) -> Result<()> {
    let bytes = crate::io::read_input(path)?;
    parse_positions(&bytes, out).map_err(|e| Error::file(path, e))
}

/// Parses vertex positions only, skipping faces and everything else.
pub fn parse_positions(bytes: &[u8], out: &mut Vec<f32>) -> std::result::Result<(), String> {
    out.clear();
    for_each_line(bytes, |line_no, line| {
        if let Some(rest) = record(line, b"v") {
            parse_vertex(rest, out).map_err(|e| format!("line {line_no}: {e}"))?;
        }
        Ok(())
    })
}

/// A mesh's faces, for checking that a pose's `f` records are the same.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Faces {
    pub face_starts: Vec<u32>,
    pub face_vertices: Vec<u32>,
}

/// Parses a pose: its vertex positions into `out`, and, when `mesh` is given, checks that its
/// face records (if it has any) are the mesh's, face by face. A pose without faces is accepted.
/// Ok(Some(problem)) when the positions parsed but the faces differ (callers report a wrong
/// vertex count first).
pub fn parse_pose(
    bytes: &[u8],
    out: &mut Vec<f32>,
    mesh: Option<&Faces>,
) -> std::result::Result<Option<String>, String> {
    let Some(mesh) = mesh else {
        return parse_positions(bytes, out).map(|()| None);
    };
    out.clear();
    let mut face = 0usize;
    let mut problem: Option<String> = None;
    let face_count = mesh.face_starts.len().saturating_sub(1);
    for_each_line(bytes, |line_no, line| {
        if let Some(rest) = record(line, b"v") {
            parse_vertex(rest, out).map_err(|e| format!("line {line_no}: {e}"))?;
        } else if problem.is_none() {
            if let Some(rest) = record(line, b"f") {
                problem = check_face(rest, line_no, face, out.len() / 3, mesh).err();
                face += 1;
            }
        }
        Ok(())
    })?;
    if problem.is_none() && face != 0 && face != face_count {
        problem = Some(format!(
            "has {face} faces but the mesh has {face_count}; every pose needs the mesh's faces"
        ));
    }
    Ok(problem)
}

/// Checks one `f` record (arguments `rest`, on line `line_no`) against the mesh's face `face`.
fn check_face(
    rest: &[u8],
    line_no: usize,
    face: usize,
    defined: usize,
    mesh: &Faces,
) -> std::result::Result<(), String> {
    let face_count = mesh.face_starts.len().saturating_sub(1);
    let want = match mesh.face_starts.get(face..face + 2) {
        Some(&[a, b]) => &mesh.face_vertices[a as usize..b as usize],
        _ => {
            return Err(format!(
                "line {line_no}: more faces than the mesh's {face_count}; every pose needs the mesh's faces"
            ))
        }
    };
    let mut corners = 0;
    for token in tokens(rest) {
        let v = parse_index(token, defined).map_err(|e| format!("line {line_no}: {e}"))?;
        if want.get(corners) != Some(&v) {
            return Err(format!(
                "line {line_no}: face {} differs from the mesh's (f {})",
                face + 1,
                want.iter()
                    .map(|v| (v + 1).to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            ));
        }
        corners += 1;
    }
    if corners != want.len() {
        return Err(format!(
            "line {line_no}: face {} has {corners} corners but the mesh's has {}",
            face + 1,
            want.len()
        ));
    }
    Ok(())
}

/// Parses an OBJ file. With `faces` false, `f` records are skipped unread.
pub fn parse(bytes: &[u8], faces: bool) -> std::result::Result<ObjData, String> {
    let mut data = ObjData {
        face_starts: vec![0],
        ..Default::default()
    };
    // Positive indices may refer to vertices defined later in the file; check them at the end.
    let mut max_index = (0u32, 0usize);
    for_each_line(bytes, |line_no, line| {
        if let Some(rest) = record(line, b"v") {
            parse_vertex(rest, &mut data.positions).map_err(|e| format!("line {line_no}: {e}"))?;
        } else if faces {
            if let Some(rest) = record(line, b"f") {
                let defined = data.positions.len() / 3;
                let start = data.face_vertices.len();
                for token in tokens(rest) {
                    let v =
                        parse_index(token, defined).map_err(|e| format!("line {line_no}: {e}"))?;
                    if v >= max_index.0 {
                        max_index = (v, line_no);
                    }
                    data.face_vertices.push(v);
                }
                let corners = data.face_vertices.len() - start;
                if corners < 3 {
                    return Err(format!(
                        "line {line_no}: face has {corners} vertices; a face needs at least 3"
                    ));
                }
                data.face_starts.push(data.face_vertices.len() as u32);
            }
        }
        Ok(())
    })?;
    let vertices = data.positions.len() / 3;
    if !data.face_vertices.is_empty() && max_index.0 as usize >= vertices {
        return Err(format!(
            "line {}: face index {} out of range (the file has {} vertices)",
            max_index.1,
            max_index.0 as u64 + 1,
            vertices
        ));
    }
    Ok(data)
}

fn for_each_line(
    bytes: &[u8],
    mut f: impl FnMut(usize, &[u8]) -> std::result::Result<(), String>,
) -> std::result::Result<(), String> {
    let mut line_no = 0;
    // A UTF-8 byte order mark (Notepad, some exporters on Windows) is not part of the first
    // record: left in, it hid the first `v` line and shifted every face index by one.
    let mut rest = bytes.strip_prefix(UTF8_BOM).unwrap_or(bytes);
    while !rest.is_empty() {
        line_no += 1;
        let end = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
        let mut line = &rest[..end];
        rest = if end < rest.len() {
            &rest[end + 1..]
        } else {
            &[]
        };
        if let [head @ .., b'\r'] = line {
            line = head;
        }
        f(line_no, line)?;
    }
    Ok(())
}

/// The UTF-8 byte order mark, ignored at the start of a text input.
pub const UTF8_BOM: &[u8] = b"\xef\xbb\xbf";

/// If `line` is a record of the given keyword, its arguments, without a trailing `# comment`
/// (DCCs write them after `v` and `f` records).
fn record<'a>(line: &'a [u8], keyword: &[u8]) -> Option<&'a [u8]> {
    let line = trim_start(line);
    let rest = line.strip_prefix(keyword)?;
    let rest = match rest.first() {
        Some(b' ') | Some(b'\t') | None => rest,
        _ => return None,
    };
    Some(memchr::memchr(b'#', rest).map_or(rest, |at| &rest[..at]))
}

fn trim_start(s: &[u8]) -> &[u8] {
    let n = s.iter().take_while(|c| **c == b' ' || **c == b'\t').count();
    &s[n..]
}

fn tokens(s: &[u8]) -> impl Iterator<Item = &[u8]> {
    s.split(|c| *c == b' ' || *c == b'\t')
        .filter(|t| !t.is_empty())
}

fn parse_vertex(rest: &[u8], out: &mut Vec<f32>) -> std::result::Result<(), String> {
    let mut n = 0;
    for token in tokens(rest).take(3) {
        let x =
            parse_f32(token).ok_or_else(|| format!("bad vertex coordinate {}", quoted(token)))?;
        if !x.is_finite() {
            return Err(format!(
                "vertex {} has a non-finite coordinate {}",
                out.len() / 3 + 1,
                quoted(token)
            ));
        }
        out.push(x);
        n += 1;
    }
    if n < 3 {
        return Err(format!("vertex record has {n} coordinates; expected x y z"));
    }
    Ok(())
}

/// A decimal number as f32, correctly rounded. Plain decimals whose significant digits fit in
/// 24 bits once trailing zeros are dropped (what exporters write) take Clinger's fast path — an
/// exact integer divided by an exact power of ten is one correctly rounded IEEE operation;
/// anything else goes to the standard parser, so the result is always what `str::parse` gives.
fn parse_f32(token: &[u8]) -> Option<f32> {
    const POW10: [f32; 11] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10];
    let (neg, body) = match token.first()? {
        b'-' => (true, &token[1..]),
        b'+' => (false, &token[1..]),
        _ => (false, token),
    };
    let (mut mantissa, mut digits, mut frac, mut seen_dot, mut any) =
        (0u64, 0u32, 0usize, false, false);
    for &c in body {
        match c {
            b'0'..=b'9' => {
                any = true;
                if mantissa != 0 || c != b'0' {
                    digits += 1;
                    if digits > 18 {
                        return parse_f32_slow(token);
                    }
                }
                mantissa = mantissa * 10 + (c - b'0') as u64;
                frac += seen_dot as usize;
            }
            b'.' if !seen_dot => seen_dot = true,
            _ => return parse_f32_slow(token),
        }
    }
    while frac > 0 && mantissa != 0 && mantissa % 10 == 0 {
        mantissa /= 10;
        frac -= 1;
    }
    if mantissa == 0 {
        frac = 0;
    }
    if !any || frac >= POW10.len() || mantissa > 1 << 24 {
        return parse_f32_slow(token);
    }
    let x = mantissa as f32 / POW10[frac];
    Some(if neg { -x } else { x })
}

fn parse_f32_slow(token: &[u8]) -> Option<f32> {
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// Parses one face corner (`i`, `i/t`, `i//n`, `i/t/n`) to a zero-based vertex index.
fn parse_index(token: &[u8], defined: usize) -> std::result::Result<u32, String> {
    let head = token.split(|c| *c == b'/').next().unwrap_or(token);
    let i = parse_int(head).ok_or_else(|| format!("bad face index {}", quoted(head)))?;
    if i > 0 {
        u32::try_from(i - 1).map_err(|_| format!("face index {i} out of range"))
    } else if i < 0 {
        let v = defined as i64 + i;
        if v < 0 {
            return Err(format!(
                "relative face index {i} points before the first vertex ({defined} defined so far)"
            ));
        }
        Ok(v as u32)
    } else {
        Err("face index 0 is invalid (OBJ indices start at 1)".to_string())
    }
}

/// A decimal integer with an optional sign; None for anything else or overflow.
fn parse_int(s: &[u8]) -> Option<i64> {
    let (neg, digits) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    if digits.is_empty() || digits.len() > 18 {
        return None;
    }
    let mut v: i64 = 0;
    for &c in digits {
        if !c.is_ascii_digit() {
            return None;
        }
        v = v * 10 + (c - b'0') as i64;
    }
    Some(if neg { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_float_path_matches_the_standard_parser() {
        let mut rng = crate::synth::Lcg(42);
        let mut texts: Vec<String> = [
            "0",
            "-0",
            "+1.5",
            ".5",
            "5.",
            "1e3",
            "-2.5E-3",
            "0.000000123",
            "123456789.5",
            "nan",
            "inf",
            "-",
            ".",
            "1.2.3",
            "0x10",
            "1_0",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for _ in 0..20000 {
            let v = (rng.next() - 0.5) * 10f64.powi((rng.next() * 12.0) as i32 - 6);
            let digits = 1 + (rng.next() * 9.0) as usize;
            texts.push(format!("{v:.digits$}"));
            texts.push(format!("{}", v as f32));
        }
        for t in &texts {
            let want: Option<f32> = t.parse().ok();
            let got = parse_f32(t.as_bytes());
            assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{t}");
        }
    }

    #[test]
    fn parses_index_forms_negative_indices_and_ignores_other_records() {
        let text =
            b"# c\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
                     g grp\ns 1\nusemtl m\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -2//1 -1//1\nl 1 2\n";
        let d = parse(text, true).unwrap();
        assert_eq!(d.positions.len(), 12);
        assert_eq!(d.face_starts, vec![0, 4, 7]);
        assert_eq!(d.face_vertices, vec![0, 1, 2, 3, 0, 2, 3]);
    }

    #[test]
    fn a_byte_order_mark_and_trailing_comments_are_ignored() {
        let text = b"\xef\xbb\xbfv 0 0 0\nv 1 0 0 # tip\nv 0 1 0#no space\n\
                     f 1 2 3 # a face\nf 3 2 1#\n";
        let d = parse(text, true).unwrap();
        assert_eq!(
            d.positions,
            vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        );
        assert_eq!(d.face_vertices, vec![0, 1, 2, 2, 1, 0]);
        let mut out = Vec::new();
        parse_positions(text, &mut out).unwrap();
        assert_eq!(out.len(), 9);
        let faces = Faces {
            face_starts: d.face_starts.clone(),
            face_vertices: d.face_vertices.clone(),
        };
        assert_eq!(parse_pose(text, &mut out, Some(&faces)), Ok(None));
        // A BOM only counts at the very start; `v#` is not a vertex record.
        let e = parse(b"v 0 0 0\n\xef\xbb\xbfv 1 0 0\nv 0 1 0\nf 1 2 3\n", true).unwrap_err();
        assert!(e.contains("out of range (the file has 2 vertices)"), "{e}");
        assert_eq!(parse(b"v#0 0 0\n", true).unwrap().positions.len(), 0);
    }

    #[test]
    fn messages_quote_the_file_text_plainly() {
        let e = parse(b"v 0 0 \\\n", true).unwrap_err();
        assert!(e.ends_with("bad vertex coordinate \"\\\""), "{e}");
        let e = parse(b"v 0 0 0\nf 1 \"x\" 1\n", true).unwrap_err();
        assert!(e.ends_with("bad face index \"\"x\"\""), "{e}");
        let e = parse(b"v 0 0 0\nf 1 a\tb\x01 1\n", true).unwrap_err();
        assert!(e.ends_with("bad face index \"a\""), "{e}");
        let e = parse(b"v 0 0 x\x01y\n", true).unwrap_err();
        assert!(e.ends_with("bad vertex coordinate \"x?y\""), "{e}");
    }

    #[test]
    fn crlf_and_tabs() {
        let d = parse(b"v\t0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n", true).unwrap();
        assert_eq!(d.face_vertices, vec![0, 1, 2]);
    }

    #[test]
    fn bad_records_name_the_line() {
        let e = parse(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 5\n", true).unwrap_err();
        assert!(e.contains("line 4") && e.contains("out of range"), "{e}");
        let e = parse(b"v 0 0 0\nv 1 0 x\n", true).unwrap_err();
        assert!(
            e.contains("line 2") && e.contains("bad vertex coordinate"),
            "{e}"
        );
        let e = parse(b"v 0 0 0\nv nan 0 0\n", true).unwrap_err();
        assert!(e.contains("line 2") && e.contains("non-finite"), "{e}");
        let e = parse(b"v 0 0 0\nf 0 1 1\n", true).unwrap_err();
        assert!(e.contains("index 0"), "{e}");
        let e = parse(b"v 0 0 0\nf 1 -3 1\n", true).unwrap_err();
        assert!(e.contains("relative"), "{e}");
        let e = parse(b"v 0 0 0\nv 0 0 0\nf 1 2\n", true).unwrap_err();
        assert!(e.contains("at least 3"), "{e}");
    }
}
