//! Drive one run: build the simulation, equilibrate, sample, and collect what the outputs need.
//!
//! The loop lives here, not in the engine, so that the engine stays free of I/O and of clocks;
//! progress is reported through a callback the caller turns into a bar or log lines.

use crate::checkpoint::{self, Checkpoint, CheckpointError};
use crate::profile::{Profile, ProfileAccumulator, profile_names};
pub use crate::records::{Phase, ThermoRow, thermo_row};
pub use crate::state::{Averages, RunState};
use mesomix_config::EventTime;
use mesomix_config::RunConfig;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::integrate::StepError;
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::{Counters, SetupError, Simulation};
use mesomix_engine::spec::{Entropy, Scheme};
use mesomix_engine::stats::{GroupResult, PhiStats};
use mesomix_engine::theory::{GroupPrediction, GroupSize, eq31_variance, stationary_groups};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The φ statistics of one mass group so far, for a live progress line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhiProgress {
    /// Particle mass of the group.
    pub mass: f64,
    /// ⟨φ⟩ over the production samples so far.
    pub phi_mean: f64,
    /// Its standard error (correlated-series estimate; NaN with fewer than 8 samples).
    pub phi_mean_stderr: f64,
    /// ⟨φ²⟩ − ⟨φ⟩² so far.
    pub phi_variance: f64,
    /// Its standard error (NaN with fewer than 8 samples).
    pub phi_variance_stderr: f64,
    /// Eq. (31)'s variance φ̄(1 − φ̄) m_0/m for this mass.
    pub eq31_variance: f64,
}

/// The groups' φ statistics so far (empty before the first production sample).
fn phi_progress(st: &RunState, molecule_mass: f64) -> Vec<PhiProgress> {
    if st.stats.samples() == 0 {
        return Vec::new();
    }
    st.stats
        .results()
        .into_iter()
        .map(|g| PhiProgress {
            mass: g.mass,
            phi_mean: g.phi_mean,
            phi_mean_stderr: g.phi_mean_stderr,
            phi_variance: g.phi_variance,
            phi_variance_stderr: g.phi_variance_stderr,
            eq31_variance: eq31_variance(st.phi_bar, g.mass, molecule_mass),
        })
        .collect()
}

