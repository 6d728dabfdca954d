//! The parts of Alembic's object/property layer (AbcCoreOgawa) this reader needs.
//!
//! The root group holds: [0] data: archive version (i32), [1] data: library version (i32),
//! [2] group: the top object, [3] data: archive metadata, [4] data: time samplings,
//! [5] data: indexed metadata strings. An object group holds its property compound at [0], its
//! child objects at [1..=n] and, last, the headers of those children (then two 16-byte hashes).
//! A compound property group holds one group per property and, last, their headers. An array
//! property group holds two children per stored sample: the data (a 16-byte digest, then the
//! values) and its dimensions.
//!
//! Samples that repeat the one before are not stored: sample indices before `first_changed` read
//! stored sample 0, those from `last_changed` on read the last stored sample (see
//! [`ArrayProperty::stored_index`]). Identical samples elsewhere share one data block.

use super::ogawa::{Container, Group, Problem};
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

pub const POD_INT32: u8 = 6;
pub const POD_FLOAT32: u8 = 10;
const POD_NAMES: [&str; 14] = [
    "bool", "uint8", "int8", "uint16", "int16", "uint32", "int32", "uint64", "int64", "float16",
    "float32", "float64", "string", "wstring",
];
/// Time per cycle that marks acyclic sampling (f64::MAX / 32, as Alembic writes it).
const ACYCLIC_TIME_PER_CYCLE: f64 = f64::MAX / 32.0;
/// Object trees deeper than this are taken for loops.
const MAX_DEPTH: usize = 256;

fn corrupt(what: impl std::fmt::Display) -> Problem {
    format!("truncated or corrupt Alembic archive: {what}")
}

/// When the samples of a property were taken, in seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSampling {
    /// Seconds per cycle (per sample when `times` has one entry); acyclic: a marker value.
    pub time_per_cycle: f64,
    /// Sample times of the first cycle (acyclic: of every sample).
    pub times: Vec<f64>,
}

impl TimeSampling {
    pub fn is_acyclic(&self) -> bool {
        self.time_per_cycle >= ACYCLIC_TIME_PER_CYCLE
    }

    /// Frames per second (1 / time per cycle); None for acyclic sampling.
    pub fn fps(&self) -> Option<f64> {
        (!self.is_acyclic()).then(|| 1.0 / self.time_per_cycle)
    }

    /// The time of sample `i`, None past the stored times of an acyclic sampling.
    pub fn time(&self, i: usize) -> Option<f64> {
        let n = self.times.len();
        if self.is_acyclic() {
            return self.times.get(i).copied();
        }
        Some(self.times[i % n] + self.time_per_cycle * (i / n) as f64)
    }
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn f64_at(b: &[u8], at: usize) -> Option<f64> {
    Some(f64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Time samplings: (u32 max samples, f64 time per cycle, u32 n, f64 × n times) repeated.
fn read_time_samplings(b: &[u8]) -> Result<Vec<TimeSampling>, Problem> {
    let bad = || corrupt("the time samplings are cut short");
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < b.len() {
        let tpc = f64_at(b, pos + 4).ok_or_else(bad)?;
        let n = u32_at(b, pos + 12).ok_or_else(bad)? as usize;
        pos += 16;
        if n == 0 || n > (b.len() - pos) / 8 {
            return Err(bad());
        }
        let times: Vec<f64> = (0..n).filter_map(|k| f64_at(b, pos + 8 * k)).collect();
        pos += 8 * n;
        let ts = TimeSampling {
            time_per_cycle: tpc,
            times,
        };
        let ascending = ts.times.windows(2).all(|w| w[0] < w[1]);
        let cycle_ok = ts.is_acyclic()
            || (tpc > 0.0 && tpc.is_finite() && ts.times[n - 1] - ts.times[0] < tpc);
        if !ascending || !cycle_ok || ts.times.iter().any(|t| !t.is_finite()) {
            return Err(corrupt(
                "a time sampling's times are not finite and ascending",
            ));
        }
        out.push(ts);
    }
    if out.is_empty() {
        // Sampling 0 is the identity (uniform, 1 s per sample, from 0) when none is stored.
        out.push(TimeSampling {
            time_per_cycle: 1.0,
            times: vec![0.0],
        });
    }
    Ok(out)
}

/// Indexed metadata: entry 0 is empty, then (u8 size, string) repeated.
fn read_indexed_metadata(b: &[u8]) -> Result<Vec<String>, Problem> {
    let mut out = vec![String::new()];
    let mut pos = 0;
    while pos < b.len() {
        let n = b[pos] as usize;
        pos += 1;
        let s = b
            .get(pos..pos + n)
            .ok_or_else(|| corrupt("the indexed metadata is cut short"))?;
        out.push(String::from_utf8_lossy(s).into_owned());
        pos += n;
    }
    Ok(out)
}

/// The value of `key` in Alembic metadata ("key=value;key=value").
pub fn metadata_value<'a>(meta: &'a str, key: &str) -> Option<&'a str> {
    meta.split(';')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == key)
        .map(|(_, v)| v)
}

