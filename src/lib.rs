//! rigidseg: split an animated mesh into near-rigid parts.
//!
//! The method: build the dual graph of the mesh (a node per face, an arc per shared edge), weight
//! each arc by the range of its signed dihedral angle over all frames, take the minimum spanning
//! tree, cut arcs heavier than t1 (third quartile of an exponential fit), then merge segments
//! smaller than t2 (1 + 3σ of a Gaussian fit to the sizes mirrored about 1) along the lightest
//! cut arcs. Each step is one function over plain arrays; [`pipeline`] strings them together.
//!
//! Layout: [`method`] holds the method's steps, [`source`] the animation readers, [`io`] the files
//! rigidseg writes and reads back, [`hierarchy`] the segment-count hierarchy, [`eval`] the quality
//! measures, [`farm`] map/reduce and the farm job writers, [`cli`] the command line.

pub mod cli;
pub mod error;
pub mod eval;
pub mod farm;
pub mod hierarchy;
pub mod io;
pub mod mesh;
pub mod method;
pub mod motion;
pub mod oom;
pub mod pipeline;
pub mod progress;
pub mod source;
pub mod stream;
pub mod synth;
pub mod threads;
pub mod usd;
pub mod view;

pub use error::{Error, Result};
pub use mesh::Mesh;
