//! `mesomix`: the command-line front end. Thin by design: it parses arguments, loads and
//! validates the configuration (`mesomix-config`), sets up the thread pool, shows progress, and hands
//! everything else to the libraries.

mod logging;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use mesomix_run::session;
use mesomix_validate as validate;
use run_command::{RunArgs, SILENT, default_threads, error_chain, load, run_loaded};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;

mod bench;
#[cfg(feature = "mpi")]
mod distributed;
mod run_command;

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
        /// couette, poiseuille, multiscale-equilibrium, multiscale-diffusion, structure-factor,
        /// giant-fluctuations.
        name: String,
        /// Short version (minutes instead of about an hour; larger error bars).
        #[arg(long)]
        quick: bool,
        /// Output directory (default: results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (cases run concurrently, one thread each; at least 1).
        #[arg(long, value_parser = at_least_one)]
        threads: Option<usize>,
        /// fig1, structure-factor, diffusion-walls, multiscale-diffusion: judge again and redraw
        /// table and plot from OUT/<name>.json without running anything (the diffusion
        /// validations: give the options of that run).
        #[arg(long)]
        replot: bool,
        /// fig1, diffusion-walls, structure-factor, giant-fluctuations: `fixed` (particles on their
        /// lattice) or `moving` (SDPD); default `fixed`, and both parts for structure-factor.
        #[arg(long, value_parser = ["fixed", "moving"])]
        motion: Option<String>,
        /// diffusion-walls, multiscale-equilibrium, multiscale-diffusion, giant-fluctuations:
        /// transverse box size (the paper's 50; a multiple of 25 for multiscale-diffusion; an even
        /// multiple of 5 for giant-fluctuations, whose walls are W/2 apart) [default: 50, and 25
        /// for `diffusion-walls --motion moving --quick`, whose W = 50 is an hour].
        #[arg(long, value_parser = positive_length)]
        width: Option<f64>,
        /// diffusion-walls, multiscale-equilibrium, multiscale-diffusion: independent replicas
        /// (their scatter is the sampling error; at least 2) [default: 4, and 8 for the full
        /// multiscale-equilibrium, whose 48 replica-scatter checks need Student's t(7) to be
        /// judged: t(3) at their share of the 5 % is 12.7].
        #[arg(long, value_parser = at_least_two_replicas)]
        replicas: Option<usize>,
        /// couette, poiseuille only: channel width L between the wall planes.
        #[arg(long, default_value_t = validate::walls::L_SHEAR, value_parser = positive_length)]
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
        /// multiscale-equilibrium, multiscale-diffusion: `smoothing.fixed_point_iterations`,
        /// the rounds per step that bring h to its fixed point (default: the input files'
        /// default)
        #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(0..=20))]
        fixed_point_iterations: Option<u32>,
        /// Every validation with noise: an independent sample of the same cases (0 gives the
        /// runs of docs/validation.md). multiscale-equilibrium adds SEED to every run's seed
        /// (rows of neighbouring φ̄ at SEED and SEED + 1 then share a noise stream: take SEEDs
        /// 10 apart for independent samples); structure-factor --motion fixed adds 4 × SEED (its
        /// four cases), --motion moving 2 × SEED (its two runs); the others run each case
        /// (replica) with its seed + 10⁶ × SEED (at most 10¹², so that every run's seed fits
        /// a TOML integer).
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1_000_000_000_000))]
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
        /// multiscale-equilibrium only: run every replica twice, the second time with
        /// `concentration.antithetic = true` (the solute noise mirrored, the motion the same),
        /// and judge the pairs' averages: the fine − coarse offset's noise cancels to first order
        /// (σ ~30× smaller), so even `--quick` can judge it; twice the cost; the first run of
        /// each pair is the run without the flag, bit for bit.
        #[arg(long)]
        antithetic: bool,
        /// multiscale-equilibrium only: the time step `run.dt` [default: the paper's 0.02]. The
        /// stationary law does not depend on it: a smaller step measures the time-discretisation
        /// part of a deviation (the runs keep their length in time units: 1/Δt steps per unit).
        #[arg(long, value_parser = parse_time_step)]
        dt: Option<f64>,
        /// multiscale-equilibrium only: the solute diffusivity `fluid.diffusivity` [default: the
        /// paper's 1]. The stationary law does not depend on it: changing it measures how a
        /// deviation scales with the solute's relaxation rate against the split/merge rate.
        #[arg(long, value_parser = parse_diffusivity)]
        diffusivity: Option<f64>,
        /// multiscale-equilibrium only: the equilibration before sampling, in time units
        /// [default: the paper's 200 (150 with --quick); for generic/stirling at least five
        /// times the offset's relaxation time ρ(L_z/2π)²/D, 1050 at D = 1].
        #[arg(long, value_name = "T", value_parser = parse_equilibration)]
        equilibration: Option<f64>,
        /// multiscale-equilibrium only: how φ is advanced, `run.solute_integrator` [default:
        /// `split`, Euler–Maruyama after each momentum step, whose O(Δt) bias raises every
        /// variance by kΔt/2]. `groot_warren` (φ at the velocity points, λ = ½) samples the
        /// stationary variance of every linear solute mode exactly at any stable Δt
        /// (docs/validation.md): a variance excess that remains with it is not the time step.
        #[arg(long, value_name = "INTEGRATOR", value_enum)]
        solute_integrator: Option<SoluteIntegratorArg>,
        /// multiscale-diffusion only: a run of seconds (target t = 20 only) that checks the
        /// plumbing, not the acceptance (used by the tests).
        #[arg(long, conflicts_with = "quick")]
        smoke: bool,
        /// fig1: the rows to run (25, 100, 200; repeat for several; default all three, each row
        /// bit for bit as in the whole table). structure-factor: the particle masses to run
        /// (100 and 25; repeat for both, the default). diffusion-walls: 100 (the default) or
        /// 200, the coarse particles of Sec. VI between coarse walls (planes 18.75 and 181.25).
        #[arg(long = "mass", value_parser = ["100", "25", "200"])]
        masses: Vec<String>,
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

