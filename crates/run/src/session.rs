//! The session: one call that runs a validated configuration into an output directory, the way
//! `mesomix run` does — the same call for the CLI and, later, the Python module.
//!
//! A session is four steps, each usable on its own:
//! 1. [`preflight`]: everything that can refuse the run before anything is allocated or written
//!    (the memory estimate against the machine, the pair-list index width, an output directory
//!    that holds an earlier run, a checkpoint that does not fit the configuration);
//! 2. [`prepare_dir`]: the output directory and `config.resolved.toml`;
//! 3. [`run_in_dir`]: the run on a thread pool of the requested size — trajectory writers with
//!    their triggers, checkpoints every `output.checkpoint_every` steps and at the end, the last
//!    frame of a run that became unstable, the outputs (summary, histograms, thermo log,
//!    profiles, plots); every failure after the first write names the last good checkpoint and
//!    the command that continues from it;
//! 4. [`report_lines`]: the closing lines a user reads (throughput, φ statistics against Eq. (31),
//!    temperature, conservation, files written).
//!
//! Nothing here prints: progress goes to the caller's callback, messages come back as values.

use crate::checkpoint::{self, Checkpoint};
use crate::files::{OutputError, create_dir, write_text};
use crate::memory::{self, human_bytes};
use crate::output::{write_run_outputs, write_xyz_frame};
use crate::profile::Profile;
use crate::runner::{self, CheckpointPlan, Progress, RunError, RunOptions, RunOutcome};
use crate::summary::Summary;
use crate::trajectory::TrajectoryWriter;
use mesomix_config::RunConfig;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Why a session did not run to its end. Each message is complete: what happened, what was kept,
/// what to do.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The estimated peak memory exceeds what the machine has available.
    #[error(
        "this run needs about {estimate} of memory, more than the {available} available here \
         ({origin}), so it is refused before it allocates anything.\n  estimate: {parts}\n  to \
         make it fit: fewer particles (lattice.N.cells), a smaller cutoff \
         (lattice.N.smoothing_length, smoothing.h0, neighbour.skin), or no trajectory frames \
         (output.xyz_every, output.vtk_every); to run it anyway, pass --force"
    )]
    TooBig {
        /// The estimate, human-readable.
        estimate: String,
        /// The memory available, human-readable.
        available: String,
        /// Where the available figure comes from.
        origin: String,
        /// The estimate's parts.
        parts: String,
    },
    /// The pair list would have more pairs than it can index.
    #[error(
        "this run would have about {pairs} neighbour pairs, more than the {max} the pair list \
         can index; use fewer particles (lattice.N.cells) or a smaller cutoff \
         (lattice.N.smoothing_length, smoothing.h0, neighbour.skin)"
    )]
    TooManyPairs {
        /// Estimated pairs.
        pairs: u64,
        /// The most the list can index.
        max: u64,
    },
    /// The output directory holds an earlier run's outputs.
    #[error(
        "{} already holds the outputs of a run ({}); choose another directory with --out, or \
         pass --overwrite to replace them", dir.display(), found.join(", ")
    )]
    OutputExists {
        /// The directory.
        dir: PathBuf,
        /// The output files found there.
        found: Vec<&'static str>,
    },
    /// The output directory names something that is not a directory.
    #[error(
        "the output directory {} is a file, not a directory: choose another (--out; nothing \
         was written)", dir.display()
    )]
    OutputNotADirectory {
        /// The path given.
        dir: PathBuf,
    },
    /// The checkpoint given to restart from does not fit the configuration.
    #[error("cannot restart from {}: {reason}", path.display())]
    Restart {
        /// The checkpoint.
        path: PathBuf,
        /// Why not.
        reason: String,
    },
    /// The thread pool could not be started.
    #[error("cannot start the thread pool: {0}")]
    ThreadPool(String),
    /// A step became unstable or left the bounds: the state then is in `last_frame`.
    #[error("the run stopped: {error}\nthe state at that point is in {}\n{checkpoint}", last_frame.display())]
    Stopped {
        /// What went wrong (step, particle, quantity).
        error: String,
        /// The last frame written.
        last_frame: PathBuf,
        /// The last good checkpoint and how to continue ([`last_good_checkpoint`]).
        checkpoint: String,
    },
    /// Stopped on request (Ctrl-C / SIGTERM), with a checkpoint if one was planned.
    #[error("{0}")]
    Interrupted(RunError),
    /// Anything else after writing began (a full disk, a removed directory, a bad restart).
    #[error("{error}\n{checkpoint}")]
    Failed {
        /// The error and its causes.
        error: String,
        /// The last good checkpoint and how to continue ([`last_good_checkpoint`]).
        checkpoint: String,
    },
}

