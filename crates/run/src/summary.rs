//! `summary.json`: the machine-readable result of a run (contract of issue #2; keys are public
//! interface, extend freely but never rename).

use crate::runner::RunOutcome;
use crate::state::ThermoEstimates;
use mesomix_engine::spec::{Entropy, Mobility, Scheme};
use mesomix_engine::stats::Estimate;
use serde::Serialize;

/// Format version of `summary.json`.
pub const SUMMARY_VERSION: u32 = 1;

/// Statistics of one mass group.
#[derive(Debug, Clone, Serialize)]
pub struct GroupSummary {
    /// Particle mass.
    pub mass: f64,
    /// Number of particles.
    pub count: usize,
    /// Measured mean φ.
    pub phi_mean: f64,
    /// Its standard error (block averages).
    pub phi_mean_stderr: f64,
    /// Mean φ of the exact stationary law.
    pub phi_mean_exact: f64,
    /// Measured ⟨φ²⟩ − ⟨φ⟩².
    pub phi_variance: f64,
    /// Its standard error (Geyer's monotone sequence with Wolff's correction,
    /// `mesomix_engine::stats::monotone_sequence_error`).
    pub phi_variance_stderr: f64,
    /// The effective degrees of freedom ν of `phi_variance_stderr`: a deviation d is consistent
    /// with theory at level α when |d| ≤ t_ν(1 − α/2) σ (Student's t; ν is n/(2M + 1) for a
    /// correlation summed to lag M, ~10–30 for the quick validations, large for long runs).
    pub phi_variance_dof: f64,
    /// Eq. (31): φ̄(1−φ̄) m_0/m.
    pub phi_variance_eq31: f64,
    /// Exact stationary law of the scheme (MODEL §4.4) with the finite-system factor.
    pub phi_variance_exact: f64,
    /// phi_variance / phi_variance_eq31 − 1.
    pub variance_deviation: f64,
    /// phi_variance_stderr / phi_variance_eq31.
    pub variance_deviation_stderr: f64,
    /// phi_variance_exact / phi_variance_eq31 − 1 (the prediction for variance_deviation).
    pub variance_deviation_exact: f64,
}

/// One event that fired during the run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FiredEvent {
    /// Index of the event in the configuration's `[[event]]` list (0-based).
    pub event: usize,
    /// Step before which it was applied (from the run start, equilibration included).
    pub step: u64,
    /// Simulated time at that point, step × dt.
    pub time: f64,
}

/// One quantity's first half of production against its second.
#[derive(Debug, Clone, Serialize)]
pub struct DriftSummary {
    /// `kinetic_temperature`, `density` or `pressure`.
    pub quantity: &'static str,
    /// Mean over the first half of the production samples.
    pub first_half: f64,
    /// Its standard error.
    pub first_half_stderr: f64,
    /// Mean over the second half.
    pub second_half: f64,
    /// Its standard error.
    pub second_half_stderr: f64,
    /// (second_half − first_half) / √(σ₁² + σ₂²).
    pub z: f64,
}

/// The check that the production samples were stationary.
#[derive(Debug, Clone, Serialize)]
pub struct EquilibrationCheck {
    /// No quantity drifts by more than `sigmas`.
    pub stationary: bool,
    /// The threshold |z|.
    pub sigmas: f64,
    /// Per quantity.
    pub quantities: Vec<DriftSummary>,
}

