//! Multiscale equilibrium (paper Sec. V; issue #5): `mesomix validate multiscale-equilibrium`.
//!
//! Periodic box W × W × 100 with a fine region (m = 100, a = 5) for z < 50 and a coarse region
//! (m = n·100) above; interfaces centred at z = 54.5 (fine below) and z = 4.5 (fine above, through
//! the periodic boundary), each 3 + 3 + 3 wide; variable smoothing length (h = 1.2 ν^(−1/3));
//! moving particles at k_BT = 1. For n = 2 the coarse region starts as the paper's 8×8×8 lattice
//! (a = 6.25); for other n the whole box starts fine and the coarse side is made by merging.
//! After equilibration, along z: density, h, φ, kinetic temperature and the particle counts per
//! mass in bins; per region (fine bulk, coarse bulk: particles whose nearest interface puts them
//! in that zone) the mean and variance of φ, compared with the exact stationary law (`generic`:
//! its entropy) including the finite-system factor, and with Eq. (31).
//!
//! The `paper` scheme has no closed-form stationary law, but its mean is exact: its drift is
//! linear in φ and vanishes for uniform φ, its noise has zero mean (Itô), splits copy φ and merges
//! average it by mass, and none of the motion or the events depends on φ; so from the uniform
//! start E[φ_i(t)] = φ̄ for every particle at every time, whatever the masses, and the fine − coarse
//! offset is 0 — not the Stirling law's (MODEL §4.4's ≈ 0.5 % at φ̄ = 0.25 is a property of
//! exp(S_Stirling), i.e. of `generic`/`stirling`, which the rows of that scheme measure). Its
//! variances are held to the Stirling law's (MODEL §4.4: the paper scheme gives nearly the same).
//! Background pressure p_b = 0 (at p_b = c²ρ_0 the particles are jammed: docs/validation.md).

use crate::verdict::{Check, ErrorSource, Verdict, judge, over_replicas, summary};
use crate::{ValidateError, advance, case_config, run_jobs, start, write_report};
use mesomix_engine::multiscale::{Zone, nearest_interface, zone};
use mesomix_engine::spec::Entropy;
use mesomix_engine::stats::correlated_stderr;
use mesomix_engine::theory::{GroupSize, eq31_variance, stationary_groups};
use mesomix_run::plot::{Figure, PlotError, draw_legend};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// Options of `validate multiscale-equilibrium`.
#[derive(Debug, Clone, PartialEq)]
pub struct EquilibriumOptions {
    /// Split factor n (coarse mass n × 100).
    pub split: u32,
    /// Transverse box size (the paper: 50).
    pub width: f64,
    /// Fewer and shorter cases.
    pub quick: bool,
    /// Independent runs per case (the fine − coarse difference relaxes on the region diffusion
    /// time L²/(π² D_F) ≈ 200, comparable to a run, so its error comes from the seed scatter).
    pub replicas: usize,
    /// `[[interface]] split_placement`: "boltzmann" (the default) or "paper".
    pub placement: &'static str,
    /// `smoothing.grad_h`: the grad-h pressure force.
    pub grad_h: bool,
    /// `smoothing.fixed_point_iterations` (`None`: the configuration's default).
    pub fixed_point_iterations: Option<u32>,
    /// Added to every run's seed (0: the seeds of the tables in docs/validation.md). Runs with
    /// another base are independent samples of the same cases.
    pub seed_base: u64,
    /// Which rows of [`SCHEMES`] to run.
    pub schemes: [bool; 3],
    /// The φ̄ to run; empty: 0.25 and 0.5 with `quick`, else 0.25, 0.4, 0.5, 0.6, 0.75. Seeds
    /// follow the position in this list (use `seed_base` for runs independent of another list's).
    pub phis: Vec<f64>,
    /// Run every replica twice, the second time with `concentration.antithetic = true` (its
    /// solute noise mirrored, its motion the same), and take each pair's average as the
    /// replica's numbers ([`pair_average`]): the first run of a pair is the run without the
    /// option, bit for bit.
    pub antithetic: bool,
    /// `run.dt` (`None`: [`DT`], the paper's 0.02). The stationary law does not depend on it; a
    /// smaller step measures the time-discretisation (Euler–Maruyama) part of a deviation.
    pub dt: Option<f64>,
    /// The equilibration before sampling, in time units (`None`: [`equilibration_time`]'s).
    pub equilibration: Option<f64>,
    /// `fluid.diffusivity` D (`None`: 1, the paper's). The stationary law does not depend on it;
    /// changing it measures how a deviation scales with the solute's relaxation rate against the
    /// rate of split and merge events (which D does not change).
    pub diffusivity: Option<f64>,
    /// `run.solute_integrator = "groot_warren"` instead of the default `"split"`: φ at the
    /// velocity points (MODEL §7, λ = ½), whose stationary variance of a linear solute mode is
    /// exact at any stable Δt where the split Euler–Maruyama step's is high by kΔt/2
    /// ([`time_step_bias`]).
    pub groot_warren_solute: bool,
}

impl EquilibriumOptions {
    /// The time step of the runs.
    pub fn time_step(&self) -> f64 {
        self.dt.unwrap_or(DT)
    }

    /// The solute diffusivity of the runs.
    pub fn solute_diffusivity(&self) -> f64 {
        self.diffusivity.unwrap_or(1.0)
    }

    /// The `run.solute_integrator` of the runs.
    pub fn solute_integrator(&self) -> &'static str {
        if self.groot_warren_solute {
            "groot_warren"
        } else {
            "split"
        }
    }
}

/// The relaxation time of the fine − coarse offset, τ₁ = ρ₀ (L_z / 2π)² / D: the decay time of the
/// slowest solute mode of the periodic box (Fickian diffusivity D/ρ₀, MODEL §1), which is the
/// mode that carries solute from one region to the other. From the uniform start the offset of
/// `generic`/`stirling` builds up on this time; the other rows' mean offset is 0 from the start.
pub fn offset_relaxation_time(diffusivity: f64) -> f64 {
    let q = 2.0 * std::f64::consts::PI / LZ;
    RHO0 / (diffusivity * q * q)
}

/// The fraction of the stationary fine − coarse offset that a run from the uniform start still
/// lacks on average over its production (`t_eq` equilibration, then `t_prod` sampled), with
/// `tau1` = [`offset_relaxation_time`].
///
/// From the uniform start the deviation from the stationary mean profile is a square wave, −a/2
/// in the fine region and +a/2 in the coarse one (a the offset; the regions hold equal masses):
/// (4/π) Σ_{k odd} sin(kπξ/50)/k in ξ = z − 4.5, the distance from the interface at z = 4.5.
/// Each mode decays as exp(−k² t/τ₁) under the Fickian equation (MODEL §1: diffusivity D/ρ),
/// the interfaces' events carrying no net solute on average. The fine bulk (ξ from 4.5 to 45.5,
/// the zone of [`zone`]) averages sin(kπξ/50) to 50 (cos(0.09kπ) − cos(0.91kπ)) / (41kπ), the
/// coarse bulk to minus that; the production average of exp(−k²t/τ₁) over [t_eq, t_eq + t_prod]
/// is (τ_k/t_prod)(e^{−t_eq/τ_k} − e^{−(t_eq+t_prod)/τ_k}). Their product summed over k is the
/// missing fraction: 0.088 for the paper's 200 + 800 at D = 1 (τ₁ = 203), 0.26 for the quick
/// version's 150 + 250, 0.0013 after 1050 + 800 (0.003 after 1050 + 250).
pub fn unrelaxed_offset_fraction(tau1: f64, t_eq: f64, t_prod: f64) -> f64 {
    use std::f64::consts::PI;
    let (lo, hi) = (4.5, 45.5);
    (1..400)
        .step_by(2)
        .map(|k| {
            let k = f64::from(k);
            let q = k * PI / 50.0;
            let avg = ((q * lo).cos() - (q * hi).cos()) / (q * (hi - lo));
            let tau = tau1 / (k * k);
            let decay = tau / t_prod * ((-t_eq / tau).exp() - (-(t_eq + t_prod) / tau).exp());
            4.0 / PI / k * avg * decay
        })
        .sum()
}