/// A number for an option: parsed, and kept if `within` holds, else refused with `outside(x)`;
/// `example` completes the message for text that is not a number.
fn parse_number(
    s: &str,
    example: &str,
    within: impl Fn(f64) -> bool,
    outside: impl Fn(f64) -> String,
) -> Result<f64, String> {
    let x: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number; give {example}"))?;
    if within(x) { Ok(x) } else { Err(outside(x)) }
}

/// A `--dt` value: a time step in (0, 0.02], the paper's step being the largest these boxes
/// are known to run stably at.
fn parse_time_step(s: &str) -> Result<f64, String> {
    parse_number(
        s,
        "a time step such as 0.01",
        |x| x > 0.0 && x <= 0.02,
        |x| {
            format!(
                "Δt = {x} is outside (0, 0.02]; give a time step such as 0.01 (the paper's is 0.02)"
            )
        },
    )
}

/// A `--diffusivity` value: D in (0, 4], above which the explicit solute step at Δt = 0.02 is
/// not known to be stable.
fn parse_diffusivity(s: &str) -> Result<f64, String> {
    parse_number(
        s,
        "a diffusivity such as 2",
        |x| x > 0.0 && x <= 4.0,
        |x| format!("D = {x} is outside (0, 4]; give a diffusivity such as 2 (the paper's is 1)"),
    )
}

/// An `--equilibration` value: a time in [0, 10⁵].
fn parse_equilibration(s: &str) -> Result<f64, String> {
    parse_number(
        s,
        "a time such as 1000",
        |x| (0.0..=1e5).contains(&x),
        |x| {
            format!(
                "an equilibration of {x} time units is outside [0, 100000]; give a time such as 1000"
            )
        },
    )
}

/// A `--solute-integrator` value (`run.solute_integrator`'s names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SoluteIntegratorArg {
    /// Euler–Maruyama after each momentum step (the default).
    #[value(name = "split")]
    Split,
    /// φ at the velocity points (MODEL §7).
    #[value(name = "groot_warren")]
    GrootWarren,
}

/// The `--placement` value as a `'static` name (clap has checked it).
fn placement_name(p: &str) -> &'static str {
    if p == "paper" { "paper" } else { "boltzmann" }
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

