//! Source → reader thread → bounded channel → accumulator workers.
//!
//! The reader decodes frames into a few recycled buffers; each worker folds whole frames into its
//! own min/max accumulator and the accumulators are folded together at the end. Min and max are
//! exact and order-free, so the result does not depend on thread count or frame order.

use crate::error::{Error, Result};
use crate::method::accumulate::{Accumulator, ArcTable};
use crate::method::frame_sample::{self, FrameSample};
use crate::progress::{Progress, ProgressMode};
use crate::source::{FrameBuf, FrameSelection, FrameSource};
use crossbeam_channel::bounded;
use std::time::Instant;

/// Frames in flight between the reader and the workers.
pub const CHANNEL_DEPTH: usize = 4;

/// Frames a worker folds per pass over the arcs (whatever is queued, up to this many).
pub const BATCH: usize = 4;

#[derive(Debug, Clone)]
pub struct StreamReport {
    pub format: &'static str,
    pub source: String,
    /// Frame numbers read, in order.
    pub frames: Vec<f64>,
    pub bytes_read: u64,
    pub seconds: f64,
    pub notes: Vec<String>,
}

/// Reads the selected frames of `source` and folds them into one accumulator.
pub fn accumulate(
    table: &ArcTable,
    source: Box<dyn FrameSource>,
    selection: &FrameSelection,
    threads: usize,
    progress: ProgressMode,
) -> Result<(Accumulator, StreamReport)> {
    let (acc, report, _) = accumulate_sampled(table, source, selection, threads, progress, 0)?;
    Ok((acc, report))
}

/// [`accumulate`], also keeping a copy of the frames in the sample of `budget`
/// ([`frame_sample::chosen`]: decided from the frame numbers before reading, so a pipe needs no
/// spooling and memory stays at `budget` frames).
pub fn accumulate_sampled(
    table: &ArcTable,
    mut source: Box<dyn FrameSource>,
    selection: &FrameSelection,
    threads: usize,
    progress: ProgressMode,
    budget: usize,
) -> Result<(Accumulator, StreamReport, FrameSample)> {
    if source.vertex_count() != table.vertex_count() {
        return Err(Error::file(
            source.name(),
            format!(
                "holds {} points per frame but the mesh has {} vertices",
                source.vertex_count(),
                table.vertex_count()
            ),
        ));
    }
    let chosen = selection.select(source.name(), source.frame_numbers())?;
    // Only the chosen frames' numbers are kept (for messages and the report).
    let frames: Vec<f64> = chosen.iter().map(|&i| source.frame_numbers()[i]).collect();
    let origin = frame_sample::origin_of(source.frame_numbers());
    let keep = frame_sample::chosen(&frames, budget, origin);
    let mut sample = FrameSample::default();
    let threads = threads.max(1);
    crate::pipeline::check_threads(threads)?;
    let start = Instant::now();

    let (full_tx, full_rx) = bounded::<FrameBuf>(CHANNEL_DEPTH);
    let buffers = CHANNEL_DEPTH + threads * BATCH;
    let (free_tx, free_rx) = bounded::<FrameBuf>(buffers + 1);
    for _ in 0..buffers {
        let _ = free_tx.send(FrameBuf::default());
    }

    // The workers start first and the reader last: when a thread cannot be started, dropping
    // the frames' sender (unsent, or with the reader's closure) ends the workers already running.
    let (read_result, accumulators) = std::thread::scope(|scope| -> Result<_> {
        let workers = (0..threads)
            .map(|_| {
                let (full_rx, free_tx) = (full_rx.clone(), free_tx.clone());
                crate::threads::spawn_scoped(scope, move || {
                    let mut acc = Accumulator::new(table);
                    let mut batch = Vec::with_capacity(BATCH);
                    for first in full_rx.iter() {
                        batch.push(first);
                        while batch.len() < BATCH {
                            match full_rx.try_recv() {
                                Ok(buf) => batch.push(buf),
                                Err(_) => break,
                            }
                        }
                        let frames: Vec<&[f32]> = batch.iter().map(FrameBuf::as_slice).collect();
                        acc.add_frames(table, &frames);
                        for buf in batch.drain(..) {
                            let _ = free_tx.send(buf);
                        }
                    }
                    acc
                })
            })
            .collect::<Result<Vec<_>>>();
        let workers = match workers {
            Ok(workers) => workers,
            Err(e) => {
                drop(full_tx);
                return Err(e);
            }
        };
        let (chosen, frames, reader_free_rx) = (&chosen, &frames, free_rx.clone());
        let (keep, sample) = (&keep, &mut sample);
        let reader =
            crate::threads::spawn_scoped(scope, move || -> Result<Box<dyn FrameSource>> {
                let free_rx = reader_free_rx;
                let mut progress = Progress::new(progress, "reading frames", chosen.len());
                for (done, &index) in chosen.iter().enumerate() {
                    let Ok(mut buf) = free_rx.recv() else { break };
                    source.read_frame(index, &mut buf)?;
                    check_finite(source.name(), frames[done], buf.as_slice())?;
                    if keep[done] {
                        sample.numbers.push(frames[done]);
                        sample.positions.push(buf.as_slice().to_vec());
                    }
                    if full_tx.send(buf).is_err() {
                        break;
                    }
                    progress.update(done + 1, source.bytes_read());
                }
                Ok(source)
            })?;
        drop(full_rx);
        let read_result = reader
            .join()
            .unwrap_or_else(|_| Err(Error::msg("the reader thread panicked")));
        drop(free_rx);
        let accs: Vec<Accumulator> = workers.into_iter().filter_map(|w| w.join().ok()).collect();
        Ok((read_result, accs))
    })?;
    let source = read_result?;
    if accumulators.len() != threads {
        return Err(Error::msg("an accumulator thread panicked"));
    }
    let mut acc = Accumulator::new(table);
    for a in &accumulators {
        acc.merge(a);
    }
    let report = StreamReport {
        format: source.format(),
        source: source.name().to_string(),
        frames,
        bytes_read: source.bytes_read(),
        seconds: start.elapsed().as_secs_f64(),
        notes: source.notes(),
    };
    Ok((
        acc,
        report,
        FrameSample::merge(vec![sample], budget, origin),
    ))
}