/// 5 τ₁ ([`offset_relaxation_time`]) rounded up to a multiple of 50 time units: the part of the
/// offset left then is ≈ 0.1 % ([`unrelaxed_offset_fraction`]).
fn five_relaxation_times(o: &EquilibriumOptions) -> f64 {
    (5.0 * offset_relaxation_time(o.solute_diffusivity()) / 50.0).ceil() * 50.0
}

/// The table's paragraph on equilibration: each row's, the offset's relaxation time τ₁, the part
/// of each nonzero theory offset left unrelaxed ([`unrelaxed_offset_fraction`]), and a warning
/// where that part exceeds a third of the offset's error (the row then is not a measurement of
/// the stationary offset).
fn equilibration_note(o: &EquilibriumOptions, rows: &[MultiscaleRow]) -> String {
    let tau1 = offset_relaxation_time(o.solute_diffusivity());
    let t_prod = if o.quick { 250.0 } else { 800.0 };
    let mut t = format!(
        "\nEquilibration before sampling, then {t_prod} time units sampled; the fine − coarse \
         offset relaxes from the uniform start on τ₁ = ρ(L_z/2π)²/D = {tau1:.0}:"
    );
    for r in rows {
        let _ = write!(t, " {} φ̄ = {}: {}", r.scheme, r.phi_bar, r.equilibration);
        // (A 0 theory offset can come back from the replicas' average as ~1e-17.)
        if r.offset.2.abs() > 1e-9 {
            let f = unrelaxed_offset_fraction(tau1, r.equilibration, t_prod);
            let _ = write!(t, " ({:.2} % of its offset unrelaxed)", 100.0 * f);
            if f * r.offset.2.abs() > r.offset.1 / 3.0 {
                let _ = write!(
                    t,
                    " — **not equilibrated for the offset**: the unrelaxed {:.5} exceeds a third of \
                     its error; raise --equilibration to ≥ {:.0}",
                    f * r.offset.2,
                    five_relaxation_times(o)
                );
            }
        }
        t.push(';');
    }
    t.pop();
    t.push_str(".\n");
    t
}

/// The local relaxation rate k of a particle of mass `mass` in the Sec. V fluid at diffusivity D,
/// k ≈ 0.167 D (m/100)^(−2/3): the diagonal of the linear solute operator, ∝ D/(ρh²) with h ∝ m^(1/3)
/// at the lattices' density. Measured in this box (docs/validation.md, split − groot_warren on the
/// same seeds, W = 25): 0.167 ± 0.010 at m = 100 and 0.129 ± 0.016 at m = 200 (the law: 0.105,
/// 1.5σ); the fixed m = 100 lattice's Δt sweep gives 0.17–0.19.
pub fn local_relaxation_rate(mass: f64, diffusivity: f64) -> f64 {
    0.167 * diffusivity * (mass / 100.0).powf(-2.0 / 3.0)
}

/// The time-step part of a region's variance deviation: kΔt/2 for the `split` Euler–Maruyama
/// step (its stationary variance of a mode of rate λ is σ²/(2λ − λ²Δt)), averaged over the modes
/// with k = [`local_relaxation_rate`] the operator's diagonal; 0 for `groot_warren` at λ = ½,
/// which samples each linear mode's variance exactly. (With y = φ + ½Δt R the Groot–Warren
/// recursion is y′ = (1 − kΔt) y + σ√Δt ξ, Euler–Maruyama's, and φ′ = (1 − kΔt/2) y + ½σ√Δt ξ,
/// the two independent; so var φ = (1 − kΔt/2)² σ²/(2k − k²Δt) + σ²Δt/4 = σ²/(2k).)
pub fn time_step_bias(o: &EquilibriumOptions, mass: f64) -> f64 {
    if o.groot_warren_solute {
        0.0
    } else {
        0.5 * local_relaxation_rate(mass, o.solute_diffusivity()) * o.time_step()
    }
}

/// The table's line on the time step: which solute integrator ran and the part of each region's
/// variance deviation it is expected to contribute ([`time_step_bias`]; not subtracted).
fn time_step_note(o: &EquilibriumOptions) -> String {
    let coarse = 100.0 * f64::from(o.split);
    let (f, c) = (time_step_bias(o, 100.0), time_step_bias(o, coarse));
    if o.groot_warren_solute {
        "\nSolute integrator `groot_warren` (φ at the velocity points, λ = ½): no time-step \
         part in the variances (each linear mode's is exact at any stable Δt).\n"
            .to_owned()
    } else {
        format!(
            "\nSolute integrator `split` (Euler–Maruyama after each momentum step, Δt = {}): its \
             O(Δt) bias kΔt/2 is expected in the variances, +{:.2} % fine and +{:.2} % coarse \
             (k ≈ 0.167 D (m/100)^(−2/3), measured), not subtracted; `--solute-integrator \
             groot_warren` has none.\n",
            o.time_step(),
            100.0 * f,
            100.0 * c
        )
    }
}

/// The equilibration of a row, in time units: the paper's 200 (150 in the quick version) where
/// the uniform start already has the stationary mean offset (0: `generic`/`binomial` and
/// `paper`), and at least 5 τ₁ ([`offset_relaxation_time`]) for `generic`/`stirling`, whose
/// offset must build up first. With 200 the unrelaxed slowest mode leaves the offset averaged
/// over the following 800 time units ≈ 9 % short of the law's (26 % in the quick version):
/// docs/validation.md derives this and measures it.
pub fn equilibration_time(o: &EquilibriumOptions, scheme: &str, entropy: &str) -> f64 {
    let paper: f64 = if o.quick { 150.0 } else { 200.0 };
    o.equilibration.unwrap_or_else(|| {
        if (scheme, entropy) == ("generic", "stirling") {
            paper.max(five_relaxation_times(o))
        } else {
            paper
        }
    })
}

/// The (scheme, entropy) pairs of the rows, and the φ̄ they run at: `generic`/`binomial` (exact
/// law: equal means) and `paper`/`stirling` (the paper's runs) at every φ̄, `generic`/`stirling`
/// (whose exact law has the Stirling offset of MODEL §4.4) at φ̄ = 0.25 and 0.75, where that offset
/// is largest (0.25 in the quick version).
pub const SCHEMES: [(&str, &str); 3] = [
    ("generic", "binomial"),
    ("paper", "stirling"),
    ("generic", "stirling"),
];

