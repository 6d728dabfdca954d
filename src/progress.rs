//! Progress on stderr: a redrawn bar on a terminal, plain periodic lines otherwise (farm logs).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    Quiet,
    Bar,
    Lines,
}

impl ProgressMode {
    /// Bar on a terminal, lines otherwise, nothing when quiet.
    pub fn detect(quiet: bool) -> ProgressMode {
        if quiet {
            ProgressMode::Quiet
        } else if std::io::stderr().is_terminal() {
            ProgressMode::Bar
        } else {
            ProgressMode::Lines
        }
    }
}

pub struct Progress {
    mode: ProgressMode,
    label: String,
    total: usize,
    start: Instant,
    last: Instant,
    interval: Duration,
    drawn: bool,
    /// What is counted ("frames"); MB/s is shown for frames only.
    unit: &'static str,
}

impl Progress {
    pub fn new(mode: ProgressMode, label: &str, total: usize) -> Progress {
        Progress::of(mode, label, total, "frames")
    }

    /// Progress over `total` of `unit` (e.g. "levels").
    pub fn of(mode: ProgressMode, label: &str, total: usize, unit: &'static str) -> Progress {
        let interval = match mode {
            ProgressMode::Bar => Duration::from_millis(100),
            _ => Duration::from_secs(5),
        };
        let now = Instant::now();
        Progress {
            mode,
            label: label.to_string(),
            total,
            start: now,
            last: now,
            interval,
            drawn: false,
            unit,
        }
    }

    /// Reports `done` of `total` frames and `bytes` read so far; rate-limited.
    pub fn update(&mut self, done: usize, bytes: u64) {
        if self.mode == ProgressMode::Quiet {
            return;
        }
        let now = Instant::now();
        if now.duration_since(self.last) < self.interval && done < self.total {
            return;
        }
        self.last = now;
        let secs = now.duration_since(self.start).as_secs_f64().max(1e-9);
        let fps = done as f64 / secs;
        let mbps = bytes as f64 / secs / 1e6;
        let eta = if fps > 0.0 {
            (self.total - done.min(self.total)) as f64 / fps
        } else {
            0.0
        };
        let unit = self.unit;
        let rates = if unit == "frames" {
            vec![format!("{fps:.0} frames/s"), format!("{mbps:.1} MB/s")]
        } else {
            vec![format!("{fps:.1} {unit}/s")]
        };
        let mut err = std::io::stderr().lock();
        match self.mode {
            ProgressMode::Bar => {
                let width = 30;
                let filled = (width * done)
                    .checked_div(self.total)
                    .unwrap_or(width)
                    .min(width);
                let bar: String = "=".repeat(filled) + &" ".repeat(width - filled);
                let _ = write!(
                    err,
                    "\r{} [{bar}] {done}/{} {unit}  {}  ETA {eta:.1}s ",
                    self.label,
                    self.total,
                    rates.join("  ")
                );
                self.drawn = true;
            }
            ProgressMode::Lines => {
                let _ = writeln!(
                    err,
                    "rigidseg: {}: {done}/{} {unit}, {}, ETA {eta:.1}s",
                    self.label,
                    self.total,
                    rates.join(", ")
                );
            }
            ProgressMode::Quiet => {}
        }
    }

    /// Ends the bar's line.
    pub fn finish(&mut self) {
        if self.drawn {
            let _ = writeln!(std::io::stderr());
            self.drawn = false;
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
