//! `mesomix run`: its arguments, the checks before the run, the output directory and run log,
//! progress on the terminal, and the closing lines — in one process or as one rank of a
//! distributed run (`crate::distributed`, feature `mpi`). Also the helpers the other commands
//! share with it (loading a configuration, default threads and output directory, the error
//! chain).

use crate::logging;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mesomix_config::{self as config, ConfigError, RunConfig};
use mesomix_run::runner::{self, Phase, Progress};
use mesomix_run::session;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

/// The arguments of `mesomix run`.
#[derive(clap::Args)]
pub(crate) struct RunArgs {
    /// Configuration file.
    pub(crate) file: PathBuf,
    /// Output directory (default: results/<file stem>).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Worker threads (default: all cores). Results are bit-identical for any value.
    #[arg(long, value_parser = crate::at_least_one)]
    pub(crate) threads: Option<usize>,
    /// Override a key of the file, e.g. --set run.steps=1000 --set lattice.0.phi=0.3.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) set: Vec<String>,
    /// No progress output.
    #[arg(long, short)]
    pub(crate) quiet: bool,
    /// Continue from a checkpoint (OUT/checkpoint.mmx of an earlier run of the same FILE) up
    /// to run.steps, which counts the whole run. Only run.steps and [output] may differ.
    #[arg(long, value_name = "CHECKPOINT")]
    pub(crate) restart: Option<PathBuf>,
    /// Replace the outputs of an earlier run in the output directory (refused otherwise).
    #[arg(long)]
    pub(crate) overwrite: bool,
    /// Run even if the estimated peak memory (`mesomix check` prints it) exceeds the memory
    /// available on this machine.
    #[arg(long)]
    pub(crate) force: bool,
}

/// Set on the ranks of a distributed run other than 0: rank 0 alone prints (the same
/// configuration and the same decisions give every rank the same outcome).
pub(crate) static SILENT: AtomicBool = AtomicBool::new(false);

/// The error and its causes joined by `: `, leaving out a cause whose text its parent already
/// ends with (e.g. `cannot write PATH: Is a directory` over the I/O error itself).
pub(crate) fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if msg.ends_with(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    msg
}

/// One rank of a distributed run (`mpirun -n R mesomix run …`, feature `mpi`).
pub(crate) struct Ranks {
    /// The exchanges and reductions of this rank.
    pub(crate) comm: std::sync::Arc<dyn mesomix_engine::comm::Comm>,
    /// This rank's exchanges so far (count, bytes, time), as a phrase for the closing report.
    pub(crate) exchanges: Box<dyn Fn() -> String>,
}

/// `mesomix run` of the loaded `cfg`: in one process (`ranks` = `None`) or as one rank of a
/// distributed run, every rank calling it with the same arguments. What only rank 0 checks (the
/// output directory, the memory) it shares with the others, so that every rank stops or none.
pub(crate) fn run_loaded(args: RunArgs, cfg: RunConfig, ranks: Option<Ranks>) -> Result<ExitCode> {
    let RunArgs {
        file,
        out,
        threads,
        quiet,
        restart,
        overwrite,
        force,
        ..
    } = args;
    let root = ranks.as_ref().is_none_or(|r| r.comm.rank() == 0);
    let agree = |bad: bool| ranks.as_ref().map_or(bad, |r| r.comm.any(bad));
    let out = out.unwrap_or_else(|| default_out(&file));
    let threads = threads.unwrap_or_else(|| match &ranks {
        // The ranks on one machine share its cores.
        Some(_) => (default_threads() / mpi_local_size()).max(1),
        None => default_threads(),
    });
    let restart = restart.map(|path| mesomix_run::checkpoint::read(&path).map(|c| (path, c)));
    if agree(matches!(restart, Some(Err(_)))) {
        restart.transpose()?;
        bail!("another rank could not read the checkpoint given to --restart");
    }
    let restart = restart.transpose()?;
    // Everything that can refuse the run does so before anything is allocated or written.
    let flight = session::Preflight {
        out: &out,
        overwrite,
        force,
    };
    let verdict = if root {
        session::preflight(
            &cfg,
            restart.as_ref().map(|(p, c)| (p.as_path(), c)),
            flight,
        )
    } else {
        Ok(Vec::new())
    };
    if agree(verdict.is_err()) {
        verdict?;
        return Ok(ExitCode::FAILURE);
    }
    for w in verdict? {
        eprintln!("warning: {w}");
    }
    run(
        &file,
        &cfg,
        &out,
        threads,
        quiet || !root,
        restart.map(|(_, c)| c),
        ranks,
    )
}

