//! Plain records of a run that several modules share (progress, logs, plots, checkpoints): a
//! leaf module, so that none of them depends on the runner for its types.

use mesomix_engine::eos::pressure;
use mesomix_engine::particles::{Kind, Particles};
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::Eos;
use mesomix_engine::spec::Motion;
use serde::{Deserialize, Serialize};

/// Which part of the run a progress report is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Before sampling starts.
    Equilibration,
    /// Sampled steps.
    Production,
}

/// One row of the thermodynamic log (`thermo.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    let moving = sim.spec().run.motion == Motion::Moving;
    thermo_row_of(
        ps,
        &ps.indices_by_tag(),
        moving.then_some(&sim.spec().fluid.eos),
        sim.counters().steps,
        sim.time(),
    )
}

/// [`thermo_row`] of the whole system's particles `ps` (any storage order; `order` their
/// indices in tag order, which the sums follow) after `step` steps at `time`; with `eos` (moving
/// particles) the pressure p(ρ_i) of each, else 0.
pub fn thermo_row_of(
    ps: &Particles,
    order: &[usize],
    eos: Option<&Eos>,
    step: u64,
    time: f64,
) -> ThermoRow {
    let idx: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&i| ps.kind[i] == Kind::Fluid)
        .collect();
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
    let pressure = match eos {
        None => 0.0,
        Some(eos) => idx.iter().map(|&i| pressure(eos, ps.rho[i])).sum::<f64>() / n,
    };
    ThermoRow {
        step,
        time,
        temperature: temperature_xyz.iter().sum::<f64>() / 3.0,
        temperature_xyz,
        pressure,
        density_mean,
        density_std: density_var.sqrt(),
        solute: idx.iter().map(|&i| ps.mass[i] * ps.phi[i]).sum(),
    }
}

/// One row per histogram bin: measured density beside Eq. (31)'s Gaussian and the exact law.
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramRow {
    /// Bin centre.
    pub phi: f64,
    /// Samples in the bin.
    pub count: u64,
    /// Measured probability density.
    pub density: f64,
    /// Gaussian of Eq. (31) (mean φ̄, variance φ̄(1−φ̄)m_0/m).
    pub gaussian_eq31: f64,
    /// Exact stationary law of the scheme.
    pub exact: f64,
}
