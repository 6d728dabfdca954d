//! The Ogawa container under Alembic: a tree of groups (lists of child offsets) and data blocks
//! (sized byte runs), read in place from a memory map.
//!
//! Layout, little-endian: a 16-byte header — `Ogawa`, a frozen flag (0xff once the writer closed
//! the file, 0x00 while it is still writing), a big-endian u16 version (1), the u64 offset of the
//! root group. A group is a u64 child count n and n u64 child offsets; the top bit marks a data
//! child. A data block is a u64 size and that many bytes. Offset 0 is the empty group (or, with
//! the top bit, the empty data block).
//!
//! Nothing here trusts the file: every offset, count and size is checked against the map's
//! length before it is used, and groups are read lazily (no list sized by a count is allocated).

use memmap2::Mmap;
use std::ops::Range;
use std::sync::Arc;

pub const MAGIC: &[u8; 5] = b"Ogawa";
/// The first bytes of an HDF5 file: the older Alembic back end.
pub const HDF5_MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";
const HEADER_BYTES: usize = 16;
const DATA_BIT: u64 = 1 << 63;

/// What is wrong with the archive, as the rest of a one-line message.
pub type Problem = String;

/// A group: `count` child offsets starting at byte `pos + 8`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Group {
    pub pos: u64,
    pub count: usize,
}

/// The container over one mapped file.
#[derive(Clone, Debug)]
pub struct Container {
    map: Arc<Mmap>,
    root: u64,
}

fn corrupt(what: impl std::fmt::Display) -> Problem {
    format!("truncated or corrupt Alembic archive: {what}")
}

impl Container {
    /// Checks the header: magic, frozen flag, version.
    pub fn new(map: Arc<Mmap>) -> Result<Container, Problem> {
        let head = &map[..map.len().min(HEADER_BYTES)];
        if head.starts_with(HDF5_MAGIC) {
            return Err(hdf5_problem());
        }
        if !head.starts_with(MAGIC) {
            return Err("not an Alembic archive (no Ogawa header)".into());
        }
        if head.len() < HEADER_BYTES {
            return Err(corrupt(format!(
                "{} bytes, shorter than the 16-byte header",
                map.len()
            )));
        }
        if head[5] != 0xff {
            return Err("the Alembic archive was not closed by its writer (still being written, or the export failed)".into());
        }
        let version = u16::from_be_bytes([head[6], head[7]]);
        if version != 1 {
            return Err(format!("Ogawa version {version}; only version 1 is known"));
        }
        let root = u64::from_le_bytes(head[8..16].try_into().unwrap_or_default());
        Ok(Container { map, root })
    }

    pub fn map(&self) -> &Arc<Mmap> {
        &self.map
    }

    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    pub fn root(&self) -> Result<Group, Problem> {
        self.group(self.root)
    }

    fn word(&self, at: u64) -> Result<u64, Problem> {
        let end = at.checked_add(8).filter(|&e| e <= self.map.len() as u64);
        match end {
            Some(end) => {
                let b = &self.map[at as usize..end as usize];
                Ok(u64::from_le_bytes(b.try_into().unwrap_or_default()))
            }
            None => Err(corrupt(format!(
                "an offset points to byte {at}, past the end of the file ({} bytes)",
                self.map.len()
            ))),
        }
    }

    /// The group at `pos` (0: the empty group).
    pub fn group(&self, pos: u64) -> Result<Group, Problem> {
        if pos == 0 {
            return Ok(Group { pos, count: 0 });
        }
        if pos < HEADER_BYTES as u64 {
            return Err(corrupt(format!(
                "a group offset ({pos}) points into the header"
            )));
        }
        let n = self.word(pos)?;
        let room = (self.map.len() as u64 - pos - 8) / 8;
        if n > room {
            return Err(corrupt(format!(
                "the group at byte {pos} lists {n} children, more than the file's {} bytes can hold",
                self.map.len()
            )));
        }
        Ok(Group {
            pos,
            count: n as usize,
        })
    }

    /// The raw offset of child `i` (top bit set for data).
    fn child(&self, g: Group, i: usize) -> Result<u64, Problem> {
        if i >= g.count {
            return Err(corrupt(format!(
                "the group at byte {} has {} children, not the {} expected",
                g.pos,
                g.count,
                i + 1
            )));
        }
        self.word(g.pos + 8 + 8 * i as u64)
    }

