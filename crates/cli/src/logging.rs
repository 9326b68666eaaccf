//! Log records: to stderr as `RUST_LOG` selects (nothing by default: the progress bar and the
//! summary lines are the normal output), and, once a run has an output directory, every record at
//! `info` or above (or as `RUST_LOG` selects, if more) to `OUT/log.txt`, which also starts with the
//! command line and the exact configuration used (after `--set`).

use log::{LevelFilter, Log, Metadata, Record};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

/// The process-wide logger.
struct Logger {
    /// `RUST_LOG`'s filter for stderr (`None`: stderr gets nothing).
    stderr: Option<env_filter::Filter>,
    /// Least severe level written to the run log file.
    file_level: LevelFilter,
    /// The run log, once opened.
    file: Mutex<Option<BufWriter<File>>>,
    start: Instant,
}

static LOGGER: OnceLock<Logger> = OnceLock::new();

impl Log for Logger {
    fn enabled(&self, m: &Metadata) -> bool {
        m.level() <= self.file_level || self.stderr.as_ref().is_some_and(|f| f.enabled(m))
    }

    fn log(&self, r: &Record) {
        let t = self.start.elapsed().as_secs_f64();
        let line = format!("[{t:10.3} s] {:<5} {}: {}", r.level(), r.target(), r.args());
        if self.stderr.as_ref().is_some_and(|f| f.matches(r)) {
            eprintln!("{line}");
        }
        if r.level() <= self.file_level
            && let Ok(mut guard) = self.file.lock()
            && let Some(f) = guard.as_mut()
        {
            let _ = writeln!(f, "{line}");
            let _ = f.flush();
        }
    }

    fn flush(&self) {
        if let Ok(mut guard) = self.file.lock()
            && let Some(f) = guard.as_mut()
        {
            let _ = f.flush();
        }
    }
}

/// Install the logger (once, at start-up).
pub fn init() {
    let stderr = std::env::var("RUST_LOG").ok().map(|spec| {
        let mut b = env_filter::Builder::new();
        b.parse(&spec);
        b.build()
    });
    let file_level = stderr
        .as_ref()
        .map_or(LevelFilter::Info, |f| f.filter().max(LevelFilter::Info));
    let logger = LOGGER.get_or_init(|| Logger {
        stderr,
        file_level,
        file: Mutex::new(None),
        start: Instant::now(),
    });
    let max = logger
        .stderr
        .as_ref()
        .map_or(file_level, |f| f.filter().max(file_level));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(max);
    }
}

/// Open `OUT/log.txt` (replacing an earlier one) with the command line and the resolved
/// configuration at its top; later records go there too. Returns its path.
pub fn open_run_log(out: &Path, resolved_config: &str) -> std::io::Result<PathBuf> {
    let path = out.join("log.txt");
    let mut f = BufWriter::new(File::create(&path)?);
    let args: Vec<String> = std::env::args().collect();
    writeln!(f, "# mesomix {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(f, "# started {}", utc_now())?;
    writeln!(f, "# command: {}", args.join(" "))?;
    writeln!(
        f,
        "# working directory: {}",
        std::env::current_dir().map_or_else(|_| "?".into(), |d| d.display().to_string())
    )?;
    writeln!(f, "# configuration used (after --set):")?;
    for line in resolved_config.lines() {
        writeln!(f, "#   {line}")?;
    }
    f.flush()?;
    if let Some(logger) = LOGGER.get()
        && let Ok(mut guard) = logger.file.lock()
    {
        *guard = Some(f);
    }
    Ok(path)
}

/// The current time as `YYYY-MM-DDTHH:MM:SSZ` (UTC), from the system clock.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Proleptic Gregorian date of `z` days since 1970-01-01 (H. Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::civil_from_days;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_801), (2026, 12, 14));
    }
}