/// One object: its full path, metadata and group.
#[derive(Debug, Clone)]
pub struct Object {
    pub path: String,
    pub meta: String,
    pub group: Group,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PropertyKind {
    Compound,
    Scalar,
    Array,
}

/// A property header with the group its samples live in.
#[derive(Debug, Clone)]
pub struct Property {
    pub name: String,
    pub kind: PropertyKind,
    pub pod: u8,
    pub extent: u8,
    pub next_sample: u32,
    pub first_changed: u32,
    pub last_changed: u32,
    pub time_sampling: u32,
    pub group: Group,
}

impl Property {
    pub fn type_name(&self) -> String {
        let pod = POD_NAMES.get(self.pod as usize).unwrap_or(&"?");
        format!("{pod}×{}", self.extent)
    }

    pub fn is_constant(&self) -> bool {
        self.first_changed == 0
    }

    /// The number of samples actually stored (two group children each).
    pub fn stored_samples(&self) -> usize {
        match (self.next_sample, self.first_changed) {
            (0, _) => 0,
            (_, 0) => 1,
            _ => (self.last_changed - self.first_changed + 2) as usize,
        }
    }

    /// The stored sample that sample `i` reads (repeats are not stored).
    pub fn stored_index(&self, i: usize) -> usize {
        let (first, last) = (self.first_changed as usize, self.last_changed as usize);
        if first == 0 || i < first {
            0
        } else {
            i.min(last) - first + 1
        }
    }

    /// The sample index stored sample `s` first stands for.
    pub fn sample_of_stored(&self, s: usize) -> usize {
        if s == 0 {
            0
        } else {
            self.first_changed as usize + s - 1
        }
    }
}

/// The archive: its container, time samplings and indexed metadata.
pub struct Archive {
    pub container: Container,
    pub time_samplings: Vec<TimeSampling>,
    metadata: Vec<String>,
    /// Header bytes still allowed to be parsed: shared subtrees cannot blow the walk up.
    budget: std::sync::atomic::AtomicUsize,
}

impl Archive {
    pub fn new(container: Container) -> Result<Archive, Problem> {
        let root = container.root()?;
        let shape_ok =
            root.count > 5 && (0..6).all(|i| container.is_data(root, i).ok() == Some(i != 2));
        if !shape_ok {
            return Err(corrupt("the root group is not laid out as Alembic's"));
        }
        let int = |i| -> Result<Option<i32>, Problem> {
            let b = container.bytes(container.child_data(root, i)?);
            Ok(b.try_into().ok().map(i32::from_le_bytes))
        };
        match int(0)? {
            Some(0 | 1) => {}
            Some(v) => return Err(format!("Alembic archive version {v} is not supported")),
            None => return Err(corrupt("the archive version is missing")),
        }
        if int(1)?.is_none_or(|v| v < 9999) {
            return Err(corrupt("the Alembic library version is missing or too old"));
        }
        let time_samplings = read_time_samplings(container.bytes(container.child_data(root, 4)?))?;
        let metadata = read_indexed_metadata(container.bytes(container.child_data(root, 5)?))?;
        let budget = AtomicUsize::new(container.len().saturating_mul(4) + (1 << 20));
        Ok(Archive {
            container,
            time_samplings,
            metadata,
            budget,
        })
    }

    fn spend(&self, bytes: usize) -> Result<(), Problem> {
        let left = self.budget.load(Ordering::Relaxed);
        if bytes > left {
            return Err(corrupt("its object tree loops back on itself"));
        }
        self.budget.store(left - bytes, Ordering::Relaxed);
        Ok(())
    }

    /// Every object below the root, depth first in stored order.
    pub fn objects(&self) -> Result<Vec<Object>, Problem> {
        let c = &self.container;
        let top = c.child_group(c.root()?, 2)?;
        let mut out = Vec::new();
        self.walk(top, "", 0, &mut out)?;
        Ok(out)
    }

