//! The method's steps, in pipeline order: the dual graph ([`topology`]), the per-arc dihedral
//! range over frames ([`accumulate`], its hot loop in [`kernel`]), the minimum spanning tree and
//! the t1 cut ([`tree`]), the t2 merge ([`segmentation`]) and the labels ([`labels`]); [`rigid`]
//! fits a rigid motion to any set of faces or points from sums that add; [`motion`] fits every
//! segment in a frame and [`skeleton`] makes the segments a joint tree. Seams are
//! welded for topology first ([`weld`]).

pub mod accumulate;
pub mod kernel;
pub mod labels;
pub mod motion;
pub mod rigid;
pub mod segmentation;
pub mod skeleton;
pub mod topology;
pub mod tree;
pub mod unionfind;
pub mod weld;
