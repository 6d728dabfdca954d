//! rigidseg: split an animated mesh into near-rigid parts.
//!
//! The method: build the dual graph of the mesh (a node per face, an arc per shared edge), weight
//! each arc by the range of its signed dihedral angle over all frames, take the minimum spanning
//! tree, cut arcs heavier than t1 (third quartile of an exponential fit), then merge segments
//! smaller than t2 (1 + 3σ of a Gaussian fit to the sizes mirrored about 1) along the lightest
//! cut arcs. Each step is one function over plain arrays; [`pipeline`] strings them together.

pub mod accumulate;
pub mod checksum;
pub mod cli;
pub mod error;
pub mod eval;
pub mod farm;
pub mod hierarchy;
pub mod kernel;
pub mod labels;
pub mod mesh;
pub mod metrics;
pub mod obj;
pub mod output;
pub mod partial;
pub mod pipeline;
pub mod progress;
pub mod relabel;
pub mod segmentation;
pub mod source;
pub mod state;
pub mod stream;
pub mod synth;
pub mod topology;
pub mod tree;
pub mod unionfind;
pub mod usd;

pub use error::{Error, Result};
pub use mesh::Mesh;
