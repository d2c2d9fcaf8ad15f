//! The packaged assets (URDF, configuration, scenes, scenarios, tasks) as bytes in the
//! binary. Only the programs link this crate (`edan`, the Python module); they hand it to
//! `edan_model::assets::embed` at start, so the libraries find the packaged files by name
//! with no checkout present, and editing an asset rebuilds only the programs.

include!(concat!(env!("OUT_DIR"), "/files.rs"));

/// The embedded tree in the form `edan_model::assets::embed` takes.
pub const fn tree() -> (&'static [(&'static str, &'static [u8])], &'static str) {
    (FILES, DIGEST)
}
