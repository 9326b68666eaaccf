//! `mesomix`: the command-line front end. Thin by design: it parses arguments, loads and
//! validates the configuration (`mesomix-config`), sets up the thread pool, shows progress, and hands
//! everything else to the libraries.

mod logging;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use mesomix_config::{self as config, ConfigError, RunConfig};
use mesomix_run::runner::{self, Phase, Progress};
use mesomix_run::session;
use mesomix_validate as validate;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

mod bench;
#[cfg(feature = "mpi")]
mod distributed;

#[derive(Parser)]
#[command(
    name = "mesomix",
    version,
    about = "Fluctuating hydrodynamics of binary mixtures with multiscale SDPD",
    long_about = "Fluctuating hydrodynamics of binary mixtures with multiscale smoothed dissipative \
                  particle dynamics (Petsev, Leal & Shell, J. Chem. Phys. 144, 084115 (2016)).\n\
                  Configuration keys: docs/config.md."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a simulation from a TOML file.
    Run(RunArgs),
    /// Validate a configuration file and list every problem in it.
    Check {
        /// Configuration file.
        file: PathBuf,
        /// Overrides, as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Reproduce one of the paper's validations and compare with theory.
    Validate {
        /// Which validation: fig1, flow-equilibrium, taylor-green, viscosity, diffusion-walls,
        /// couette, poiseuille, multiscale-equilibrium, multiscale-diffusion.
        name: String,
        /// Short version (minutes instead of about an hour; larger error bars).
        #[arg(long)]
        quick: bool,
        /// Output directory (default: results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (cases run concurrently, one thread each).
        #[arg(long)]
        threads: Option<usize>,
        /// fig1 only: redraw table and plot from OUT/fig1.json without running anything.
        #[arg(long)]
        replot: bool,
        /// fig1, diffusion-walls: `fixed` (particles on their lattice) or `moving` (SDPD).
        #[arg(long, default_value = "fixed", value_parser = ["fixed", "moving"])]
        motion: String,
        /// diffusion-walls, multiscale-equilibrium, multiscale-diffusion: transverse box size (the
        /// paper's 50; a multiple of 25 for multiscale-diffusion).
        #[arg(long, default_value_t = 50.0)]
        width: f64,
        /// diffusion-walls, multiscale-equilibrium, multiscale-diffusion: independent replicas
        /// (their scatter is the sampling error).
        #[arg(long, default_value_t = 4)]
        replicas: usize,
        /// couette, poiseuille only: channel width L between the wall planes.
        #[arg(long, default_value_t = validate::walls::L_SHEAR)]
        length: f64,
        /// multiscale-equilibrium only: split factor n (coarse mass n × 100).
        #[arg(long, default_value_t = 2)]
        split: u32,
        /// multiscale-equilibrium, multiscale-diffusion: how splits place their daughters
        /// (`[[interface]] split_placement`).
        #[arg(long, default_value = "boltzmann", value_parser = ["boltzmann", "paper"])]
        placement: String,
        /// multiscale-equilibrium, multiscale-diffusion: run without the grad-h pressure force
        /// (`smoothing.grad_h = false`: MODEL §5's force alone).
        #[arg(long)]
        no_grad_h: bool,
        /// The grad-h force is the default now; kept so that older commands still run.
        #[arg(long, hide = true, conflicts_with = "no_grad_h")]
        grad_h: bool,
        /// multiscale-equilibrium only: added to every run's seed (0 gives the runs of
        /// docs/validation.md; another value, an independent sample of the same cases).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// multiscale-equilibrium only: the rows to run (repeat the flag for several; default all:
        /// generic/binomial, paper/stirling, and generic/stirling at φ̄ = 0.25, and 0.75 without
        /// --quick).
        #[arg(long = "scheme", value_parser = ["generic/binomial", "paper/stirling", "generic/stirling"])]
        schemes: Vec<String>,
        /// multiscale-equilibrium only: the φ̄ to run (repeat for several; default 0.25 and 0.5
        /// with --quick, else 0.25, 0.4, 0.5, 0.6, 0.75).
        #[arg(long = "phi", value_parser = parse_phi)]
        phis: Vec<f64>,
        /// multiscale-diffusion only: a run of seconds (target t = 20 only) that checks the
        /// plumbing, not the acceptance (used by the tests).
        #[arg(long, conflicts_with = "quick")]
        smoke: bool,
    },
    /// Check a checkpoint file (header, length, checksum, contents) and say what it holds.
    Checkpoint {
        /// The checkpoint (OUT/checkpoint.mmx).
        file: PathBuf,
        /// Print only the step it holds (for scripts).
        #[arg(long)]
        step: bool,
    },
    /// Measure throughput of the reference systems (issue #6, MODEL §10).
    Bench(bench::BenchArgs),
}