/// Files whose presence marks a directory as holding a run's outputs.
pub const RUN_OUTPUTS: [&str; 5] = [
    "summary.json",
    "config.resolved.toml",
    checkpoint::FILE_NAME,
    "trajectory.xyz",
    "trajectory.h5md",
];

/// What [`preflight`] checks against.
#[derive(Debug, Clone, Copy)]
pub struct Preflight<'a> {
    /// The output directory.
    pub out: &'a Path,
    /// Replace an earlier run's outputs there.
    pub overwrite: bool,
    /// Run even if the memory estimate exceeds the available memory.
    pub force: bool,
}

/// Everything that can refuse the run, before anything is allocated or written. Returns the
/// warnings to show (a memory estimate over the available memory with `force`).
pub fn preflight(
    cfg: &RunConfig,
    restart: Option<(&Path, &Checkpoint)>,
    p: Preflight<'_>,
) -> Result<Vec<String>, SessionError> {
    let mut warnings = Vec::new();
    let estimate = memory::estimate(cfg);
    if let Some((avail, source)) = memory::available_memory()
        && estimate.total() > avail
    {
        if !p.force {
            return Err(SessionError::TooBig {
                estimate: human_bytes(estimate.total()),
                available: human_bytes(avail),
                origin: source.to_owned(),
                parts: estimate.describe(),
            });
        }
        warnings.push(format!(
            "the estimated peak memory {} exceeds the {} available ({source}); running anyway (--force)",
            human_bytes(estimate.total()),
            human_bytes(avail)
        ));
    }
    for l in mesomix_engine::time_step::exceeded(&cfg.sim) {
        warnings.push(format!(
            "run.dt = {} exceeds the {} time-step limit {} ({}, a rule of thumb with a margin of \
             about two): the run may go unstable; reduce run.dt to at most that",
            cfg.sim.run.dt,
            l.rule,
            fmt_dt(l.dt),
            l.formula
        ));
    }
    let max = mesomix_engine::neighbour::MAX_PAIRS as u64;
    if estimate.engine.pairs > max {
        return Err(SessionError::TooManyPairs {
            pairs: estimate.engine.pairs,
            max,
        });
    }
    if let Some((path, c)) = restart {
        runner::check_restart(cfg, c).map_err(|e| SessionError::Restart {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
    }
    if p.out.exists() && !p.out.is_dir() {
        return Err(SessionError::OutputNotADirectory {
            dir: p.out.to_owned(),
        });
    }
    if !p.overwrite {
        let found: Vec<&'static str> = RUN_OUTPUTS
            .iter()
            .copied()
            .filter(|f| p.out.join(f).is_file())
            .collect();
        if !found.is_empty() {
            return Err(SessionError::OutputExists {
                dir: p.out.to_owned(),
                found,
            });
        }
    }
    Ok(warnings)
}

/// A time step to three significant digits, rounded down (the advice is "at most").
fn fmt_dt(dt: f64) -> String {
    if !(dt.is_finite() && dt > 0.0) {
        return format!("{dt}");
    }
    let decimals = (2 - dt.log10().floor() as i32).max(0);
    let scale = 10f64.powi(decimals);
    let s = format!(
        "{:.*}",
        decimals as usize,
        // Down, but not below a value that is exact up to rounding (0.25 × 6 / 5 is 0.3).
        (dt * scale * (1.0 + 1e-12)).floor() / scale
    );
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// Create the output directory and write `config.resolved.toml` (the configuration after
/// overrides, every default written out: loading it repeats the run).
pub fn prepare_dir(out: &Path, cfg: &RunConfig) -> Result<(), OutputError> {
    create_dir(out)?;
    write_text(out, "config.resolved.toml", &cfg.resolved)?;
    Ok(())
}

/// What [`run_in_dir`] runs.
#[derive(Debug)]
pub struct Request<'a> {
    /// The validated configuration.
    pub cfg: &'a RunConfig,
    /// The configuration file as the user named it (for the restart command in messages).
    pub file: &'a Path,
    /// The output directory ([`prepare_dir`] done).
    pub out: &'a Path,
    /// Worker threads (the results are bit-identical for any number).
    pub threads: usize,
    /// Progress reports over the run (about; at least one per phase).
    pub reports: u64,
    /// Continue from this checkpoint ([`preflight`] checked it).
    pub restart: Option<Checkpoint>,
    /// Checked between steps: when set, the run writes a checkpoint and stops.
    pub stop: Option<&'a AtomicBool>,
    /// One rank of a decomposed run (`RunOptions::comm`): every rank calls [`run_in_dir`] with
    /// the same request; rank 0 alone writes files.
    pub comm: Option<std::sync::Arc<dyn mesomix_engine::comm::Comm>>,
}

/// A run that reached its end, with what it wrote.
#[derive(Debug)]
pub struct Finished {
    /// The run's results.
    pub outcome: RunOutcome,
    /// The files written (summary, histograms, thermo log, profiles, plots, trajectories).
    pub files: Vec<PathBuf>,
    /// Frames written: (XYZ, VTK, H5MD).
    pub frames: (u64, usize, usize),
    /// The checkpoint written at the end.
    pub checkpoint: PathBuf,
}

/// Run `req.cfg` into `req.out` (see the module docs); `progress` sees every report.
pub fn run_in_dir(
    req: Request<'_>,
    progress: &mut (dyn FnMut(&Progress) + Send),
) -> Result<Finished, SessionError> {
    let (cfg, out) = (req.cfg, req.out);
    let failed = |error: String| SessionError::Failed {
        error,
        checkpoint: last_good_checkpoint(req.file, out),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(req.threads)
        .build()
        .map_err(|e| SessionError::ThreadPool(e.to_string()))?;
    let root = req.comm.as_ref().is_none_or(|c| c.rank() == 0);
    // Rank 0 writes the frames (the other ranks' writer is off: its triggers alone are read).
    let mut trajectory = if root {
        TrajectoryWriter::new(out, &cfg.output, &cfg.sim.sim_box).map_err(|e| failed(chain(&e)))?
    } else {
        TrajectoryWriter::triggers_only(&cfg.output)
    };
    let checkpoint = out.join(checkpoint::FILE_NAME);
    let opts = RunOptions {
        reports: req.reports,
        // Every rank: a decomposed run gathers the state on rank 0, which alone writes it.
        checkpoint: Some(CheckpointPlan {
            path: checkpoint.clone(),
            every: cfg.output.checkpoint_every,
        }),
        restart: req.restart,
        stop: req.stop,
        frames: Some(Box::new(&mut trajectory)),
        comm: req.comm,
    };
    let result =
        pool.install(|| runner::run_session(cfg, |_| {}, opts, progress, &mut |_, _, _| Ok(())));
    let frames = {
        let (xyz, vtk) = trajectory.frames();
        (xyz, vtk, trajectory.h5md_frames())
    };
    let trajectory_files = trajectory.finish();
    let outcome = match result {
        Ok(o) => o,
        Err(RunError::Step { error, frame }) => {
            let last_frame = if root {
                write_xyz_frame(
                    out,
                    "last_frame.xyz",
                    &frame,
                    &cfg.sim.sim_box,
                    &error.to_string(),
                )
                .map_err(|e| failed(chain(&e)))?
            } else {
                out.join("last_frame.xyz")
            };
            return Err(SessionError::Stopped {
                error: error.to_string(),
                last_frame,
                checkpoint: last_good_checkpoint(req.file, out),
            });
        }
        Err(e @ RunError::Interrupted { .. }) => return Err(SessionError::Interrupted(e)),
        Err(e) => return Err(failed(chain(&e))),
    };
    let trajectory_files = trajectory_files.map_err(|e| failed(chain(&e)))?;
    // (Rank 0 alone writes; the other ranks of a decomposed run hold no statistics.)
    let mut files = if root {
        write_run_outputs(out, &outcome, req.threads).map_err(|e| failed(chain(&e)))?
    } else {
        Vec::new()
    };
    files.extend(trajectory_files);
    Ok(Finished {
        outcome,
        files,
        frames,
        checkpoint,
    })
}

/// The error and its causes joined by `: `, leaving out a cause whose text its parent already
/// ends with (e.g. `cannot write PATH: Is a directory` over the I/O error itself).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut msg = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let text = c.to_string();
        if !msg.ends_with(&text) {
            if !msg.is_empty() {
                msg.push_str(": ");
            }
            msg.push_str(&text);
        }
        cause = c.source();
    }
    msg
}

/// One line on a valid checkpoint: where it is, its step and what it holds.
pub fn checkpoint_description(path: &Path, c: &Checkpoint) -> String {
    format!(
        "{}: a valid mesomix checkpoint (format {}, written by mesomix {}) at step {}, {} particles",
        path.display(),
        checkpoint::FORMAT_VERSION,
        c.program_version,
        c.step,
        c.sim.particles.len()
    )
}

/// What a user needs after a run failed: the last good checkpoint in `out` (read back and checked
/// now, so that the name is never that of a torn or corrupted file) and how to continue from it.
pub fn last_good_checkpoint(file: &Path, out: &Path) -> String {
    let path = out.join(checkpoint::FILE_NAME);
    if !path.exists() {
        return format!(
            "no checkpoint at {} (none was written yet, or it was removed): the run must start again",
            path.display()
        );
    }
    match checkpoint::read(&path) {
        Ok(c) => format!(
            "the last good checkpoint is {} (step {}); after the fix, continue with \
             `mesomix run {} --restart {} --out NEW_DIR`",
            path.display(),
            c.step,
            file.display(),
            path.display()
        ),
        Err(e) => format!("the checkpoint cannot be used: {e}"),
    }
}

/// The closing lines of a run: throughput; per mass ⟨φ⟩ and the variance against Eq. (31) and
/// the exact law; for moving particles the temperature, density and pressure; conservation;
/// walls and events; the files written (`extra_files` besides [`Finished::files`] and the
/// checkpoint, e.g. the CLI's run log).
pub fn report_lines(
    cfg: &RunConfig,
    out: &Path,
    done: &Finished,
    threads: usize,
    extra_files: &[PathBuf],
) -> Vec<String> {
    let mut said: Vec<String> = Vec::new();
    let s = Summary::new(&done.outcome, threads);
    said.push(format!(
        "{} particles, {} steps in {:.1} s ({:.3e} particle-steps/s, {} threads)",
        s.particles,
        s.equilibration_steps + s.steps,
        s.wall_seconds,
        s.particle_steps_per_second,
        threads
    ));
    // (With the solute off φ is frozen: no statistics to show.)
    for g in s.groups.iter().filter(|_| s.scheme != "off") {
        said.push(format!(
            "  m = {}: <φ> = {:.5}, var = {:.4e} ± {:.1e}; vs Eq. (31) {:+.2}% ± {:.2}% (exact law {:+.2}%)",
            g.mass,
            g.phi_mean,
            g.phi_variance,
            g.phi_variance_stderr,
            100.0 * g.variance_deviation,
            100.0 * g.variance_deviation_stderr,
            100.0 * g.variance_deviation_exact
        ));
    }
    if s.motion == "moving" {
        let pm = |e: Option<f64>| e.map(|e| format!(" ± {e:.1e}")).unwrap_or_default();
        said.push(format!(
            "  T_kin = {:.4}{} (x {:.4}, y {:.4}, z {:.4}); <ρ> = {:.5}{}, δρ/ρ = {:.4}; <p> = {:.4}{}",
            s.kinetic_temperature,
            pm(s.kinetic_temperature_stderr),
            s.kinetic_temperature_xyz[0],
            s.kinetic_temperature_xyz[1],
            s.kinetic_temperature_xyz[2],
            s.density_mean,
            pm(s.density_mean_stderr),
            s.density_rel_std,
            s.pressure_mean,
            pm(s.pressure_mean_stderr)
        ));
        match &s.equilibration_check {
            Some(c) if c.stationary => said.push(format!(
                "  production stationary: first and second halves agree within {}σ ({})",
                c.sigmas,
                c.quantities
                    .iter()
                    .map(|q| format!("{} {:+.1}σ", q.quantity, q.z))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            Some(_) => {}
            None => said.push(
                "  production too short to check that it was stationary (fewer than 32 sample \
                 blocks)"
                    .to_owned(),
            ),
        }
    }
    for n in &s.notes {
        said.push(format!("note: {n}"));
    }
    for w in &s.warnings {
        said.push(format!("warning: {w}"));
    }
    said.push(format!(
        "φ excursions refined: {}; solute change {:.1e}; hash {}",
        s.phi_out_of_bounds, s.solute_relative_change, s.trajectory_hash
    ));
    if cfg.sim.lattices.iter().any(|l| l.wall.is_some()) {
        said.push(format!(
            "  walls: {} crossings; solute through walls {:.6e}; solute balance error {:.1e}",
            s.wall_crossings, s.solute_through_walls, s.solute_balance_error
        ));
    }
    if !s.events_fired.is_empty() {
        said.push(format!("  {} events fired", s.events_fired.len()));
    }
    // + config.resolved.toml and the checkpoint
    said.push(format!(
        "wrote {} files to {}",
        done.files.len() + extra_files.len() + 2,
        out.display()
    ));
    let mut named: Vec<String> = extra_files
        .iter()
        .map(|f| format!("run log {}", f.display()))
        .collect();
    named.push(format!("checkpoint {}", done.checkpoint.display()));
    said.push(format!("  {}", named.join(", ")));
    for line in profile_listing(out, &done.outcome.profiles, &done.files) {
        said.push(format!("  {line}"));
    }
    if let Some(line) = trajectory_listing(cfg, done.frames) {
        said.push(format!("  {line}"));
    }
    said
}

/// One line per profile naming its files relative to `out`: the window CSVs (first and last when
/// there are more than three) and the plots.
fn profile_listing(out: &Path, profiles: &[Profile], files: &[PathBuf]) -> Vec<String> {
    let rel = |p: &Path| p.strip_prefix(out).unwrap_or(p).display().to_string();
    profiles
        .iter()
        .map(|p| {
            let csvs: Vec<String> = p
                .windows
                .iter()
                .map(|w| rel(&out.join("profiles").join(p.csv_name(w))))
                .collect();
            let csv_text = match csvs.len() {
                0 => "no windows (no production samples)".to_owned(),
                1..=3 => csvs.join(", "),
                n => format!("{} … {} ({n} windows)", csvs[0], csvs[n - 1]),
            };
            let plots: Vec<String> = ["svg", "png"]
                .iter()
                .map(|ext| out.join("profiles").join(format!("{}.{ext}", p.name)))
                .filter(|f| files.contains(f))
                .map(|f| rel(&f))
                .collect();
            let mut line = format!("profile {}: {csv_text}", p.name);
            if !plots.is_empty() {
                line.push_str(", ");
                line.push_str(&plots.join(", "));
            }
            line
        })
        .collect()
}

/// One line naming the trajectory files and their frame counts (`None` when all are off).
fn trajectory_listing(cfg: &RunConfig, (xyz, vtk, h5md): (u64, usize, usize)) -> Option<String> {
    let mut parts = Vec::new();
    if cfg.output.xyz_every > 0 {
        parts.push(format!("trajectory.xyz ({xyz} frames)"));
    }
    if cfg.output.vtk_every > 0 {
        parts.push(format!(
            "trajectory.pvd + vtk/frame_<step>.vtp ({vtk} frames)"
        ));
    }
    if cfg.output.h5md_every > 0 {
        parts.push(format!("trajectory.h5md ({h5md} frames)"));
    }
    (!parts.is_empty()).then(|| format!("trajectory: {}", parts.join(", ")))
}