/// A progress report.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Current phase.
    pub phase: Phase,
    /// Steps done so far, both phases together.
    pub done: u64,
    /// Total steps of the run.
    pub total: u64,
    /// Steps done when this session started (the checkpoint's step for a restarted run, else
    /// 0): rates and ETAs are over `done − first` steps in `elapsed` seconds.
    pub first: u64,
    /// Seconds since the run started.
    pub elapsed: f64,
    /// `Some(i)`: this report says that event `i` (index into `SimSpec::events`) has just been
    /// applied, before step `done`; `None` for the regular progress reports.
    pub event: Option<usize>,
    /// The latest row of the thermodynamic log (for a live thermo line).
    pub thermo: Option<ThermoRow>,
    /// Per mass group, the φ statistics of the production samples so far (empty before the
    /// first; the live line of fixed-particle runs, whose thermo row has no motion).
    pub phi: Vec<PhiProgress>,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation could not be built.
    #[error("cannot set up the simulation")]
    Setup(#[from] SetupError),
    /// An observer (e.g. a trajectory writer) could not write its output.
    #[error(transparent)]
    Output(#[from] crate::files::OutputError),
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A restart that does not fit its checkpoint (different physics, nothing left to run).
    #[error("{0}")]
    Restart(String),
    /// Stopped on request (Ctrl-C / SIGTERM) before step `step`.
    #[error("stopped before step {step}{}", checkpoint.as_ref().map(|p| format!("; continue with --restart {}", p.display())).unwrap_or_default())]
    Interrupted {
        /// Steps done.
        step: u64,
        /// The checkpoint written, if any.
        checkpoint: Option<PathBuf>,
    },
    /// A step failed (instability, bounds).
    #[error("{error}")]
    Step {
        /// What went wrong.
        error: StepError,
        /// The particle state when the failure was detected, for a last frame.
        frame: Box<Particles>,
    },
}

/// Everything a finished run produced.
#[derive(Debug)]
pub struct RunOutcome {
    /// The run plan that was run (length, sampling, events).
    pub plan: mesomix_config::RunPlan,
    /// The final simulation state.
    pub sim: Simulation,
    /// Measured φ statistics per mass group.
    pub groups: Vec<GroupResult>,
    /// Predictions per group (same order): exact stationary law with the finite-system factor.
    pub predictions: Vec<GroupPrediction>,
    /// Eq. (31) variance per group, with φ̄ the overall solute mass fraction.
    pub eq31: Vec<f64>,
    /// Entropy used for the predictions (`stirling` stands in for the `paper` scheme).
    pub theory_entropy: Entropy,
    /// Total solute Σ m φ at the start.
    pub solute_initial: f64,
    /// Total fluid mass at the start.
    pub mass_initial: f64,
    /// Total fluid momentum at the start.
    pub momentum_initial: [f64; 3],
    /// Overall mass-weighted φ̄.
    pub phi_bar: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
    /// Run counters.
    pub counters: Counters,
    /// `trajectory_hash` of the final state.
    pub trajectory_hash: u64,
    /// Samples taken.
    pub samples: u64,
    /// Thermodynamic log (every `thermo_every` steps, production and equilibration).
    pub thermo: Vec<ThermoRow>,
    /// Time averages over production samples.
    pub averages: Averages,
    /// Events that fired: (index into `SimSpec::events`, step before which it was applied), in
    /// firing order.
    pub events_fired: Vec<(usize, u64)>,
    /// The binned profiles (`RunConfig::output.profiles`, same order).
    pub profiles: Vec<Profile>,
    /// Solute that entered the fluid through walls over the run (`Simulation::solute_through_walls`).
    pub solute_through_walls: f64,
    /// Fluid particles found across a wall plane over the run (`Counters::wall_crossings`).
    pub wall_crossings: u64,
    /// Step of the checkpoint the run continued from (`None`: a fresh run).
    pub restarted_from_step: Option<u64>,
}

/// The runner's state at the start of a fresh run.
fn fresh_state(cfg: &RunConfig, sim: &Simulation) -> RunState {
    let ps = sim.particles();
    let solute_initial = ps.solute();
    let mass_initial = ps.fluid_mass();
    let phi_bar = solute_initial / mass_initial;
    let m0 = cfg.sim.fluid.molecule_mass;
    // Histogram range: φ̄ ± 6σ of Eq. (31), inside [0, 1].
    let range = |m: f64| {
        let s = eq31_variance(phi_bar, m, m0).sqrt();
        ((phi_bar - 6.0 * s).max(0.0), (phi_bar + 6.0 * s).min(1.0))
    };
    RunState {
        stats: PhiStats::new(ps, cfg.output.histogram_bins, range),
        thermo: vec![thermo_row(sim)],
        averages: Averages::default(),
        profiles: cfg
            .output
            .profiles
            .iter()
            .zip(profile_names(&cfg.output.profiles))
            .map(|(s, name)| ProfileAccumulator::new(*s, name, cfg.sim.sim_box.lengths[s.axis]))
            .collect(),
        pending: (0..cfg.plan.events.len()).collect(),
        events_fired: Vec::new(),
        solute_initial,
        mass_initial,
        momentum_initial: ps.momentum(),
        phi_bar,
        wall_seconds: 0.0,
    }
}

/// Whether `cfg` may continue from checkpoint `c`: the same physics (only `run.steps` and
/// `[output]` may differ), the same `[[profile]]` tables (their accumulators continue), and the checkpoint not past the
/// run's end. Errors name the differing keys with both values.
pub fn check_restart(cfg: &RunConfig, c: &Checkpoint) -> Result<(), RunError> {
    let total = cfg.plan.equilibration_steps + cfg.plan.steps;
    let diffs = checkpoint::physics_differences(&c.resolved_config, &cfg.resolved);
    if !diffs.is_empty() {
        let list: Vec<String> = diffs
            .iter()
            .map(|(k, a, b)| format!("  {k}: {a} in the checkpoint, {b} now"))
            .collect();
        return Err(RunError::Restart(format!(
            "the configuration's physics differs from the checkpoint's (only run.steps and \
             [output] may change on restart):\n{}\nrun with the configuration the \
             checkpoint was written with",
            list.join("\n")
        )));
    }
    let specs: Vec<_> = c.run.profiles.iter().map(|p| *p.spec()).collect();
    if specs != cfg.output.profiles {
        return Err(RunError::Restart(
            "the [[profile]] tables differ from the checkpoint's (their accumulators continue); \
             keep the profiles of the run that wrote the checkpoint"
                .into(),
        ));
    }
    if c.step > total {
        return Err(RunError::Restart(format!(
            "the checkpoint is at step {}, beyond run.equilibration_steps + run.steps = {total}; \
             run.steps counts the whole run, so raise it above {} to continue",
            c.step,
            c.step.saturating_sub(cfg.plan.equilibration_steps)
        )));
    }
    if c.sim.counters.steps != c.step {
        return Err(RunError::Restart(format!(
            "the checkpoint's header says step {} but its state is at step {}",
            c.step, c.sim.counters.steps
        )));
    }
    Ok(())
}

/// The simulation and runner state of checkpoint `c`, checked against `cfg` ([`check_restart`]);
/// fired events are re-applied.
fn restore(cfg: &RunConfig, c: Checkpoint) -> Result<(Simulation, RunState), RunError> {
    check_restart(cfg, &c)?;
    let mut sim = Simulation::restore(cfg.sim.clone(), c.sim)?;
    for &(i, _) in &c.run.events_fired {
        let Some(event) = cfg.plan.events.get(i) else {
            return Err(RunError::Restart(format!(
                "the checkpoint fired event {i}, which the configuration does not have"
            )));
        };
        for a in &event.actions {
            sim.apply(a);
        }
    }
    Ok((sim, c.run))
}

/// The entropy whose exp(S) law is the prediction for a scheme (MODEL §4.4): the configured one
/// for `generic`; for `paper` (no closed form) the Stirling law it approximates.
pub fn theory_entropy(scheme: Scheme, entropy: Entropy) -> Entropy {
    match scheme {
        Scheme::Generic => entropy,
        Scheme::Paper => Entropy::Stirling,
    }
}

/// Run `cfg` to completion, reporting progress about `reports` times.
///
/// Events (`cfg.plan.events`) are applied between steps, each once, in input order among those
/// due at the same step: `EventTime::Step(n)` right before step n (counted from the start of the
/// run, equilibration included; 0 is before the first step), `EventTime::Time(t)` before the
/// first step whose start time `sim.time()` is ≥ t − 10⁻⁹Δt. An event due after the last step
/// never fires. Each firing is also reported through `progress` (with `event: Some(i)`).
///
/// The profiles (`cfg.output.profiles`) are sampled at every production sample, with the time
/// since the start of production (k·Δt after production step k).
pub fn run(
    cfg: &RunConfig,
    reports: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<RunOutcome, RunError> {
    run_with(cfg, |_| {}, reports, progress)
}

/// As [`run`], with `init` applied to the initial particles (see `Simulation::new_with`).
pub fn run_with(
    cfg: &RunConfig,
    init: impl FnOnce(&mut Particles),
    reports: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<RunOutcome, RunError> {
    run_with_observer(cfg, init, reports, progress, &mut |_, _, _| Ok(()))
}

/// What [`run_with_observer`] shows each state to: `(simulation, step, phase)`, where `step` is
/// the number of steps done since the start of the run (0 for the initial state) and `phase`
/// is the phase of the state (`Production` from step `equilibration_steps` on). An error stops
/// the run ([`RunError::Output`]).
pub type Observer<'a> =
    dyn FnMut(&Simulation, u64, Phase) -> Result<(), crate::files::OutputError> + 'a;

/// As [`run_with`], showing `observer` the initial state and the state after every step
/// (before the events due at that step are applied). Observers only read the state, so the
/// trajectory is the same with or without them.
pub fn run_with_observer(
    cfg: &RunConfig,
    init: impl FnOnce(&mut Particles),
    reports: u64,
    progress: &mut dyn FnMut(&Progress),
    observer: &mut Observer<'_>,
) -> Result<RunOutcome, RunError> {
    let opts = RunOptions {
        reports,
        ..RunOptions::default()
    };
    run_session(cfg, init, opts, progress, observer)
}

/// Where and how often a run writes its checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointPlan {
    /// The checkpoint file (replaced atomically each time).
    pub path: PathBuf,
    /// Steps between checkpoints (0: only at the end and when stopped).
    pub every: u64,
}

/// How [`run_session`] runs: progress, checkpoints, restart, stop request.
#[derive(Debug, Default)]
pub struct RunOptions<'a> {
    /// About how many progress reports over the run.
    pub reports: u64,
    /// Write checkpoints (every `every` steps, at the end, and when stopped).
    pub checkpoint: Option<CheckpointPlan>,
    /// Continue from this checkpoint instead of the initial state (`init` is then not used).
    pub restart: Option<Checkpoint>,
    /// Checked between steps: when set, the run writes a checkpoint (if planned) and stops with
    /// [`RunError::Interrupted`] (Ctrl-C / SIGTERM).
    pub stop: Option<&'a AtomicBool>,
}

/// The general runner: [`run_with_observer`] plus checkpoints, restart and a stop request
/// (see [`RunOptions`]). A restarted run continues at the checkpoint's step up to
/// `equilibration_steps + steps` of `cfg`, which must fit the checkpoint ([`check_restart`]); the observer is not shown the restored state (the run that
/// wrote the checkpoint showed it), so trajectories of the two runs concatenate exactly.
pub fn run_session(
    cfg: &RunConfig,
    init: impl FnOnce(&mut Particles),
    opts: RunOptions<'_>,
    progress: &mut dyn FnMut(&Progress),
    observer: &mut Observer<'_>,
) -> Result<RunOutcome, RunError> {
    let run = cfg.sim.run;
    let plan = &cfg.plan;
    let total = plan.equilibration_steps + plan.steps;
    let m0 = cfg.sim.fluid.molecule_mass;
    let restarted_from_step = opts.restart.as_ref().map(|c| c.step);
    let restarted = restarted_from_step.is_some();
    let (mut sim, mut st) = match opts.restart {
        Some(c) => restore(cfg, c)?,
        None => {
            let sim = Simulation::new_with(cfg.sim.clone(), init)?;
            let st = fresh_state(cfg, &sim);
            (sim, st)
        }
    };
    let first = sim.counters().steps;
    let every = (total / opts.reports.max(1)).max(1);
    // At most ~5000 thermo rows, on sampling steps.
    let thermo_every = plan.sample_every * (total / plan.sample_every / 5000).max(1);
    let phase_of = |step: u64| {
        if step < plan.equilibration_steps {
            Phase::Equilibration
        } else {
            Phase::Production
        }
    };
    if !restarted {
        observer(&sim, 0, phase_of(0))?;
    }
    let save = |sim: &Simulation, st: &RunState, elapsed: f64| -> Result<(), RunError> {
        if let Some(plan) = &opts.checkpoint {
            log::debug!(
                "checkpoint at step {} → {}",
                sim.counters().steps,
                plan.path.display()
            );
            let mut run = st.clone();
            run.wall_seconds += elapsed;
            checkpoint::write_atomic(
                &plan.path,
                &Checkpoint {
                    program_version: env!("CARGO_PKG_VERSION").to_owned(),
                    resolved_config: cfg.resolved.clone(),
                    step: sim.counters().steps,
                    sim: sim.state(),
                    run,
                },
            )?;
        }
        Ok(())
    };
    let events = &cfg.plan.events;
    let start = Instant::now();
    for done in first..total {
        if opts.stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
            save(&sim, &st, start.elapsed().as_secs_f64())?;
            return Err(RunError::Interrupted {
                step: done,
                checkpoint: opts.checkpoint.as_ref().map(|p| p.path.clone()),
            });
        }
        let phase = phase_of(done);
        if done.is_multiple_of(every) {
            progress(&Progress {
                phase,
                done,
                total,
                first,
                elapsed: start.elapsed().as_secs_f64(),
                event: None,
                thermo: st.thermo.last().copied(),
                phi: phi_progress(&st, m0),
            });
        }
        if !st.pending.is_empty() {
            let now = sim.time();
            let mut k = 0;
            while k < st.pending.len() {
                let i = st.pending[k];
                let due = match events[i].at {
                    EventTime::Step(n) => done >= n,
                    EventTime::Time(t) => now >= t - 1e-9 * run.dt,
                };
                if !due {
                    k += 1;
                    continue;
                }
                st.pending.remove(k);
                for a in &events[i].actions {
                    sim.apply(a);
                }
                st.events_fired.push((i, done));
                progress(&Progress {
                    phase,
                    done,
                    total,
                    first,
                    elapsed: start.elapsed().as_secs_f64(),
                    event: Some(i),
                    thermo: st.thermo.last().copied(),
                    phi: Vec::new(),
                });
            }
        }
        if let Err(error) = sim.step() {
            return Err(RunError::Step {
                error,
                frame: Box::new(sim.particles().clone()),
            });
        }
        let k = done + 1;
        observer(&sim, k, phase_of(k))?;
        if k.is_multiple_of(thermo_every) {
            st.thermo.push(thermo_row(&sim));
        }
        if phase == Phase::Production {
            let k = done + 1 - plan.equilibration_steps;
            if k.is_multiple_of(plan.sample_every) {
                st.stats.sample(sim.particles());
                st.averages.add(&thermo_row(&sim));
                let t = k as f64 * run.dt;
                for p in &mut st.profiles {
                    p.sample(sim.particles(), t);
                }
            }
        }
        if let Some(plan) = &opts.checkpoint
            && plan.every > 0
            && k.is_multiple_of(plan.every)
            && k < total
        {
            save(&sim, &st, start.elapsed().as_secs_f64())?;
        }
    }
    save(&sim, &st, start.elapsed().as_secs_f64())?;
    let phi_last = phi_progress(&st, m0);
    let RunState {
        stats,
        thermo,
        averages,
        profiles,
        events_fired,
        solute_initial,
        mass_initial,
        momentum_initial,
        phi_bar,
        wall_seconds: wall_before,
        ..
    } = st;
    let wall_seconds = wall_before + start.elapsed().as_secs_f64();
    progress(&Progress {
        phase: Phase::Production,
        done: total,
        total,
        first,
        elapsed: wall_seconds,
        event: None,
        thermo: thermo.last().copied(),
        phi: phi_last,
    });
    let t_end = plan.steps as f64 * run.dt;
    let profiles = profiles.into_iter().map(|p| p.finish(t_end)).collect();

    let groups = stats.results();
    let sizes: Vec<GroupSize> = groups
        .iter()
        .map(|g| GroupSize {
            mass: g.mass,
            count: g.count,
        })
        .collect();
    let th_entropy = cfg
        .sim
        .solute
        .map(|s| theory_entropy(s.scheme, s.entropy))
        .unwrap_or(Entropy::Binomial);
    let predictions = stationary_groups(th_entropy, m0, &sizes, solute_initial);
    let eq31 = groups
        .iter()
        .map(|g| eq31_variance(phi_bar, g.mass, m0))
        .collect();
    Ok(RunOutcome {
        plan: cfg.plan.clone(),
        trajectory_hash: trajectory_hash(sim.particles()),
        counters: sim.counters(),
        events_fired,
        profiles,
        solute_through_walls: sim.solute_through_walls(),
        wall_crossings: sim.counters().wall_crossings,
        restarted_from_step,
        samples: stats.samples(),
        thermo,
        averages: averages.finish(),
        sim,
        groups,
        predictions,
        eq31,
        theory_entropy: th_entropy,
        solute_initial,
        mass_initial,
        momentum_initial,
        phi_bar,
        wall_seconds,
    })
}
