//! Files rigidseg writes and reads back: OBJ meshes and poses ([`obj`]), the label and report
//! outputs ([`output`]), the hierarchy state ([`state`]), farm partials ([`partial`]) and the
//! checksum they share ([`checksum`]); the topology fingerprint labels layers check
//! ([`fingerprint`]) and which files a run owns in its OUTDIR ([`owned`]).

pub mod atomic;
pub mod checksum;
pub mod fingerprint;
pub mod obj;
pub mod output;
pub mod owned;
pub mod partial;
pub mod state;
mod state_check;

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Opens an input that must be a regular file (a device or pipe could be endless) and returns
/// it with its size.
pub fn open_regular(path: &Path) -> Result<(std::fs::File, u64)> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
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
    Ok((file, meta.len()))
}

/// Reads a whole input file. Only regular files: a device such as /dev/zero or a pipe could be
/// endless, so it is refused before anything is read; a file that grows while being read stops
/// at its size when opened.
pub fn read_input(path: &Path) -> Result<Vec<u8>> {
    let (file, size) = open_regular(path)?;
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(size)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, &e))?;
    if (bytes.len() as u64) < size {
        return Err(Error::file(
            path,
            format!(
                "changed while being read: {size} bytes when opened, {} when read",
                bytes.len()
            ),
        ));
    }
    Ok(bytes)
}