/// The number of processes of the MPI job this process was started in, from the launchers'
/// environment (Open MPI's `OMPI_COMM_WORLD_SIZE`, MPICH's and Slurm's `PMI_SIZE`); 1 outside one.
fn mpi_job_size() -> usize {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .filter_map(|k| std::env::var(k).ok()?.parse().ok())
        .max()
        .unwrap_or(1)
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
            fixed_point_iterations,
            seed,
            schemes,
            phis,
            antithetic,
            dt,
            diffusivity,
            equilibration,
            solute_integrator,
            masses,
        } => {
            let grad_h = !no_grad_h;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&name));
            let threads = threads.unwrap_or_else(default_threads);
            let parts = motion.clone();
            let motion = motion.unwrap_or_else(|| "fixed".to_owned());
            let allowed: &[&str] = match name.as_str() {
                "structure-factor" => &["100", "25"],
                "diffusion-walls" => &["100", "200"],
                "fig1" => &["25", "100", "200"],
                _ => &[],
            };
            if let Some(m) = masses.iter().find(|m| !allowed.contains(&m.as_str())) {
                anyhow::bail!(
                    "--mass {m} does not apply to `validate {name}`: {}",
                    if allowed.is_empty() {
                        "only fig1 (25, 100, 200), structure-factor (100, 25) and \
                         diffusion-walls (100, 200) take it"
                            .to_owned()
                    } else {
                        format!("it takes {}", allowed.join(" or "))
                    }
                );
            }
            if antithetic && name != "multiscale-equilibrium" {
                anyhow::bail!(
                    "--antithetic does not apply to `validate {name}`: only multiscale-equilibrium \
                     takes it (other runs can set `concentration.antithetic = true` in a \
                     configuration)"
                );
            }
            for (flag, given) in [
                ("--dt", dt.is_some()),
                ("--diffusivity", diffusivity.is_some()),
                ("--equilibration", equilibration.is_some()),
                ("--solute-integrator", solute_integrator.is_some()),
            ] {
                if given && name != "multiscale-equilibrium" {
                    anyhow::bail!(
                        "{flag} does not apply to `validate {name}`: only multiscale-equilibrium \
                         takes it (other runs set `run.dt`, `fluid.diffusivity`, \
                         `run.equilibration_steps` and `run.solute_integrator` in a \
                         configuration)"
                    );
                }
            }
            if name == "diffusion-walls" && masses.len() > 1 {
                anyhow::bail!("--mass: diffusion-walls runs one resolution at a time (100 or 200)");
            }
            let width = width.unwrap_or(default_width(&name, &motion, quick));
            let replicas = replicas.unwrap_or(default_replicas(&name, quick));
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
                        let masses: Vec<f64> =
                            masses.iter().filter_map(|m| m.parse().ok()).collect();
                        validate::fig1::run(
                            quick,
                            motion,
                            seed,
                            &masses,
                            threads,
                            &out,
                            &mut |msg| eprintln!("{msg}"),
                        )?
                    };
                    Ok(finish(&report.table_markdown, report.all_pass, &out))
                }
                "flow-equilibrium" => {
                    let report =
                        validate::flow::flow_equilibrium(quick, seed, threads, &out, &|m| {
                            eprintln!("{m}")
                        })?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "viscosity" => {
                    let report = validate::flow::viscosity(quick, seed, threads, &out, &|m| {
                        eprintln!("{m}")
                    })?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "diffusion-walls" => {
                    let o = validate::walls::DiffusionOptions {
                        moving: motion == "moving",
                        width,
                        replicas,
                        quick,
                        seed,
                        coarse: masses.iter().any(|m| m == "200"),
                    };
                    let report = if replot {
                        validate::walls::diffusion_walls_replot(&o, &out)?
                    } else {
                        validate::walls::diffusion_walls(&o, threads, &out, &|m| eprintln!("{m}"))?
                    };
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
                        fixed_point_iterations,
                        seed_base: seed,
                        schemes: std::array::from_fn(|k| {
                            let (s, e) = validate::multiscale::SCHEMES[k];
                            schemes.is_empty() || schemes.iter().any(|x| *x == format!("{s}/{e}"))
                        }),
                        phis: phis.clone(),
                        antithetic,
                        dt,
                        equilibration,
                        diffusivity,
                        groot_warren_solute: solute_integrator
                            == Some(SoluteIntegratorArg::GrootWarren),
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
                        fixed_point_iterations,
                        seed,
                    };
                    let report = if replot {
                        validate::multiscale_diffusion::replot(&o, &out)?
                    } else {
                        multiscale_diffusion(&o, threads, &out, &|m| eprintln!("{m}"))?
                    };
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "structure-factor" => {
                    let masses: Vec<f64> = masses.iter().filter_map(|m| m.parse().ok()).collect();
                    // With --replot and no --motion, redraw whichever parts were run.
                    let fixed = parts.as_deref() != Some("moving")
                        && !(replot
                            && parts.is_none()
                            && !out.join("structure_factor.json").exists());
                    let moving = parts.as_deref() != Some("fixed");
                    let mut tables = Vec::new();
                    let mut pass = true;
                    if fixed {
                        let report = if replot {
                            validate::structure_factor::replot(&out)?
                        } else {
                            validate::structure_factor::run(
                                quick,
                                &masses,
                                seed,
                                threads,
                                &out,
                                &mut |m| eprintln!("{m}"),
                            )?
                        };
                        pass &= report.all_pass;
                        tables.push(report.table_markdown);
                    }
                    if moving {
                        let report = if replot {
                            validate::current_modes::replot(&out)?
                        } else {
                            Some(validate::current_modes::run(
                                quick,
                                seed,
                                threads,
                                &out,
                                &mut |m| eprintln!("{m}"),
                            )?)
                        };
                        if let Some(report) = report {
                            pass &= report.all_pass;
                            tables.push(report.table_markdown);
                        }
                    }
                    Ok(finish(&tables.join("\n"), pass, &out))
                }
                "couette" | "poiseuille" => {
                    let flow = if name == "couette" {
                        validate::walls::Shear::Couette
                    } else {
                        validate::walls::Shear::Poiseuille
                    };
                    let report = validate::walls::shear_flow(
                        flow,
                        quick,
                        length,
                        seed,
                        threads,
                        &out,
                        &|m| eprintln!("{m}"),
                    )?;
                    Ok(finish(&report.table_markdown, report.pass, &out))
                }
                "giant-fluctuations" => {
                    let o = validate::giant_fluctuations::GiantOptions {
                        quick,
                        seed,
                        moving: motion == "moving",
                        threads,
                        width,
                        ..Default::default()
                    };
                    let report =
                        validate::giant_fluctuations::run(&o, &out, &mut |m| eprintln!("{m}"))?;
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
/// `--threads`: a count of at least one.
pub(crate) fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("thread counts must be at least 1".to_owned()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{e}: give a whole number of threads, such as 2")),
    }
}

/// `--width`, `--length`: a positive, finite length.
fn positive_length(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!(
            "{x} is not a usable length: give a positive number, such as 50"
        )),
        Err(e) => Err(format!("{e}: give a positive number, such as 50")),
    }
}

