//! Drive one run: build the simulation, equilibrate, sample, and collect what the outputs need.
//!
//! The loop lives here, not in the engine, so that the engine stays free of I/O and of clocks;
//! progress is reported through a callback the caller turns into a bar or log lines.

use crate::config::RunConfig;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::integrate::StepError;
use mesomix_engine::sim::{Counters, SetupError, Simulation};
use mesomix_engine::spec::{Entropy, Scheme};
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
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation could not be built.
    #[error("cannot set up the simulation")]
    Setup(#[from] SetupError),
    /// A step failed (instability, bounds).
    #[error(transparent)]
    Step(#[from] StepError),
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
pub fn run(
    cfg: &RunConfig,
    reports: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<RunOutcome, RunError> {
    let mut sim = Simulation::new(cfg.sim.clone())?;
    let run = cfg.sim.run;
    let ps = sim.particles();
    let solute_initial = ps.solute();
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
            });
        }
        sim.step()?;
        if phase == Phase::Production {
            let k = done + 1 - run.equilibration_steps;
            if k.is_multiple_of(run.sample_every) {
                stats.sample(sim.particles());
            }
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    progress(&Progress {
        phase: Phase::Production,
        done: total,
        total,
        elapsed: wall_seconds,
    });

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
        samples: stats.samples(),
        sim,
        groups,
        predictions,
        eq31,
        theory_entropy: th_entropy,
        solute_initial,
        phi_bar,
        wall_seconds,
    })
}
