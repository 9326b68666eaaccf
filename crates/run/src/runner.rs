//! Drive one run: build the simulation, equilibrate, sample, and collect what the outputs need.
//!
//! The loop lives here, in [`Run`], not in the engine, so that the engine stays free of I/O and
//! of clocks; progress is reported through a callback the caller turns into a bar or log lines.
//! [`run_session`] and its wrappers run a whole plan in one call; a caller that samples between
//! phases, or interleaves runs, advances a [`Run`] itself.

use crate::checkpoint::{self, Checkpoint, CheckpointError};
use crate::profile::{Profile, ProfileAccumulator, profile_names};
pub use crate::records::{Phase, ThermoRow, tally_thermo, thermo_from, thermo_row};
pub use crate::state::{Averages, RunState, ThermoEstimates, ThermoSeries};
use mesomix_config::EventTime;
use mesomix_config::RunConfig;
use mesomix_engine::comm::Comm;
use mesomix_engine::exact::{Tally, TallyReader};
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::integrate::StepError;
use mesomix_engine::particles::{Kind, Particles};
use mesomix_engine::sim::{Counters, SetupError, Simulation};
use mesomix_engine::spec::{Entropy, Scheme};
use mesomix_engine::stats::{GroupResult, PhiStats};
use mesomix_engine::theory::{GroupPrediction, GroupSize, eq31_variance, stationary_groups};
use std::path::PathBuf;
use std::sync::Arc;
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
    /// [`Run::advance`] was asked for more steps than the plan has left.
    #[error(
        "cannot advance {steps} steps from step {step}: the run ends at step {total} \
         (run.equilibration_steps + run.steps), {} steps on; raise run.steps for a longer run",
        total.saturating_sub(*step)
    )]
    Beyond {
        /// Steps done.
        step: u64,
        /// Steps asked for.
        steps: u64,
        /// Steps of the whole run.
        total: u64,
    },
    /// [`Run::finish`] before the end of the plan.
    #[error(
        "the run is at step {step} of {total}: advance the remaining {} steps before finishing it",
        total.saturating_sub(*step)
    )]
    Unfinished {
        /// Steps done.
        step: u64,
        /// Steps of the whole run.
        total: u64,
    },
    /// A run whose step failed was asked to go on (its state is that of the failure).
    #[error("step {step} of this run failed; it cannot go on")]
    Failed {
        /// The step that failed (steps done before it).
        step: u64,
    },
    /// A decomposed run: rank 0 could not write an output or a checkpoint (its own error says
    /// what), so the other ranks stop with it.
    #[error("rank 0 could not write the run's outputs; its message says why")]
    OnRankZero,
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
    /// Their error bars and the check that production was stationary.
    pub estimates: ThermoEstimates,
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
    /// The whole system at the end (summed in tag order: the same for any decomposition).
    pub last: FinalState,
    /// Ranks of the run (1: one process).
    pub ranks: usize,
}

/// The whole system's particles at the end of a run, summed in tag order (on rank 0 of a
/// decomposed run, from the gathered particles).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FinalState {
    /// Particles, walls included.
    pub particles: usize,
    /// Fluid particles.
    pub fluid: usize,
    /// Σ m φ over the fluid.
    pub solute: f64,
    /// Σ m over the fluid.
    pub mass: f64,
    /// Σ m v over the fluid.
    pub momentum: [f64; 3],
    /// Σ m |v| over the fluid (the scale of momentum round-off).
    pub momentum_scale: f64,
    /// Pairs in the lists, over all ranks (a pair across two subdomains counts on both).
    pub pairs: u64,
}

/// What a frame writer does for [`Run`]: say when a frame is due and write the whole system's
/// particles then. A decomposed run gathers its particles on rank 0 only when a frame is due,
/// and only rank 0 writes.
pub trait FrameSink: std::fmt::Debug + Send {
    /// Whether a frame is due after `step` steps in `phase`.
    fn due(&self, step: u64, phase: Phase) -> bool;
    /// Write the frame of `particles` (the whole system, any storage order) at `time`.
    fn write(
        &mut self,
        particles: &Particles,
        time: f64,
        step: u64,
    ) -> Result<(), crate::files::OutputError>;
}

