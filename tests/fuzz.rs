//! Deterministic mutation fuzzing of every parser, in process, through the library.
//!
//! For each target of [`targets`] (one table row per input format) valid seed files are mutated
//! — bit flips, byte runs, truncation at every header boundary and at random points, header
//! fields set to 0, −1, 2^31−1, NaN and huge counts, checksums recomputed after the damage — and
//! each case must: not panic, allocate at most `ALLOWANCE + GROWTH × input size` bytes live at
//! once (a counting global allocator), and fail, if it fails, with one plain line (no Rust Debug
//! text). `FUZZ_CASES` sets the cases per target (default 2,000, what CI runs); `FUZZ_SEED`
//! shifts the random stream; scripts/fuzz.sh runs many more.

mod cache_writers;
mod common;

use rigidseg::source::{FrameBuf, FrameSource};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

// ---- a counting allocator: live and peak bytes of the current thread --------------------------

struct Counting;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn note(delta: isize) {
    let _ = LIVE.try_with(|l| {
        let v = l.get() + delta;
        l.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(-(layout.size() as isize));
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size as isize - layout.size() as isize);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Runs `f`, returning its result and the peak of live bytes it added on this thread.
fn measured<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.with(|l| l.get());
    PEAK.with(|p| p.set(base));
    let out = f();
    (out, (PEAK.with(|p| p.get()) - base).max(0) as usize)
}

const ALLOWANCE: usize = 48 << 20;
const GROWTH: usize = 64;

// ---- the targets -----------------------------------------------------------------------------

/// A header field a mutation may overwrite: byte offset, width, byte order.
#[derive(Clone, Copy)]
struct Field {
    at: usize,
    size: usize,
    big_endian: bool,
}

const fn le(at: usize, size: usize) -> Field {
    Field {
        at,
        size,
        big_endian: false,
    }
}

const fn be(at: usize, size: usize) -> Field {
    Field {
        at,
        size,
        big_endian: true,
    }
}

/// How a format's checksum is recomputed after a mutation, so damage reaches the checks behind it.
#[derive(Clone, Copy)]
enum Checksum {
    None,
    /// Trailing u64 of `words64` over everything before it (state files, partials).
    Words64,
}

struct Target {
    name: &'static str,
    /// File name the input is written to (the extension some readers look at).
    file: &'static str,
    /// Valid inputs to mutate.
    seeds: fn(&Path) -> Vec<Vec<u8>>,
    /// Header fields, and the header boundaries truncation tries.
    fields: Vec<Field>,
    checksum: Checksum,
    /// Parses the file at the path as the CLI would, reading everything it offers.
    parse: fn(&Path) -> Result<(), String>,
}

/// One row per parser.
fn targets() -> Vec<Target> {
    vec![
        Target {
            name: "abc",
            file: "anim.abc",
            seeds: seeds_abc,
            // Ogawa: magic, frozen flag, version, then the root group's offset.
            fields: vec![le(5, 1), le(6, 2), le(8, 8)],
            checksum: Checksum::None,
            parse: parse_abc,
        },
        Target {
            name: "obj",
            file: "pose.obj",
            seeds: seeds_obj,
            fields: vec![],
            checksum: Checksum::None,
            parse: parse_obj,
        },
        Target {
            name: "pc2",
            file: "anim.pc2",
            seeds: seeds_pc2,
            fields: vec![le(12, 4), le(16, 4), le(20, 4), le(24, 4), le(28, 4)],
            checksum: Checksum::None,
            parse: parse_cache,
        },
        Target {
            name: "mdd",
            file: "anim.mdd",
            seeds: seeds_mdd,
            fields: vec![be(0, 4), be(4, 4), be(8, 4)],
            checksum: Checksum::None,
            parse: parse_cache,
        },
        Target {
            name: "exr",
            file: "anim.exr",
            seeds: seeds_exr,
            fields: vec![le(4, 4)],
            checksum: Checksum::None,
            parse: parse_cache,
        },
        Target {
            name: "dump",
            file: "anim.dump",
            seeds: seeds_dump,
            // version, flags, index, count, path length, then (after "/M") the u64 counts.
            fields: vec![
                le(8, 4),
                le(12, 4),
                le(16, 4),
                le(20, 4),
                le(24, 4),
                le(30, 8),
                le(38, 8),
                le(46, 8),
                le(54, 8),
                le(62, 8),
            ],
            checksum: Checksum::None,
            parse: parse_dump,
        },
        Target {
            name: "state",
            file: "state.rsg",
            seeds: seeds_state,
            fields: vec![
                le(8, 4),
                le(12, 4),
                le(16, 4),
                le(20, 4),
                le(24, 4),
                le(28, 4),
                le(32, 4),
                le(36, 4),
                le(40, 4),
                le(44, 8),
                le(52, 8),
                le(68, 4),
                le(72, 4),
                le(76, 4),
                le(80, 4),
            ],
            checksum: Checksum::Words64,
            parse: parse_state,
        },
        Target {
            name: "partial",
            file: "chunk.rsp",
            seeds: seeds_partial,
            fields: vec![
                le(8, 4),
                le(20, 8),
                le(28, 8),
                le(36, 8),
                le(44, 8),
                le(52, 8),
                le(60, 8),
            ],
            checksum: Checksum::Words64,
            parse: parse_partial,
        },
        Target {
            name: "truth",
            file: "truth.npy",
            seeds: seeds_truth,
            fields: vec![le(6, 2), le(8, 2)],
            checksum: Checksum::None,
            parse: parse_truth,
        },
    ]
}

// ---- seeds: small valid files ------------------------------------------------------------------

fn anim() -> rigidseg::synth::Articulated {
    common::chain(2)
}

fn frames(n: usize) -> Vec<Vec<f32>> {
    common::frames(&anim(), n)
}

fn seeds_obj(_: &Path) -> Vec<Vec<u8>> {
    let a = anim();
    vec![
        a.obj_text(&a.frame(1)).into_bytes(),
        b"# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 -1/1\n".to_vec(),
    ]
}

fn read_back(dir: &Path, name: &str, write: impl FnOnce(&Path)) -> Vec<u8> {
    let p = dir.join(name);
    write(&p);
    std::fs::read(&p).unwrap()
}

fn seeds_pc2(dir: &Path) -> Vec<Vec<u8>> {
    vec![read_back(dir, "s.pc2", |p| {
        cache_writers::pc2(p, &frames(4), 1.0, 1.0)
    })]
}

fn seeds_mdd(dir: &Path) -> Vec<Vec<u8>> {
    let f = frames(3);
    vec![
        read_back(dir, "s.mdd", |p| cache_writers::mdd(p, &f, None)),
        read_back(dir, "r.mdd", |p| cache_writers::mdd(p, &f, Some(&f[0]))),
    ]
}

fn seeds_exr(dir: &Path) -> Vec<Vec<u8>> {
    use exr::prelude::AttributeValue;
    let f = frames(3);
    let plain = cache_writers::Vat {
        width: 32,
        ..Default::default()
    };
    let described = cache_writers::Vat {
        width: 40,
        half: true,
        attributes: vec![
            ("vatFrameCount", AttributeValue::I32(3)),
            ("vatBoundsMin", AttributeValue::F32(-3.0)),
            ("vatBoundsMax", AttributeValue::F32(3.0)),
        ],
        normalise: Some((-3.0, 3.0)),
        encoding: exr::prelude::Encoding::SMALL_LOSSLESS,
        ..Default::default()
    };
    vec![
        read_back(dir, "a.exr", |p| cache_writers::vat(p, &f, &plain)),
        read_back(dir, "b.exr", |p| cache_writers::vat(p, &f, &described)),
    ]
}

fn seeds_dump(_: &Path) -> Vec<Vec<u8>> {
    use rigidseg::source::dump::{frame_bytes, DumpHeader};
    let a = anim();
    let f = frames(3);
    let counts: Vec<u32> = (0..a.mesh.face_count())
        .map(|i| a.mesh.face_starts[i + 1] - a.mesh.face_starts[i])
        .collect();
    let header = DumpHeader {
        flags: 0,
        mesh_index: 0,
        mesh_count: 1,
        prim: "/M".into(),
        vertex_count: a.mesh.vertex_count(),
        face_vertex_counts: counts,
        face_vertex_indices: a.mesh.face_vertices.clone(),
        hole_indices: vec![],
        time_codes: vec![1.0, 2.0, 3.0],
        rest: None,
        members: Vec::new(),
    };
    // Without a rest pose, with one (a skinned mesh's bind pose), and as a record of meshes
    // together (`usd_dump.py --together`: the member list is parsed too).
    let with_rest = DumpHeader {
        rest: Some(a.mesh.positions.clone()),
        ..header.clone()
    };
    let together = DumpHeader {
        flags: rigidseg::source::dump::FLAG_TOGETHER,
        members: vec![rigidseg::source::dump::DumpMember {
            prim: "/M/Body".into(),
            vertex_count: header.vertex_count,
            face_count: header.face_vertex_counts.len(),
        }],
        ..header.clone()
    };
    [header, with_rest, together]
        .iter()
        .map(|h| {
            let mut bytes = h.to_bytes();
            for (i, fr) in f.iter().enumerate() {
                bytes.extend(frame_bytes(i as f64 + 1.0, fr));
            }
            bytes
        })
        .collect()
}

fn seeds_state(dir: &Path) -> Vec<Vec<u8>> {
    let a = anim();
    let run = common::segment_frames(&a.mesh, frames(6), &Default::default());
    let out = dir.join("seg");
    run.write(&out, &a.mesh).unwrap();
    vec![std::fs::read(out.join("state.rsg")).unwrap()]
}

fn seeds_partial(_: &Path) -> Vec<Vec<u8>> {
    let a = anim();
    let prepared = rigidseg::pipeline::prepare(&a.mesh);
    let source = rigidseg::source::MemoryFrames::new(frames(5), a.mesh.vertex_count()).unwrap();
    let p = rigidseg::farm::mapreduce::map_source(
        &a.mesh,
        &prepared,
        Box::new(source),
        1000,
        Some((2.0, 4.0)),
        1,
        rigidseg::progress::ProgressMode::Quiet,
    )
    .unwrap();
    vec![p.to_bytes()]
}

fn seeds_truth(_: &Path) -> Vec<Vec<u8>> {
    let a = anim();
    vec![
        rigidseg::io::output::npy_i32(a.face_part.iter().map(|&p| p as i32)),
        b"0\n1\n1\n-1\n2\n".to_vec(),
    ]
}

// ---- parsers, run as the CLI runs them ---------------------------------------------------------

fn text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn parse_obj(path: &Path) -> Result<(), String> {
    let bytes = rigidseg::io::read_input(path).map_err(text)?;
    let data = rigidseg::io::obj::parse(&bytes, true)?;
    let mesh = rigidseg::Mesh {
        positions: data.positions,
        face_starts: data.face_starts.clone(),
        face_vertices: data.face_vertices.clone(),
    };
    mesh.validate()?;
    let faces = rigidseg::io::obj::Faces {
        face_starts: data.face_starts,
        face_vertices: data.face_vertices,
    };
    let mut out = Vec::new();
    if let Some(problem) = rigidseg::io::obj::parse_pose(&bytes, &mut out, Some(&faces))? {
        return Err(problem);
    }
    rigidseg::pipeline::prepare(&mesh);
    Ok(())
}

fn drain(mut src: Box<dyn FrameSource>) -> Result<(), String> {
    let n = src.frame_numbers().len();
    let mut buf = FrameBuf::default();
    for i in (0..n).take(8) {
        src.read_frame(i, &mut buf).map_err(text)?;
        let _ = buf.as_slice().iter().sum::<f32>();
    }
    Ok(())
}

/// Blender-written archives (tests/fixtures/alembic): one mesh, several, and a robot's pieces
/// under animated transforms.
fn seeds_abc(_: &Path) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/alembic");
    ["tube.abc", "subframes.abc", "several.abc", "pieces.abc"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect()
}

/// Every animated mesh of the archive, as `segment --all-meshes` reads them.
fn parse_abc(path: &Path) -> Result<(), String> {
    let file =
        std::sync::Arc::new(rigidseg::source::alembic::AlembicFile::open(path).map_err(text)?);
    let meshes: Vec<_> = file.animated().into_iter().cloned().collect();
    for m in &meshes {
        let (mesh, source) = file.open_mesh(m).map_err(text)?;
        rigidseg::pipeline::prepare(&mesh);
        drain(Box::new(source))?;
    }
    // And every moving mesh together, through the transforms (`segment --together`).
    let together = file.open_together().map_err(text)?;
    rigidseg::pipeline::prepare(&together.mesh);
    drain(Box::new(together.source))
}

fn parse_cache(path: &Path) -> Result<(), String> {
    let vertices = anim().mesh.vertex_count();
    let src = rigidseg::source::open_inputs(&[path.to_path_buf()], vertices).map_err(text)?;
    drain(src)
}

fn parse_dump(path: &Path) -> Result<(), String> {
    use rigidseg::source::dump::{lock, DumpSource};
    use rigidseg::usd::open_dump;
    use std::sync::{Arc, Mutex};
    let stream = Arc::new(Mutex::new(open_dump(path).map_err(text)?));
    loop {
        let header = match lock(&stream).next_header().map_err(text)? {
            Some(h) => h,
            None => return Ok(()),
        };
        let mesh = header.mesh()?;
        rigidseg::pipeline::prepare(&mesh);
        drain(Box::new(DumpSource::new(stream.clone(), &header)))?;
        lock(&stream).finish_mesh().map_err(text)?;
    }
}

fn parse_state(path: &Path) -> Result<(), String> {
    let state = rigidseg::io::state::State::load(path).map_err(text)?;
    let seg = &state.segmentation;
    let levels = rigidseg::hierarchy::levels(seg);
    let (lo, hi) = rigidseg::hierarchy::count_range(seg);
    for d in [lo, seg.d1, seg.d2, (lo + hi) / 2, hi] {
        rigidseg::hierarchy::labels_at(seg, &state.t1_labels, d).map_err(text)?;
    }
    rigidseg::hierarchy::rethreshold(seg, &state.t1_labels, Some(seg.t1 * 0.5), None)
        .map_err(text)?;
    rigidseg::hierarchy::relabel::relabel(
        &state,
        rigidseg::hierarchy::relabel::Request::Segments(seg.d2),
        path,
        0.0,
    )
    .map_err(text)?;
    let _ = rigidseg::eval::face_areas(&state);
    let _ = levels.len();
    Ok(())
}

fn parse_partial(path: &Path) -> Result<(), String> {
    rigidseg::io::partial::Partial::load(path)
        .map(|_| ())
        .map_err(text)
}

fn parse_truth(path: &Path) -> Result<(), String> {
    rigidseg::eval::read_truth(path).map(|_| ()).map_err(text)
}

// ---- mutations ---------------------------------------------------------------------------------

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const SPECIAL: [u64; 9] = [
    0,
    u64::MAX,    // −1
    0x7fff_ffff, // 2^31 − 1
    0x7fc0_0000, // NaN as f32
    1 << 26,     // huge counts
    1 << 31,
    0x8000_0000_0000, // 2^47
    0xffff,
    3,
];

fn set_field(bytes: &mut [u8], f: Field, value: u64) {
    if f.at + f.size > bytes.len() {
        return;
    }
    let le = value.to_le_bytes();
    let field = &mut bytes[f.at..f.at + f.size];
    if f.big_endian {
        for i in 0..f.size {
            field[i] = le[f.size - 1 - i];
        }
    } else {
        field.copy_from_slice(&le[..f.size]);
    }
}

/// Case `i`: a deterministic mutation of `seed`.
fn mutate(t: &Target, seed: &[u8], i: usize, rng: &mut Rng) -> (Vec<u8>, String) {
    let mut b = seed.to_vec();
    // The first cases walk every header boundary; then random mutations.
    let boundaries: Vec<usize> = t
        .fields
        .iter()
        .flat_map(|f| [f.at, f.at + f.size])
        .chain([0, 1, 4, 8, 12])
        .collect();
    let what;
    if i < boundaries.len() {
        b.truncate(boundaries[i].min(b.len()));
        what = format!("truncate at {}", boundaries[i]);
        return (b, what);
    }
    match rng.below(8) {
        0 | 1 if !t.fields.is_empty() => {
            let f = t.fields[rng.below(t.fields.len())];
            let v = SPECIAL[rng.below(SPECIAL.len())];
            set_field(&mut b, f, v);
            what = format!("field @{} = {v:#x}", f.at);
        }
        2 => {
            let at = rng.below(b.len() + 1);
            b.truncate(at);
            what = format!("truncate at {at}");
        }
        3 => {
            let at = rng.below(b.len());
            let run = 1 + rng.below(16);
            let v = rng.next() as u8;
            for x in b.iter_mut().skip(at).take(run) {
                *x = v;
            }
            what = format!("{run} bytes @{at} = {v}");
        }
        4 => {
            // Flips in the first 256 bytes: headers.
            let at = rng.below(b.len().min(256));
            let bit = rng.below(8);
            if let Some(x) = b.get_mut(at) {
                *x ^= 1 << bit;
            }
            what = format!("flip bit {bit} @{at}");
        }
        5 => {
            let at = rng.below(b.len() + 1);
            let n = 1 + rng.below(64);
            let junk: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(at..at, junk);
            what = format!("insert {n} bytes @{at}");
        }
        _ => {
            let flips = 1 + rng.below(4);
            let mut at_list = Vec::new();
            for _ in 0..flips {
                let at = rng.below(b.len());
                let bit = rng.below(8);
                if let Some(x) = b.get_mut(at) {
                    *x ^= 1 << bit;
                }
                at_list.push(at);
            }
            what = format!("flip bits @{at_list:?}");
        }
    }
    // Half the cases get their checksum recomputed, so the damage reaches the checks after it.
    if rng.below(2) == 0 && b.len() >= 8 {
        let body = b.len() - 8;
        let sum = match t.checksum {
            Checksum::None => None,
            Checksum::Words64 => Some(rigidseg::io::checksum::words64(&b[..body])),
        };
        if let Some(sum) = sum {
            b[body..].copy_from_slice(&sum.to_le_bytes());
        }
    }
    (b, what)
}

fn cases() -> usize {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

/// Runs `cases` mutations of every seed of target `name`; returns (cases, errors, accepted).
fn fuzz(name: &str) {
    let t = targets().into_iter().find(|t| t.name == name).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let seeds = (t.seeds)(dir.path());
    let path = dir.path().join(t.file);
    // The seeds themselves parse.
    for s in &seeds {
        std::fs::write(&path, s).unwrap();
        (t.parse)(&path).unwrap_or_else(|e| panic!("{name}: seed does not parse: {e}"));
    }
    let shift: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let total = cases();
    let (mut failed, mut accepted) = (0, 0);
    for i in 0..total {
        let seed = &seeds[i % seeds.len()];
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ (i as u64 + 1).wrapping_mul(0x1000_0001) ^ shift);
        let (bytes, what) = mutate(&t, seed, i / seeds.len(), &mut rng);
        std::fs::write(&path, &bytes).unwrap();
        let limit = ALLOWANCE + GROWTH * bytes.len();
        let (result, peak) = measured(|| {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (t.parse)(&path)))
        });
        let repro = format!(
            "{name} case {i} (FUZZ_SEED={shift}, seed {}, {what})",
            i % seeds.len()
        );
        match result {
            Err(_) => panic!("{repro}: the parser panicked"),
            Ok(Err(e)) => {
                failed += 1;
                assert!(
                    !e.trim().is_empty() && !e.contains('\n'),
                    "{repro}: bad error {e:?}"
                );
                for debug in ["Custom {", "kind:", "Os {", "Error {", "Some("] {
                    assert!(
                        !e.contains(debug),
                        "{repro}: Rust Debug text in the error: {e}"
                    );
                }
            }
            Ok(Ok(())) => accepted += 1,
        }
        assert!(
            peak <= limit,
            "{repro}: {peak} bytes live at once for a {}-byte input (limit {limit})",
            bytes.len()
        );
    }
    eprintln!("fuzz {name}: {total} cases, {failed} refused, {accepted} accepted");
}