/// A `--phi` value: a mass fraction strictly between 0 and 1.
fn parse_phi(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number; give a mass fraction such as 0.4"))?;
    if x > 0.0 && x < 1.0 {
        Ok(x)
    } else {
        Err(format!(
            "φ̄ = {x} is outside (0, 1); give a mass fraction such as 0.4"
        ))
    }
}

/// The `--placement` value as a `'static` name (clap has checked it).
fn placement_name(p: &str) -> &'static str {
    if p == "paper" { "paper" } else { "boltzmann" }
}

/// The arguments of `mesomix run`.
#[derive(clap::Args)]
struct RunArgs {
    /// Configuration file.
    file: PathBuf,
    /// Output directory (default: results/<file stem>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores). Results are bit-identical for any value.
    #[arg(long)]
    threads: Option<usize>,
    /// Override a key of the file, e.g. --set run.steps=1000 --set lattice.0.phi=0.3.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
    /// Continue from a checkpoint (OUT/checkpoint.mmx of an earlier run of the same FILE) up
    /// to run.steps, which counts the whole run. Only run.steps and [output] may differ.
    #[arg(long, value_name = "CHECKPOINT")]
    restart: Option<PathBuf>,
    /// Replace the outputs of an earlier run in the output directory (refused otherwise).
    #[arg(long)]
    overwrite: bool,
    /// Run even if the estimated peak memory (`mesomix check` prints it) exceeds the memory
    /// available on this machine.
    #[arg(long)]
    force: bool,
}

fn main() -> ExitCode {
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            if !SILENT.load(Ordering::SeqCst) {
                eprintln!("error: {}", error_chain(&e));
            }
            ExitCode::FAILURE
        }
    }
}

/// Set on the ranks of a distributed run other than 0: rank 0 alone prints (the same
/// configuration and the same decisions give every rank the same outcome).
static SILENT: AtomicBool = AtomicBool::new(false);

