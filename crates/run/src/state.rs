//! The runner's accumulators between steps ([`RunState`]), what a checkpoint stores beside the
//! engine's state: a leaf module (the runner and the checkpoint format both use it).

use crate::profile::ProfileAccumulator;
use crate::records::ThermoRow;
use mesomix_engine::stats::PhiStats;
use serde::{Deserialize, Serialize};

/// Time averages of the thermodynamic state over the production samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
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
    pub(crate) fn add(&mut self, r: &ThermoRow) {
        self.temperature += r.temperature;
        for k in 0..3 {
            self.temperature_xyz[k] += r.temperature_xyz[k];
        }
        self.pressure += r.pressure;
        self.density_mean += r.density_mean;
        self.density_rel_std += r.density_std / r.density_mean;
        self.samples += 1;
    }

    pub(crate) fn finish(mut self) -> Self {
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

/// The runner's accumulators between steps: what a checkpoint needs, beside the engine's state,
/// for the restarted run's outputs to equal an uninterrupted run's.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunState {
    /// φ statistics per mass group.
    pub stats: PhiStats,
    /// Thermodynamic log so far.
    pub thermo: Vec<ThermoRow>,
    /// Sums of the production averages.
    pub averages: Averages,
    /// Profile accumulators (`cfg.output.profiles`, same order).
    pub profiles: Vec<ProfileAccumulator>,
    /// Events not yet fired (indices into `SimSpec::events`).
    pub pending: Vec<usize>,
    /// Events fired: (index, step before which it was applied).
    pub events_fired: Vec<(usize, u64)>,
    /// Σ m φ at the start of the run.
    pub solute_initial: f64,
    /// Fluid mass at the start.
    pub mass_initial: f64,
    /// Fluid momentum at the start.
    pub momentum_initial: [f64; 3],
    /// Mass-weighted φ̄ at the start.
    pub phi_bar: f64,
    /// Wall-clock seconds of stepping before this session.
    pub wall_seconds: f64,
}