/// `--replicas`: at least two, since their scatter is the sampling error.
fn at_least_two_replicas(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 2 => Ok(n),
        Ok(n) => Err(format!(
            "{n} replica(s): at least 2 are needed, since the scatter between replicas is the \
             sampling error of the profiles, slopes and variances (4, the default, gives a \
             Student's t with 3 degrees of freedom)"
        )),
        Err(e) => Err(format!("{e}: give a whole number of replicas, such as 4")),
    }
}

/// The transverse box size a validation runs at without `--width`: the paper's 50, except the
/// quick moving diffusion between walls, which at W = 50 and 4 replicas takes about an hour on
/// two cores; at 25 it takes minutes and says which checks its error bars cannot resolve.
fn default_width(name: &str, motion: &str, quick: bool) -> f64 {
    if name == "diffusion-walls" && motion == "moving" && quick {
        25.0
    } else {
        50.0
    }
}

/// `--replicas`' default: 4, and 8 for the full `multiscale-equilibrium` (its replica-scatter
/// checks, one per row and quantity, cannot be resolved with Student's t(3) at their share of
/// the family rate).
fn default_replicas(name: &str, quick: bool) -> usize {
    if name == "multiscale-equilibrium" && !quick {
        8
    } else {
        4
    }
}

const VALIDATIONS: &str = "fig1, flow-equilibrium, taylor-green, viscosity, diffusion-walls, couette, poiseuille, \
     multiscale-equilibrium, multiscale-diffusion, structure-factor, giant-fluctuations";
