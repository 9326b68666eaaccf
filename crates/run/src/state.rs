//! The runner's accumulators between steps ([`RunState`]), what a checkpoint stores beside the
//! engine's state: a leaf module (the runner and the checkpoint format both use it).

use crate::profile::ProfileAccumulator;
use crate::records::ThermoRow;
use mesomix_engine::stats::{Drift, Estimate, PhiStats, Series};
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
    /// The production samples' kinetic temperature, pressure and density as series, for their
    /// error bars and the equilibration check (empty in runs restarted from a format-4
    /// checkpoint until they sample).
    pub series: ThermoSeries,
}

/// The production samples of the thermodynamic state as bounded block series
/// ([`mesomix_engine::stats::Series`]): the error bars of [`Averages`] and the drift check.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ThermoSeries {
    /// Kinetic temperature per sample.
    pub temperature: Series<f64>,
    /// Mean pressure per sample.
    pub pressure: Series<f64>,
    /// Mean density per sample.
    pub density: Series<f64>,
}

/// The error bars of the production averages and the check that production was stationary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ThermoEstimates {
    /// Kinetic temperature (`None` for fixed particles).
    pub temperature: Option<Estimate>,
    /// Mean pressure (`None` for fixed particles).
    pub pressure: Option<Estimate>,
    /// Mean density (`None` for fixed particles).
    pub density: Option<Estimate>,
    /// First against second half of production, per quantity checked (`kinetic_temperature`,
    /// `density`, `pressure`); empty when production is too short to tell.
    pub drifts: Vec<(&'static str, Drift)>,
}

impl ThermoEstimates {
    /// A drift beyond this many σ between the halves of production says the run was not
    /// equilibrated (a stationary run exceeds it in one check of ~370, three quantities
    /// in ~1 of 120 runs if they were independent; they are correlated, so fewer).
    pub const DRIFT_SIGMAS: f64 = 3.0;

    /// The quantities whose halves differ by more than [`ThermoEstimates::DRIFT_SIGMAS`].
    pub fn drifting(&self) -> Vec<(&'static str, Drift)> {
        self.drifts
            .iter()
            .filter(|(_, d)| d.z.abs() > Self::DRIFT_SIGMAS)
            .copied()
            .collect()
    }
}

impl ThermoSeries {
    pub(crate) fn add(&mut self, r: &ThermoRow) {
        self.temperature.push(r.temperature);
        self.pressure.push(r.pressure);
        self.density.push(r.density_mean);
    }

    /// The error bars and drifts (`moving`: the particles move; fixed particles have no
    /// temperature and a constant density, nothing to check).
    pub fn estimates(&self, moving: bool) -> ThermoEstimates {
        if !moving {
            return ThermoEstimates::default();
        }
        let all = [
            ("kinetic_temperature", &self.temperature),
            ("density", &self.density),
            ("pressure", &self.pressure),
        ];
        ThermoEstimates {
            temperature: Some(self.temperature.estimate()),
            pressure: Some(self.pressure.estimate()),
            density: Some(self.density.estimate()),
            drifts: all
                .iter()
                .filter_map(|(name, s)| s.drift().map(|d| (*name, d)))
                .collect(),
        }
    }
}
