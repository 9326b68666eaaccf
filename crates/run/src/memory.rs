//! A run's peak memory, estimated before anything is allocated, and the memory this machine has
//! for it: `mesomix check` prints the estimate and `mesomix run` refuses a run that does not fit.
//!
//! The estimate is the engine's arrays ([`mesomix_engine::memory`]) plus the largest short-lived
//! buffer of the run: a checkpoint being written (streamed from the store: a few MiB) or a
//! trajectory frame being formatted, whichever is larger, plus a fixed overhead (the program,
//! thread stacks). docs/performance.md ("Memory") compares it with measured peaks.

use mesomix_config::RunConfig;
use mesomix_engine::memory::{Footprint, footprint};

/// A checkpoint being written: its write buffer (1 MiB), one field of 64 Ki particles packed
/// (≤ 1.5 MiB) and their indices (0.5 MiB). The body streams from the particle store to the file
/// (`checkpoint::write_atomic_ref`), so this does not grow with the particle count. (A decomposed
/// run gathers the state on rank 0 first; the estimate is that of one process.)
const CHECKPOINT: u64 = 3 << 20;
/// Bytes per particle of an XYZ or VTK frame being formatted (text, full precision).
const FRAME: f64 = 600.0;
/// The program, its thread stacks and small tables.
const OVERHEAD: u64 = 10 << 20;

/// The estimated peak memory of a run, by part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    /// The engine's arrays.
    pub engine: Footprint,
    /// The largest short-lived buffer: a checkpoint being written or a trajectory frame.
    pub transient: u64,
    /// The program and small tables.
    pub overhead: u64,
}

impl MemoryEstimate {
    /// The estimated peak in bytes.
    pub fn total(&self) -> u64 {
        self.engine.bytes() + self.transient + self.overhead
    }

    /// One line with the total and its parts, e.g. `1.9 GiB (1000000 particles × 105 B +
    /// 28952 pairs × 67 B + 191 MiB checkpoint/frame buffer + 10.0 MiB program)`.
    pub fn describe(&self) -> String {
        let e = &self.engine;
        format!(
            "{} ({} particles × {:.0} B + {} pairs × {:.0} B + {} checkpoint/frame buffer + {} program)",
            human_bytes(self.total()),
            e.particles,
            e.bytes_per_particle,
            e.pairs,
            e.bytes_per_pair,
            human_bytes(self.transient),
            human_bytes(self.overhead)
        )
    }
}

/// The estimate for `cfg` (arithmetic only: it answers at once for any particle count).
pub fn estimate(cfg: &RunConfig) -> MemoryEstimate {
    let engine = footprint(&cfg.sim);
    let n = engine.particles as f64;
    let frame = if cfg.output.xyz_every > 0 || cfg.output.vtk_every > 0 {
        (n * FRAME).ceil() as u64
    } else {
        0
    };
    MemoryEstimate {
        engine,
        transient: CHECKPOINT.max(frame),
        overhead: OVERHEAD,
    }
}

/// The memory available to a new process here, in bytes, and where the number comes from: the
/// smaller of the kernel's `MemAvailable` and the room left under this process's cgroup (v2
/// `memory.max` − `memory.current`, or v1 `memory.limit_in_bytes` − `memory.usage_in_bytes`).
/// `None` where neither can be read (not Linux).
pub fn available_memory() -> Option<(u64, &'static str)> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map(|kib| kib * 1024)
    });
    let read = |p: &str| -> Option<u64> { std::fs::read_to_string(p).ok()?.trim().parse().ok() };
    let cgroup = match (
        read("/sys/fs/cgroup/memory.max"),
        read("/sys/fs/cgroup/memory.current"),
    ) {
        (Some(max), Some(cur)) => Some(max.saturating_sub(cur)),
        _ => match (
            read("/sys/fs/cgroup/memory/memory.limit_in_bytes"),
            read("/sys/fs/cgroup/memory/memory.usage_in_bytes"),
        ) {
            // v1 reports "no limit" as a huge number, which the minimum below ignores.
            (Some(max), Some(cur)) => Some(max.saturating_sub(cur)),
            _ => None,
        },
    };
    match (meminfo, cgroup) {
        (Some(a), Some(c)) if c < a => Some((c, "the room left under this cgroup's memory limit")),
        (Some(a), _) => Some((a, "MemAvailable in /proc/meminfo")),
        (None, Some(c)) => Some((c, "the room left under this cgroup's memory limit")),
        (None, None) => None,
    }
}

/// `bytes` for a person: `512 B`, `3.4 KiB`, `1.9 GiB`.
pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_read_as_people_write_them() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(3 << 20), "3.0 MiB");
        assert_eq!(human_bytes((19 << 30) / 10), "1.9 GiB");
    }

    #[test]
    fn the_machine_reports_some_memory() {
        if cfg!(target_os = "linux") {
            let (bytes, source) = available_memory().expect("Linux has /proc/meminfo");
            assert!(bytes > 1 << 20, "{bytes} from {source}");
        }
    }
}
