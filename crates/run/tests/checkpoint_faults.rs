//! A checkpoint with any single byte changed, or cut at any length, is refused with a named error
//! (never a panic, never a silently different continuation), for a small multiscale run with
//! walls: its checkpoint holds particles, integrator state, statistics, profiles and events.
//!
//! Why every single-byte change is caught: the header's magic, version and length are compared
//! exactly, and the body is covered by FNV-1a 64, whose step h ← (h ⊕ b)·p mod 2⁶⁴ (p odd) is a
//! bijection of h for each byte b and injective in b for each h. A body that differs from the
//! original in one byte therefore reaches a different state at that byte, and the bijective steps
//! over the identical bytes after it keep the states different to the end: the checksum differs.
//! A change in the stored checksum itself leaves the body's sum unchanged, so they differ too.
//! The test checks every position rather than relying on the argument.

use mesomix_config::{load_file, parse_overrides};
use mesomix_run::checkpoint::{self, CheckpointError};
use mesomix_run::runner::{CheckpointPlan, RunOptions, run_session};
use std::path::{Path, PathBuf};

/// The bytes of the final checkpoint of a 20-step run of the Sec. V multiscale box (narrowed to
/// 25 × 25, 378 particles, so that the file is small) with its profile.
fn checkpoint_bytes(dir: &Path) -> Vec<u8> {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/multiscale_sec5.toml");
    let set: Vec<String> = [
        "box.lengths=[25.0,25.0,100.0]",
        "lattice.0.hi=[25.0,25.0,50.0]",
        "lattice.0.cells=[5,5,10]",
        "lattice.1.hi=[25.0,25.0,100.0]",
        "lattice.1.cells=[4,4,8]",
        "run.equilibration_steps=0",
        "run.steps=20",
        "run.sample_every=5",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .collect();
    let cfg = load_file(&path, &parse_overrides(&set).unwrap())
        .unwrap_or_else(|e| panic!("{}", e.render("multiscale_sec5", "")));
    let ckpt = dir.join(checkpoint::FILE_NAME);
    let opts = RunOptions {
        reports: 1,
        checkpoint: Some(CheckpointPlan {
            path: ckpt.clone(),
            every: 0,
        }),
        ..RunOptions::default()
    };
    run_session(&cfg, |_| {}, opts, &mut |_| {}, &mut |_, _, _| Ok(())).unwrap();
    std::fs::read(&ckpt).unwrap()
}

/// `decode` must refuse `bytes` with `Invalid` naming `path`.
fn assert_refused(bytes: &[u8], path: &Path, what: &str) {
    match checkpoint::decode(bytes, path) {
        Ok(_) => panic!("{what}: accepted"),
        Err(CheckpointError::Invalid { path: p, why }) => {
            assert_eq!(p, path, "{what}");
            assert!(!why.is_empty(), "{what}");
        }
        Err(e) => panic!("{what}: unexpected error {e}"),
    }
}

#[test]
fn every_single_byte_change_and_every_truncation_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = checkpoint_bytes(dir.path());
    let path = dir.path().join("checkpoint.mmx");
    assert!(checkpoint::decode(&good, &path).is_ok());
    assert!(good.len() > 1000, "{} bytes", good.len());
    let mut bad = good.clone();
    for p in 0..good.len() {
        bad[p] ^= 0xff;
        assert_refused(&bad, &path, &format!("byte {p} inverted"));
        bad[p] ^= 0xff;
    }
    for len in 0..good.len() {
        assert_refused(&good[..len], &path, &format!("truncated to {len} bytes"));
    }
    // One byte too many is refused as well (a file appended to).
    let mut longer = good.clone();
    longer.push(0);
    assert_refused(&longer, &path, "one byte appended");
}

#[test]
fn the_errors_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let good = checkpoint_bytes(dir.path());
    let path = dir.path().join("checkpoint.mmx");
    let why = |bytes: &[u8]| match checkpoint::decode(bytes, &path) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    };
    let mut b = good.clone();
    b[0] ^= 1;
    assert!(why(&b).contains("does not start with the checkpoint header"));
    let mut b = good.clone();
    b[8] ^= 1;
    assert!(why(&b).contains("format version"));
    assert!(why(&good[..good.len() - 1]).contains("truncated file"));
    let mut b = good.clone();
    let last = b.len() - 1;
    b[last] ^= 1;
    assert!(why(&b).contains("checksum mismatch (corrupted file)"));
    assert!(why(&b).starts_with(&format!(
        "{} is not a valid mesomix checkpoint",
        path.display()
    )));
}