/// The error and its causes joined by `: `, leaving out a cause whose text its parent already
/// ends with (e.g. `cannot write PATH: Is a directory` over the I/O error itself).
fn error_chain(e: &anyhow::Error) -> String {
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

/// The number of processes of the MPI job this process was started in, from the launchers'
/// environment (Open MPI's `OMPI_COMM_WORLD_SIZE`, MPICH's and Slurm's `PMI_SIZE`); 1 outside one.
fn mpi_job_size() -> usize {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .filter_map(|k| std::env::var(k).ok()?.parse().ok())
        .max()
        .unwrap_or(1)
}

/// One rank of a distributed run (`mpirun -n R mesomix run …`, feature `mpi`).
struct Ranks {
    /// The exchanges and reductions of this rank.
    comm: std::sync::Arc<dyn mesomix_engine::comm::Comm>,
    /// This rank's exchanges so far (count, bytes, time), as a phrase for the closing report.
    exchanges: Box<dyn Fn() -> String>,
}

/// `mesomix run` of the loaded `cfg`: in one process (`ranks` = `None`) or as one rank of a
/// distributed run, every rank calling it with the same arguments. What only rank 0 checks (the
/// output directory, the memory) it shares with the others, so that every rank stops or none.
fn run_loaded(args: RunArgs, cfg: RunConfig, ranks: Option<Ranks>) -> Result<ExitCode> {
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
fn mpi_local_size() -> usize {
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

fn real_main() -> Result<ExitCode> {
    let cli = Cli::parse();
    logging::init();
    let procs = mpi_job_size();
    if procs > 1 {
        // Rank 0 alone says what went wrong (every rank finds the same).
        let rank: usize = ["OMPI_COMM_WORLD_RANK", "PMI_RANK"]
            .iter()
            .find_map(|k| std::env::var(k).ok()?.parse().ok())
            .unwrap_or(0);
        SILENT.store(rank != 0, Ordering::SeqCst);
        #[cfg(feature = "mpi")]
        return match cli.command {
            Command::Run(args) => distributed::run(args),
            _ => bail!(
                "started as one of {procs} MPI processes: only `mesomix run` runs distributed; run \
                 the other commands as one process (without mpirun)"
            ),
        };
        #[cfg(not(feature = "mpi"))]
        bail!(
            "started as one of {procs} MPI processes, but this mesomix was built without MPI: \
             every process would run the whole system into the same output directory. Build it \
             with `cargo build --release --features mpi` (README, \"Distributed runs\"), or run \
             it without mpirun and use --threads for the cores of one machine"
        );
    }
    match cli.command {
        Command::Bench(args) => bench::main(args).map(|()| ExitCode::SUCCESS),
        Command::Checkpoint { file, step } => {
            let c = mesomix_run::checkpoint::read(&file)?;
            if step {
                println!("{}", c.step);
            } else {
                println!("{}", session::checkpoint_description(&file, &c));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => {
            let Some(cfg) = load(&args.file, &args.set)? else {
                return Ok(ExitCode::from(2));
            };
            run_loaded(args, cfg, None)
        }
        Command::Check { file, set } => match load(&file, &set)? {
            Some(cfg) => {
                let n: usize = cfg.sim.lattices.iter().map(|l| l.count()).sum();
                println!(
                    "{}: ok ({n} particles, {} + {} steps of dt = {})",
                    file.display(),
                    cfg.plan.equilibration_steps,
                    cfg.plan.steps,
                    cfg.sim.run.dt
                );
                let estimate = mesomix_run::memory::estimate(&cfg);
                println!("estimated peak memory: {}", estimate.describe());
                match mesomix_run::memory::available_memory() {
                    Some((avail, source)) if estimate.total() > avail => println!(
                        "warning: more than the {} available here ({source}): `mesomix run` \
                         will refuse it without --force",
                        mesomix_run::memory::human_bytes(avail)
                    ),
                    Some((avail, _)) => {
                        println!(
                            "available here: {}",
                            mesomix_run::memory::human_bytes(avail)
                        )
                    }
                    None => {}
                }
                Ok(ExitCode::SUCCESS)
            }
            None => Ok(ExitCode::from(2)),
        },
        Command::Validate {
            name,
            quick,
            out,
            threads,
            motion,
            replot,
            width,
            replicas,
            split,
            length,
            smoke,
            placement,
            no_grad_h,
            grad_h: _,
            seed,
            schemes,
            phis,
        } => {
            let grad_h = !no_grad_h;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&name));
            let threads = threads.unwrap_or_else(default_threads);
            match name.as_str() {
                "fig1" => {
                    let motion = if motion == "moving" {
                        validate::fig1::Fig1Motion::Moving
                    } else {
                        validate::fig1::Fig1Motion::Fixed
                    };
                    let report = if replot {
                        validate::fig1::replot(&out)?
                    } else {
                        validate::fig1::run(quick, motion, threads, &out, &mut |msg| {
                            eprintln!("{msg}")
                        })?
                    };
                    Ok(finish(&report.table_markdown, report.all_pass, &out))
                }
                "flow-equilibrium" => {
                    let report = validate::flow::flow_equilibrium(quick, threads, &out, &|m| {
                        eprintln!("{m}")
                    })?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "viscosity" => {
                    let report =
                        validate::flow::viscosity(quick, threads, &out, &|m| eprintln!("{m}"))?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "diffusion-walls" => {
                    let o = validate::walls::DiffusionOptions {
                        moving: motion == "moving",
                        width,
                        replicas,
                        quick,
                    };
                    let report =
                        validate::walls::diffusion_walls(&o, threads, &out, &|m| eprintln!("{m}"))?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "multiscale-equilibrium" => {
                    let o = validate::multiscale::EquilibriumOptions {
                        split,
                        width,
                        quick,
                        replicas,
                        placement: placement_name(&placement),
                        grad_h,
                        seed_base: seed,
                        schemes: std::array::from_fn(|k| {
                            let (s, e) = validate::multiscale::SCHEMES[k];
                            schemes.is_empty() || schemes.iter().any(|x| *x == format!("{s}/{e}"))
                        }),
                        phis: phis.clone(),
                    };
                    let report =
                        validate::multiscale::multiscale_equilibrium(&o, threads, &out, &|m| {
                            eprintln!("{m}")
                        })?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "multiscale-diffusion" => {
                    use validate::multiscale_diffusion::{
                        Length, MultiscaleDiffusionOptions, multiscale_diffusion,
                    };
                    let o = MultiscaleDiffusionOptions {
                        width,
                        replicas,
                        length: match (smoke, quick) {
                            (true, _) => Length::Smoke,
                            (false, true) => Length::Quick,
                            (false, false) => Length::Full,
                        },
                        placement: placement_name(&placement),
                        grad_h,
                    };
                    let report = multiscale_diffusion(&o, threads, &out, &|m| eprintln!("{m}"))?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "couette" | "poiseuille" => {
                    let flow = if name == "couette" {
                        validate::walls::Shear::Couette
                    } else {
                        validate::walls::Shear::Poiseuille
                    };
                    let report =
                        validate::walls::shear_flow(flow, quick, length, threads, &out, &|m| {
                            eprintln!("{m}")
                        })?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "taylor-green" => {
                    let report = validate::flow::taylor_green(quick, &out)?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                other => bail!("unknown validation `{other}`; available: {VALIDATIONS}"),
            }
        }
    }
}

/// Print a validation's table and where it was written; exit code by whether it passed.
fn finish(table: &str, pass: bool, out: &Path) -> ExitCode {
    println!("{table}");
    println!("written to {}", out.display());
    if pass {
        ExitCode::SUCCESS
    } else {
        eprintln!("some cases are outside their tolerance (see the table)");
        ExitCode::FAILURE
    }
}

/// Names accepted by `mesomix validate`.
const VALIDATIONS: &str = "fig1, flow-equilibrium, taylor-green, viscosity, diffusion-walls, couette, poiseuille, \
     multiscale-equilibrium, multiscale-diffusion";

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn default_out(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("results").join(stem)
}

/// Load and validate; on problems print them all (rustc style) and return None.
fn load(file: &Path, set: &[String]) -> Result<Option<RunConfig>> {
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
static STOP: AtomicBool = AtomicBool::new(false);

/// Install the Ctrl-C / SIGTERM handler: the first signal asks the run to stop after the current
/// step (with a checkpoint); a second one exits at once.
fn install_stop_handler() {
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
fn fixed_progress_line(t: &runner::ThermoRow, phi: &[runner::PhiProgress]) -> String {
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

fn run(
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
        log::info!("{line}");
        if !quiet {
            eprintln!("{line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The progress callback of `mesomix run`: events as lines; the phase, position and live thermo
/// (or φ) line on the progress bar, or as plain lines when stderr is not a terminal.
fn progress_printer<'a>(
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
            let eta = if ran > 0 {
                p.elapsed * (p.total - p.done) as f64 / ran as f64
            } else {
                f64::NAN
            };
            eprintln!(
                "{phase}: step {}/{} ({:.0}%), {:.1} s elapsed, ETA {:.0} s{}",
                p.done,
                p.total,
                100.0 * p.done as f64 / p.total.max(1) as f64,
                p.elapsed,
                eta,
                thermo.map(|l| format!("\n  {l}")).unwrap_or_default()
            );
        }
    }
}
