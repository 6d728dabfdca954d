//! Files rigidseg writes and reads back: OBJ meshes and poses ([`obj`]), the label and report
//! outputs ([`output`]), the hierarchy state ([`state`]), farm partials ([`partial`]) and the
//! checksum they share ([`checksum`]); the topology fingerprint labels layers check
//! ([`fingerprint`]) and which files a run owns in its OUTDIR ([`owned`]).

pub mod checksum;
pub mod fingerprint;
pub mod obj;
pub mod output;
pub mod owned;
pub mod partial;
pub mod state;