    fn walk(
        &self,
        g: Group,
        parent: &str,
        depth: usize,
        out: &mut Vec<Object>,
    ) -> Result<(), Problem> {
        if depth > MAX_DEPTH {
            return Err(corrupt(
                "its object tree is deeper than 256 levels (a loop?)",
            ));
        }
        let c = &self.container;
        if g.count == 0 || !c.is_data(g, g.count - 1)? {
            return Ok(());
        }
        let b = c.bytes(c.child_data(g, g.count - 1)?);
        self.spend(b.len())?;
        // The last 32 bytes are the properties' and children's hashes.
        let b = &b[..b.len().saturating_sub(32)];
        let mut pos = 0;
        let mut index = 0;
        while pos < b.len() {
            let bad = || corrupt("an object header is cut short");
            let n = u32_at(b, pos).ok_or_else(bad)? as usize;
            pos += 4;
            let name = b
                .get(pos..pos.saturating_add(n))
                .filter(|_| n > 0)
                .ok_or_else(bad)?;
            let name = String::from_utf8_lossy(name).into_owned();
            pos += n;
            let md_index = *b.get(pos).ok_or_else(bad)?;
            pos += 1;
            let meta = if md_index == 0xff {
                let m = u32_at(b, pos).ok_or_else(bad)? as usize;
                pos += 4;
                let s = b.get(pos..pos.saturating_add(m)).ok_or_else(bad)?;
                pos += m;
                String::from_utf8_lossy(s).into_owned()
            } else {
                self.metadata
                    .get(md_index as usize)
                    .cloned()
                    .ok_or_else(|| corrupt("an object names metadata that is not there"))?
            };
            index += 1;
            let group = c.child_group(g, index)?;
            let path = format!("{parent}/{name}");
            out.push(Object {
                path: path.clone(),
                meta,
                group,
            });
            self.walk(group, &path, depth + 1, out)?;
        }
        Ok(())
    }

    /// The properties of an object (its top compound).
    pub fn object_properties(&self, o: &Object) -> Result<Vec<Property>, Problem> {
        let c = &self.container;
        if o.group.count == 0 || c.is_data(o.group, 0)? {
            return Ok(Vec::new());
        }
        self.properties(c.child_group(o.group, 0)?)
    }

    /// The properties of a compound property group.
    pub fn properties(&self, g: Group) -> Result<Vec<Property>, Problem> {
        let c = &self.container;
        if g.count == 0 || !c.is_data(g, g.count - 1)? {
            return Ok(Vec::new());
        }
        let b = c.bytes(c.child_data(g, g.count - 1)?);
        self.spend(b.len())?;
        let mut out = Vec::new();
        let mut pos = 0;
        while pos < b.len() {
            let (mut p, next) = self.property_header(b, pos)?;
            p.group = c.child_group(g, out.len())?;
            out.push(p);
            pos = next;
        }
        Ok(out)
    }

    /// One packed property header at `pos`; returns it (without its group) and the next position.
    fn property_header(&self, b: &[u8], mut pos: usize) -> Result<(Property, usize), Problem> {
        let bad = || corrupt("a property header is cut short or malformed");
        let info = u32_at(b, pos).ok_or_else(bad)?;
        pos += 4;
        let kind = match info & 3 {
            0 => PropertyKind::Compound,
            1 => PropertyKind::Scalar,
            _ => PropertyKind::Array,
        };
        let hint = (info >> 2) & 3;
        let read = |pos: &mut usize| -> Result<u32, Problem> {
            let (v, n) = match hint {
                0 => (b.get(*pos).map(|&x| x as u32), 1),
                1 => (
                    b.get(*pos..*pos + 2)
                        .map(|s| u16::from_le_bytes([s[0], s[1]]) as u32),
                    2,
                ),
                2 => (u32_at(b, *pos), 4),
                _ => (None, 0),
            };
            *pos += n;
            v.ok_or_else(bad)
        };
        let mut p = Property {
            name: String::new(),
            kind,
            pod: 0,
            extent: 0,
            next_sample: 0,
            first_changed: 0,
            last_changed: 0,
            time_sampling: 0,
            group: Group { pos: 0, count: 0 },
        };
        if kind != PropertyKind::Compound {
            p.pod = ((info >> 4) & 0xf) as u8;
            if p.pod as usize >= POD_NAMES.len() {
                return Err(corrupt(format!(
                    "a property has unknown data type {}",
                    p.pod
                )));
            }
            p.extent = ((info >> 12) & 0xff) as u8;
            p.next_sample = read(&mut pos)?;
            (p.first_changed, p.last_changed) = if info & 0x200 != 0 {
                (read(&mut pos)?, read(&mut pos)?)
            } else if info & 0x800 != 0 {
                (0, 0)
            } else {
                (1, p.next_sample.saturating_sub(1))
            };
            if info & 0x100 != 0 {
                p.time_sampling = read(&mut pos)?;
            }
            if p.time_sampling as usize >= self.time_samplings.len() {
                return Err(corrupt(
                    "a property names a time sampling that is not there",
                ));
            }
            let consistent = p.next_sample <= 1
                || p.first_changed == 0
                || (p.first_changed <= p.last_changed && p.last_changed < p.next_sample);
            if !consistent || (p.first_changed == 0 && p.last_changed != 0) {
                return Err(corrupt("a property's sample counts disagree"));
            }
        }
        let n = read(&mut pos)? as usize;
        let name = b
            .get(pos..pos.saturating_add(n))
            .filter(|_| n > 0)
            .ok_or_else(bad)?;
        p.name = String::from_utf8_lossy(name).into_owned();
        pos += n;
        if (info >> 20) & 0xff == 0xff {
            let m = read(&mut pos)? as usize;
            if pos.saturating_add(m) > b.len() {
                return Err(bad());
            }
            pos += m;
        }
        Ok((p, pos))
    }

