//! The method's steps, in pipeline order: the dual graph ([`topology`]), the per-arc dihedral
//! range over frames ([`accumulate`], its hot loop in [`kernel`]), the minimum spanning tree and
//! the t1 cut ([`tree`]), the t2 merge ([`segmentation`]) and the labels ([`labels`]; the rigid
//! method's faces follow its fitted vertices, [`face_labels`]); [`rigid`]
//! fits a rigid motion to any set of faces or points from sums that add; [`motion`] fits every
//! segment in a frame and [`skeleton`] makes the segments a joint tree. Seams are
//! welded for topology first ([`weld`]); steps in f32 work on a copy scaled by a power of two
//! when the mesh is far from unit size ([`float_scale`]).

pub mod accumulate;
pub mod blend_motions;
pub mod blend_weights;
pub mod bridges;
pub mod coarser_levels;
pub mod face_labels;
pub mod finer_levels;
pub mod float_scale;
pub mod frame_sample;
pub mod joint_links;
pub mod kernel;
pub mod labels;
pub mod motion;
pub mod ownership;
pub mod piece_sums;
pub mod pieces;
pub mod reassign;
pub mod refine;
pub mod rigid;
pub mod rigid_lanes;
pub mod rigid_merge;
pub mod rigid_segment;
pub mod robust_labels;
pub mod segmentation;
pub mod skeleton;
pub mod stopping;
pub mod topology;
pub mod tree;
pub mod unionfind;
pub mod weld;

/// Which method segments the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum Method {
    /// Ward agglomeration on rigid-fit residual over a sample of frames ([`rigid_segment`]).
    #[default]
    Rigid = 0,
    /// The paper's dual-graph method: dihedral ranges, t1 cut, t2 merge (bit-for-bit).
    Paper = 1,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Rigid => "rigid",
            Method::Paper => "paper",
        }
    }
}
