//! Drive one run: build the simulation, equilibrate, sample, and collect what the outputs need.
//!
//! The loop lives here, not in the engine, so that the engine stays free of I/O and of clocks;
//! progress is reported through a callback the caller turns into a bar or log lines.

use crate::config::RunConfig;
use crate::profile::{Profile, ProfileAccumulator, profile_names};
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::integrate::StepError;
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::{Counters, SetupError, Simulation};
use mesomix_engine::spec::{Entropy, EventTime, Scheme};
use mesomix_engine::stats::{GroupResult, PhiStats};
use mesomix_engine::theory::{GroupPrediction, GroupSize, eq31_variance, stationary_groups};
use std::time::Instant;

/// Which part of the run a progress report is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Before sampling starts.
    Equilibration,
    /// Sampled steps.
    Production,
}

/// A progress report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Current phase.
    pub phase: Phase,
    /// Steps done so far, both phases together.
    pub done: u64,
    /// Total steps of the run.
    pub total: u64,
    /// Seconds since the run started.
    pub elapsed: f64,
    /// `Some(i)`: this report says that event `i` (index into `SimSpec::events`) has just been
    /// applied, before step `done`; `None` for the regular progress reports.
    pub event: Option<usize>,
}

/// One row of the thermodynamic log (`thermo.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermoRow {
    /// Step.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Kinetic temperature Σ m v²/(3(N − 1)) of fluid particles.
    pub temperature: f64,
    /// Per component.
    pub temperature_xyz: [f64; 3],
    /// Mean pressure p(ρ_i) over fluid particles (0 for fixed runs).
    pub pressure: f64,
    /// Mean mass density.
    pub density_mean: f64,
    /// Standard deviation of the mass density over particles.
    pub density_std: f64,
    /// Total solute Σ m φ.
    pub solute: f64,
}

/// The thermodynamic state of the fluid particles now.
pub fn thermo_row(sim: &Simulation) -> ThermoRow {
    let ps = sim.particles();
    let idx: Vec<usize> = ps.fluid_indices().collect();
    let n = idx.len() as f64;
    let dof = (n - 1.0).max(1.0);
    let temperature_xyz: [f64; 3] = std::array::from_fn(|k| {
        idx.iter()
            .map(|&i| ps.mass[i] * ps.vel[i][k].powi(2))
            .sum::<f64>()
            / dof
    });
    let density_mean = idx.iter().map(|&i| ps.rho[i]).sum::<f64>() / n;
    let density_var = idx
        .iter()
        .map(|&i| (ps.rho[i] - density_mean).powi(2))
        .sum::<f64>()
        / n;
    let p = sim.pressures();
    let pressure = if p.is_empty() {
        0.0
    } else {
        idx.iter().map(|&i| p[i]).sum::<f64>() / n
    };
    ThermoRow {
        step: sim.counters().steps,
        time: sim.time(),
        temperature: temperature_xyz.iter().sum::<f64>() / 3.0,
        temperature_xyz,
        pressure,
        density_mean,
        density_std: density_var.sqrt(),
        solute: ps.solute(),
    }
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation could not be built.
    #[error("cannot set up the simulation")]
    Setup(#[from] SetupError),
    /// An observer (e.g. a trajectory writer) could not write its output.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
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
}

/// Time averages of the thermodynamic state over the production samples.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Averages {
    /// Mean kinetic temperature.
    pub temperature: f64,
    /// Per component.
    pub temperature_xyz: [f64; 3],
    /// Mean pressure.
    pub pressure: f64,
    /// Mean density.
    pub density_mean: f64,
    /// Mean of (std ρ / mean ρ).
    pub density_rel_std: f64,
    /// Samples averaged.
    pub samples: u64,
}

impl Averages {
    fn add(&mut self, r: &ThermoRow) {
        self.temperature += r.temperature;
        for k in 0..3 {
            self.temperature_xyz[k] += r.temperature_xyz[k];
        }
        self.pressure += r.pressure;
        self.density_mean += r.density_mean;
        self.density_rel_std += r.density_std / r.density_mean;
        self.samples += 1;
    }