/// The whole summary.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Format version.
    pub format_version: u32,
    /// Number of particles.
    pub particles: usize,
    /// Production steps.
    pub steps: u64,
    /// Equilibration steps.
    pub equilibration_steps: u64,
    /// Time step.
    pub dt: f64,
    /// Seed.
    pub seed: u64,
    /// Worker threads (per rank in a decomposed run).
    pub threads: usize,
    /// MPI ranks (1: one process).
    pub ranks: usize,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
    /// particles × (equilibration + production steps) / wall_seconds.
    pub particle_steps_per_second: f64,
    /// Pair evaluations per second in the solute pass (pairs × steps / wall_seconds).
    pub pair_updates_per_second: f64,
    /// Σ m φ at the start.
    pub solute_initial: f64,
    /// Σ m φ at the end.
    pub solute_final: f64,
    /// (solute_final − solute_initial) / solute_initial.
    pub solute_relative_change: f64,
    /// Particle updates whose plain Euler–Maruyama value left [0, 1] (refined by sub-steps).
    pub phi_out_of_bounds: u64,
    /// Brownian-bridge bisections done to avoid them.
    pub bridge_refinements: u64,
    /// FNV-1a hash of the final state (tag order), hex.
    pub trajectory_hash: String,
    /// Solute scheme.
    pub scheme: &'static str,
    /// Entropy.
    pub entropy: &'static str,
    /// Mobility.
    pub mobility: &'static str,
    /// Entropy of the exact law used for `phi_variance_exact`.
    pub exact_law_entropy: &'static str,
    /// Samples per particle.
    pub samples: u64,
    /// `fixed` or `moving`.
    pub motion: &'static str,
    /// Mean kinetic temperature Σ m v²/(3(N−1)) over production samples (moving runs).
    pub kinetic_temperature: f64,
    /// Per component.
    pub kinetic_temperature_xyz: [f64; 3],
    /// Σ m v at the end.
    pub momentum_final: [f64; 3],
    /// Σ m |v| at the end (scale for momentum_final).
    pub momentum_scale: f64,
    /// Mean mass density over production samples.
    pub density_mean: f64,
    /// Mean over samples of std(ρ)/mean(ρ) across particles.
    pub density_rel_std: f64,
    /// Mean over samples of the particle-averaged EOS pressure.
    pub pressure_mean: f64,
    /// Standard error of `kinetic_temperature` from the integrated autocorrelation time of the
    /// production samples (`null`: fixed particles, or fewer than 8 sample blocks).
    pub kinetic_temperature_stderr: Option<f64>,
    /// Standard error of `density_mean` (as `kinetic_temperature_stderr`).
    pub density_mean_stderr: Option<f64>,
    /// Standard error of `pressure_mean` (as `kinetic_temperature_stderr`).
    pub pressure_mean_stderr: Option<f64>,
    /// The check that production was stationary: each quantity's first half against its second
    /// (`null`: fixed particles, or production too short to tell).
    pub equilibration_check: Option<EquilibrationCheck>,
    /// What the user should know about the results (a drifting production series, …); the
    /// closing lines print them, also with `--quiet`.
    pub warnings: Vec<String>,
    /// Remarks on how far the results can be trusted (a production too short for its error
    /// bars, …); the closing lines print them.
    pub notes: Vec<String>,
    /// Neighbour-list builds.
    pub list_builds: u64,
    /// Fluid particles found across a wall plane (reflected back) over the run.
    pub wall_crossings: u64,
    /// Solute that entered the fluid through the walls over the run (Σ of fluid–wall fluxes).
    pub solute_through_walls: f64,
    /// (solute_final − solute_initial − solute_through_walls) / solute_initial: the solute
    /// balance, zero to round-off.
    pub solute_balance_error: f64,
    /// Events that fired, in firing order.
    pub events_fired: Vec<FiredEvent>,
    /// Coarse particles split (Eq. (32)).
    pub splits: u64,
    /// Merges (Eq. (33)).
    pub merges: u64,
    /// Splits whose daughters' normal displacements were shortened to keep them out of the
    /// coarsening zone.
    pub split_clips: u64,
    /// Merge candidates that had to wait for partners.
    pub merge_waits: u64,
    /// Mean ΔU = Δ Σ m e(ρ) per split (MODEL §8): the pressure energy a split puts into the fluid
    /// (0 when there were none).
    pub split_energy_mean: f64,
    /// Mean ΔU = Δ Σ m e(ρ) per merge (MODEL §8; 0 when there were none).
    pub merge_energy_mean: f64,
    /// Total fluid mass at the start.
    pub mass_initial: f64,
    /// Total fluid mass at the end.
    pub mass_final: f64,
    /// Total fluid momentum at the start.
    pub momentum_initial: [f64; 3],
    /// Fluid particles at the end.
    pub particles_final: usize,
    /// Step of the checkpoint this run continued from (`null`: started from the lattices). The
    /// statistics cover the whole run, before and after the restart.
    pub restarted_from_step: Option<u64>,
    /// Per-mass statistics.
    pub groups: Vec<GroupSummary>,
}