#[test]
fn fuzz_abc() {
    fuzz("abc");
}

#[test]
fn fuzz_obj() {
    fuzz("obj");
}

#[test]
fn fuzz_pc2() {
    fuzz("pc2");
}

#[test]
fn fuzz_mdd() {
    fuzz("mdd");
}

#[test]
fn fuzz_exr() {
    fuzz("exr");
}

#[test]
fn fuzz_dump() {
    fuzz("dump");
}

#[test]
fn fuzz_state() {
    fuzz("state");
}

#[test]
fn fuzz_partial() {
    fuzz("partial");
}

#[test]
fn fuzz_truth() {
    fuzz("truth");
}

/// The cases, pinned: each once exhausted memory or panicked.
#[test]
fn known_bad_inputs_fail_small() {
    let dir = tempfile::tempdir().unwrap();
    let t = targets();
    let dump = t.iter().find(|t| t.name == "dump").unwrap();
    let mut bytes = (dump.seeds)(dir.path()).remove(0);
    bytes.truncate(4975);
    let path = dir.path().join("big.dump");
    for claim in [1u64 << 26, 1 << 31] {
        set_field(&mut bytes, le(30, 8), claim);
        std::fs::write(&path, &bytes).unwrap();
        let (r, peak) = measured(|| parse_dump(&path));
        let e = r.unwrap_err();
        assert!(peak < ALLOWANCE, "{claim} vertices: {peak} bytes");
        assert!(e.contains("ends") || e.contains("plausible"), "{e}");
    }
    // EXR: dataWindow.xMin = 2^28.
    let exr = t.iter().find(|t| t.name == "exr").unwrap();
    let bytes = (exr.seeds)(dir.path()).remove(0);
    let at = bytes
        .windows(17)
        .position(|w| w.starts_with(b"dataWindow\0box2i\0"))
        .expect("seed has a dataWindow")
        + 21;
    let mut bad = bytes.clone();
    bad[at..at + 4].copy_from_slice(&(1i32 << 28).to_le_bytes());
    let path = dir.path().join("big.exr");
    std::fs::write(&path, &bad).unwrap();
    let (r, peak) = measured(|| parse_cache(&path));
    let e = r.unwrap_err();
    assert!(peak < ALLOWANCE, "{peak} bytes: {e}");
}
