//! Checkpoints: the full state of a run, to continue it bit for bit (`mesomix run FILE --restart
//! OUT/checkpoint.mmx`).
//!
//! # File format (version 1)
//!
//! ```text
//! offset  size  content
//! 0       8     magic  b"MESOMIX\x1a"
//! 8       4     format version, u32 little-endian (1)
//! 12      8     body length in bytes, u64 little-endian
//! 20      8     FNV-1a 64 of the body, u64 little-endian
//! 28      …     body: a `Body` in postcard's wire format (serde data model; f64 as their
//!               8 IEEE-754 bytes, little-endian, so values round-trip bit for bit)
//! ```
//!
//! The body holds the program version that wrote it, the resolved configuration text (to refuse a
//! restart whose physics differs), the engine's [`SimState`] and the runner's [`RunState`]. Any
//! change to those types bumps [`FORMAT_VERSION`]; a reader refuses other versions with a message
//! rather than misreading them.
//!
//! Files are written atomically: to `NAME.tmp` in the same directory, flushed to disk, then renamed
//! over `NAME` (and the directory synced), so a run killed at any moment leaves either the previous
//! complete checkpoint or the new one, never a torn file.

use crate::state::RunState;
use mesomix_engine::sim::SimState;
use serde::{Deserialize, Serialize};
use std::hash::Hasher;
use std::io::Write;
use std::path::{Path, PathBuf};

/// First bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"MESOMIX\x1a";
/// Version of the layout described in the module docs (2: the split energy counter of MODEL §8).
pub const FORMAT_VERSION: u32 = 3;
/// Header size in bytes.
const HEADER: usize = 28;
/// The file name runs write into their output directory.
pub const FILE_NAME: &str = "checkpoint.mmx";

/// Everything a checkpoint holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// `mesomix` version that wrote it (informational).
    pub program_version: String,
    /// The resolved configuration of the run that wrote it (`config.resolved.toml`).
    pub resolved_config: String,
    /// Steps done (equilibration included) when it was written.
    pub step: u64,
    /// The engine's state.
    pub sim: SimState,
    /// The runner's accumulators (statistics, profiles, thermo log, events).
    pub run: RunState,
}

/// Why a checkpoint could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File-system error.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Not a checkpoint, truncated, or corrupted.
    #[error("{path} is not a valid mesomix checkpoint: {why}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

/// FNV-1a 64 of `bytes`.
fn checksum(bytes: &[u8]) -> u64 {
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    h.finish()
}

/// The file's bytes: header + body.
pub fn encode(c: &Checkpoint) -> Vec<u8> {
    let body = postcard::to_stdvec(c).expect("checkpoint types serialise");
    let mut out = Vec::with_capacity(HEADER + body.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&checksum(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// Parse a file's bytes (`path` names it in errors).
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
    let invalid = |why: String| CheckpointError::Invalid {
        path: path.to_owned(),
        why,
    };
    if bytes.len() < HEADER || bytes[..8] != MAGIC {
        return Err(invalid(
            "it does not start with the checkpoint header (give the checkpoint.mmx a run wrote)"
                .into(),
        ));
    }
    let word = |a: usize, b: usize| -> [u8; 8] {
        let mut w = [0u8; 8];
        w[..b - a].copy_from_slice(&bytes[a..b]);
        w
    };
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(invalid(format!(
            "format version {version}; this mesomix ({}) reads version {FORMAT_VERSION} — \
             continue the run with the mesomix version that wrote it",
            env!("CARGO_PKG_VERSION")
        )));
    }
    let len = u64::from_le_bytes(word(12, 20));
    let sum = u64::from_le_bytes(word(20, 28));
    let body = &bytes[HEADER..];
    if body.len() as u64 != len {
        return Err(invalid(format!(
            "the body is {} bytes, the header says {len} (truncated file)",
            body.len()
        )));
    }
    if checksum(body) != sum {
        return Err(invalid("checksum mismatch (corrupted file)".into()));
    }
    postcard::from_bytes(body).map_err(|e| invalid(format!("cannot decode the body: {e}")))
}

/// Write `c` to `path` atomically (temporary file in the same directory, fsync, rename, fsync of
/// the directory). On failure the previous file at `path` is left as it was and the temporary file
/// removed.
pub fn write_atomic(path: &Path, c: &Checkpoint) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        action: "write",
        path: path.to_owned(),
        source,
    };
    let mut tmp_name = path.file_name().unwrap_or_default().to_owned();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let bytes = encode(c);
    let written = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(&bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = written {
        // The previous checkpoint at `path` is untouched; leave no partial file behind (on a full
        // disk it would hold the space the next try needs).
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // Make the rename itself durable; not every platform can open a directory, so best effort.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Read and check the checkpoint at `path`.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        action: "read",
        path: path.to_owned(),
        source,
    })?;
    decode(&bytes, path)
}

/// Keys a restart may change: the run length and everything about output.
fn may_differ(key: &str) -> bool {
    key == "run.steps" || key == "output" || key.starts_with("output.") || key == "profile"
}

/// Flatten a TOML value into `prefix.key = value` lines (arrays of tables indexed `name.0.key`).
fn flatten(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}.{i}"), x, out);
            }
        }
        other => out.push((prefix.to_owned(), other.to_string())),
    }
}

/// The keys whose values differ between the checkpoint's resolved configuration and `resolved`
/// (the restarted run's), leaving out those a restart may change (`run.steps`, `[output]`,
/// `[[profile]]`): `(key, checkpoint value, new value)`, with `"(absent)"` for a missing key.
pub fn physics_differences(saved: &str, resolved: &str) -> Vec<(String, String, String)> {
    let parse = |text: &str| {
        let mut out = Vec::new();
        if let Ok(t) = text.parse::<toml::Table>() {
            flatten("", &toml::Value::Table(t), &mut out);
        }
        out.retain(|(k, _)| {
            let top = k.split('.').next().unwrap_or("");
            !(may_differ(k) || may_differ(top))
        });
        out.into_iter()
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (a, b) = (parse(saved), parse(resolved));
    let absent = || "(absent)".to_owned();
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| {
            (
                k.clone(),
                a.get(k).cloned().unwrap_or_else(absent),
                b.get(k).cloned().unwrap_or_else(absent),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn physics_differences_ignore_run_length_and_output() {
        let a = "[run]\nsteps = 10\ndt = 0.1\n[output]\nxyz_every = 5\n[[lattice]]\nphi = 0.4\n";
        let b = "[run]\nsteps = 20\ndt = 0.2\n[output]\nxyz_every = 0\n[[lattice]]\nphi = 0.5\n";
        let d = physics_differences(a, b);
        let keys: Vec<&str> = d.iter().map(|(k, _, _)| k.as_str()).collect();
        assert_eq!(keys, ["lattice.0.phi", "run.dt"]);
        assert_eq!(d[1].1, "0.1");
        assert_eq!(d[1].2, "0.2");
        assert!(physics_differences(a, a).is_empty());
    }
}