fn scheme_name(s: Scheme) -> &'static str {
    s.into()
}

fn entropy_name(e: Entropy) -> &'static str {
    e.into()
}

fn mobility_name(m: Mobility) -> &'static str {
    m.into()
}

/// A finite standard error, or `None`.
fn stderr_of(e: Option<Estimate>) -> Option<f64> {
    e.map(|e| e.stderr).filter(|s| s.is_finite())
}

/// The drift table of `e`, if production was long enough to tell.
fn equilibration_check(e: &ThermoEstimates) -> Option<EquilibrationCheck> {
    if e.drifts.is_empty() {
        return None;
    }
    Some(EquilibrationCheck {
        stationary: e.drifting().is_empty(),
        sigmas: ThermoEstimates::DRIFT_SIGMAS,
        quantities: e
            .drifts
            .iter()
            .map(|(quantity, d)| DriftSummary {
                quantity,
                first_half: d.first.mean,
                first_half_stderr: d.first.stderr,
                second_half: d.second.mean,
                second_half_stderr: d.second.stderr,
                z: d.z,
            })
            .collect(),
    })
}

/// The warnings of a finished run: production series that drift (not equilibrated), in one
/// line.
fn warnings(out: &RunOutcome) -> Vec<String> {
    let drifting = out.estimates.drifting();
    if drifting.is_empty() {
        return Vec::new();
    }
    let dt = out.sim.spec().run.dt;
    let eq = out.plan.equilibration_steps;
    let what: Vec<String> = drifting
        .iter()
        .map(|(quantity, d)| {
            format!(
                "{quantity} {:.5} ± {:.5} → {:.5} ± {:.5} ({:+.1}σ)",
                d.first.mean, d.first.stderr, d.second.mean, d.second.stderr, d.z
            )
        })
        .collect();
    vec![format!(
        "not equilibrated: the production series drift between their first and second halves \
         (beyond {}σ): {}; raise run.equilibration_steps (now {eq} = {} time units), or start \
         from lattice.N.arrangement = \"bcc\" (docs/equilibration.md)",
        ThermoEstimates::DRIFT_SIGMAS,
        what.join(", "),
        eq as f64 * dt
    )]
}

/// Production shorter than this many τ_int of the kinetic temperature gets a note: at 18 τ_int
/// the error bars of the reference crystal's T_kin were 1.4× too small over 20 seeds, at 90
/// they were right (docs/equilibration.md).
pub const TRUSTED_TAU_INT: f64 = 50.0;

/// The notes of a finished run: a production too short for its thermodynamic error bars.
fn notes(out: &RunOutcome) -> Vec<String> {
    let Some(t) = out.estimates.temperature else {
        return Vec::new();
    };
    let lengths = out.samples as f64 / t.tau_samples;
    if !(t.tau_samples.is_finite() && lengths < TRUSTED_TAU_INT) {
        return Vec::new();
    }
    vec![format!(
        "production is {lengths:.0} × τ_int of T_kin long (τ_int = {:.0} samples = {:.3} time \
         units); error bars from fewer than {TRUSTED_TAU_INT} τ_int can be too small (by ~1.4× at \
         18 τ_int, docs/equilibration.md): raise run.steps for error bars to rely on",
        t.tau_samples,
        t.tau_samples * out.plan.sample_every as f64 * out.sim.spec().run.dt
    )]
}

