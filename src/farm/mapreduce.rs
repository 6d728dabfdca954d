//! `map`: one frame chunk → a partial. `reduce`: checked partials → the same segmentation as
//! one `segment` over all their frames.

use super::coverage::{coverage, format_spans, Coverage, Span};
use crate::error::{Error, Result};
use crate::io::output::AtomicFiles;
use crate::io::partial::{Partial, PARTIAL_EXTENSION};
use crate::mesh::Mesh;
use crate::method::accumulate::Accumulator;
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::pipeline::{self, Prepared, SegmentOptions, SegmentRun};
use crate::progress::ProgressMode;
use crate::source::{self, FrameSelection, FrameSource};
use crate::stream::{self, StreamReport};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Written by `reduce` beside the labels.
pub const COVERAGE_FILE: &str = "coverage.json";

/// Opens CACHE for `map`: an OBJ pose list (frames 1..k) or one cache file.
pub fn open_cache(
    inputs: &[PathBuf],
    opts: &source::InputOptions,
    vertex_count: usize,
) -> Result<Box<dyn FrameSource>> {
    source::open_inputs_with(inputs, opts, vertex_count)
}

/// Accumulates the cache frames in `range` (clipped to `within`, when given) into a partial.
#[allow(clippy::too_many_arguments)] // one call site (cli/map.rs); a struct would only rename them
pub fn map(
    mesh: &Mesh,
    prepared: &Prepared,
    inputs: &[PathBuf],
    input: &source::InputOptions,
    range: Option<Span>,
    within: Option<Span>,
    threads: usize,
    progress: ProgressMode,
) -> Result<Partial> {
    // Pose OBJ files' face records are checked against the mesh, as `segment` checks them.
    let input = source::open::with_faces(input, mesh);
    let source = open_cache(inputs, &input, mesh.vertex_count())?;
    let mut source_size = 0u64;
    for p in inputs {
        source_size += std::fs::metadata(p).map_err(|e| Error::io(p, &e))?.len();
    }
    let range = clip(range, within)?;
    map_source(
        mesh,
        prepared,
        source,
        source_size,
        range,
        threads,
        progress,
    )
}

fn clip(range: Option<Span>, within: Option<Span>) -> Result<Option<Span>> {
    Ok(match (range, within) {
        (Some((a, b)), Some((lo, hi))) => {
            let clipped = (a.max(lo), b.min(hi));
            if clipped.0 > clipped.1 {
                return Err(Error::msg(format!(
                    "--frames {a}-{b} lies outside --within {lo}-{hi}"
                )));
            }
            Some(clipped)
        }
        (None, w) => w,
        (r, None) => r,
    })
}

/// [`map`] over an open frame source of `source_size` bytes.
pub fn map_source(
    mesh: &Mesh,
    prepared: &Prepared,
    source: Box<dyn FrameSource>,
    source_size: u64,
    range: Option<Span>,
    threads: usize,
    progress: ProgressMode,
) -> Result<Partial> {
    let numbers = source.frame_numbers().to_vec();
    if numbers
        .windows(2)
        .any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
    {
        return Err(Error::file(
            source.name(),
            "frame numbers are not ascending; a farm partial needs them in order",
        ));
    }
    let selection = FrameSelection { range, step: 1 };
    let chosen = selection.select(source.name(), &numbers)?;
    let (first, last) = (chosen[0], chosen[chosen.len() - 1]);
    let before = if first > 0 {
        numbers[first - 1]
    } else {
        f64::NEG_INFINITY
    };
    let after = numbers.get(last + 1).copied().unwrap_or(f64::INFINITY);
    // Every partial carries the chunk's share of the rigidity sample, so one set of partials
    // serves both methods.
    let (acc, report, sample) = stream::accumulate_sampled(
        &prepared.table,
        source,
        &selection,
        threads,
        progress,
        FRAME_BUDGET,
    )?;
    let header = Partial {
        topology_hash: mesh.topology_hash(),
        vertex_count: mesh.vertex_count() as u64,
        face_count: mesh.face_count() as u64,
        arc_count: prepared.table.arc_count() as u64,
        range: range.unwrap_or((numbers[0], numbers[numbers.len() - 1])),
        frames: report.frames,
        before,
        after,
        sample_origin: crate::method::frame_sample::origin_of(&numbers),
        source_size,
        source_format: report.format.to_string(),
        source_name: report.source,
        min: Vec::new(),
        max: Vec::new(),
        degenerate: Vec::new(),
        apart: Vec::new(),
        sample,
    };
    Ok(Partial::from_accumulator(&acc, header))
}

