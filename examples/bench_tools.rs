//! Benchmark helpers for scripts/bench_stream.sh (an example, so the project ships one binary).
//!
//!   cargo run --release --example bench_tools -- blend|read|kernel ...
//!
//!   bench_tools blend --frames N -o OUT.pc2 POSE.obj...   poses blended into an N-frame PC2
//!   bench_tools read FILE                                 seconds to read FILE (page cache)
//!   bench_tools frames CACHE [--mesh MESH]                seconds to read every frame of CACHE
//!                                  through its FrameSource (an Alembic archive needs no mesh)
//!   bench_tools kernel MESH.obj CACHE [--frames N] [--batch B] [--scalar | --avx2]
//!                                  one thread folding N in-memory frames: arc updates per
//!                                  second of wall time and of this thread's CPU time
//!
//! `blend` writes one frame at a time, so it runs in constant memory whatever N is.

use std::io::{BufWriter, Read, Write};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("blend") => blend(&args[1..]),
        Some("read") => read(&args[1..]),
        Some("kernel") => kernel(&args[1..]),
        Some("frames") => frames(&args[1..]),
        _ => Err(
            "usage: bench_tools blend --frames N -o OUT.pc2 POSE.obj... | read FILE".to_string(),
        ),
    };
    if let Err(e) = result {
        eprintln!("bench_tools: error: {e}");
        std::process::exit(1);
    }
}

/// Frame t of N walks through the poses in order, smoothstep-blending neighbours, so every
/// pose appears and the motion between them is smooth.
fn blend(args: &[String]) -> Result<(), String> {
    let (mut frames, mut out, mut poses) = (0usize, None, Vec::new());
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--frames" => frames = it.next().and_then(|v| v.parse().ok()).ok_or("--frames N")?,
            "-o" => out = it.next().map(PathBuf::from),
            p => poses.push(PathBuf::from(p)),
        }
    }
    let out = out.ok_or("-o OUT.pc2 is required")?;
    if frames == 0 || poses.is_empty() {
        return Err("need --frames N ≥ 1 and at least one pose".into());
    }
    let mut shapes = Vec::new();
    for p in &poses {
        let mut v = Vec::new();
        rigidseg::io::obj::read_positions(p, &mut v).map_err(|e| e.to_string())?;
        if shapes
            .first()
            .is_some_and(|s: &Vec<f32>| s.len() != v.len())
        {
            return Err(format!(
                "{}: vertex count differs from the first pose",
                p.display()
            ));
        }
        shapes.push(v);
    }
    let points = shapes[0].len() / 3;
    let file = std::fs::File::create(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let mut header = b"POINTCACHE2\0".to_vec();
    for v in [
        1i32.to_le_bytes(),
        (points as i32).to_le_bytes(),
        1f32.to_le_bytes(),
        1f32.to_le_bytes(),
        (frames as i32).to_le_bytes(),
    ] {
        header.extend(v);
    }
    w.write_all(&header).map_err(|e| e.to_string())?;
    let mut frame = vec![0f32; 3 * points];
    let mut bytes = Vec::with_capacity(12 * points);
    for t in 0..frames {
        let u = if frames == 1 {
            0.0
        } else {
            t as f64 * (shapes.len() - 1) as f64 / (frames - 1) as f64
        };
        let i = (u.floor() as usize).min(shapes.len() - 1);
        let j = (i + 1).min(shapes.len() - 1);
        let s = u - i as f64;
        let s = (s * s * (3.0 - 2.0 * s)) as f32;
        for (k, f) in frame.iter_mut().enumerate() {
            *f = shapes[i][k] * (1.0 - s) + shapes[j][k] * s;
        }
        bytes.clear();
        bytes.extend(frame.iter().flat_map(|x| x.to_le_bytes()));
        w.write_all(&bytes).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())?;
    println!("{}: {frames} frames of {points} points", out.display());
    Ok(())
}

/// Reads FILE twice over: read() into a 1 MiB buffer, and a memory map summed as f32 (what
/// the PC2 reader does). Prints both times in seconds.
fn read(args: &[String]) -> Result<(), String> {
    let path = args.first().ok_or("read FILE")?;
    let start = Instant::now();
    let mut f = std::fs::File::open(path).map_err(|e| format!("{path}: {e}"))?;
    let mut buf = vec![0u8; 1 << 20];
    let mut total = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(|e| e.to_string())?;
        if n == 0 {
            break;
        }
        total += n as u64;
    }
    let read_secs = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let file = std::fs::File::open(path).map_err(|e| format!("{path}: {e}"))?;
    // SAFETY: read-only map of a file nobody writes during the benchmark.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| e.to_string())?;
    let sum: f32 = map
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .sum();
    let map_secs = start.elapsed().as_secs_f64();
    println!(
        "bytes {total} read_seconds {read_secs:.4} mmap_sum_seconds {map_secs:.4} (sum {sum})"
    );
    Ok(())
}