impl Summary {
    /// Summarise a finished run that used `threads` worker threads.
    pub fn new(out: &RunOutcome, threads: usize) -> Self {
        let spec = out.sim.spec();
        let last = &out.last;
        let n = last.particles;
        let total_steps = out.plan.total_steps();
        let solute_final = last.solute;
        let groups = out
            .groups
            .iter()
            .zip(&out.predictions)
            .zip(&out.eq31)
            .map(|((g, p), &e31)| GroupSummary {
                mass: g.mass,
                count: g.count,
                phi_mean: g.phi_mean,
                phi_mean_stderr: g.phi_mean_stderr,
                phi_mean_exact: p.moments.mean,
                phi_variance: g.phi_variance,
                phi_variance_stderr: g.phi_variance_stderr,
                phi_variance_dof: g.phi_variance_dof,
                phi_variance_eq31: e31,
                phi_variance_exact: p.variance_finite,
                variance_deviation: g.phi_variance / e31 - 1.0,
                variance_deviation_stderr: g.phi_variance_stderr / e31,
                variance_deviation_exact: p.variance_finite / e31 - 1.0,
            })
            .collect();
        let per_s = |x: f64| {
            if out.wall_seconds > 0.0 {
                x / out.wall_seconds
            } else {
                0.0
            }
        };
        let (scheme, entropy, mobility) = match spec.solute {
            Some(s) => (
                scheme_name(s.scheme),
                entropy_name(s.entropy),
                mobility_name(s.mobility),
            ),
            None => ("off", "none", "none"),
        };
        Self {
            format_version: SUMMARY_VERSION,
            particles: n,
            steps: out.plan.steps,
            equilibration_steps: out.plan.equilibration_steps,
            dt: spec.run.dt,
            seed: spec.run.seed,
            threads,
            ranks: out.ranks,
            wall_seconds: out.wall_seconds,
            particle_steps_per_second: per_s(n as f64 * total_steps as f64),
            pair_updates_per_second: per_s(last.pairs as f64 * total_steps as f64),
            solute_initial: out.solute_initial,
            solute_final,
            solute_relative_change: (solute_final - out.solute_initial) / out.solute_initial,
            phi_out_of_bounds: out.counters.phi_out_of_bounds,
            bridge_refinements: out.counters.bridge_refinements,
            trajectory_hash: format!("{:016x}", out.trajectory_hash),
            scheme,
            entropy,
            mobility,
            exact_law_entropy: entropy_name(out.theory_entropy),
            samples: out.samples,
            motion: spec.run.motion.into(),
            kinetic_temperature: out.averages.temperature,
            kinetic_temperature_xyz: out.averages.temperature_xyz,
            momentum_final: last.momentum,
            momentum_scale: last.momentum_scale,
            density_mean: out.averages.density_mean,
            density_rel_std: out.averages.density_rel_std,
            pressure_mean: out.averages.pressure,
            kinetic_temperature_stderr: stderr_of(out.estimates.temperature),
            density_mean_stderr: stderr_of(out.estimates.density),
            pressure_mean_stderr: stderr_of(out.estimates.pressure),
            equilibration_check: equilibration_check(&out.estimates),
            warnings: warnings(out),
            notes: notes(out),
            list_builds: out.counters.list_builds,
            wall_crossings: out.wall_crossings,
            splits: out.counters.splits,
            merges: out.counters.merges,
            split_clips: out.counters.split_clips,
            merge_waits: out.counters.merge_waits,
            split_energy_mean: if out.counters.splits > 0 {
                out.counters.split_energy / out.counters.splits as f64
            } else {
                0.0
            },
            merge_energy_mean: if out.counters.merges > 0 {
                out.counters.merge_energy / out.counters.merges as f64
            } else {
                0.0
            },
            mass_initial: out.mass_initial,
            mass_final: last.mass,
            momentum_initial: out.momentum_initial,
            particles_final: last.fluid,
            restarted_from_step: out.restarted_from_step,
            solute_through_walls: out.solute_through_walls,
            solute_balance_error: (solute_final - out.solute_initial - out.solute_through_walls)
                / out.solute_initial,
            events_fired: out
                .events_fired
                .iter()
                .map(|&(event, step)| FiredEvent {
                    event,
                    step,
                    time: step as f64 * spec.run.dt,
                })
                .collect(),
            groups,
        }
    }

    /// Pretty JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("summary serialises")
    }
}