/// A NaN or infinite position is an error naming the frame and the vertex.
pub fn check_finite(name: &str, frame: f64, points: &[f32]) -> Result<()> {
    // Branch-free over chunks so it vectorises: the largest magnitude bit pattern is below
    // that of infinity exactly when every value is finite.
    let all_finite = points
        .chunks(1024)
        .all(|c| c.iter().fold(0u32, |m, x| m.max(x.to_bits() & 0x7fff_ffff)) < 0x7f80_0000);
    if all_finite {
        return Ok(());
    }
    let i = points.iter().position(|x| !x.is_finite()).unwrap_or(0);
    Err(Error::file(
        name,
        format!(
            "frame {frame}: vertex {} has a non-finite coordinate ({})",
            i / 3,
            points[i]
        ),
    ))
}

/// Reads the selected frames of `source`, maps each through `work` on `threads` workers and
/// hands the results to `fold` on the calling thread in frame order (whatever order the workers
/// finish in), so the outcome does not depend on the thread count. Results that arrive early
/// wait in a small queue: the reader is never more than a few buffers ahead.
pub fn fold_frames<R: Send>(
    mut source: Box<dyn FrameSource>,
    vertex_count: usize,
    selection: &FrameSelection,
    threads: usize,
    progress: ProgressMode,
    work: impl Fn(&[f32]) -> R + Sync,
    mut fold: impl FnMut(usize, R),
) -> Result<StreamReport> {
    if source.vertex_count() != vertex_count {
        return Err(Error::file(
            source.name(),
            format!(
                "holds {} points per frame but the mesh has {vertex_count} vertices",
                source.vertex_count()
            ),
        ));
    }
    let chosen = selection.select(source.name(), source.frame_numbers())?;
    let frames: Vec<f64> = chosen.iter().map(|&i| source.frame_numbers()[i]).collect();
    let threads = threads.max(1);
    let start = Instant::now();

    let (full_tx, full_rx) = bounded::<(usize, FrameBuf)>(CHANNEL_DEPTH);
    let buffers = CHANNEL_DEPTH + threads;
    let (free_tx, free_rx) = bounded::<FrameBuf>(buffers + 1);
    for _ in 0..buffers {
        let _ = free_tx.send(FrameBuf::default());
    }
    let (done_tx, done_rx) = bounded::<(usize, R)>(buffers);
    let work = &work;
    // Workers first, reader last, as in [`accumulate_sampled`].
    let (read_result, folded, workers_ok) = std::thread::scope(|scope| -> Result<_> {
        let workers = (0..threads)
            .map(|_| {
                let (full_rx, free_tx, done_tx) =
                    (full_rx.clone(), free_tx.clone(), done_tx.clone());
                crate::threads::spawn_scoped(scope, move || {
                    for (position, buf) in full_rx.iter() {
                        let r = work(buf.as_slice());
                        let _ = free_tx.send(buf);
                        if done_tx.send((position, r)).is_err() {
                            break;
                        }
                    }
                })
            })
            .collect::<Result<Vec<_>>>();
        let workers = match workers {
            Ok(workers) => workers,
            Err(e) => {
                drop(full_tx);
                return Err(e);
            }
        };
        let (chosen, frames, reader_free_rx) = (&chosen, &frames, free_rx.clone());
        let reader =
            crate::threads::spawn_scoped(scope, move || -> Result<Box<dyn FrameSource>> {
                let free_rx = reader_free_rx;
                let mut progress = Progress::new(progress, "reading frames", chosen.len());
                for (done, &index) in chosen.iter().enumerate() {
                    let Ok(mut buf) = free_rx.recv() else { break };
                    source.read_frame(index, &mut buf)?;
                    check_finite(source.name(), frames[done], buf.as_slice())?;
                    if full_tx.send((done, buf)).is_err() {
                        break;
                    }
                    progress.update(done + 1, source.bytes_read());
                }
                Ok(source)
            })?;
        drop((full_rx, done_tx, free_rx));
        let mut pending = std::collections::BTreeMap::new();
        let mut next = 0;
        for (position, r) in done_rx.iter() {
            pending.insert(position, r);
            while let Some(r) = pending.remove(&next) {
                fold(next, r);
                next += 1;
            }
        }
        let read_result = reader
            .join()
            .unwrap_or_else(|_| Err(Error::msg("the reader thread panicked")));
        let workers_ok = workers.into_iter().all(|w| w.join().is_ok());
        Ok((read_result, next, workers_ok))
    })?;
    let source = read_result?;
    if !workers_ok {
        return Err(Error::msg("a worker thread panicked"));
    }
    if folded != frames.len() {
        return Err(Error::msg(
            "internal: a frame went missing between the threads",
        ));
    }
    Ok(StreamReport {
        format: source.format(),
        source: source.name().to_string(),
        frames,
        bytes_read: source.bytes_read(),
        seconds: start.elapsed().as_secs_f64(),
        notes: source.notes(),
    })
}
