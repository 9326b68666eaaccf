//! `mesomix`: the command-line front end. Thin by design: it parses arguments, loads and
//! validates the configuration (`mesomix-io`), sets up the thread pool, shows progress, and hands
//! everything else to the libraries.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use mesomix_io::config::{self, ConfigError, RunConfig};
use mesomix_io::runner::{self, Phase, Progress};
use mesomix_io::validate;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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
    Run {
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
    },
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
        /// multiscale-diffusion only: a run of seconds (target t = 20 only) that checks the
        /// plumbing, not the acceptance (used by the tests).
        #[arg(long, conflicts_with = "quick")]
        smoke: bool,
    },
}

fn main() -> ExitCode {
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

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

fn real_main() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            file,
            out,
            threads,
            set,
            quiet,
        } => {
            let Some(cfg) = load(&file, &set)? else {
                return Ok(ExitCode::from(2));
            };
            let out = out.unwrap_or_else(|| default_out(&file));
            let threads = threads.unwrap_or_else(default_threads);
            run(&cfg, &out, threads, quiet)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { file, set } => match load(&file, &set)? {
            Some(cfg) => {
                let n: usize = cfg.sim.lattices.iter().map(|l| l.count()).sum();
                println!(
                    "{}: ok ({n} particles, {} + {} steps of dt = {})",
                    file.display(),
                    cfg.sim.run.equilibration_steps,
                    cfg.sim.run.steps,
                    cfg.sim.run.dt
                );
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
        } => {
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
    let print = |e: &ConfigError, name: &str, text: &str| eprint!("{}", e.render(name, text));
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
            eprintln!(
                "{n} problem{} in {}",
                if n == 1 { "" } else { "s" },
                file.display()
            );
            Ok(None)
        }
    }
}

/// One line per profile naming its files relative to `out`: the window CSVs (first and last when
/// there are more than three) and the plots.
fn profile_listing(
    out: &Path,
    profiles: &[mesomix_io::profile::Profile],
    files: &[PathBuf],
) -> Vec<String> {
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

/// One line naming the trajectory files and their frame counts (`None` when both are off).
fn trajectory_listing(cfg: &RunConfig, (xyz, vtk): (u64, usize)) -> Option<String> {
    let mut parts = Vec::new();
    if cfg.output.xyz_every > 0 {
        parts.push(format!("trajectory.xyz ({xyz} frames)"));
    }
    if cfg.output.vtk_every > 0 {
        parts.push(format!(
            "trajectory.pvd + vtk/frame_<step>.vtp ({vtk} frames)"
        ));
    }
    (!parts.is_empty()).then(|| format!("trajectory: {}", parts.join(", ")))
}

fn run(cfg: &RunConfig, out: &Path, threads: usize, quiet: bool) -> Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    mesomix_io::output::create_dir(out)?;
    mesomix_io::output::write_text(out, "config.resolved.toml", &cfg.resolved)?;
    let mut trajectory =
        mesomix_io::trajectory::TrajectoryWriter::new(out, &cfg.output, &cfg.sim.sim_box)?;
    let total = cfg.sim.run.equilibration_steps + cfg.sim.run.steps;
    let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(total);
        b.set_style(
            ProgressStyle::with_template(
                "{msg:>13} [{elapsed_precise}] {wide_bar} {pos}/{len} steps, ETA {eta}",
            )
            .expect("valid template"),
        );
        b
    });
    let dt = cfg.sim.run.dt;
    let mut on_progress = |p: &Progress| {
        if let Some(i) = p.event {
            let msg = format!(
                "event {i} applied before step {} (t = {})",
                p.done,
                p.done as f64 * dt
            );
            if let Some(b) = &bar {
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
        if let Some(b) = &bar {
            b.set_message(phase);
            b.set_position(p.done);
        } else if !quiet {
            let eta = if p.done > 0 {
                p.elapsed * (p.total - p.done) as f64 / p.done as f64
            } else {
                f64::NAN
            };
            eprintln!(
                "{phase}: step {}/{} ({:.0}%), {:.1} s elapsed, ETA {:.0} s",
                p.done,
                p.total,
                100.0 * p.done as f64 / p.total.max(1) as f64,
                p.elapsed,
                eta
            );
        }
    };
    let reports = if bar.is_some() { 1000 } else { 10 };
    let result = pool.install(|| {
        runner::run_with_observer(
            cfg,
            |_| {},
            reports,
            &mut on_progress,
            &mut |sim, step, phase| trajectory.maybe_write(sim, step, phase).map(|_| ()),
        )
    });
    let frames = trajectory.frames();
    let trajectory_files = trajectory.finish()?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let outcome = match result {
        Ok(o) => o,
        Err(runner::RunError::Step { error, frame }) => {
            let path = mesomix_io::output::write_xyz_frame(
                out,
                "last_frame.xyz",
                &frame,
                &cfg.sim.sim_box,
                &error.to_string(),
            )?;
            bail!(
                "the run stopped: {error}\nthe state at that point is in {}",
                path.display()
            );
        }
        Err(e) => return Err(e.into()),
    };
    let mut files = mesomix_io::output::write_run_outputs(out, &outcome, threads)?;
    files.extend(trajectory_files);
    if !quiet {
        let s = mesomix_io::summary::Summary::new(&outcome, threads);
        eprintln!(
            "{} particles, {} steps in {:.1} s ({:.3e} particle-steps/s, {} threads)",
            s.particles,
            s.equilibration_steps + s.steps,
            s.wall_seconds,
            s.particle_steps_per_second,
            threads
        );
        for g in &s.groups {
            eprintln!(
                "  m = {}: <φ> = {:.5}, var = {:.4e} ± {:.1e}; vs Eq. (31) {:+.2}% ± {:.2}% (exact law {:+.2}%)",
                g.mass,
                g.phi_mean,
                g.phi_variance,
                g.phi_variance_stderr,
                100.0 * g.variance_deviation,
                100.0 * g.variance_deviation_stderr,
                100.0 * g.variance_deviation_exact
            );
        }
        if s.motion == "moving" {
            eprintln!(
                "  T_kin = {:.4} (x {:.4}, y {:.4}, z {:.4}); <ρ> = {:.4}, δρ/ρ = {:.4}; <p> = {:.4}",
                s.kinetic_temperature,
                s.kinetic_temperature_xyz[0],
                s.kinetic_temperature_xyz[1],
                s.kinetic_temperature_xyz[2],
                s.density_mean,
                s.density_rel_std,
                s.pressure_mean
            );
        }
        eprintln!(
            "φ excursions refined: {}; solute change {:.1e}; hash {}",
            s.phi_out_of_bounds, s.solute_relative_change, s.trajectory_hash
        );
        if cfg.sim.lattices.iter().any(|l| l.wall.is_some()) {
            eprintln!(
                "  walls: {} crossings; solute through walls {:.6e}; solute balance error {:.1e}",
                s.wall_crossings, s.solute_through_walls, s.solute_balance_error
            );
        }
        if !s.events_fired.is_empty() {
            eprintln!("  {} events fired", s.events_fired.len());
        }
        eprintln!("wrote {} files to {}", files.len() + 1, out.display());
        for line in profile_listing(out, &outcome.profiles, &files) {
            eprintln!("  {line}");
        }
        if let Some(line) = trajectory_listing(cfg, frames) {
            eprintln!("  {line}");
        }
    }
    Ok(())
}
