//! The threshold flags `segment` and `reduce` share.

use crate::error::{Error, Result};
use crate::method::segmentation::T1Fit;
use crate::method::Method;
use crate::pipeline::{self, SegmentOptions};

#[derive(Debug, Clone, clap::Args)]
pub struct ThresholdArgs {
    /// `rigid` (default): parts that move rigidly, no parameters; `paper`: the paper's
    /// dihedral-range method (t1, t2), bit-for-bit as before.
    #[arg(long, value_enum, default_value = "rigid")]
    pub method: MethodArg,
    /// Override t1 (radians): tree arcs heavier than this are cut.
    #[arg(long, allow_negative_numbers = true)]
    pub t1: Option<f64>,
    /// Override t2 (faces): segments smaller than this are merged.
    #[arg(long, allow_negative_numbers = true)]
    pub t2: Option<f64>,
    /// Arc weights the exponential fit for t1 sees.
    #[arg(long, value_enum, default_value = "tree")]
    pub t1_fit: T1FitArg,
    /// Weights below this (radians) count as zero: float noise on rigid parts.
    #[arg(long, default_value_t = pipeline::DEFAULT_NOISE_FLOOR)]
    pub noise_floor: f32,
    /// Do not weld coincident vertices for topology (by default copies split along seams, within
    /// the smaller of 1e-6 × the bounding-box diagonal and 1/100 of the median edge, in the rest
    /// pose and every frame, count as one).
    #[arg(long)]
    pub no_weld: bool,
    /// Write the hierarchy's level with this many segments instead of the automatic count (as
    /// `rigidseg relabel --segments N` would; the state keeps the whole hierarchy).
    #[arg(long, value_name = "N")]
    pub segments: Option<usize>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum MethodArg {
    Rigid,
    Paper,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum T1FitArg {
    Tree,
    Dual,
}

impl ThresholdArgs {
    /// Checks the values and returns default options carrying them.
    pub fn options(&self) -> Result<SegmentOptions> {
        for (flag, v) in [("--t1", self.t1), ("--t2", self.t2)] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(Error::msg(format!(
                    "{flag} {v}: must be a finite number ≥ 0"
                )));
            }
        }
        let most = std::f32::consts::TAU;
        if !(self.noise_floor >= 0.0 && self.noise_floor <= most) {
            return Err(Error::msg(format!(
                "--noise-floor {}: must be between 0 and 2π = {most:.4} radians (weights are angles)",
                self.noise_floor
            )));
        }
        let method = match self.method {
            MethodArg::Rigid => Method::Rigid,
            MethodArg::Paper => Method::Paper,
        };
        if method == Method::Rigid && (self.t1.is_some() || self.t2.is_some()) {
            return Err(Error::msg(
                "--t1 and --t2 set the thresholds of --method paper; the rigid method fits its own (add --method paper)",
            ));
        }
        if self.segments == Some(0) {
            return Err(Error::msg("--segments 0: give a count of at least 1"));
        }
        Ok(SegmentOptions {
            method,
            segments: self.segments,
            t1: self.t1,
            t2: self.t2,
            t1_fit: match self.t1_fit {
                T1FitArg::Tree => T1Fit::Tree,
                T1FitArg::Dual => T1Fit::Dual,
            },
            noise_floor: self.noise_floor,
            weld: !self.no_weld,
            ..Default::default()
        })
    }
}
