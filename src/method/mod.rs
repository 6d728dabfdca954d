//! The method's steps, in pipeline order: the dual graph ([`topology`]), the per-arc dihedral
//! range over frames ([`accumulate`], its hot loop in [`kernel`]), the minimum spanning tree and
//! the t1 cut ([`tree`]), the t2 merge ([`segmentation`]) and the labels ([`labels`]). Seams are
//! welded for topology first ([`weld`]).

pub mod accumulate;
pub mod kernel;
pub mod labels;
pub mod segmentation;
pub mod topology;
pub mod tree;
pub mod unionfind;
pub mod weld;