/// Reads every frame of a cache through the reader `segment` uses (no accumulation) and prints
/// the seconds it took and the bytes of positions it returned.
fn frames(args: &[String]) -> Result<(), String> {
    let (mut mesh, mut cache) = (None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--mesh" => mesh = it.next().map(PathBuf::from),
            p => cache = Some(PathBuf::from(p)),
        }
    }
    let cache = cache.ok_or("frames CACHE [--mesh MESH]")?;
    let start = Instant::now();
    let opts = rigidseg::source::InputOptions::default();
    let (_, mut source) =
        rigidseg::source::open::open_mesh_and_frames(&[cache], &opts, mesh.as_deref())
            .map_err(|e| e.to_string())?;
    let mut buf = rigidseg::source::FrameBuf::default();
    let mut sum = 0f32;
    let n = source.frame_numbers().len();
    for i in 0..n {
        source.read_frame(i, &mut buf).map_err(|e| e.to_string())?;
        sum += buf.as_slice().first().copied().unwrap_or(0.0);
    }
    println!(
        "frames {n} bytes {} frames_seconds {:.4} (sum {sum})",
        source.bytes_read(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Times the accumulator alone, on one thread, over frames already in memory. CPU time comes
/// from the scheduler (/proc/thread-self/schedstat), which on a shared VM excludes stolen time.
fn kernel(args: &[String]) -> Result<(), String> {
    let (mut frames, mut batch, mut scalar, mut avx2, mut paths) =
        (usize::MAX, 1usize, false, false, Vec::new());
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--frames" => frames = it.next().and_then(|v| v.parse().ok()).ok_or("--frames N")?,
            "--batch" => batch = it.next().and_then(|v| v.parse().ok()).ok_or("--batch B")?,
            "--scalar" => scalar = true,
            "--avx2" => avx2 = true,
            p => paths.push(PathBuf::from(p)),
        }
    }
    let [mesh, cache] = paths.as_slice() else {
        return Err("kernel MESH.obj CACHE".into());
    };
    let mesh = rigidseg::io::obj::read_mesh(mesh).map_err(|e| e.to_string())?;
    let mut source =
        rigidseg::source::open_inputs(std::slice::from_ref(cache), mesh.vertex_count())
            .map_err(|e| e.to_string())?;
    let n = source.frame_numbers().len().min(frames);
    let mut data = Vec::with_capacity(n);
    let mut buf = rigidseg::source::FrameBuf::default();
    for i in 0..n {
        source.read_frame(i, &mut buf).map_err(|e| e.to_string())?;
        data.push(buf.as_slice().to_vec());
    }
    let mut prepared = rigidseg::pipeline::prepare(&mesh);
    if let Some(t) = prepared.table.triangle_path_mut() {
        if scalar {
            t.force_scalar();
        } else if avx2 && !t.force_avx2() {
            return Err("this CPU has no AVX2".into());
        }
    }
    let table = &prepared.table;
    let mut acc = rigidseg::method::accumulate::Accumulator::new(table);
    let (wall, cpu, ticks) = (Instant::now(), thread_cpu_ns(), user_ticks());
    for chunk in data.chunks(batch.max(1)) {
        let views: Vec<&[f32]> = chunk.iter().map(Vec::as_slice).collect();
        acc.add_frames(table, &views);
    }
    let (wall, cpu) = (
        wall.elapsed().as_secs_f64(),
        (thread_cpu_ns() - cpu) as f64 * 1e-9,
    );
    let user = (user_ticks() - ticks) as f64 / 100.0;
    let updates = (n * table.arc_count()) as f64;
    println!(
        "frames {n} arcs {} batch {batch} scalar {scalar}: {:.1} M arc updates/s wall, {:.1} M per CPU second ({:.3} s CPU, {user:.2} s user time)",
        table.arc_count(),
        updates / wall / 1e6,
        updates / cpu / 1e6,
        cpu
    );
    Ok(())
}

fn thread_cpu_ns() -> u64 {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    text.split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// User time of this process in clock ticks (100 per second on Linux), which excludes time
/// stolen by the hypervisor.
fn user_ticks() -> u64 {
    let text = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = text.rsplit_once(')').map_or("", |(_, r)| r);
    after
        .split_whitespace()
        .nth(11)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}