    /// The values of stored sample `s` of an array property (after the 16-byte digest).
    pub fn stored_values(&self, p: &Property, s: usize) -> Result<Range<usize>, Problem> {
        let r = self.container.child_data(p.group, 2 * s)?;
        if r.is_empty() {
            return Ok(r);
        }
        if r.len() < 16 {
            return Err(corrupt(format!(
                "a sample of {} is shorter than its digest",
                p.name
            )));
        }
        Ok(r.start + 16..r.end)
    }
}

impl Archive {
    /// The values of stored sample `s` of a scalar property (one data child per stored
    /// sample: a 16-byte digest, then the values).
    pub fn scalar_values(&self, p: &Property, s: usize) -> Result<Range<usize>, Problem> {
        let r = self.container.child_data(p.group, s)?;
        if r.len() < 16 {
            return Err(corrupt(format!(
                "a sample of {} is shorter than its digest",
                p.name
            )));
        }
        Ok(r.start + 16..r.end)
    }
}

/// The properties named `name` in `props`.
pub fn find<'a>(props: &'a [Property], name: &str) -> Option<&'a Property> {
    props.iter().find(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prop(next: u32, first: u32, last: u32) -> Property {
        Property {
            name: "P".into(),
            kind: PropertyKind::Array,
            pod: POD_FLOAT32,
            extent: 3,
            next_sample: next,
            first_changed: first,
            last_changed: last,
            time_sampling: 0,
            group: Group { pos: 0, count: 0 },
        }
    }

    #[test]
    fn repeated_samples_map_to_stored_ones() {
        // 10 samples; 0..=2 equal, 3..=6 changed, 7..=9 repeat 6.
        let p = prop(10, 3, 6);
        let stored: Vec<usize> = (0..10).map(|i| p.stored_index(i)).collect();
        assert_eq!(stored, vec![0, 0, 0, 1, 2, 3, 4, 4, 4, 4]);
        assert_eq!(p.stored_samples(), 5);
        assert_eq!(p.sample_of_stored(1), 3);
        let constant = prop(10, 0, 0);
        assert_eq!(constant.stored_samples(), 1);
        assert_eq!(constant.stored_index(9), 0);
        let every = prop(4, 1, 3);
        assert_eq!(
            (0..4).map(|i| every.stored_index(i)).collect::<Vec<_>>(),
            vec![0, 1, 2, 3]
        );
    }

    #[test]
    fn times_follow_the_sampling() {
        let uniform = TimeSampling {
            time_per_cycle: 1.0 / 24.0,
            times: vec![1.0 / 24.0],
        };
        assert_eq!(uniform.fps(), Some(24.0));
        assert!((uniform.time(23).unwrap() * 24.0 - 24.0).abs() < 1e-9);
        let cyclic = TimeSampling {
            time_per_cycle: 1.0,
            times: vec![0.0, 0.25],
        };
        assert_eq!(cyclic.time(3), Some(1.25));
        let acyclic = TimeSampling {
            time_per_cycle: ACYCLIC_TIME_PER_CYCLE,
            times: vec![0.0, 0.5],
        };
        assert_eq!((acyclic.fps(), acyclic.time(2)), (None, None));
        assert_eq!(
            metadata_value("a=1;schema=AbcGeom_SubD_v1", "schema"),
            Some("AbcGeom_SubD_v1")
        );
        assert!(read_time_samplings(&[1, 2, 3]).is_err());
    }
}
