//! Which reader a file needs: by `--format`, else by its content (magic numbers, header and size).
//!
//! To add a format: a [`Format`] variant, its name in [`Format::NAMES`], a line in [`detect`]
//! and an arm in [`open_inputs_with`].

use super::mdd::{self, Mdd};
use super::pc2::{self, Pc2};
use super::vat::{self, Vat, VatOptions};
use super::{FrameSource, ObjSequence};
use crate::error::{Error, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Obj,
    Pc2,
    Mdd,
    Exr,
}

impl Format {
    pub const NAMES: &'static [(&'static str, Format)] = &[
        ("obj", Format::Obj),
        ("pc2", Format::Pc2),
        ("mdd", Format::Mdd),
        ("exr", Format::Exr),
    ];

    /// The name `--format` takes and the report shows.
    pub fn name(self) -> &'static str {
        Format::NAMES
            .iter()
            .find(|(_, f)| *f == self)
            .map_or("?", |(n, _)| n)
    }

    pub fn parse(name: &str) -> Result<Format> {
        let lower = name.to_ascii_lowercase();
        Format::NAMES
            .iter()
            .find(|(n, _)| *n == lower)
            .map(|&(_, f)| f)
            .ok_or_else(|| {
                let names: Vec<&str> = Format::NAMES.iter().map(|(n, _)| *n).collect();
                Error::msg(format!(
                    "--format {name}: unknown format; use one of {}",
                    names.join(", ")
                ))
            })
    }
}

/// How to open the inputs: the format (None: detect) and the EXR texture layout.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputOptions {
    pub format: Option<Format>,
    pub vat: VatOptions,
    /// The mesh's faces: OBJ poses that have face records must have these.
    pub faces: Option<std::sync::Arc<crate::io::obj::Faces>>,
}

/// Tells the format from the first bytes of a file and its size; None if nothing fits.
pub fn detect(head: &[u8], size: u64) -> Option<Format> {
    if head.starts_with(pc2::MAGIC) {
        return Some(Format::Pc2);
    }
    if head.starts_with(&vat::MAGIC) {
        return Some(Format::Exr);
    }
    // MDD has no magic: its header must predict the file size exactly.
    if let Some((_, _, plain, with_rest)) = mdd::header_sizes(head) {
        if size == plain || size == with_rest {
            return Some(Format::Mdd);
        }
    }
    if looks_like_obj(head) {
        return Some(Format::Obj);
    }
    None
}

/// Text whose first record is one an OBJ file starts with.
fn looks_like_obj(head: &[u8]) -> bool {
    if head.contains(&0) {
        return false;
    }
    let text = String::from_utf8_lossy(head);
    let first = text.lines().map(str::trim).find(|l| !l.is_empty());
    first.is_some_and(|l| {
        let word = l.split_whitespace().next().unwrap_or("");
        l.starts_with('#')
            || [
                "v", "vn", "vt", "f", "o", "g", "s", "mtllib", "usemtl", "l", "p",
            ]
            .contains(&word)
    })
}

fn sniff(path: &Path) -> Result<Option<Format>> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, &e))?;
    if meta.is_dir() {
        return Err(Error::file(path, "is a directory, not a file"));
    }
    if !meta.is_file() {
        return Err(Error::file(
            path,
            "is not a regular file (a device, pipe or socket); give a file",
        ));
    }
    let size = meta.len();
    if size == 0 {
        return Err(Error::file(path, "the file is empty"));
    }
    let mut head = Vec::with_capacity(512);
    file.by_ref()
        .take(512)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, &e))?;
    Ok(detect(&head, size))
}

/// The first input as the mesh when no `--mesh` is given: only OBJ poses carry faces.
pub fn require_obj_for_mesh(inputs: &[PathBuf], opts: &InputOptions) -> Result<PathBuf> {
    let first = inputs
        .first()
        .ok_or_else(|| Error::msg("no input files given"))?;
    let format = match opts.format {
        Some(f) => Some(f),
        None if first.exists() => sniff(first)?,
        None => return Err(Error::file(first, "no such file")),
    };
    match format {
        Some(Format::Obj) | None => Ok(first.clone()),
        Some(f) => Err(Error::file(
            first,
            format!(
                "a {} cache holds no faces; give the rest mesh with --mesh REST.obj",
                f.name()
            ),
        )),
    }
}

/// Opens the frame source for `rigidseg segment`'s inputs: several pose OBJ files, or one file
/// of any format (`opts.format`, else detected from its content).
pub fn open_inputs_with(
    inputs: &[PathBuf],
    opts: &InputOptions,
    vertex_count: usize,
) -> Result<Box<dyn FrameSource>> {
    for p in inputs {
        if !p.exists() {
            return Err(Error::file(p, "no such file"));
        }
    }
    let format = match (opts.format, inputs) {
        (Some(f), _) => f,
        (None, []) => return Err(Error::msg("no input files given")),
        (None, [one]) => sniff(one)?.ok_or_else(|| {
            Error::file(
                one,
                "cannot tell the format (not PC2, MDD, OpenEXR or OBJ); give --format",
            )
        })?,
        (None, several) => {
            for p in several {
                if let Some(f) = sniff(p)?.filter(|&f| f != Format::Obj) {
                    return Err(Error::file(
                        p,
                        format!(
                            "is a {} cache; caches are read one file at a time (give one cache, or OBJ poses)",
                            f.name()
                        ),
                    ));
                }
            }
            Format::Obj
        }
    };
    if format != Format::Obj && inputs.len() != 1 {
        return Err(Error::msg(format!(
            "{} caches are read one file at a time; got {} files",
            format.name(),
            inputs.len()
        )));
    }
    Ok(match format {
        Format::Obj => Box::new(ObjSequence::with_faces(
            inputs.to_vec(),
            vertex_count,
            opts.faces.clone(),
        )?),
        Format::Pc2 => Box::new(Pc2::open(&inputs[0])?),
        Format::Mdd => Box::new(Mdd::open(&inputs[0])?),
        Format::Exr => Box::new(Vat::open(&inputs[0], &opts.vat, vertex_count)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_by_content() {
        let mut pc2 = pc2::MAGIC.to_vec();
        pc2.extend([0u8; 20]);
        assert_eq!(detect(&pc2, 32), Some(Format::Pc2));
        assert_eq!(
            detect(&[0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0], 100),
            Some(Format::Exr)
        );
        // 2 frames of 3 points: 8 + 8 + 72 bytes, or 36 more with a rest frame.
        let mdd = [0, 0, 0, 2, 0, 0, 0, 3];
        assert_eq!(detect(&mdd, 88), Some(Format::Mdd));
        assert_eq!(detect(&mdd, 124), Some(Format::Mdd));
        assert_eq!(detect(&mdd, 90), None);
        assert_eq!(detect(b"# exported\nv 1 2 3\n", 19), Some(Format::Obj));
        assert_eq!(detect(b"\x01\x02binary", 8), None);
        assert_eq!(Format::parse("PC2").unwrap(), Format::Pc2);
        for &(name, f) in Format::NAMES {
            assert_eq!(Format::parse(f.name()).unwrap(), f, "{name}");
        }
        assert!(Format::parse("fbx")
            .unwrap_err()
            .to_string()
            .contains("unknown format"));
    }
}
