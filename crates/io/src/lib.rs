//! # mesomix-io
//!
//! The edge of mesomix: configuration files (TOML → validated [`mesomix_engine::spec::SimSpec`]),
//! the run driver with progress reporting, output files and plots, and the validation harness.
//! The engine never reads or writes files; everything that does lives here.

pub mod checkpoint;
pub mod config;
#[cfg(feature = "h5md")]
pub mod h5md;
pub mod memory;
pub mod output;
pub mod plot;
pub mod profile;
pub mod runner;
pub mod summary;
pub mod trajectory;
pub mod validate;
