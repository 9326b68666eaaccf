//! Validations: the paper's test cases run end to end and compared with theory.
//!
//! Each validation builds its cases as configuration text (so it goes through exactly the same
//! validation and set-up path as a user's file), runs them concurrently on single-threaded pools,
//! and writes a table, a CSV/JSON and a plot.

pub mod current_modes;
pub mod diffusion;
pub mod fig1;
pub mod flow;
pub mod giant_fluctuations;
pub mod multiscale;
pub mod multiscale_diffusion;
pub mod structure_factor;
pub mod verdict;
pub mod walls;

use mesomix_config::{RunConfig, load_str};
use mesomix_engine::sim::Simulation;
use mesomix_run::runner::{self, Run, RunOutcome};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Errors of a validation run.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// A generated case did not validate (a bug in the harness).
    #[error("validation case {case}: invalid configuration:\n{message}")]
    Config {
        /// Case label.
        case: String,
        /// Rendered problems.
        message: String,
    },
    /// A case failed to run.
    #[error("validation case {case}: {source}")]
    Run {
        /// Case label.
        case: String,
        /// What went wrong.
        #[source]
        source: runner::RunError,
    },
    /// Writing results failed.
    #[error(transparent)]
    Output(#[from] mesomix_run::output::OutputError),
    /// A plot could not be drawn.
    #[error("plot {0}")]
    Plot(String),
}

/// An earlier run's report, `out/<file>`, for `--replot`: its JSON and a maker of errors that
/// name the file.
pub fn read_report(
    out: &std::path::Path,
    file: &str,
) -> Result<(serde_json::Value, impl Fn(String) -> ValidateError), ValidateError> {
    let path = out.join(file);
    let bad = move |e: String| {
        ValidateError::Output(mesomix_run::output::OutputError {
            path: path.clone(),
            source: std::io::Error::other(e),
        })
    };
    let text = std::fs::read_to_string(out.join(file)).map_err(|e| bad(e.to_string()))?;
    let json = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    Ok((json, bad))
}

/// Write a validation's results: `<stem>.md` (the table), `<stem>.json` (the rows) and the
/// figure as `<plot>.svg` and `<plot>.png`.
pub fn write_report(
    out: &std::path::Path,
    stem: &str,
    table: &str,
    rows: &impl serde::Serialize,
    plot: &str,
    size: (u32, u32),
    figure: &impl mesomix_run::plot::Figure,
) -> Result<(), ValidateError> {
    mesomix_run::output::create_dir(out)?;
    mesomix_run::output::write_text(out, &format!("{stem}.md"), table)?;
    mesomix_run::output::write_text(
        out,
        &format!("{stem}.json"),
        &serde_json::to_string_pretty(rows).expect("rows serialise"),
    )?;
    for ext in ["svg", "png"] {
        mesomix_run::plot::draw_to(&out.join(format!("{plot}.{ext}")), size, figure)
            .map_err(ValidateError::Plot)?;
    }
    Ok(())
}

/// The run of a validation case: its configuration's [`runner::Run`] (no checkpoints, no stop
/// request), with `init` applied to the initial particles. A validation samples the states
/// through the observers it gives [`advance`].
pub fn start(
    case: &str,
    cfg: &RunConfig,
    init: impl FnOnce(&mut mesomix_engine::particles::Particles),
) -> Result<Run<'static>, ValidateError> {
    Run::new(cfg, init, runner::RunOptions::default()).map_err(|source| ValidateError::Run {
        case: case.to_owned(),
        source,
    })
}

/// Take `steps` steps of `run` ([`Run::advance`], without progress reports), showing
/// `observer` the state after each step as `(simulation, steps done since the start of the
/// run)` (the first call of a run shows it the initial state, step 0, first); a failure becomes
/// a [`ValidateError::Run`] for `case`.
pub fn advance(
    run: &mut Run<'_>,
    case: &str,
    steps: u64,
    observer: &mut dyn FnMut(&Simulation, u64),
) -> Result<(), ValidateError> {
    run.advance(steps, &mut |_| {}, &mut |sim, step, _| {
        observer(sim, step);
        Ok(())
    })
    .map_err(|source| ValidateError::Run {
        case: case.to_owned(),
        source,
    })
}

/// Parse a generated case.
pub fn case_config(label: &str, text: &str) -> Result<RunConfig, ValidateError> {
    load_str(text, &[]).map_err(|e| ValidateError::Config {
        case: label.to_owned(),
        message: e.render(label, text),
    })
}

/// Run `jobs` on `workers` threads, each job on the worker's own single-threaded pool (jobs are
/// independent, so this keeps every core busy without parallel overhead inside a job). Results
/// come back in job order; the first error (in job order) is returned.
pub fn run_jobs<J: Sync, T: Send>(
    jobs: &[J],
    workers: usize,
    f: &(dyn Fn(&J) -> Result<T, ValidateError> + Sync),
) -> Result<Vec<T>, ValidateError> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<T, ValidateError>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers.clamp(1, jobs.len().max(1)) {
            scope.spawn(|| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .expect("a one-thread pool can always be built");
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(k) else {
                        break;
                    };
                    let r = pool.install(|| f(job));
                    results
                        .lock()
                        .expect("no worker panics while holding the lock")[k] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("workers finished")
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}

/// Run configured cases with [`run_jobs`]; `log` receives one line per finished case.
pub fn run_cases(
    cases: &[(String, RunConfig)],
    workers: usize,
    log: &(dyn Fn(&str) + Sync),
) -> Result<Vec<RunOutcome>, ValidateError> {
    let start = std::time::Instant::now();
    run_jobs(cases, workers, &|(label, cfg)| {
        let o = runner::run(cfg, 1, &mut |_| {}).map_err(|source| ValidateError::Run {
            case: label.clone(),
            source,
        })?;
        log(&format!(
            "[{:>6.0} s] {label}: done in {:.0} s",
            start.elapsed().as_secs_f64(),
            o.wall_seconds
        ));
        Ok(o)
    })
}