/// Refuses a job range that runs past the cache's own first or last frame (a partial that read
/// it has no cache frame before or after): those frames are no gap a re-run could fill, and
/// `segment` and `map` refuse such a range too. Before, `reduce --frames 1-100` over a cache of
/// frames 1-8 segmented them and said nothing.
fn check_within_cache((a, b): Span, parts: &[&Partial]) -> Result<()> {
    let first = parts
        .iter()
        .filter(|p| p.before == f64::NEG_INFINITY)
        .map(|p| p.first_frame())
        .reduce(f64::min);
    let last = parts
        .iter()
        .filter(|p| p.after == f64::INFINITY)
        .map(|p| p.last_frame())
        .reduce(f64::max);
    let short = crate::source::short_number;
    let outside = match (first, last) {
        (Some(f), _) if a < f => Some(format!("starts at frame {}", short(f))),
        (_, Some(l)) if b > l => Some(format!("ends at frame {}", short(l))),
        _ => None,
    };
    match outside {
        Some(end) => Err(Error::msg(format!(
            "--frames {}-{} runs past the cache, which {end}; give the frames the cache holds",
            short(a),
            short(b)
        ))),
        None => Ok(()),
    }
}

/// The partial files named by `paths`: files as given, directories as their `*.rsp` files
/// (hidden ones, such as an interrupted map's temporary file, skipped), sorted by name.
pub fn partial_paths(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| Error::io(p, &e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == PARTIAL_EXTENSION))
                .filter(|f| {
                    f.file_name()
                        .is_some_and(|n| !n.to_string_lossy().starts_with('.'))
                })
                .collect();
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

#[derive(Debug, Clone)]
pub struct ReduceOptions {
    pub segment: SegmentOptions,
    /// The frames the job was meant to cover; frames of it no partial read are gaps.
    pub expected: Option<Span>,
    pub allow_gaps: bool,
}

/// The result of a reduce: the segmentation, the coverage and what to tell the user.
pub struct Reduced {
    pub run: SegmentRun,
    pub coverage: Coverage,
    pub partials: Vec<(PathBuf, Partial)>,
    pub notes: Vec<String>,
}

/// Checks every partial against `mesh` and the others, refuses gaps (unless allowed), folds the
/// extremes and segments. Labels, t1 and t2 equal one `segment` over the same frames.
pub fn reduce(
    mesh: &Mesh,
    prepared: &Prepared,
    paths: &[PathBuf],
    opts: &ReduceOptions,
) -> Result<Reduced> {
    let start = Instant::now();
    let given: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let paths = partial_paths(paths)?;
    if paths.is_empty() {
        let missing = opts
            .expected
            .map(|r| format!("; frames {} are missing", format_spans(&[r])))
            .unwrap_or_default();
        return Err(Error::msg(format!(
            "{}: no partials there (no .{PARTIAL_EXTENSION} files; `rigidseg map -o DIR/NAME.{PARTIAL_EXTENSION}` writes them){missing}",
            given.join(", ")
        )));
    }
    let hash = mesh.topology_hash();
    let mut partials = Vec::with_capacity(paths.len());
    let mut bytes_read = 0u64;
    // Samples are folded in as partials load, so memory holds at most two budgets of frames.
    let mut sample = FrameSample::default();
    let mut sample_origin: Option<f64> = None;
    for path in paths {
        let mut p = Partial::load(&path)?;
        bytes_read += std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        check_matches(&path, &p, mesh, prepared, hash)?;
        if let Some((a, b)) = opts.expected {
            if p.first_frame() < a || p.last_frame() > b {
                return Err(Error::file(
                    &path,
                    format!(
                        "holds frames {}-{}, outside --frames {a}-{b}",
                        p.first_frame(),
                        p.last_frame()
                    ),
                ));
            }
        }
        let origin = *sample_origin.get_or_insert(p.sample_origin);
        if p.sample_origin.to_bits() != origin.to_bits() {
            return Err(Error::file(
                &path,
                format!(
                    "comes from a cache whose frames start at {}, the other partials' at {origin}; map every chunk from the same cache",
                    p.sample_origin
                ),
            ));
        }
        let part = std::mem::take(&mut p.sample);
        sample = FrameSample::merge(vec![sample, part], FRAME_BUDGET, origin);
        partials.push((path, p));
    }
    let refs: Vec<&Partial> = partials.iter().map(|(_, p)| p).collect();
    if let Some(range) = opts.expected {
        check_within_cache(range, &refs)?;
    }
    let cov = coverage(&refs, opts.expected);
    let mut notes = vec![format!(
        "{} partials cover frames {} ({} frames)",
        partials.len(),
        format_spans(&cov.covered),
        cov.frames.len()
    )];
    if !cov.gaps.is_empty() {
        let list = format_spans(&cov.gaps);
        if !opts.allow_gaps {
            return Err(Error::msg(format!(
                "frames {list} are missing: no partial holds them (re-run those chunks, or pass --allow-gaps to segment without them)"
            )));
        }
        notes.push(format!(
            "frames {list} are missing; segmenting without them (--allow-gaps)"
        ));
    }
    if !cov.overlaps.is_empty() {
        notes.push(format!(
            "frames {} were read by more than one partial; min/max is idempotent, so each counts once",
            format_spans(&cov.overlaps)
        ));
    }

    let mut acc = Accumulator::new(&prepared.table);
    for (_, p) in &partials {
        for (a, &b) in acc.min.iter_mut().zip(&p.min) {
            *a = a.min(b);
        }
        for (a, &b) in acc.max.iter_mut().zip(&p.max) {
            *a = a.max(b);
        }
        for (a, &b) in acc.degenerate.iter_mut().zip(&p.degenerate) {
            *a |= b;
        }
        for (a, &b) in acc.apart.iter_mut().zip(&p.apart) {
            *a |= b;
        }
    }
    acc.frames = cov.frames.len() as u64;
    let names: Vec<&str> = dedup(partials.iter().map(|(_, p)| p.source_name.as_str()));
    let report = StreamReport {
        format: "partials",
        source: if names.len() == 1 {
            names[0].to_string()
        } else {
            format!("{} sources", names.len())
        },
        frames: cov.frames.clone(),
        bytes_read,
        seconds: start.elapsed().as_secs_f64(),
        notes: notes.clone(),
    };
    let mut run =
        pipeline::segment_accumulated(mesh, prepared, &acc, sample, report, &opts.segment)?;
    run.seconds.insert(0, ("topology", prepared.seconds));
    run.seconds
        .push(("total", start.elapsed().as_secs_f64() + prepared.seconds));
    Ok(Reduced {
        run,
        coverage: cov,
        partials,
        notes,
    })
}