/// The processes of this MPI job on this machine (Open MPI's `OMPI_COMM_WORLD_LOCAL_SIZE`,
/// Slurm's `SLURM_NTASKS_PER_NODE`; 1 when neither says).
pub(crate) fn mpi_local_size() -> usize {
    [
        "OMPI_COMM_WORLD_LOCAL_SIZE",
        "MPI_LOCALNRANKS",
        "SLURM_NTASKS_PER_NODE",
    ]
    .iter()
    .find_map(|k| std::env::var(k).ok()?.parse().ok())
    .unwrap_or(1usize)
    .max(1)
}

pub(crate) fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

pub(crate) fn default_out(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("results").join(stem)
}

/// Load and validate; on problems print them all (rustc style) and return None.
pub(crate) fn load(file: &Path, set: &[String]) -> Result<Option<RunConfig>> {
    let print = |e: &ConfigError, name: &str, text: &str| {
        if !SILENT.load(Ordering::SeqCst) {
            eprint!("{}", e.render(name, text));
        }
    };
    let overrides = match config::parse_overrides(set) {
        Ok(o) => o,
        Err(e) => {
            print(&e, "--set", "");
            return Ok(None);
        }
    };
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => bail!("cannot read {}: {e}", file.display()),
    };
    match config::load_str(&text, &overrides) {
        Ok(cfg) => Ok(Some(cfg)),
        Err(e) => {
            print(&e, &file.display().to_string(), &text);
            let n = e.problems.len();
            if SILENT.load(Ordering::SeqCst) {
                return Ok(None);
            }
            eprintln!(
                "{n} problem{} in {}",
                if n == 1 { "" } else { "s" },
                file.display()
            );
            Ok(None)
        }
    }
}

/// Set by Ctrl-C / SIGTERM: the run writes a checkpoint and stops between two steps.
pub(crate) static STOP: AtomicBool = AtomicBool::new(false);

/// Install the Ctrl-C / SIGTERM handler: the first signal asks the run to stop after the current
/// step (with a checkpoint); a second one exits at once.
pub(crate) fn install_stop_handler() {
    let result = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\nsecond interrupt: exiting without a checkpoint");
            std::process::exit(130);
        }
        if !SILENT.load(Ordering::SeqCst) {
            eprintln!("\ninterrupt: writing a checkpoint and stopping after this step");
        }
    });
    if let Err(e) = result {
        eprintln!("warning: cannot install the Ctrl-C handler ({e}); Ctrl-C will not checkpoint");
    }
}

/// The live line of a fixed-particle run: per mass, ⟨φ⟩ and the variance so far against
/// Eq. (31), with their errors, and the total solute Σmφ (conserved).
pub(crate) fn fixed_progress_line(t: &runner::ThermoRow, phi: &[runner::PhiProgress]) -> String {
    let groups: Vec<String> = phi
        .iter()
        .map(|g| {
            let dev = g.phi_variance / g.eq31_variance - 1.0;
            let dev_err = g.phi_variance_stderr / g.eq31_variance;
            format!(
                "m = {}: <φ> = {:.5} ± {:.1e}, var = {:.4e} ± {:.1e} (Eq. (31) {:.4e}: {:+.2}% ± {:.2}%)",
                mesomix_run::output::mass_label(g.mass),
                g.phi_mean,
                g.phi_mean_stderr,
                g.phi_variance,
                g.phi_variance_stderr,
                g.eq31_variance,
                100.0 * dev,
                100.0 * dev_err
            )
        })
        .collect();
    let stats = if groups.is_empty() {
        "no production samples yet".to_owned()
    } else {
        groups.join("; ")
    };
    format!(
        "step {} t = {:.6}: {stats}; Σmφ = {:.8e}",
        t.step, t.time, t.solute
    )
}

