//! Files rigidseg writes and reads back: OBJ meshes and poses ([`obj`]), the label and report
//! outputs ([`output`]), the hierarchy state ([`state`]), farm partials ([`partial`]) and the
//! checksum they share ([`checksum`]).

pub mod checksum;
pub mod obj;
pub mod output;
pub mod partial;
pub mod state;
