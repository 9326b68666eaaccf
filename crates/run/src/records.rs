//! Plain records of a run that several modules share (progress, logs, plots, checkpoints): a
//! leaf module, so that none of them depends on the runner for its types.

use mesomix_engine::eos::pressure;
use mesomix_engine::exact::{Tally, TallyReader};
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

/// The thermodynamic state of the fluid particles now (collective in a decomposed run: each
/// rank sums its own particles, [`tally_thermo`]).
pub fn thermo_row(sim: &Simulation) -> ThermoRow {
    let ps = sim.particles();
    let moving = sim.spec().run.motion == Motion::Moving;
    let eos = &sim.spec().fluid.eos;
    let mut tally = Tally::new();
    tally_thermo(
        ps,
        sim.comm().owned().unwrap_or(ps.len()),
        eos,
        moving,
        &mut tally,
    );
    sim.comm().sum_tally(&mut tally);
    thermo_from(
        &mut TallyReader::new(&tally),
        eos,
        sim.counters().steps,
        sim.time(),
    )
}

/// Open the slots of a [`ThermoRow`] in `tally` and add the fluid particles among the first
/// `owned` of `ps` (a rank's own) to them: Σ m v_k² per component, Σ p(ρ_i) (with `moving`,
/// else nothing), Σ (ρ_i − ρ_0) and Σ (ρ_i − ρ_0)² (ρ_0 of `eos`: deviations, so that the
/// variance does not cancel), Σ m φ and the count. Exact sums: the same bits for any storage
/// order and decomposition ([`mesomix_engine::exact`]). [`thermo_from`] reads them back.
pub fn tally_thermo(ps: &Particles, owned: usize, eos: &Eos, moving: bool, tally: &mut Tally) {
    let s = tally.open_sums(7);
    let c = tally.open_counts(1);
    for i in 0..owned {
        if ps.kind[i] != Kind::Fluid {
            continue;
        }
        let m = ps.mass[i];
        for k in 0..3 {
            tally.sums[s + k].add(m * ps.vel[i][k] * ps.vel[i][k]);
        }
        if moving {
            tally.sums[s + 3].add(pressure(eos, ps.rho[i]));
        }
        let d = ps.rho[i] - eos.density;
        tally.sums[s + 4].add(d);
        tally.sums[s + 5].add(d * d);
        tally.sums[s + 6].add(m * ps.phi[i]);
        tally.counts[c] += 1;
    }
}

/// The [`ThermoRow`] after `step` steps at `time` from the reduced slots [`tally_thermo`]
/// opened (with the same `eos`): T_k = Σ m v_k² / (N − 1), T their mean, the means over the N
/// fluid particles of p and ρ, and the standard deviation of ρ.
pub fn thermo_from(r: &mut TallyReader<'_>, eos: &Eos, step: u64, time: f64) -> ThermoRow {
    let mv2: [f64; 3] = std::array::from_fn(|_| r.sum());
    let (p, d1, d2, solute) = (r.sum(), r.sum(), r.sum(), r.sum());
    let n = r.count() as f64;
    let dof = (n - 1.0).max(1.0);
    let temperature_xyz = mv2.map(|x| x / dof);
    let mean_d = d1 / n;
    ThermoRow {
        step,
        time,
        temperature: temperature_xyz.iter().sum::<f64>() / 3.0,
        temperature_xyz,
        pressure: p / n,
        density_mean: eos.density + mean_d,
        density_std: (d2 / n - mean_d * mean_d).max(0.0).sqrt(),
        solute,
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