    fn finish(mut self) -> Self {
        let n = self.samples.max(1) as f64;
        self.temperature /= n;
        for t in &mut self.temperature_xyz {
            *t /= n;
        }
        self.pressure /= n;
        self.density_mean /= n;
        self.density_rel_std /= n;
        self
    }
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
/// Events (`cfg.sim.events`) are applied between steps, each once, in input order among those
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
    dyn FnMut(&Simulation, u64, Phase) -> Result<(), crate::output::OutputError> + 'a;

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
    let mut sim = Simulation::new_with(cfg.sim.clone(), init)?;
    let run = cfg.sim.run;
    let ps = sim.particles();
    let solute_initial = ps.solute();
    let mass_initial = ps.fluid_mass();
    let momentum_initial = ps.momentum();
    let total_mass: f64 = ps.fluid_indices().map(|i| ps.mass[i]).sum();
    let phi_bar = solute_initial / total_mass;
    let m0 = cfg.sim.fluid.molecule_mass;
    // Histogram range: φ̄ ± 6σ of Eq. (31), inside [0, 1].
    let range = |m: f64| {
        let s = eq31_variance(phi_bar, m, m0).sqrt();
        ((phi_bar - 6.0 * s).max(0.0), (phi_bar + 6.0 * s).min(1.0))
    };
    let mut stats = PhiStats::new(ps, cfg.output.histogram_bins, range);

    let total = run.equilibration_steps + run.steps;
    let every = (total / reports.max(1)).max(1);
    // At most ~5000 thermo rows, on sampling steps.
    let thermo_every = run.sample_every * (total / run.sample_every / 5000).max(1);
    let mut thermo = vec![thermo_row(&sim)];
    let mut averages = Averages::default();
    let mut profiles: Vec<ProfileAccumulator> = cfg
        .output
        .profiles
        .iter()
        .zip(profile_names(&cfg.output.profiles))
        .map(|(s, name)| ProfileAccumulator::new(*s, name, cfg.sim.sim_box.lengths[s.axis]))
        .collect();
    let phase_of = |step: u64| {
        if step < run.equilibration_steps {
            Phase::Equilibration
        } else {
            Phase::Production
        }
    };
    observer(&sim, 0, phase_of(0))?;
    let events = &cfg.sim.events;
    let mut pending: Vec<usize> = (0..events.len()).collect();
    let mut events_fired = Vec::new();
    let start = Instant::now();
    for done in 0..total {
        let phase = if done < run.equilibration_steps {
            Phase::Equilibration
        } else {
            Phase::Production
        };
        if done.is_multiple_of(every) {
            progress(&Progress {
                phase,
                done,
                total,
                elapsed: start.elapsed().as_secs_f64(),
                event: None,
            });
        }
        if !pending.is_empty() {
            let now = sim.time();
            let mut k = 0;
            while k < pending.len() {
                let i = pending[k];
                let due = match events[i].at {
                    EventTime::Step(n) => done >= n,
                    EventTime::Time(t) => now >= t - 1e-9 * run.dt,
                };
                if !due {
                    k += 1;
                    continue;
                }
                pending.remove(k);
                for a in &events[i].actions {
                    sim.apply(a);
                }
                events_fired.push((i, done));
                progress(&Progress {
                    phase,
                    done,
                    total,
                    elapsed: start.elapsed().as_secs_f64(),
                    event: Some(i),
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
            thermo.push(thermo_row(&sim));
        }
        if phase == Phase::Production {
            let k = done + 1 - run.equilibration_steps;
            if k.is_multiple_of(run.sample_every) {
                stats.sample(sim.particles());
                averages.add(&thermo_row(&sim));
                let t = k as f64 * run.dt;
                for p in &mut profiles {
                    p.sample(sim.particles(), t);
                }
            }
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    progress(&Progress {
        phase: Phase::Production,
        done: total,
        total,
        elapsed: wall_seconds,
        event: None,
    });
    let t_end = run.steps as f64 * run.dt;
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
        trajectory_hash: trajectory_hash(sim.particles()),
        counters: sim.counters(),
        events_fired,
        profiles,
        solute_through_walls: sim.solute_through_walls(),
        wall_crossings: sim.counters().wall_crossings,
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