/// `mesh`, or its every face wound the other way when that is the connectivity the first of
/// `paths`' partials was mapped with: an Alembic archive's (Blender writes its OBJ the other
/// way round), when the map tasks were given that OBJ as the rest pose. Anything else is left
/// for [`reduce`] to refuse.
pub fn wound_as_partials(mesh: Mesh, paths: &[PathBuf]) -> Result<Mesh> {
    let Some(first) = partial_paths(paths)?.into_iter().next() else {
        return Ok(mesh);
    };
    let Some(wanted) = Partial::peek_topology_hash(&first) else {
        return Ok(mesh);
    };
    if mesh.topology_hash() == wanted {
        return Ok(mesh);
    }
    let face_vertices = (0..mesh.face_count())
        .flat_map(|f| mesh.face(f).iter().rev().copied())
        .collect();
    let reversed = Mesh {
        face_vertices,
        ..mesh.clone()
    };
    Ok(if reversed.topology_hash() == wanted {
        reversed
    } else {
        mesh
    })
}

fn check_matches(
    path: &Path,
    p: &Partial,
    mesh: &Mesh,
    prepared: &Prepared,
    hash: u64,
) -> Result<()> {
    if p.topology_hash != hash {
        return Err(Error::file(
            path,
            format!(
                "partial is for another mesh (topology hash {:016x}, {} vertices, {} faces; the --mesh has {:016x}, {} vertices, {} faces)",
                p.topology_hash,
                p.vertex_count,
                p.face_count,
                hash,
                mesh.vertex_count(),
                mesh.face_count()
            ),
        ));
    }
    if p.apart.len() != prepared.table.pair_count() {
        return Err(Error::file(
            path,
            format!(
                "partial checked {} welded vertex pairs, but this mesh has {} (map and reduce must agree on --no-weld)",
                p.apart.len(),
                prepared.table.pair_count()
            ),
        ));
    }
    let counts = (
        p.vertex_count as usize,
        p.face_count as usize,
        p.arc_count as usize,
    );
    if counts
        != (
            mesh.vertex_count(),
            mesh.face_count(),
            prepared.table.arc_count(),
        )
    {
        return Err(Error::file(
            path,
            "partial's vertex, face or arc count does not match the --mesh",
        ));
    }
    Ok(())
}

fn dedup<'a>(items: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for s in items {
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

impl Reduced {
    /// What `coverage.json` holds: every partial and the runs covered, missing and repeated.
    pub fn coverage_json(&self) -> Value {
        let spans = |s: &[Span]| s.iter().map(|&(a, b)| json!([a, b])).collect::<Vec<_>>();
        json!({
            "partials": self.partials.iter().map(|(path, p)| json!({
                "file": path.display().to_string(),
                "range": [p.range.0, p.range.1],
                "first": p.first_frame(),
                "last": p.last_frame(),
                "frames": p.frames.len(),
                "source": p.source_name,
                "format": p.source_format,
            })).collect::<Vec<_>>(),
            "frames": self.coverage.frames.len(),
            "covered": spans(&self.coverage.covered),
            "gaps": spans(&self.coverage.gaps),
            "overlaps": spans(&self.coverage.overlaps),
        })
    }

    /// Writes the same files as `segment` (labels, state, report.json, whose source notes
    /// carry the coverage) plus `coverage.json`, as one output set.
    pub fn write(&self, outdir: &Path, mesh: &Mesh) -> Result<()> {
        let mut text = serde_json::to_string_pretty(&self.coverage_json())
            .map_err(|e| Error::msg(e.to_string()))?;
        text.push('\n');
        let mut files = AtomicFiles::new(outdir)?;
        files.add(COVERAGE_FILE, text.as_bytes())?;
        self.run
            .add_outputs(&mut files, "", mesh, &self.run.report())?;
        files.commit()
    }
}