/// Whether row `k` of [`SCHEMES`] runs at `phi`.
fn runs_at(k: usize, phi: f64) -> bool {
    k < 2 || (phi - 0.5).abs() > 0.2
}

/// Statistics of one region.
#[derive(Debug, Clone, Serialize)]
pub struct RegionStats {
    /// Particle mass of the region.
    pub mass: f64,
    /// Mean number of particles.
    pub count: f64,
    /// Mean φ and its standard error.
    pub phi_mean: (f64, f64),
    /// Prediction of the stationary law for the mean.
    pub phi_mean_theory: f64,
    /// ⟨(φ − φ̄)²⟩ and its standard error.
    pub variance: (f64, f64),
    /// Prediction (exact law with the finite-system factor).
    pub variance_theory: f64,
    /// Eq. (31).
    pub variance_eq31: f64,
}

/// One case.
#[derive(Debug, Clone, Serialize)]
pub struct MultiscaleRow {
    /// "generic/binomial", "paper/stirling" or "generic/stirling".
    pub scheme: String,
    /// Overall φ̄.
    pub phi_bar: f64,
    /// Fine bulk.
    pub fine: RegionStats,
    /// Coarse bulk.
    pub coarse: RegionStats,
    /// Fine minus coarse mean φ, its standard error, and the theory's difference.
    pub offset: (f64, f64, f64),
    /// The seed of each replica (one entry for a single run).
    pub seeds: Vec<u64>,
    /// Fine minus coarse mean φ of each replica, in the order of `seeds`.
    pub offset_replicas: Vec<f64>,
    /// The fine and the coarse variance ⟨(φ − φ̄)²⟩ of each replica, in the order of `seeds`
    /// (for comparisons between runs of the same seeds: their motion is the same).
    pub variance_replicas: Vec<(f64, f64)>,
    /// Bin centres along z.
    pub z: Vec<f64>,
    /// Mean density per bin / overall mean − 1.
    pub density_dev: Vec<f64>,
    /// Mean h per bin.
    pub h: Vec<f64>,
    /// Mean φ per bin.
    pub phi: Vec<f64>,
    /// Kinetic temperature per bin and its standard error.
    pub temperature: Vec<(f64, f64)>,
    /// Mean fine and coarse counts per bin.
    pub counts: Vec<(f64, f64)>,
    /// The equilibration before sampling, in time units ([`equilibration_time`]).
    pub equilibration: f64,
    /// Splits and merges per unit time.
    pub splits_per_time: f64,
    /// Merges per unit time.
    pub merges_per_time: f64,
    /// Relative change of mass, |momentum| / Σ m|v|, relative change of solute.
    pub conservation: (f64, f64, f64),
    /// No density check failed (every bin within 1 %; see [`row_checks`]).
    pub density_pass: bool,
    /// No temperature check failed (every bin's T within 1 % + q σ).
    pub temperature_pass: bool,
    /// No variance check failed (each region within 1 % + q σ of the prediction, σ from the
    /// replicas' scatter, q Student's).
    pub variance_pass: bool,
    /// The fine − coarse offset within q σ of the theory's: 0 for generic/binomial and
    /// paper/stirling, the Stirling law's for generic/stirling.
    pub mean_pass: bool,
}

/// Result.
#[derive(Debug, Clone, Serialize)]
pub struct MultiscaleReport {
    /// Split factor.
    pub split: u32,
    /// `run.solute_integrator` of the runs: "split" or "groot_warren".
    pub solute_integrator: &'static str,
    /// Each replica the average of a run and its antithetic partner.
    pub antithetic: bool,
    /// Cases.
    pub rows: Vec<MultiscaleRow>,
    /// All pass.
    pub pass: bool,
    /// Markdown.
    #[serde(skip)]
    pub table_markdown: String,
}

const LZ: f64 = 100.0;
/// The fluid's density (`fluid.eos.density`).
const RHO0: f64 = 0.8;
const BINS: usize = 20;
/// The paper's time step (Sec. V).
pub const DT: f64 = 0.02;

