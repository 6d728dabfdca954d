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

/// Checks, by `stat` and before anything opens it, that an input is a regular file, and returns
/// its size. Opening a FIFO blocks until a writer comes (forever, for a pipe nobody feeds) and
/// opening a device can act on it, so a pipe, socket or device is refused without being opened.
pub fn check_regular(path: &Path) -> Result<u64> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, &e))?;
    not_regular(path, &meta).map_or(Ok(meta.len()), Err)
}

fn not_regular(path: &Path, meta: &std::fs::Metadata) -> Option<Error> {
    use std::os::unix::fs::FileTypeExt;
    let kind = meta.file_type();
    let what = if kind.is_file() {
        return None;
    } else if kind.is_dir() {
        return Some(Error::file(path, "is a directory, not a file"));
    } else if kind.is_fifo() {
        "a named pipe (FIFO)"
    } else if kind.is_socket() {
        "a socket"
    } else if kind.is_char_device() || kind.is_block_device() {
        "a device"
    } else {
        "not a file"
    };
    Some(Error::file(
        path,
        format!(
            "is not a regular file but {what}; give a regular file (copy a stream to a file first)"
        ),
    ))
}

/// Opens an input that must be a regular file (a device or pipe could be endless, and opening a
/// FIFO blocks) and returns it with its size. The path is checked by `stat` first; the open is
/// non-blocking and the opened file checked again, so a FIFO swapped in between cannot hang it.
pub fn open_regular(path: &Path) -> Result<(std::fs::File, u64)> {
    use std::os::unix::fs::OpenOptionsExt;
    use std::os::unix::io::AsRawFd;
    check_regular(path)?;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| Error::io(path, &e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, &e))?;
    if let Some(e) = not_regular(path, &meta) {
        return Err(e);
    }
    // Back to blocking reads (a no-op on regular files on Linux, but stated rather than relied on).
    // SAFETY: fcntl on a descriptor this function owns; no memory is passed.
    unsafe {
        let flags = libc::fcntl(file.as_raw_fd(), libc::F_GETFL);
        if flags >= 0 {
            libc::fcntl(file.as_raw_fd(), libc::F_SETFL, flags & !libc::O_NONBLOCK);
        }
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