pub(crate) fn run(
    file: &Path,
    cfg: &RunConfig,
    out: &Path,
    threads: usize,
    quiet: bool,
    restart: Option<mesomix_run::checkpoint::Checkpoint>,
    ranks: Option<Ranks>,
) -> Result<ExitCode> {
    let root = ranks.as_ref().is_none_or(|r| r.comm.rank() == 0);
    // A failure once writing has begun: the error, then the checkpoint to continue from.
    let failed = |e: anyhow::Error| {
        let msg = format!(
            "{}\n{}",
            error_chain(&e),
            session::last_good_checkpoint(file, out)
        );
        log::error!("{msg}");
        anyhow::anyhow!(msg)
    };
    install_stop_handler();
    // Rank 0 makes the directory and the run log before any rank steps.
    let prepared = if root {
        session::prepare_dir(out, cfg)
            .map_err(|e| failed(e.into()))
            .and_then(|()| {
                logging::open_run_log(out, &cfg.resolved)
                    .with_context(|| format!("cannot write {}", out.join("log.txt").display()))
                    .map_err(failed)
            })
            .map(Some)
    } else {
        Ok(None)
    };
    if ranks
        .as_ref()
        .is_some_and(|r| r.comm.any(prepared.is_err()))
    {
        prepared?;
        return Ok(ExitCode::FAILURE);
    }
    let log_path = prepared?;
    let n: usize = cfg.sim.lattices.iter().map(|l| l.count()).sum();
    let on = match &ranks {
        Some(r) => format!("{} ranks × {threads} threads", r.comm.ranks()),
        None => format!("{threads} threads"),
    };
    log::info!(
        "{} particles at the start, {} + {} steps of dt = {}, {on}, output in {}",
        n,
        cfg.plan.equilibration_steps,
        cfg.plan.steps,
        cfg.sim.run.dt,
        out.display()
    );
    if let Some(c) = &restart {
        log::info!(
            "continuing from a checkpoint at step {} (written by mesomix {})",
            c.step,
            c.program_version
        );
    }
    let total = cfg.plan.equilibration_steps + cfg.plan.steps;
    let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(total);
        b.set_style(
            ProgressStyle::with_template(
                "{msg:>13} [{elapsed_precise}] {wide_bar} {pos}/{len} steps, ETA {eta}\n{prefix}",
            )
            .expect("valid template"),
        );
        b
    });
    let mut on_progress = progress_printer(cfg, bar.as_ref(), quiet);
    let request = session::Request {
        cfg,
        file,
        out,
        threads,
        reports: if bar.is_some() { 1000 } else { 10 },
        restart,
        stop: Some(&STOP),
        comm: ranks.as_ref().map(|r| r.comm.clone()),
    };
    let result = session::run_in_dir(request, &mut on_progress);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let done = match result {
        Ok(done) => done,
        Err(e @ session::SessionError::Interrupted(_)) => {
            log::warn!("{e}");
            if root {
                eprintln!("{e}");
            }
            return Ok(ExitCode::from(130));
        }
        Err(e) => {
            log::error!("{e}");
            bail!(e.to_string());
        }
    };
    let mut lines = session::report_lines(
        cfg,
        out,
        &done,
        threads,
        &log_path.into_iter().collect::<Vec<_>>(),
    );
    if let Some(r) = &ranks {
        lines.insert(
            1,
            format!(
                "  {} MPI ranks × {threads} threads; rank 0: {}",
                r.comm.ranks(),
                (r.exchanges)()
            ),
        );
    }
    for line in lines {
        // Warnings are printed even with --quiet.
        let warning = line.starts_with("warning:");
        if warning {
            log::warn!("{line}");
        } else {
            log::info!("{line}");
        }
        if !quiet || (warning && root) {
            eprintln!("{line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The progress callback of `mesomix run`: events as lines; the phase, position and live thermo
/// (or φ) line on the progress bar, or as plain lines when stderr is not a terminal.
pub(crate) fn progress_printer<'a>(
    cfg: &RunConfig,
    bar: Option<&'a ProgressBar>,
    quiet: bool,
) -> impl FnMut(&Progress) + 'a {
    let dt = cfg.sim.run.dt;
    let moving = cfg.sim.run.motion == mesomix_engine::spec::Motion::Moving;
    move |p: &Progress| {
        if let Some(i) = p.event {
            let msg = format!(
                "event {i} applied before step {} (t = {})",
                p.done,
                p.done as f64 * dt
            );
            log::info!("{msg}");
            if let Some(b) = bar {
                b.println(msg);
            } else if !quiet {
                eprintln!("{msg}");
            }
            return;
        }
        let phase = match p.phase {
            Phase::Equilibration => "equilibration",
            Phase::Production => "production",
        };
        let thermo = p.thermo.map(|t| {
            if moving {
                format!(
                    "step {} t = {:.6}: T_kin = {:.4}  <p> = {:.4}  <ρ> = {:.4} (δρ {:.4})  Σmφ = {:.8e}",
                    t.step, t.time, t.temperature, t.pressure, t.density_mean, t.density_std, t.solute
                )
            } else {
                fixed_progress_line(&t, &p.phi)
            }
        });
        if let Some(b) = bar {
            if p.done == p.first {
                b.set_position(p.done);
                b.reset_eta();
            }
            b.set_message(phase);
            b.set_position(p.done);
            if let Some(line) = &thermo {
                b.set_prefix(line.clone());
            }
        } else if !quiet {
            let ran = p.done.saturating_sub(p.first);
            // No rate before the first step: no ETA either.
            let eta = if ran > 0 {
                let s = p.elapsed * (p.total - p.done) as f64 / ran as f64;
                format!("ETA {s:.0} s")
            } else {
                "ETA not yet known".to_owned()
            };
            eprintln!(
                "{phase}: step {}/{} ({:.0}%), {:.1} s elapsed, {eta}{}",
                p.done,
                p.total,
                100.0 * p.done as f64 / p.total.max(1) as f64,
                p.elapsed,
                thermo.map(|l| format!("\n  {l}")).unwrap_or_default()
            );
        }
    }
}
