//! # mesomix-run
//!
//! The run layer of mesomix: it drives a validated configuration ([`mesomix_config::RunConfig`])
//! through the engine — the step loop with equilibration and production, events, sampling,
//! profiles, progress reporting, checkpoints and restarts — and writes what a run produces
//! (summary, histograms, thermo log, trajectories, plots). The engine never reads or writes
//! files; everything that does lives here or in the CLI.

pub mod checkpoint;
pub mod files;
#[cfg(feature = "h5md")]
pub mod h5md;
pub mod memory;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod output;
pub mod plot;
pub mod profile;
pub mod records;
pub mod runner;
pub mod session;
pub mod state;
pub mod summary;
pub mod trajectory;