/// A borrowed sink (the caller keeps the writer and reads it after the run).
impl<T: FrameSink + ?Sized> FrameSink for &mut T {
    fn due(&self, step: u64, phase: Phase) -> bool {
        (**self).due(step, phase)
    }
    fn write(
        &mut self,
        particles: &Particles,
        time: f64,
        step: u64,
    ) -> Result<(), crate::files::OutputError> {
        (**self).write(particles, time, step)
    }
}

impl FrameSink for crate::trajectory::TrajectoryWriter {
    fn due(&self, step: u64, phase: Phase) -> bool {
        crate::trajectory::TrajectoryWriter::due(self, step, phase)
    }
    fn write(
        &mut self,
        particles: &Particles,
        time: f64,
        step: u64,
    ) -> Result<(), crate::files::OutputError> {
        self.write_frame(particles, time, step)
    }
}

/// Open the slots of the whole system's totals in `tally` and add the first `owned` particles
/// of `ps` (a rank's own) to them: over the fluid Σ m φ, Σ m, Σ m v, Σ m |v|; the particles and
/// the fluid particles. Exact sums: the same bits for any decomposition. [`Totals::read`] reads
/// them back.
fn tally_totals(ps: &Particles, owned: usize, tally: &mut Tally) {
    let s = tally.open_sums(6);
    let c = tally.open_counts(2);
    tally.counts[c] += owned as u64;
    for i in 0..owned {
        if ps.kind[i] != Kind::Fluid {
            continue;
        }
        let (m, v) = (ps.mass[i], ps.vel[i]);
        tally.sums[s].add(m * ps.phi[i]);
        tally.sums[s + 1].add(m);
        for (slot, vk) in tally.sums[s + 2..s + 5].iter_mut().zip(v) {
            slot.add(m * vk);
        }
        tally.sums[s + 5].add(m * v.iter().map(|x| x * x).sum::<f64>().sqrt());
        tally.counts[c + 1] += 1;
    }
}

/// The whole system's totals, from the slots [`tally_totals`] opened.
#[derive(Debug, Clone, Copy)]
struct Totals {
    solute: f64,
    mass: f64,
    momentum: [f64; 3],
    momentum_scale: f64,
    particles: usize,
    fluid: usize,
}

impl Totals {
    /// Read the slots of [`tally_totals`] (after the reduction).
    fn read(r: &mut TallyReader<'_>) -> Self {
        let (solute, mass) = (r.sum(), r.sum());
        let momentum = std::array::from_fn(|_| r.sum());
        let momentum_scale = r.sum();
        Self {
            solute,
            mass,
            momentum,
            momentum_scale,
            particles: r.count() as usize,
            fluid: r.count() as usize,
        }
    }

    /// The totals of `sim`'s whole system now (collective in a decomposed run).
    fn of(sim: &Simulation) -> Self {
        let ps = sim.particles();
        let mut tally = Tally::new();
        tally_totals(ps, sim.comm().owned().unwrap_or(ps.len()), &mut tally);
        sim.comm().sum_tally(&mut tally);
        Self::read(&mut TallyReader::new(&tally))
    }
}

