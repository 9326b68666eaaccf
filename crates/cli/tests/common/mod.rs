//! Helpers shared by the binary's integration tests (each test file includes this module).
#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `mesomix` binary built for these tests.
pub fn mesomix() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mesomix"))
}

/// `examples/NAME` in the repository.
pub fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name)
}

/// The `trajectory_hash` of `DIR/summary.json`.
pub fn hash_of(dir: &Path) -> String {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s["trajectory_hash"].as_str().unwrap().to_owned()
}

/// The step a checkpoint holds (it must read back).
pub fn checkpoint_step(path: &Path) -> u64 {
    mesomix_run::checkpoint::read(path)
        .unwrap_or_else(|e| panic!("{e}"))
        .step
}
