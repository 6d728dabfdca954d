use crate::error::{Error, Result};
use crate::hierarchy::turns::split_turns;
use crate::hierarchy::{count_range, levels, Level};
use crate::io::state::State;
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A directory `rigidseg segment` wrote (it holds state.rsg).
    pub outdir: PathBuf,
    /// Show counts up to this many segments (default: twice d2, at least d2 + 20; the face count
    /// shows every level).
    #[arg(long)]
    pub up_to: Option<usize>,
    /// Print the table as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let state = State::load_dir(&args.outdir)?;
    let seg = &state.segmentation;
    let (lo, hi) = count_range(seg);
    let up_to = args.up_to.unwrap_or((2 * seg.d2).max(seg.d2 + 20)).min(hi);
    if up_to < lo {
        return Err(Error::msg(format!(
            "--up-to {up_to}: the hierarchy offers {lo} to {hi} segments"
        )));
    }
    let all = levels(seg);
    let shown = &all[..=up_to - lo];
    // A rigid run's joins: how far apart the segments they merge turn. The row of D segments
    // is the join that undoes the split reaching D + 1.
    let turns = split_turns(&state, lo + 1..=up_to + 1);
    let turn_of = |l: &Level| {
        let turns = turns.as_ref()?;
        turns.get(l.segments - lo).copied().flatten()
    };
    let mark = |l: &Level| match l.segments {
        d if d == seg.d2 && d == seg.d1 => "d1 = d2 (t1 cut, base)",
        d if d == seg.d2 => "d2 (base)",
        d if d == seg.d1 => "d1 (t1 cut)",
        _ => "",
    };
    if args.json {
        let rows: Vec<_> = shown
            .iter()
            .map(|l| {
                json!({
                    "segments": l.segments,
                    "join_weight": l.join.map(|j| j.0),
                    "join_phase": l.join.map(|j| j.1.name()),
                    "smallest": l.smallest,
                    "largest": l.largest,
                    "turn_degrees": turn_of(l).map(|t| t.degrees),
                    "split_faces": turn_of(l).map(|t| t.faces),
                    "mark": mark(l),
                })
            })
            .collect();
        let doc = json!({
            "faces": seg.face_count, "min_segments": lo, "max_segments": hi,
            "t1": seg.t1, "t2": seg.t2, "d1": seg.d1, "d2": seg.d2, "levels": rows,
        });
        outln!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(|e| Error::msg(e.to_string()))?
        );
        return Ok(());
    }
    let rigid = state.method == crate::method::Method::Rigid;
    if rigid {
        outln!(
            "{} faces (rigid method): the hierarchy offers {lo} to {hi} segments; merges up to ΔE = {:.3e} give the automatic {} segments",
            seg.face_count, seg.t1, seg.d2
        );
    } else {
        outln!(
            "{} faces: the hierarchy offers {lo} to {hi} segments; t1 = {:.4} rad cuts to d1 = {}, t2 = {:.1} faces merges to d2 = {}",
            seg.face_count, seg.t1, seg.d1, seg.t2, seg.d2
        );
    }
    let turned = turns.is_some();
    outln!(
        "{:>9}  {:>12}  {:>6}  {:>9}  {:>9}  {}mark",
        "segments",
        if rigid { "join (ΔE)" } else { "join (rad)" },
        "phase",
        "smallest",
        "largest",
        if turned {
            "   turn  smaller side  "
        } else {
            ""
        }
    );
    for l in shown {
        let (w, phase) = l.join.map_or(("-".to_string(), "-"), |(w, p)| {
            (
                if rigid {
                    format!("{w:.3e}")
                } else {
                    format!("{w:.5}")
                },
                p.name(),
            )
        });
        let turn = match (turned, turn_of(l)) {
            (false, _) => String::new(),
            (true, Some(t)) => format!("{:>6.1}°  {:>12}  ", t.degrees, t.faces[0]),
            (true, None) => format!("{:>7}  {:>12}  ", "-", "-"),
        };
        outln!(
            "{:>9}  {w:>12}  {phase:>6}  {:>9}  {:>9}  {turn}{}",
            l.segments,
            l.smallest,
            l.largest,
            mark(l)
        );
    }
    if up_to < hi {
        let d1 = if seg.d1 > up_to {
            format!(", d1 = {} among them", seg.d1)
        } else {
            String::new()
        };
        outln!(
            "({} more levels up to {hi}{d1}; --up-to N shows them)",
            hi - up_to
        );
    }
    Ok(())
}