/// The runner's state at the start of a fresh run of `sim` (collective in a decomposed run:
/// every rank keeps the same statistics, summed over the ranks, and rank 0 writes them).
fn fresh_state(cfg: &RunConfig, sim: &Simulation) -> RunState {
    let totals = Totals::of(sim);
    let phi_bar = totals.solute / totals.mass;
    let m0 = cfg.sim.fluid.molecule_mass;
    // Histogram range: φ̄ ± 6σ of Eq. (31), inside [0, 1].
    let range = |m: f64| {
        let s = eq31_variance(phi_bar, m, m0).sqrt();
        ((phi_bar - 6.0 * s).max(0.0), (phi_bar + 6.0 * s).min(1.0))
    };
    let ps = sim.particles();
    let owned = sim.comm().owned().unwrap_or(ps.len());
    let masses = mesomix_engine::stats::new_masses(ps, owned, &[], sim.comm());
    RunState {
        stats: PhiStats::with_masses(&masses, cfg.output.histogram_bins, range),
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
        solute_initial: totals.solute,
        mass_initial: totals.mass,
        momentum_initial: totals.momentum,
        phi_bar,
        series: ThermoSeries::default(),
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
fn restore(
    cfg: &RunConfig,
    c: Checkpoint,
    comm: Option<Arc<dyn Comm>>,
) -> Result<(Simulation, RunState), RunError> {
    check_restart(cfg, &c)?;
    let mut sim = match comm {
        Some(comm) => Simulation::restore_decomposed(cfg.sim.clone(), c.sim, comm)?,
        None => Simulation::restore(cfg.sim.clone(), c.sim)?,
    };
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

/// How a [`Run`] (and so [`run_session`]) runs: progress, checkpoints, restart, stop request.
#[derive(Debug, Default)]
pub struct RunOptions<'a> {
    /// About how many progress reports over the run.
    pub reports: u64,
    /// Write checkpoints (every `every` steps, at the end, and when stopped).
    pub checkpoint: Option<CheckpointPlan>,
    /// Continue from this checkpoint instead of the initial state (`init` is then not used).
    pub restart: Option<Checkpoint>,
    /// Checked between steps: when set, the run writes a checkpoint (if planned) and stops with
    /// [`RunError::Interrupted`] (Ctrl-C / SIGTERM). In a decomposed run, set on any rank stops
    /// every rank at the same step.
    pub stop: Option<&'a AtomicBool>,
    /// Trajectory frames, written on their triggers from the whole system's particles (in a
    /// decomposed run gathered on rank 0, which alone writes).
    pub frames: Option<Box<dyn FrameSink + 'a>>,
    /// One rank of a decomposed run (issue #18): the simulation is
    /// `Simulation::new_decomposed` (or `restore_decomposed`) with this comm, `init` is not
    /// applied, and the statistics, outputs and checkpoints are rank 0's, from the particles of
    /// every rank gathered in tag order — the same numbers, bit for bit, as one process gives.
    /// Every rank makes the same calls on its `Run`.
    pub comm: Option<Arc<dyn Comm>>,
}

/// The general runner: [`run_with_observer`] plus checkpoints, restart and a stop request
/// (see [`RunOptions`]). A restarted run continues at the checkpoint's step up to
/// `equilibration_steps + steps` of `cfg`, which must fit the checkpoint ([`check_restart`]); the
/// observer is not shown the restored state (the run that wrote the checkpoint showed it), so
/// trajectories of the two runs concatenate exactly.
///
/// It is [`Run::new`], one [`Run::advance`] over the remaining steps and [`Run::finish`].
pub fn run_session(
    cfg: &RunConfig,
    init: impl FnOnce(&mut Particles),
    opts: RunOptions<'_>,
    progress: &mut dyn FnMut(&Progress),
    observer: &mut Observer<'_>,
) -> Result<RunOutcome, RunError> {
    let mut run = Run::new(cfg, init, opts)?;
    run.advance(run.remaining(), progress, observer)?;
    run.finish()
}

/// A run in progress: the simulation of a configuration with the runner's bookkeeping around
/// it, advanced in as many calls as the caller likes.
///
/// This is the one step loop of mesomix: [`run_session`] (and so the CLI) advances it once over
/// the whole plan, the validations advance it phase by phase and sample the states through their
/// observers, and a caller that interleaves several runs (a timing comparison) advances each in
/// turn. Per step, [`Run::advance`] does what the run plan asks (see [`run`] for the event and
/// sampling rules): the stop request, the progress report, the events due, `Simulation::step`,
/// the thermo row, the production sample (φ statistics, averages, profiles), the observer and
/// the periodic checkpoint. Splitting a run into several `advance` calls gives the same
/// trajectory and the same outcome as one call.
///
/// The run's length is its plan's, `equilibration_steps + steps`: `advance` refuses to go past
/// it ([`RunError::Beyond`]; raise `run.steps` for a longer run), and [`Run::finish`] wants it
/// reached ([`RunError::Unfinished`]). The lifetime is that of the stop flag in [`RunOptions`]
/// (`Run<'static>` without one).
#[derive(Debug)]
pub struct Run<'a> {
    /// The configuration run (owned: the run outlives the caller's borrow).
    cfg: RunConfig,
    sim: Simulation,
    st: RunState,
    checkpoint: Option<CheckpointPlan>,
    stop: Option<&'a AtomicBool>,
    /// Steps done when this session started (the checkpoint's step of a restart, else 0).
    first: u64,
    /// Steps of the whole run, `equilibration_steps + steps`.
    total: u64,
    /// Steps between progress reports.
    report_every: u64,
    /// Steps between thermo rows.
    thermo_every: u64,
    restarted_from_step: Option<u64>,
    /// Whether the observer has been shown the initial state (true from the start for a restart).
    shown_initial: bool,
    /// Wall-clock seconds spent in `advance` and `finish` by this session so far.
    seconds: f64,
    /// `Some(step)`: step `step` failed, and the state is that of the failure.
    failed: Option<u64>,
    frames: Option<Box<dyn FrameSink + 'a>>,
    /// What the statistics read: the whole system's particles in tag order.
    view: View,
}

/// The whole system's particles, for what reads them all at once (frames, the final hash): the
/// store itself in one process, the particles of every rank gathered on rank 0 in a decomposed
/// run (the statistics do not need it: each rank sums its own, [`Run::record`]).
#[derive(Debug, Default)]
struct View {
    /// A decomposed run's gathered particles (rank 0; empty elsewhere and in one process).
    gathered: Particles,
    /// Steps done when the view was last refreshed.
    at: Option<u64>,
    /// Whether this rank holds the view (one process, or rank 0).
    here: bool,
}

impl View {
    /// Bring the view to the state of `sim` (collective in a decomposed run); whether this rank
    /// holds it.
    fn refresh(&mut self, sim: &Simulation) -> bool {
        let step = sim.counters().steps;
        if self.at == Some(step) {
            return self.here;
        }
        self.at = Some(step);
        if sim.comm().ranks() == 1 {
            self.here = true;
        } else {
            self.gathered.truncate(0);
            self.here = sim.gather_particles_into(&mut self.gathered);
        }
        self.here
    }

    /// Forget the view (the state changed between steps: an event, an impulse).
    fn invalidate(&mut self) {
        self.at = None;
    }

    /// The whole system's particles, in any storage order (after a [`View::refresh`] that
    /// returned true).
    fn get<'s>(&'s self, sim: &'s Simulation) -> &'s Particles {
        if sim.comm().ranks() == 1 {
            sim.particles()
        } else {
            &self.gathered
        }
    }
}

impl<'a> Run<'a> {
    /// Build the run of `cfg`: its simulation with `init` applied to the initial particles (see
    /// `Simulation::new_with`), or, with `opts.restart`, the state of that checkpoint (checked
    /// against `cfg` by [`check_restart`]; its fired events are re-applied and `init` is not
    /// used). No step is taken.
    pub fn new(
        cfg: &RunConfig,
        init: impl FnOnce(&mut Particles),
        opts: RunOptions<'a>,
    ) -> Result<Self, RunError> {
        let plan = &cfg.plan;
        let total = plan.total_steps();
        let restarted_from_step = opts.restart.as_ref().map(|c| c.step);
        let (sim, st) = match opts.restart {
            Some(c) => restore(cfg, c, opts.comm)?,
            None => {
                let sim = match opts.comm {
                    Some(comm) => Simulation::new_decomposed(cfg.sim.clone(), comm)?,
                    None => Simulation::new_with(cfg.sim.clone(), init)?,
                };
                let st = fresh_state(cfg, &sim);
                (sim, st)
            }
        };
        Ok(Self {
            first: sim.counters().steps,
            total,
            report_every: (total / opts.reports.max(1)).max(1),
            // At most ~5000 thermo rows, on sampling steps.
            thermo_every: plan.sample_every * (total / plan.sample_every / 5000).max(1),
            shown_initial: restarted_from_step.is_some(),
            restarted_from_step,
            checkpoint: opts.checkpoint,
            stop: opts.stop,
            cfg: cfg.clone(),
            sim,
            st,
            seconds: 0.0,
            failed: None,
            frames: opts.frames,
            view: View::default(),
        })
    }

    /// The simulation now (read-only: what the run does to it goes through the run).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The configuration being run.
    pub fn config(&self) -> &RunConfig {
        &self.cfg
    }

    /// The runner's accumulators so far (statistics, thermo log, profiles, events fired).
    pub fn state(&self) -> &RunState {
        &self.st
    }

    /// Steps done since the start of the run (a restarted run counts the steps before its
    /// checkpoint).
    pub fn steps_done(&self) -> u64 {
        self.sim.counters().steps
    }

    /// Steps of the whole run, `equilibration_steps + steps` of the plan.
    pub fn total_steps(&self) -> u64 {
        self.total
    }

    /// Steps left to the end of the plan.
    pub fn remaining(&self) -> u64 {
        self.total.saturating_sub(self.steps_done())
    }

    /// Simulated time now (`steps_done() × Δt`).
    pub fn time(&self) -> f64 {
        self.sim.time()
    }

    /// The phase of the current state, as the observer is told it: `Production` from
    /// `equilibration_steps` steps on.
    pub fn phase(&self) -> Phase {
        self.phase_of(self.steps_done())
    }

    fn phase_of(&self, step: u64) -> Phase {
        if step < self.cfg.plan.equilibration_steps {
            Phase::Equilibration
        } else {
            Phase::Production
        }
    }

    /// Add the velocity field `f(position)` to every fluid particle now, between steps
    /// (`Simulation::add_velocity_field`: an impulse whose relaxation a validation follows).
    /// Unlike an event it is not part of the configuration: a checkpoint written later holds the
    /// changed velocities, but a restart from an earlier checkpoint does not repeat it.
    pub fn add_velocity_field(&mut self, f: impl Fn([f64; 3]) -> [f64; 3]) {
        self.sim.add_velocity_field(f);
        self.view.invalidate();
    }

    /// Set the fluid particles' φ now, between steps, in tag order (`Simulation::set_fluid_phi`:
    /// checked first, nothing changed on an error). Like [`Run::add_velocity_field`], not part
    /// of the configuration: a checkpoint written later holds the new values.
    pub fn set_fluid_phi(&mut self, phi: &[f64]) -> Result<(), mesomix_engine::sim::SetStateError> {
        self.sim.set_fluid_phi(phi)?;
        self.view.invalidate();
        Ok(())
    }

    /// Set the fluid particles' velocities now, between steps, in tag order
    /// (`Simulation::set_fluid_velocities`; as [`Run::set_fluid_phi`]).
    pub fn set_fluid_velocities(
        &mut self,
        vel: &[[f64; 3]],
    ) -> Result<(), mesomix_engine::sim::SetStateError> {
        self.sim.set_fluid_velocities(vel)?;
        self.view.invalidate();
        Ok(())
    }

    /// Whether this process keeps the run's statistics and writes its outputs: rank 0 of a
    /// decomposed run, and a run in one process.
    pub fn is_root(&self) -> bool {
        self.sim.comm().rank() == 0
    }

    /// In a decomposed run, every rank learns whether rank 0's `result` failed: rank 0 returns
    /// its error, the others [`RunError::OnRankZero`]. One process: `result`. Collective.
    fn together(&self, result: Result<(), RunError>) -> Result<(), RunError> {
        if self.sim.comm().ranks() == 1 {
            return result;
        }
        if self.sim.comm().any(result.is_err()) {
            result?;
            return Err(RunError::OnRankZero);
        }
        Ok(())
    }

    /// Seconds of stepping of this session: the earlier calls' and the current call's since
    /// `t0` (what the progress reports' rates are over).
    fn session_seconds(&self, t0: Instant) -> f64 {
        self.seconds + t0.elapsed().as_secs_f64()
    }

    /// Seconds of stepping of the whole run: this session's and those before the checkpoint of
    /// a restart.
    fn elapsed(&self, t0: Instant) -> f64 {
        self.st.wall_seconds + self.session_seconds(t0)
    }

    /// Take `steps` more steps (0 is allowed), reporting progress through `progress` and
    /// showing `observer` the state after each step (`(simulation, steps done, phase)`, after
    /// the sampling of that step and before the events due at the next). The first call of a
    /// fresh run shows it the initial state (step 0) first.
    ///
    /// Events, sampling, thermo rows and profiles follow the plan as in [`run`]; checkpoints are
    /// written every `checkpoint.every` steps (not at the end of the run: that one is
    /// [`Run::finish`]'s). When the call reaches the end of the plan it sends the closing
    /// progress report (`done == total`).
    ///
    /// Errors: [`RunError::Beyond`] when the plan ends before `steps` more (nothing is done);
    /// [`RunError::Interrupted`] on the stop request, before a step, after writing a checkpoint
    /// (if planned; the run may be advanced again); [`RunError::Step`] when a step fails (the
    /// run then refuses to go on, [`RunError::Failed`]); an observer's or a checkpoint's error
    /// (the step is done and counted; the run may go on).
    pub fn advance(
        &mut self,
        steps: u64,
        progress: &mut dyn FnMut(&Progress),
        observer: &mut Observer<'_>,
    ) -> Result<(), RunError> {
        if let Some(step) = self.failed {
            return Err(RunError::Failed { step });
        }
        let done = self.steps_done();
        let end = done.saturating_add(steps);
        if end > self.total {
            return Err(RunError::Beyond {
                step: done,
                steps,
                total: self.total,
            });
        }
        let t0 = Instant::now();
        let result = self.advance_to(end, t0, progress, observer);
        self.seconds += t0.elapsed().as_secs_f64();
        result
    }

    /// The loop of [`Run::advance`], up to `end` steps done; `t0` is the call's start.
    fn advance_to(
        &mut self,
        end: u64,
        t0: Instant,
        progress: &mut dyn FnMut(&Progress),
        observer: &mut Observer<'_>,
    ) -> Result<(), RunError> {
        let (total, first) = (self.total, self.first);
        let m0 = self.cfg.sim.fluid.molecule_mass;
        let dt = self.cfg.sim.run.dt;
        if !self.shown_initial {
            self.shown_initial = true;
            observer(&self.sim, 0, self.phase_of(0))?;
            let r = self.write_frame(0);
            self.together(r)?;
        }
        let decomposed = self.sim.comm().ranks() > 1;
        for done in self.steps_done()..end {
            let stop = self.stop.is_some_and(|s| s.load(Ordering::SeqCst));
            if (decomposed && self.sim.comm().any(stop)) || (!decomposed && stop) {
                self.save(self.elapsed(t0))?;
                return Err(RunError::Interrupted {
                    step: done,
                    checkpoint: self.checkpoint.as_ref().map(|p| p.path.clone()),
                });
            }
            let phase = self.phase_of(done);
            if done.is_multiple_of(self.report_every) {
                progress(&Progress {
                    phase,
                    done,
                    total,
                    first,
                    elapsed: self.session_seconds(t0),
                    event: None,
                    thermo: self.st.thermo.last().copied(),
                    phi: phi_progress(&self.st, m0),
                });
            }
            if !self.st.pending.is_empty() {
                let events = &self.cfg.plan.events;
                let now = self.sim.time();
                let mut k = 0;
                while k < self.st.pending.len() {
                    let i = self.st.pending[k];
                    let due = match events[i].at {
                        EventTime::Step(n) => done >= n,
                        EventTime::Time(t) => now >= t - 1e-9 * dt,
                    };
                    if !due {
                        k += 1;
                        continue;
                    }
                    self.st.pending.remove(k);
                    for a in &events[i].actions {
                        self.sim.apply(a);
                    }
                    self.view.invalidate();
                    self.st.events_fired.push((i, done));
                    progress(&Progress {
                        phase,
                        done,
                        total,
                        first,
                        elapsed: self.session_seconds(t0),
                        event: Some(i),
                        thermo: self.st.thermo.last().copied(),
                        phi: Vec::new(),
                    });
                }
            }
            if let Err(error) = self.sim.step() {
                self.failed = Some(done);
                // (Every rank of a decomposed run fails at the same step: the frame is gathered.)
                let mut frame = Particles::new();
                self.sim.gather_particles_into(&mut frame);
                return Err(RunError::Step {
                    error,
                    frame: Box::new(frame),
                });
            }
            let k = done + 1;
            let thermo = k.is_multiple_of(self.thermo_every);
            let plan = &self.cfg.plan;
            let sample = phase == Phase::Production
                && (k - plan.equilibration_steps).is_multiple_of(plan.sample_every);
            if thermo || sample {
                self.record(k, thermo, sample);
            }
            // The observer after the bookkeeping: an observer only reads the state, so the
            // order changes nothing, and an observer's error leaves the step fully counted.
            observer(&self.sim, k, self.phase_of(k))?;
            let r = self.write_frame(k);
            self.together(r)?;
            if let Some(plan) = &self.checkpoint
                && plan.every > 0
                && k.is_multiple_of(plan.every)
                && k < total
            {
                self.save(self.elapsed(t0))?;
            }
        }
        if end == total {
            progress(&Progress {
                phase: Phase::Production,
                done: total,
                total,
                first,
                elapsed: self.elapsed(t0),
                event: None,
                thermo: self.st.thermo.last().copied(),
                phi: phi_progress(&self.st, m0),
            });
        }
        Ok(())
    }

    /// The bookkeeping after `k` steps: the thermo row (with `thermo`) and the production
    /// sample (with `sample`: φ statistics, averages, profiles). Each rank sums its own
    /// particles into one tally, reduced over the ranks in one message (collective in a
    /// decomposed run): every rank keeps the same statistics, the one-process bits.
    fn record(&mut self, k: u64, thermo: bool, sample: bool) {
        let (sim, st) = (&self.sim, &mut self.st);
        let ps = sim.particles();
        let comm = sim.comm();
        let owned = comm.owned().unwrap_or(ps.len());
        let eos = &self.cfg.sim.fluid.eos;
        let moving = self.cfg.sim.run.motion == mesomix_engine::spec::Motion::Moving;
        let mut tally = Tally::new();
        tally_thermo(ps, owned, eos, moving, &mut tally);
        if sample {
            st.stats.tally(ps, owned, &mut tally);
            for p in &mut st.profiles {
                p.prepare(ps, owned, comm);
                p.tally(ps, owned, &mut tally);
            }
        }
        comm.sum_tally(&mut tally);
        let mut r = TallyReader::new(&tally);
        let row = thermo_from(&mut r, eos, k, sim.time());
        if thermo {
            st.thermo.push(row);
        }
        if sample {
            st.stats.add(&mut r);
            st.averages.add(&row);
            st.series.add(&row);
            let t = (k - self.cfg.plan.equilibration_steps) as f64 * self.cfg.sim.run.dt;
            for p in &mut st.profiles {
                p.add(&mut r, t);
            }
        }
    }

    /// The frames due after `step` steps, if any (collective in a decomposed run: the
    /// particles are gathered on rank 0, which writes).
    fn write_frame(&mut self, step: u64) -> Result<(), RunError> {
        let phase = self.phase_of(step);
        let Some(frames) = self.frames.as_deref_mut() else {
            return Ok(());
        };
        if !frames.due(step, phase) || !self.view.refresh(&self.sim) {
            return Ok(());
        }
        let ps = self.view.get(&self.sim);
        frames.write(ps, self.sim.time(), step)?;
        Ok(())
    }

    /// Write the checkpoint, if planned, with `elapsed` seconds of stepping so far (a decomposed
    /// run: the state gathered on rank 0 in tag order, which writes it; collective).
    fn save(&self, elapsed: f64) -> Result<(), RunError> {
        match &self.checkpoint {
            None => Ok(()),
            Some(plan) => self.checkpoint_to(&plan.path, elapsed),
        }
    }

    /// Write a checkpoint of the run now to `path` (atomically: a temporary file, then renamed),
    /// from which a run of the same configuration continues bit for bit (`RunOptions::restart`).
    /// Collective in a decomposed run (rank 0 writes).
    pub fn write_checkpoint(&self, path: &std::path::Path) -> Result<(), RunError> {
        self.checkpoint_to(path, self.st.wall_seconds + self.seconds)
    }

    /// The checkpoint of the state now, with `elapsed` seconds of stepping, written to `path`.
    fn checkpoint_to(&self, path: &std::path::Path, elapsed: f64) -> Result<(), RunError> {
        // One process writes from its store in place; a decomposed run gathers the state on
        // rank 0 (in tag order), which writes it.
        let gathered = if self.sim.comm().ranks() == 1 {
            None
        } else {
            self.sim.gather_state()
        };
        let sim = match &gathered {
            Some(state) => Some(state.as_ref()),
            None if self.sim.comm().ranks() == 1 => Some(self.sim.state_ref()),
            None => None,
        };
        let result = match sim {
            None => Ok(()),
            Some(sim) => {
                log::debug!(
                    "checkpoint at step {} → {}",
                    self.sim.counters().steps,
                    path.display()
                );
                let mut run = self.st.clone();
                run.wall_seconds = elapsed;
                checkpoint::write_atomic_ref(
                    path,
                    &checkpoint::CheckpointRef {
                        program_version: env!("CARGO_PKG_VERSION"),
                        resolved_config: &self.cfg.resolved,
                        step: self.sim.counters().steps,
                        sim,
                        run: &run,
                    },
                )
                .map_err(RunError::from)
            }
        };
        self.together(result)
    }

    /// End the run: write the final checkpoint (if planned) and collect the outcome (statistics
    /// against theory, averages, profiles closed at the end of production, counters, hash).
    ///
    /// Errors: [`RunError::Unfinished`] before the end of the plan (advance the
    /// [`Run::remaining`] steps first), [`RunError::Failed`] after a failed step, and a
    /// checkpoint's error.
    pub fn finish(mut self) -> Result<RunOutcome, RunError> {
        if let Some(step) = self.failed {
            return Err(RunError::Failed { step });
        }
        let step = self.steps_done();
        if step < self.total {
            return Err(RunError::Unfinished {
                step,
                total: self.total,
            });
        }
        let t0 = Instant::now();
        self.save(self.elapsed(t0))?;
        let wall_seconds = self.elapsed(t0);
        let pairs = self.sim.comm().sum_u64(self.sim.pairs().len() as u64);
        let totals = Totals::of(&self.sim);
        let last = FinalState {
            particles: totals.particles,
            fluid: totals.fluid,
            solute: totals.solute,
            mass: totals.mass,
            momentum: totals.momentum,
            momentum_scale: totals.momentum_scale,
            pairs,
        };
        // The hash reads the whole system in tag order: the one gather of a decomposed run's
        // ending (rank 0 holds it; the other ranks report 0).
        let mut view = std::mem::take(&mut self.view);
        view.invalidate();
        let trajectory_hash = if view.refresh(&self.sim) {
            trajectory_hash(view.get(&self.sim))
        } else {
            0
        };
        let Self {
            cfg,
            sim,
            st,
            restarted_from_step,
            ..
        } = self;
        let m0 = cfg.sim.fluid.molecule_mass;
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
            series,
            ..
        } = st;
        let t_end = cfg.plan.steps as f64 * cfg.sim.run.dt;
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
            trajectory_hash,
            last,
            ranks: sim.comm().ranks(),
            counters: sim.counters(),
            events_fired,
            profiles,
            solute_through_walls: sim.solute_through_walls(),
            wall_crossings: sim.counters().wall_crossings,
            restarted_from_step,
            samples: stats.samples(),
            thermo,
            averages: averages.finish(),
            estimates: series.estimates(cfg.sim.run.motion == mesomix_engine::spec::Motion::Moving),
            plan: cfg.plan,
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
}