/// The case's configuration, `equilibration` steps and then `steps` sampled ones.
fn case_text(
    o: &EquilibriumOptions,
    scheme: &str,
    entropy: &str,
    phi: f64,
    seed: u64,
    antithetic: bool,
    (equilibration, steps): (u64, u64),
) -> String {
    let w = o.width;
    let n = (w / 5.0).round() as usize;
    let coarse_mass = 100.0 * f64::from(o.split);
    let lattices = if o.split == 2 {
        let nc = (w / 6.25).round() as usize;
        format!(
            "[[lattice]]\nlo = [0.0, 0.0, 0.0]\nhi = [{w}, {w}, 50.0]\ncells = [{n}, {n}, 10]\nmass = 100.0\nphi = {phi}\nvelocity = \"thermal\"\n\
             [[lattice]]\nlo = [0.0, 0.0, 50.0]\nhi = [{w}, {w}, 100.0]\ncells = [{nc}, {nc}, 8]\nmass = 200.0\nphi = {phi}\nvelocity = \"thermal\"\n"
        )
    } else {
        format!(
            "[[lattice]]\nlo = [0.0, 0.0, 0.0]\nhi = [{w}, {w}, 100.0]\ncells = [{n}, {n}, 20]\nmass = 100.0\nphi = {phi}\nvelocity = \"thermal\"\n"
        )
    };
    let _ = coarse_mass;
    format!(
        r#"version = 1
[box]
lengths = [{w}, {w}, {LZ}]
[fluid]
temperature = 1.0
diffusivity = {diffusivity}
shear_viscosity = 1.9
bulk_viscosity = 0.9
[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = {RHO0}
background_pressure = 0.0
[concentration]
scheme = "{scheme}"
entropy = "{entropy}"
antithetic = {antithetic}
[smoothing]
variable = true
h0 = 1.2
grad_h = {grad_h}
{rounds}[[interface]]
axis = "z"
center = 54.5
fine_side = "below"
fine_mass = 100.0
split = {split}
split_placement = "{placement}"
[[interface]]
axis = "z"
center = 4.5
fine_side = "above"
fine_mass = 100.0
split = {split}
split_placement = "{placement}"
{lattices}
[run]
motion = "moving"
dt = {dt}
equilibration_steps = {equilibration}
steps = {steps}
sample_every = 1
seed = {seed}
solute_integrator = "{integrator}"
"#,
        split = o.split,
        placement = o.placement,
        grad_h = o.grad_h,
        rounds = rounds_line(o.fixed_point_iterations),
        dt = o.time_step(),
        diffusivity = o.solute_diffusivity(),
        integrator = o.solute_integrator(),
    )
}

/// The `[smoothing]` line that sets `fixed_point_iterations` (none for the default).
pub(crate) fn rounds_line(rounds: Option<u32>) -> String {
    rounds.map_or(String::new(), |k| format!("fixed_point_iterations = {k}\n"))
}

struct Series {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: Vec<f64>,
}

fn stats_of(s: &[f64]) -> (f64, f64) {
    let m = s.iter().sum::<f64>() / s.len().max(1) as f64;
    (m, correlated_stderr(s).0)
}

fn equilibrium_case(
    o: &EquilibriumOptions,
    scheme: &str,
    entropy: &str,
    phi_bar: f64,
    seed: u64,
    antithetic: bool,
) -> Result<MultiscaleRow, ValidateError> {
    let partner = if antithetic { ", antithetic" } else { "" };
    let label = format!("multiscale {scheme}/{entropy} φ̄ = {phi_bar}{partner}");
    let t_eq = equilibration_time(o, scheme, entropy);
    let t_prod = if o.quick { 250.0 } else { 800.0 };
    let dt = o.time_step();
    let n_eq = (t_eq / dt).round() as u64;
    let n_prod = (t_prod / dt).round() as u64;
    let text = case_text(
        o,
        scheme,
        entropy,
        phi_bar,
        seed,
        antithetic,
        (n_eq, n_prod),
    );
    let cfg = case_config(&label, &text)?;
    let mut run = start(&label, &cfg, |_| {})?;
    let ps = run.sim().particles();
    let (m0, s0) = (ps.fluid_mass(), ps.solute());
    let p_scale: f64 = ps
        .fluid_indices()
        .map(|i| ps.mass[i] * ps.vel[i].iter().map(|v| v.abs()).sum::<f64>())
        .sum();
    advance(&mut run, &label, n_eq, &mut |_, _| {})?;
    let c0 = run.sim().counters();
    let interfaces = cfg.sim.interfaces.clone();
    let b = cfg.sim.sim_box;
    let coarse_mass = interfaces[0].coarse_mass();
    let mut fine = Series {
        mean: vec![],
        var: vec![],
        count: vec![],
    };
    let mut coarse = Series {
        mean: vec![],
        var: vec![],
        count: vec![],
    };
    let mut bins_rho = [0.0; BINS];
    let mut bins_h = [0.0; BINS];
    let mut bins_phi = [0.0; BINS];
    let mut bins_n = [0.0; BINS];
    let mut bins_counts = vec![(0.0, 0.0); BINS];
    let mut bins_t: Vec<Vec<f64>> = vec![Vec::new(); BINS];
    let every = ((0.5 / dt).round() as u64).max(1);
    let mut samples = 0.0;
    // The state after production step k + 1 (k = 0, 1, …) for k a multiple of `every`.
    advance(&mut run, &label, n_prod, &mut |sim, done| {
        let k = done - n_eq - 1;
        if !k.is_multiple_of(every) {
            return;
        }
        samples += 1.0;
        let ps = sim.particles();
        let (mut fs, mut fs2, mut fnn) = (0.0, 0.0, 0.0);
        let (mut cs, mut cs2, mut cn) = (0.0, 0.0, 0.0);
        let mut t_bin = vec![(0.0, 0.0); BINS];
        for i in ps.fluid_indices() {
            let r = ps.pos[i];
            let bin = ((r[2] / LZ * BINS as f64).floor() as usize).min(BINS - 1);
            bins_rho[bin] += ps.rho[i];
            bins_h[bin] += ps.h[i];
            bins_phi[bin] += ps.phi[i];
            bins_n[bin] += 1.0;
            if ps.mass[i] == 100.0 {
                bins_counts[bin].0 += 1.0;
            } else {
                bins_counts[bin].1 += 1.0;
            }
            let v = ps.vel[i];
            t_bin[bin].0 += ps.mass[i] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 3.0;
            t_bin[bin].1 += 1.0;
            let Some((f, u)) = nearest_interface(&interfaces, r, &b) else {
                continue;
            };
            let d = ps.phi[i] - phi_bar;
            match zone(&interfaces[f], u) {
                Zone::FineBulk if ps.mass[i] == 100.0 => {
                    fs += ps.phi[i];
                    fs2 += d * d;
                    fnn += 1.0;
                }
                Zone::CoarseBulk if ps.mass[i] == coarse_mass => {
                    cs += ps.phi[i];
                    cs2 += d * d;
                    cn += 1.0;
                }
                _ => {}
            }
        }
        for (s, (sum, n)) in [(&mut fine, (fs, fnn)), (&mut coarse, (cs, cn))] {
            if n > 0.0 {
                s.mean.push(sum / n);
                s.count.push(n);
            }
        }
        if fnn > 0.0 {
            fine.var.push(fs2 / fnn);
        }
        if cn > 0.0 {
            coarse.var.push(cs2 / cn);
        }
        for (b, t) in t_bin.iter().enumerate() {
            if t.1 > 0.0 {
                bins_t[b].push(t.0 / t.1);
            }
        }
    })?;
    let c1 = run.sim().counters();
    let ps = run.sim().particles();
    let p = ps.momentum();
    let conservation = (
        (ps.fluid_mass() - m0).abs() / m0,
        p.iter().map(|x| x.abs()).fold(0.0, f64::max) / p_scale,
        (ps.solute() - s0).abs() / s0,
    );
    // Theory: the stationary law of the scheme's entropy for the two groups with their mean
    // counts over the whole box (finite-system factor included).
    let th_entropy = if entropy == "binomial" && scheme == "generic" {
        Entropy::Binomial
    } else {
        Entropy::Stirling
    };
    let n_fine = ps.fluid_indices().filter(|&i| ps.mass[i] == 100.0).count();
    let n_coarse = ps.fluid_indices().count() - n_fine;
    let pred = stationary_groups(
        th_entropy,
        1.0,
        &[
            GroupSize {
                mass: 100.0,
                count: n_fine,
            },
            GroupSize {
                mass: coarse_mass,
                count: n_coarse,
            },
        ],
        s0,
    );
    // `paper`: E[φ_i] = φ̄ exactly (module docs), the variance the Stirling law's.
    let linear = scheme == "paper";
    let region = |s: &Series, mass: f64, k: usize| {
        let pm = &pred[k];
        let mean = if linear { phi_bar } else { pm.moments.mean };
        RegionStats {
            mass,
            count: s.count.iter().sum::<f64>() / s.count.len().max(1) as f64,
            phi_mean: stats_of(&s.mean),
            phi_mean_theory: mean,
            variance: stats_of(&s.var),
            variance_theory: pm.variance_finite + (mean - phi_bar).powi(2),
            variance_eq31: eq31_variance(phi_bar, mass, 1.0),
        }
    };
    let fine_r = region(&fine, 100.0, 0);
    let coarse_r = region(&coarse, coarse_mass, 1);
    // Offset fine − coarse: the two series are sampled together; its error from the difference
    // series.
    let diff: Vec<f64> = fine
        .mean
        .iter()
        .zip(&coarse.mean)
        .map(|(a, b)| a - b)
        .collect();
    let (off, off_err) = stats_of(&diff);
    let off_theory = fine_r.phi_mean_theory - coarse_r.phi_mean_theory;
    let z: Vec<f64> = (0..BINS)
        .map(|b| (b as f64 + 0.5) * LZ / BINS as f64)
        .collect();
    let rho_all: f64 = bins_rho.iter().sum::<f64>() / bins_n.iter().sum::<f64>();
    let density_dev: Vec<f64> = (0..BINS)
        .map(|b| bins_rho[b] / bins_n[b].max(1.0) / rho_all - 1.0)
        .collect();
    let temperature: Vec<(f64, f64)> = bins_t.iter().map(|s| stats_of(s)).collect();
    let time = t_prod;
    Ok(MultiscaleRow {
        scheme: format!("{scheme}/{entropy}"),
        phi_bar,
        offset: (off, off_err, off_theory),
        seeds: vec![seed],
        offset_replicas: vec![off],
        variance_replicas: vec![(fine_r.variance.0, coarse_r.variance.0)],
        fine: fine_r,
        coarse: coarse_r,
        z,
        density_dev,
        h: (0..BINS).map(|b| bins_h[b] / bins_n[b].max(1.0)).collect(),
        phi: (0..BINS)
            .map(|b| bins_phi[b] / bins_n[b].max(1.0))
            .collect(),
        temperature,
        counts: bins_counts
            .iter()
            .map(|c| (c.0 / samples, c.1 / samples))
            .collect(),
        equilibration: t_eq,
        splits_per_time: (c1.splits - c0.splits) as f64 / time,
        merges_per_time: (c1.merges - c0.merges) as f64 / time,
        conservation,
        // Set when the table is judged (`row_checks`).
        density_pass: false,
        temperature_pass: false,
        variance_pass: false,
        mean_pass: false,
    })
}

/// One replica from a run `a` and its antithetic partner `b` (the same seed, the solute noise
/// mirrored): the positions, velocities and events of the two are the same (nothing that moves
/// the particles reads φ), so the densities, h, temperatures, counts and rates are `a`'s, and the
/// φ statistics are the pair's averages. Each run samples the scheme's law, so an average has
/// the same expectation; the noise enters φ − φ̄ with opposite signs, so the offset's first-order
/// noise cancels (the variances, even in δφ, gain little).
fn pair_average(a: &MultiscaleRow, b: &MultiscaleRow) -> MultiscaleRow {
    let mid = |x: f64, y: f64| 0.5 * (x + y);
    let region = |ra: &RegionStats, rb: &RegionStats| RegionStats {
        phi_mean: (mid(ra.phi_mean.0, rb.phi_mean.0), ra.phi_mean.1),
        variance: (mid(ra.variance.0, rb.variance.0), ra.variance.1),
        ..ra.clone()
    };
    let offset = mid(a.offset.0, b.offset.0);
    let (fine, coarse) = (region(&a.fine, &b.fine), region(&a.coarse, &b.coarse));
    MultiscaleRow {
        offset: (offset, a.offset.1, a.offset.2),
        offset_replicas: vec![offset],
        variance_replicas: vec![(fine.variance.0, coarse.variance.0)],
        fine,
        coarse,
        phi: a.phi.iter().zip(&b.phi).map(|(&x, &y)| mid(x, y)).collect(),
        conservation: worst(a.conservation, b.conservation),
        ..a.clone()
    }
}

/// The worse of two runs' conservation errors (mass, momentum, solute), each on its own.
fn worst(a: (f64, f64, f64), b: (f64, f64, f64)) -> (f64, f64, f64) {
    (a.0.max(b.0), a.1.max(b.1), a.2.max(b.2))
}

/// Combine the replicas of one case: means over seeds, errors from the seed scatter (the
/// temperature's from the runs' own errors, pooled); the pass flags are set by the table's
/// judgement ([`row_checks`]).
fn combine(reps: &[MultiscaleRow]) -> MultiscaleRow {
    let mut out = reps[0].clone();
    let pick =
        |f: &dyn Fn(&MultiscaleRow) -> f64| over_replicas(&reps.iter().map(f).collect::<Vec<_>>());
    let region = |sel: &dyn Fn(&MultiscaleRow) -> &RegionStats| {
        let r0 = sel(&reps[0]).clone();
        RegionStats {
            count: pick(&|r| sel(r).count).0,
            phi_mean: pick(&|r| sel(r).phi_mean.0),
            variance: pick(&|r| sel(r).variance.0),
            phi_mean_theory: pick(&|r| sel(r).phi_mean_theory).0,
            variance_theory: pick(&|r| sel(r).variance_theory).0,
            ..r0
        }
    };
    out.fine = region(&|r| &r.fine);
    out.coarse = region(&|r| &r.coarse);
    let off = pick(&|r| r.offset.0);
    out.offset = (off.0, off.1, pick(&|r| r.offset.2).0);
    out.seeds = reps.iter().flat_map(|r| r.seeds.iter().copied()).collect();
    out.offset_replicas = reps.iter().map(|r| r.offset.0).collect();
    out.variance_replicas = reps
        .iter()
        .map(|r| (r.fine.variance.0, r.coarse.variance.0))
        .collect();
    let nb = out.z.len();
    out.density_dev = (0..nb).map(|b| pick(&|r| r.density_dev[b]).0).collect();
    out.h = (0..nb).map(|b| pick(&|r| r.h[b]).0).collect();
    out.phi = (0..nb).map(|b| pick(&|r| r.phi[b]).0).collect();
    // Kinetic temperature: velocities decorrelate within a few time units, so each run's own
    // (correlated) standard error is well determined; pool those instead of the scatter of a
    // few replicas (itself uncertain by ±50 % with three).
    out.temperature = (0..nb)
        .map(|b| {
            let n = reps.len() as f64;
            let mean = reps.iter().map(|r| r.temperature[b].0).sum::<f64>() / n;
            let pooled = reps
                .iter()
                .map(|r| r.temperature[b].1.powi(2))
                .sum::<f64>()
                .sqrt()
                / n;
            (mean, pooled)
        })
        .collect();
    out.counts = (0..nb)
        .map(|b| (pick(&|r| r.counts[b].0).0, pick(&|r| r.counts[b].1).0))
        .collect();
    out.splits_per_time = pick(&|r| r.splits_per_time).0;
    out.merges_per_time = pick(&|r| r.merges_per_time).0;
    out.conservation = reps
        .iter()
        .fold((0.0, 0.0, 0.0), |a, r| worst(a, r.conservation));
    // The pass flags are set when the whole table is judged (`row_checks`).
    out
}

/// A row's checks ([`crate::verdict`]): [density and T per bin (density within 1 %, no error
/// estimated; T within 1 % + q σ, τ_int errors pooled over the replicas), the fine and the
/// coarse variance (1 % + q σ), the fine − coarse offset (q σ)], the last two from the scatter
/// of `replicas` replicas.
fn row_checks(r: &MultiscaleRow, replicas: usize) -> [Vec<Check>; 4] {
    let name = format!("{} φ̄ = {}", r.scheme, r.phi_bar);
    let per_bin: Vec<Check> = r
        .density_dev
        .iter()
        .map(|&d| {
            Check::new(
                format!("ρ per bin, {name}"),
                d,
                0.0,
                0.01,
                0.02,
                ErrorSource::Series,
            )
        })
        .chain(r.temperature.iter().map(|&(t, e)| {
            Check::new(
                format!("T per bin, {name}"),
                t - 1.0,
                e,
                0.01,
                0.05,
                ErrorSource::Series,
            )
        }))
        .collect();
    let var = |s: &RegionStats, side: &str| {
        Check::new(
            format!("variance {side}, {name}"),
            s.variance.0 / s.variance_theory - 1.0,
            s.variance.1 / s.variance_theory,
            0.01,
            0.03,
            ErrorSource::Replicas(replicas),
        )
    };
    [
        per_bin,
        vec![var(&r.fine, "fine")],
        vec![var(&r.coarse, "coarse")],
        vec![Check::new(
            format!("mean offset, {name}"),
            r.offset.0 - r.offset.2,
            r.offset.1,
            0.0,
            0.003,
            ErrorSource::Replicas(replicas),
        )],
    ]
}

/// The φ̄ of the rows.
fn phi_bars(o: &EquilibriumOptions) -> &[f64] {
    if !o.phis.is_empty() {
        &o.phis
    } else if o.quick {
        &[0.25, 0.5]
    } else {
        &[0.25, 0.4, 0.5, 0.6, 0.75]
    }
}

/// A run of the table.
type Case = (&'static str, &'static str, f64, u64, bool);

/// Every run: (scheme, entropy, φ̄, seed, antithetic); the seeds are distinct, except that with
/// `antithetic` each seed runs twice, without and with the option.
fn cases(o: &EquilibriumOptions) -> Vec<Case> {
    let mut cases = Vec::new();
    for (k, &phi) in phi_bars(o).iter().enumerate() {
        for r in 0..o.replicas.max(2) as u64 {
            let seed = o.seed_base + 1000 * r + k as u64;
            for (c, &(scheme, entropy)) in SCHEMES.iter().enumerate() {
                if o.schemes[c] && runs_at(c, phi) {
                    let seed = seed + 100 * (c as u64 + 1);
                    cases.push((scheme, entropy, phi, seed, false));
                    if o.antithetic {
                        cases.push((scheme, entropy, phi, seed, true));
                    }
                }
            }
        }
    }
    cases
}

/// `mesomix validate multiscale-equilibrium`: writes `multiscale_equilibrium.{md,json,svg,png}`.
pub fn multiscale_equilibrium(
    o: &EquilibriumOptions,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<MultiscaleReport, ValidateError> {
    let phis = phi_bars(o);
    let cases = cases(o);
    let reps = o.replicas.max(2) as u64;
    let t0 = std::time::Instant::now();
    let runs = run_jobs(&cases, workers, &|&(s, e, phi, seed, anti)| {
        let r = equilibrium_case(o, s, e, phi, seed, anti)?;
        log(&format!(
            "[{:>6.0} s] multiscale {s}/{e} φ̄ = {phi}{} done",
            t0.elapsed().as_secs_f64(),
            if anti { " (antithetic partner)" } else { "" }
        ));
        Ok(r)
    })?;
    // With `antithetic` the runs come in pairs (a run, then its partner): one replica each.
    let runs: Vec<MultiscaleRow> = if o.antithetic {
        runs.chunks(2).map(|p| pair_average(&p[0], &p[1])).collect()
    } else {
        runs
    };
    let mut rows: Vec<MultiscaleRow> = Vec::new();
    for &phi in phis {
        for (scheme, entropy) in SCHEMES {
            let name = format!("{scheme}/{entropy}");
            let group: Vec<MultiscaleRow> = runs
                .iter()
                .filter(|r| r.phi_bar == phi && r.scheme == name)
                .cloned()
                .collect();
            if !group.is_empty() {
                rows.push(combine(&group));
            }
        }
    }
    // Every row's checks in four groups (density and T per bin, the two variances, the
    // offset), judged as one family ([`crate::verdict`]).
    let mut checks: Vec<[Vec<Check>; 4]> =
        rows.iter().map(|r| row_checks(r, reps as usize)).collect();
    let verdict = {
        let mut groups: Vec<&mut [Check]> = checks
            .iter_mut()
            .flat_map(|g| g.iter_mut().map(|c| c.as_mut_slice()))
            .collect();
        judge(&mut groups)
    };
    let row_words: Vec<String> = rows
        .iter_mut()
        .zip(&checks)
        .map(|(r, g)| {
            let no_fail = |k: usize| g[k].iter().all(|c| c.verdict != Verdict::Fail);
            r.density_pass = g[0]
                .iter()
                .filter(|c| c.label.starts_with('ρ'))
                .all(|c| c.verdict != Verdict::Fail);
            r.temperature_pass = g[0]
                .iter()
                .filter(|c| c.label.starts_with('T'))
                .all(|c| c.verdict != Verdict::Fail);
            r.variance_pass = no_fail(1) && no_fail(2);
            r.mean_pass = no_fail(3);
            let with = |v: Verdict| {
                let mut l: Vec<&str> = g
                    .iter()
                    .flatten()
                    .filter(|c| c.verdict == v)
                    .map(|c| c.label.split(' ').next().unwrap_or(""))
                    .collect();
                l.dedup();
                l.join(", ")
            };
            match g
                .iter()
                .flatten()
                .fold(Verdict::Pass, |a, c| a.and(c.verdict))
            {
                Verdict::Pass => "yes".to_string(),
                Verdict::Fail => format!("NO ({})", with(Verdict::Fail)),
                Verdict::Unresolved => format!("not resolved ({})", with(Verdict::Unresolved)),
            }
        })
        .collect();
    let pass = verdict != Verdict::Fail;
    let mut t = format!(
        "Multiscale equilibrium (paper Sec. V), box {w}×{w}×100, fine m = 100 | coarse m = {}, split n = {}, variable h, p_b = 0, Δt = {}, D = {}, {} replicas per row (errors from their scatter)\n\n\
         {}| scheme | φ̄ | fine ⟨φ⟩ | coarse ⟨φ⟩ | fine − coarse (theory) | var fine / theory − 1 | var coarse / theory − 1 | (Eq. 31: fine, coarse) | max \\|ρ dev\\| | T range | splits, merges per t | pass |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
        100 * o.split,
        o.split,
        o.time_step(),
        o.solute_diffusivity(),
        reps,
        if o.antithetic {
            "Each replica is the average of a run and its antithetic partner (`concentration.antithetic = true`: \
             the same motion, the solute noise mirrored), so the offset's first-order noise cancels.\n\n"
        } else {
            ""
        },
        w = o.width
    );
    for (r, verdict) in rows.iter().zip(&row_words) {
        let dv = |s: &RegionStats| {
            (
                s.variance.0 / s.variance_theory - 1.0,
                s.variance.1 / s.variance_theory,
                s.variance.0 / s.variance_eq31 - 1.0,
            )
        };
        let (f, c) = (dv(&r.fine), dv(&r.coarse));
        let max_rho = r.density_dev.iter().map(|d| d.abs()).fold(0.0, f64::max);
        let tmin = r.temperature.iter().map(|t| t.0).fold(f64::MAX, f64::min);
        let tmax = r.temperature.iter().map(|t| t.0).fold(f64::MIN, f64::max);
        let _ = writeln!(
            t,
            "| {} | {} | {:.5} ± {:.5} | {:.5} ± {:.5} | {:+.5} ± {:.5} ({:+.5}) | {:+.2} % ± {:.2} | {:+.2} % ± {:.2} | {:+.2} %, {:+.2} % | {:.2} % | {:.3}–{:.3} | {:.2}, {:.2} | {} |",
            r.scheme,
            r.phi_bar,
            r.fine.phi_mean.0,
            r.fine.phi_mean.1,
            r.coarse.phi_mean.0,
            r.coarse.phi_mean.1,
            r.offset.0,
            r.offset.1,
            r.offset.2,
            100.0 * f.0,
            100.0 * f.1,
            100.0 * c.0,
            100.0 * c.1,
            100.0 * f.2,
            100.0 * c.2,
            100.0 * max_rho,
            tmin,
            tmax,
            r.splits_per_time,
            r.merges_per_time,
            verdict
        );
    }
    let q = |k: usize| {
        checks
            .first()
            .and_then(|g| g[k].iter().find(|c| c.stderr > 0.0).or(g[k].first()))
            .map_or(f64::NAN, |c| c.quantile)
    };
    let _ = writeln!(
        t,
        "\nChecks: density per bin within 1 %; T per bin within 1 % + {:.2} σ (σ pooled from the \
         runs' own errors); variances per region within 1 % + {:.2} σ and the fine − coarse offset \
         within {:.2} σ of the theory, σ from the scatter of the replicas and q from Student's t \
         with R − 1 degrees of freedom, each at its share of a {:.0} % false-failure rate for the \
         table. Resolved when they can catch a 5 % T, 3 % variance or 0.003 offset deviation.",
        q(0),
        q(1),
        q(3),
        100.0 * crate::verdict::FAMILY_ALPHA
    );
    let _ = write!(t, "{}", equilibration_note(o, &rows));
    let _ = write!(t, "{}", time_step_note(o));
    let groups: Vec<&[Check]> = checks
        .iter()
        .flat_map(|g| g.iter().map(|c| c.as_slice()))
        .collect();
    let _ = writeln!(t, "\n{}", summary(verdict, &groups));
    let worst_cons = rows.iter().fold((0.0f64, 0.0f64, 0.0f64), |a, r| {
        (
            a.0.max(r.conservation.0),
            a.1.max(r.conservation.1),
            a.2.max(r.conservation.2),
        )
    });
    let _ = writeln!(
        t,
        "\nConservation over each run (worst case): mass {:.1e}, momentum {:.1e} (of Σm|v|), solute {:.1e}.",
        worst_cons.0, worst_cons.1, worst_cons.2
    );
    let report = MultiscaleReport {
        split: o.split,
        solute_integrator: o.solute_integrator(),
        antithetic: o.antithetic,
        rows,
        pass,
        table_markdown: t,
    };
    write_report(
        out,
        "multiscale_equilibrium",
        &report.table_markdown,
        &report,
        "multiscale_equilibrium",
        (900, 900),
        &MultiscaleFigure { report: &report },
    )?;
    Ok(report)
}

struct MultiscaleFigure<'a> {
    report: &'a MultiscaleReport,
}

const COLORS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
];