    pub fn is_data(&self, g: Group, i: usize) -> Result<bool, Problem> {
        Ok(self.child(g, i)? & DATA_BIT != 0)
    }

    /// Child `i` of `g`, which must be a group.
    pub fn child_group(&self, g: Group, i: usize) -> Result<Group, Problem> {
        let raw = self.child(g, i)?;
        if raw & DATA_BIT != 0 {
            return Err(corrupt(format!(
                "child {i} of the group at byte {} is data where a group belongs",
                g.pos
            )));
        }
        if raw == g.pos {
            return Err(corrupt(format!("the group at byte {raw} contains itself")));
        }
        self.group(raw)
    }

    /// The byte range of child `i` of `g`, which must be data (empty data: an empty range).
    pub fn child_data(&self, g: Group, i: usize) -> Result<Range<usize>, Problem> {
        let raw = self.child(g, i)?;
        if raw & DATA_BIT == 0 {
            return Err(corrupt(format!(
                "child {i} of the group at byte {} is a group where data belongs",
                g.pos
            )));
        }
        self.data(raw & !DATA_BIT)
    }

    fn data(&self, pos: u64) -> Result<Range<usize>, Problem> {
        if pos == 0 {
            return Ok(0..0);
        }
        let size = self.word(pos)?;
        let start = pos + 8;
        match start.checked_add(size).filter(|&e| e <= self.map.len() as u64) {
            Some(end) => Ok(start as usize..end as usize),
            None => Err(corrupt(format!(
                "a data block at byte {pos} claims {size} bytes, past the end of the file ({} bytes)",
                self.map.len()
            ))),
        }
    }

    /// The bytes of a range returned by [`child_data`](Self::child_data).
    pub fn bytes(&self, r: Range<usize>) -> &[u8] {
        &self.map[r]
    }
}

pub fn hdf5_problem() -> Problem {
    "an HDF5-based Alembic archive; rigidseg reads Ogawa archives only: re-export it as Ogawa (e.g. abcconvert -toOgawa IN.abc OUT.abc)".into()
}

/// An anonymous read-only map holding `bytes`: archives built in memory (tests, pipelines).
pub fn map_bytes(bytes: &[u8]) -> std::io::Result<Mmap> {
    let mut m = memmap2::MmapOptions::new().len(bytes.len()).map_anon()?;
    m.copy_from_slice(bytes);
    m.make_read_only()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn container(bytes: &[u8]) -> Result<Container, Problem> {
        Container::new(Arc::new(map_bytes(bytes).unwrap()))
    }

    fn header(root: u64) -> Vec<u8> {
        let mut v = b"Ogawa\xff\x00\x01".to_vec();
        v.extend(root.to_le_bytes());
        v
    }

    #[test]
    fn reads_groups_and_data_and_checks_every_offset() {
        // root at 16: 2 children: data at 40, empty group.
        let mut f = header(16);
        f.extend(2u64.to_le_bytes());
        f.extend((40u64 | DATA_BIT).to_le_bytes());
        f.extend(0u64.to_le_bytes());
        f.extend(3u64.to_le_bytes());
        f.extend(b"abc");
        let c = container(&f).unwrap();
        let root = c.root().unwrap();
        assert_eq!(root.count, 2);
        let d = c.child_data(root, 0).unwrap();
        assert_eq!(c.bytes(d), b"abc");
        assert_eq!(c.child_group(root, 1).unwrap().count, 0);
        assert!(c.child_data(root, 1).is_err());
        assert!(c.child_group(root, 2).is_err());
        // Cut the data short, claim a huge child count: errors, not panics.
        assert!(container(&f[..f.len() - 1])
            .unwrap()
            .child_data(root, 0)
            .is_err());
        let mut g = f.clone();
        g[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(container(&g).unwrap().root().is_err());
    }

    #[test]
    fn refuses_other_files() {
        assert!(container(b"\x89HDF\r\n\x1a\n....")
            .unwrap_err()
            .contains("HDF5"));
        assert!(container(b"hello").unwrap_err().contains("not an Alembic"));
        let mut f = header(16);
        f[5] = 0;
        assert!(container(&f).unwrap_err().contains("not closed"));
        assert!(container(b"Ogawa\xff").unwrap_err().contains("shorter"));
        assert!(container(b"").unwrap_err().contains("not an Alembic"));
    }
}
