//! A simulation: state plus the ordered passes of one time step.
//!
//! One step for fixed particles (paper Sec. IV case 1):
//! 1. (once, at set-up) neighbour list, mass and number densities, solute pair constants;
//! 2. solute: pair noise → pair fluxes (drift + noise) → reduce onto particles → Euler–Maruyama
//!    update, refined by Brownian-bridge sub-steps where it would leave [0, 1].
//!
//! Observation (statistics, outputs) is done by the caller between steps; it only reads the state.

use crate::density::compute_densities;
use crate::diffusion::SolutePairs;
use crate::integrate::{SoluteEulerMaruyama, SoluteStep, SoluteStepReport, StepError};
use crate::neighbour::{NeighbourError, PairList, build_pairs};
use crate::particles::Particles;
use crate::setup::particles_from_lattices;
use crate::spec::{Motion, SimSpec};

/// Problems found when building a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// Neighbour search failed (box too small for the kernel support, bad smoothing length).
    #[error(transparent)]
    Neighbour(#[from] NeighbourError),
    /// A feature that this version of the engine does not implement.
    #[error("{0} is not implemented yet")]
    Unsupported(&'static str),
    /// There are no particles.
    #[error("the lattices define no particles")]
    Empty,
}

/// Counters accumulated over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Steps taken.
    pub steps: u64,
    /// Particle updates whose plain Euler–Maruyama value left [0, 1] (then refined).
    pub phi_out_of_bounds: u64,
    /// Brownian-bridge bisections.
    pub bridge_refinements: u64,
}

/// A running simulation.
#[derive(Debug)]
pub struct Simulation {
    spec: SimSpec,
    particles: Particles,
    pairs: PairList,
    solute_pairs: SolutePairs,
    solute_stepper: SoluteEulerMaruyama,
    counters: Counters,
}

impl Simulation {
    /// Build the initial state and everything the first step needs.
    pub fn new(spec: SimSpec) -> Result<Self, SetupError> {
        if spec.run.motion == Motion::Moving {
            return Err(SetupError::Unsupported("run.motion = \"moving\""));
        }
        let mut particles = particles_from_lattices(&spec.lattices);
        if particles.is_empty() {
            return Err(SetupError::Empty);
        }
        let cutoff: Vec<f64> = particles
            .h
            .iter()
            .map(|&h| spec.kernel.support(h))
            .collect();
        let pairs = build_pairs(&particles.pos, &cutoff, &spec.sim_box)?;
        compute_densities(&mut particles, &pairs, &spec.sim_box, spec.kernel);
        let solute_pairs = SolutePairs::build(&particles, &pairs, &spec.sim_box, spec.kernel);
        Ok(Self {
            spec,
            particles,
            pairs,
            solute_pairs,
            solute_stepper: SoluteEulerMaruyama::default(),
            counters: Counters::default(),
        })
    }

    /// Advance one time step.
    pub fn step(&mut self) -> Result<SoluteStepReport, StepError> {
        let mut report = SoluteStepReport::default();
        if let Some(params) = &self.spec.solute {
            let s = SoluteStep {
                params,
                pairs: &self.pairs,
                sp: &self.solute_pairs,
                seed: self.spec.run.seed,
                step: self.counters.steps,
            };
            report = self
                .solute_stepper
                .step(&s, &mut self.particles, self.spec.run.dt)?;
        }
        self.counters.steps += 1;
        self.counters.phi_out_of_bounds += report.excursions;
        self.counters.bridge_refinements += report.refinements;
        Ok(report)
    }

    /// The particle state (read-only: observers never change it).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The specification the simulation was built from.
    pub fn spec(&self) -> &SimSpec {
        &self.spec
    }

    /// The current pair list.
    pub fn pairs(&self) -> &PairList {
        &self.pairs
    }

    /// Run counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Simulated time.
    pub fn time(&self) -> f64 {
        self.counters.steps as f64 * self.spec.run.dt
    }
}