impl Figure for MultiscaleFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let panels = root.split_evenly((3, 1));
        let all = &self.report.rows;
        // The generic/binomial rows, or all when that scheme was not run.
        let main = "generic/binomial";
        let rows: Vec<&MultiscaleRow> = if all.iter().any(|r| r.scheme == main) {
            all.iter().filter(|r| r.scheme == main).collect()
        } else {
            all.iter().collect()
        };
        // (a) h(z) (paper Fig. 3b), the axis from the data (h grows as n^(1/3) with the split).
        let (h_lo, h_hi) = rows.first().map_or((5.5, 8.0), |r| {
            let lo = r.h.iter().copied().fold(f64::MAX, f64::min);
            let hi = r.h.iter().copied().fold(f64::MIN, f64::max);
            ((lo - 0.5).floor().min(5.5), (hi + 0.5).ceil().max(8.0))
        });
        let mut c = ChartBuilder::on(&panels[0])
            .caption("h(z) (Fig. 3b)", ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..LZ, h_lo..h_hi)
            .map_err(|x| e(&x))?;
        c.configure_mesh().y_desc("h").draw().map_err(|x| e(&x))?;
        if let Some(r) = rows.first() {
            c.draw_series(LineSeries::new(
                r.z.iter().zip(&r.h).map(|(&z, &h)| (z, h)),
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
        }
        // (b) φ(z) for each φ̄ (Fig. 4a).
        let mut c = ChartBuilder::on(&panels[1])
            .caption(
                format!(
                    "φ(z), {} (Fig. 4a)",
                    rows.first().map_or(main, |r| r.scheme.as_str())
                ),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..LZ, 0.2..0.8)
            .map_err(|x| e(&x))?;
        c.configure_mesh().y_desc("φ").draw().map_err(|x| e(&x))?;
        for (k, r) in rows.iter().enumerate() {
            let col = COLORS[k % COLORS.len()];
            c.draw_series(LineSeries::new(
                r.z.iter().zip(&r.phi).map(|(&z, &p)| (z, p)),
                col.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label(format!("φ̄ = {}", r.phi_bar))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        draw_legend(&mut c)?;
        // (c) density deviation and temperature.
        let mut c = ChartBuilder::on(&panels[2])
            .caption(
                "density / mean − 1 and k_BT − 1 per bin",
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..LZ, -0.04..0.04)
            .map_err(|x| e(&x))?;
        c.configure_mesh().x_desc("z").draw().map_err(|x| e(&x))?;
        if let Some(r) = rows.first() {
            c.draw_series(LineSeries::new(
                r.z.iter().zip(&r.density_dev).map(|(&z, &d)| (z, d)),
                BLUE.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label("ρ/⟨ρ⟩ − 1")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
            c.draw_series(LineSeries::new(
                r.z.iter().zip(&r.temperature).map(|(&z, t)| (z, t.0 - 1.0)),
                RED.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label("T − 1")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        draw_legend(&mut c)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(quick: bool, schemes: [bool; 3], seed_base: u64) -> EquilibriumOptions {
        EquilibriumOptions {
            split: 2,
            width: 50.0,
            quick,
            replicas: 4,
            placement: "boltzmann",
            grad_h: false,
            fixed_point_iterations: None,
            seed_base,
            schemes,
            phis: Vec::new(),
            antithetic: false,
            dt: None,
            equilibration: None,
            diffusivity: None,
            groot_warren_solute: false,
        }
    }

    #[test]
    fn the_table_names_the_solute_integrator_and_the_time_step_part_it_expects() {
        let mut o = options(false, [true; 3], 0);
        // Euler–Maruyama's kΔt/2 at Δt = 0.02: k = 0.167 (m = 100) and 0.167 × 2^(−2/3) (m = 200).
        assert!((time_step_bias(&o, 100.0) - 0.00167).abs() < 1e-12);
        assert!((time_step_bias(&o, 200.0) - 0.00167 * 0.5f64.powf(2.0 / 3.0)).abs() < 1e-12);
        assert!(time_step_note(&o).contains("+0.17 % fine and +0.11 % coarse"));
        let text = case_text(&o, "generic", "binomial", 0.5, 1, false, (1, 1));
        assert!(text.contains("solute_integrator = \"split\""), "{text}");
        o.groot_warren_solute = true;
        assert_eq!(time_step_bias(&o, 200.0), 0.0);
        assert!(time_step_note(&o).contains("no time-step part"));
        let text = case_text(&o, "generic", "binomial", 0.5, 1, false, (1, 1));
        assert!(
            text.contains("solute_integrator = \"groot_warren\""),
            "{text}"
        );
        case_config("groot_warren", &text).expect("the case with groot_warren is a valid input");
    }

    #[test]
    fn the_offset_relaxes_on_the_slowest_mode_and_the_stirling_rows_wait_five_times_it() {
        let tau1 = offset_relaxation_time(1.0);
        assert!((tau1 - 0.8 * (50.0 / std::f64::consts::PI).powi(2)).abs() < 1e-9);
        // At the start the whole offset is missing; long after, none of it.
        assert!((unrelaxed_offset_fraction(tau1, 0.0, 1e-9) - 1.0).abs() < 0.01);
        assert!(unrelaxed_offset_fraction(tau1, 5000.0, 800.0) < 1e-9);
        // Against the Fickian equation solved on its own (explicit finite differences on the
        // periodic 100, the square-wave start, the bulk zones' means sampled over the
        // production): the paper's 200 + 800 and the quick 150 + 250.
        let fd = |t_eq: f64, t_prod: f64| {
            let (cells, d) = (200usize, 1.0 / RHO0);
            let dz = LZ / cells as f64;
            let dt = 0.2 * dz * dz / d;
            let z = |j: usize| (j as f64 + 0.5) * dz;
            let fine = |zz: f64| (4.5..54.5).contains(&zz);
            let mut u: Vec<f64> = (0..cells)
                .map(|j| if fine(z(j)) { -0.5 } else { 0.5 })
                .collect();
            let bulk = |j: usize, want_fine: bool| {
                let zz = z(j);
                if want_fine {
                    (9.0..50.0).contains(&zz)
                } else {
                    zz > 59.0
                }
            };
            let region = |u: &[f64], f: bool| {
                let sel: Vec<f64> = (0..cells).filter(|&j| bulk(j, f)).map(|j| u[j]).collect();
                sel.iter().sum::<f64>() / sel.len() as f64
            };
            let (mut t, mut acc, mut n, mut step) = (0.0, 0.0, 0.0, 0u64);
            while t < t_eq + t_prod {
                step += 1;
                let next: Vec<f64> = (0..cells)
                    .map(|j| {
                        let (l, r) = (u[(j + cells - 1) % cells], u[(j + 1) % cells]);
                        u[j] + d * dt / (dz * dz) * (l - 2.0 * u[j] + r)
                    })
                    .collect();
                u = next;
                t += dt;
                if t > t_eq && step.is_multiple_of(4) {
                    acc += region(&u, true) - region(&u, false);
                    n += 1.0;
                }
            }
            -acc / n
        };
        for (t_eq, t_prod, want) in [(200.0, 800.0, 0.088), (150.0, 250.0, 0.26)] {
            let f = unrelaxed_offset_fraction(tau1, t_eq, t_prod);
            assert!((f - want).abs() < 0.002, "{t_eq} + {t_prod}: {f}");
            let g = fd(t_eq, t_prod);
            assert!(
                (f - g).abs() < 0.02 * f,
                "{t_eq} + {t_prod}: series {f}, FD {g}"
            );
        }
        // The rows: the paper's start for the exact-mean rows, ≥ 5 τ₁ for generic/stirling.
        let o = options(false, [true; 3], 0);
        assert_eq!(equilibration_time(&o, "generic", "binomial"), 200.0);
        assert_eq!(equilibration_time(&o, "paper", "stirling"), 200.0);
        assert_eq!(equilibration_time(&o, "generic", "stirling"), 1050.0);
        assert_eq!(
            equilibration_time(&options(true, [true; 3], 0), "paper", "stirling"),
            150.0
        );
        let slow = EquilibriumOptions {
            diffusivity: Some(0.5),
            ..o.clone()
        };
        assert_eq!(equilibration_time(&slow, "generic", "stirling"), 2050.0);
        let given = EquilibriumOptions {
            equilibration: Some(300.0),
            ..o
        };
        assert_eq!(equilibration_time(&given, "generic", "stirling"), 300.0);
    }

    #[test]
    fn every_run_has_its_own_seed_and_the_stirling_rows_skip_the_symmetric_phi() {
        for quick in [true, false] {
            let all = cases(&options(quick, [true; 3], 0));
            let mut seeds: Vec<u64> = all.iter().map(|c| c.3).collect();
            seeds.sort_unstable();
            seeds.dedup();
            assert_eq!(seeds.len(), all.len());
            let stirling: Vec<f64> = all
                .iter()
                .filter(|c| c.0 == "generic" && c.1 == "stirling")
                .map(|c| c.2)
                .collect();
            let want: &[f64] = if quick { &[0.25] } else { &[0.25, 0.75] };
            assert_eq!(stirling.len(), 4 * want.len());
            assert!(stirling.iter().all(|p| want.contains(p)));
        }
        // The default base keeps the seeds of the documented runs; another base shares none.
        let base = cases(&options(true, [true, true, false], 0));
        assert_eq!(base[0], ("generic", "binomial", 0.25, 100, false));
        assert_eq!(base[1], ("paper", "stirling", 0.25, 200, false));
        let other = cases(&options(true, [true; 3], 50_000));
        assert!(other.iter().all(|c| base.iter().all(|b| b.3 != c.3)));
        // A selection runs only its rows.
        let only = cases(&options(true, [false, false, true], 0));
        assert!(only.iter().all(|c| c.0 == "generic" && c.1 == "stirling"));
        // Antithetic: each run followed by its partner, the same seed, the runs without the
        // option those of the table without it.
        let anti = cases(&EquilibriumOptions {
            antithetic: true,
            ..options(true, [true; 3], 0)
        });
        let plain = cases(&options(true, [true; 3], 0));
        assert_eq!(anti.len(), 2 * plain.len());
        for (pair, want) in anti.chunks(2).zip(&plain) {
            assert_eq!(pair[0], *want);
            assert_eq!(pair[1], (want.0, want.1, want.2, want.3, true));
        }
    }

    #[test]
    fn an_antithetic_pair_averages_the_phi_statistics_and_keeps_the_motion() {
        let region = |mean: f64, var: f64| RegionStats {
            mass: 100.0,
            count: 800.0,
            phi_mean: (mean, 1e-4),
            phi_mean_theory: 0.4,
            variance: (var, 1e-5),
            variance_theory: 0.0024,
            variance_eq31: 0.0024,
        };
        let row = |off: f64, fine: f64, t: f64| MultiscaleRow {
            scheme: "paper/stirling".into(),
            phi_bar: 0.4,
            fine: region(fine, 0.0024 + off),
            coarse: region(fine - off, 0.0012),
            offset: (off, 2e-4, 0.0),
            seeds: vec![202],
            offset_replicas: vec![off],
            variance_replicas: vec![(0.0024 + off, 0.0012)],
            z: vec![2.5, 7.5],
            density_dev: vec![0.001, -0.001],
            h: vec![6.0, 7.5],
            phi: vec![0.4 + off, 0.4 - off],
            temperature: vec![(t, 0.01), (t, 0.01)],
            counts: vec![(40.0, 0.0), (0.0, 20.0)],
            equilibration: 200.0,
            splits_per_time: 0.2,
            merges_per_time: 0.2,
            conservation: (0.0, 1e-16, 2e-15),
            density_pass: false,
            temperature_pass: false,
            variance_pass: false,
            mean_pass: false,
        };
        let (a, b) = (row(0.0008, 0.4004, 1.01), row(-0.0006, 0.3996, 1.01));
        let p = pair_average(&a, &b);
        assert!((p.offset.0 - 0.0001).abs() < 1e-15);
        assert_eq!(p.offset_replicas, vec![p.offset.0]);
        assert!((p.fine.phi_mean.0 - 0.4).abs() < 1e-15);
        assert!((p.fine.variance.0 - 0.0025).abs() < 1e-15);
        assert!((p.phi[0] - 0.4001).abs() < 1e-15);
        assert_eq!(
            (p.seeds, p.temperature, p.density_dev),
            (a.seeds, a.temperature, a.density_dev)
        );
    }
}
