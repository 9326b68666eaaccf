//! `mesomix validate structure-factor`: fluctuations of every wavelength on the fixed lattice
//! (MODEL §11, issue #21) — beyond the paper, which checks one-particle statistics only.
//!
//! The modes a_k = Σ_i m δφ_i e^{ik·r_i} for k = (2π/L) n on the box's reciprocal lattice (the
//! fixed total solute does not touch them):
//!
//! - **static**: S(k) = ⟨|a_k|²⟩ / (N m²) is flat and equal to the one-particle variance of the
//!   scheme's stationary law without the finite-system factor (the law is a product measure on the
//!   constraint surface, and for k ≠ 0 the constraint drops out). `generic`/`binomial` is held to
//!   its exact law; `paper`/`stirling` (no closed form) to the variance the paper reports, with
//!   fig1's allowance for its linearisation error (1 % at m = 25, 0.3 % at m = 100);
//! - **dynamic**: ⟨a_k(t) a_k*(0)⟩ = ⟨|a_k|²⟩ e^{−Γ(k) t}, Γ(k) the eigenvalue of the discrete SPH
//!   diffusion operator of MODEL §4.1 on the lattice, Γ(k) = 2D Σ_{j≠i} (m/ρ²) F(r_ij)
//!   (1 − cos k·r_ij), summed over the lattice within the support with ρ the summation density
//!   ([`lattice_rate`]). Exact for the `paper` scheme's linear drift; `generic` linearises to Γ
//!   times f = φ̄(1−φ̄) μ′(φ̄) (1 for Stirling, 1 − O(1/N) for the binomial entropy), and the
//!   nonlinear terms are of the order of 1 − f, which the tolerance adds. The continuum (D/ρ) k² is
//!   shown beside it: the lattice value is the test.
//!
//! **Errors**: from the run's own series, with no model of the modes' law ([`data_errors`]): the
//! long-run variance of the class's mean |a_k|² and, by the delta method, of the lag correlation
//! that gives Γ = −ln C(τ)/τ at τ ≈ 0.7/Γ, each with its integrated autocorrelation time from
//! the whole series (Geyer's initial monotone sequence), taken relative and scaled to the tested
//! S and Γ (errors under the hypothesis: a run whose S came out low must not get a smaller
//! error for it). Until 2026-12-23 they were the errors of
//! Gaussian modes with the tested S and Γ ([`gaussian_mode_errors`], still in the JSON beside
//! them): on five seeds the `paper` scheme at m = 25 scattered 1.56× those at large k and failed
//! two runs in five (docs/validation.md). Block errors were tried first and given up: with the
//! 5–20 blocks a run of 50–1000 relaxation times allows, the scatter of block means misjudged the
//! error by 2× either way from class to class. **Tolerance**: Student's t with n/τ − 1 degrees
//! of freedom (n/τ the effective samples behind the error) at a family-wise rate of 5 % over
//! every check of the run (Bonferroni), so a correct code fails a whole run 1 time in 20 at most;
//! Γ is judged through its lag correlation r, whose estimate is near normal, with the band of r
//! mapped into Γ ([`correlation_band`]: asymmetric, longer upward).
//! A class is judged only when the run holds 50 relaxation times of it (the errors are
//! asymptotic ones); the others are reported, not judged.
//!
//! Wave vectors are judged in classes (ten, from (1,0,0) to (4,0,0), 50 wave vectors in all): the
//! vectors a permutation or sign change of n gives, which the cubic lattice gives the same Γ and S.

use crate::verdict::{mean_and_error, pooled_tau};
use crate::{ValidateError, advance, case_config, fig1::paper_reported, run_jobs, start};
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::spec::Entropy;
use mesomix_engine::theory::{GroupSize, eq31_variance, stationary_groups};
use mesomix_run::plot::{Figure, PALETTE, PlotError, draw_error_bars, draw_legend_at};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// Lattice and run of one particle mass (the lattices of `validate fig1`).
#[derive(Debug, Clone, Copy)]
struct MassCase {
    mass: f64,
    box_len: f64,
    cells: usize,
    h: f64,
    dt: f64,
    /// Production time of the full validation.
    time: f64,
    /// Equilibration time (≈ 20 relaxation times of one particle).
    equilibration: f64,
}

const MASSES: [MassCase; 2] = [
    MassCase {
        mass: 100.0,
        box_len: 50.0,
        cells: 10,
        h: 6.0,
        dt: 0.005,
        time: 4000.0,
        equilibration: 100.0,
    },
    MassCase {
        mass: 25.0,
        box_len: 25.0,
        cells: 8,
        h: 3.75,
        dt: 0.002,
        time: 2000.0,
        equilibration: 40.0,
    },
];

/// The mean solute mass fraction of every case.
const PHI: f64 = 0.5;
/// The classes of wave vectors k = (2π/L) n judged: every n obtained from these by permuting
/// and changing the signs of its components (one of ±n), which the cubic lattice's symmetry
/// gives the same Γ and S.
pub(crate) const CLASSES: [[i32; 3]; 10] = [
    [1, 0, 0],
    [1, 1, 0],
    [1, 1, 1],
    [2, 0, 0],
    [2, 1, 1],
    [2, 2, 0],
    [3, 0, 0],
    [2, 2, 2],
    [3, 3, 0],
    [4, 0, 0],
];

/// The distinct wave vectors n of a class, one of each pair ±n.
pub(crate) fn members(class: [i32; 3]) -> Vec<[i32; 3]> {
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut out: Vec<[i32; 3]> = Vec::new();
    for p in perms {
        for signs in 0..8 {
            let n: [i32; 3] = std::array::from_fn(|k| {
                let v = class[p[k]];
                if signs >> k & 1 == 1 { -v } else { v }
            });
            let first = n.iter().find(|&&v| v != 0).copied().unwrap_or(0);
            let n = if first < 0 { n.map(|v| -v) } else { n };
            if !out.contains(&n) {
                out.push(n);
            }
        }
    }
    out
}
/// A class is judged when the run holds this many relaxation times 1/Γ of it (the errors are the
/// long-run ones of Gaussian modes).
const JUDGED_RELAXATIONS: f64 = 50.0;
/// The two model variants.
const SCHEMES: [(&str, &str); 2] = [("paper", "stirling"), ("generic", "binomial")];

/// Γ(k) of the discrete SPH diffusion operator (MODEL §4.1, §11) for a simple-cubic lattice of
/// spacing `a`, particle mass `m`, smoothing length `h`, diffusivity `d`, at wave vector `k`, and
/// the summation density ρ: lattice sums over the sites within the support.
pub fn lattice_rate(kernel: KernelKind, a: f64, m: f64, h: f64, d: f64, k: [f64; 3]) -> (f64, f64) {
    let support = kernel.support(h);
    let reach = (support / a).ceil() as i64;
    let (mut rho, mut sum) = (0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            for l in -reach..=reach {
                let r = [i as f64 * a, j as f64 * a, l as f64 * a];
                let dist = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
                if dist >= support {
                    continue;
                }
                rho += m * kernel.w(dist, h);
                if dist > 0.0 {
                    let kr = k[0] * r[0] + k[1] * r[1] + k[2] * r[2];
                    sum += m * kernel.f(dist, h) * (1.0 - kr.cos());
                }
            }
        }
    }
    (2.0 * d * sum / (rho * rho), rho)
}

/// φ̄(1−φ̄) μ′(φ̄) for N molecules per particle: the factor by which the `generic` drift,
/// linearised, differs from the `paper` one (1 for the Stirling entropy).
fn generic_factor(entropy: Entropy, n: f64, phi: f64) -> f64 {
    let dphi = 1e-5;
    let mu = |p: f64| mesomix_engine::entropy::chemical_potential(entropy, n, p);
    phi * (1.0 - phi) * (mu(phi + dphi) - mu(phi - dphi)) / (2.0 * dphi)
}

/// One wave number of one case.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ShellRow {
    /// Scheme.
    pub scheme: String,
    /// Entropy.
    pub entropy: String,
    /// Particle mass.
    pub mass: f64,
    /// The class of n (k = 2πn/L), as its sorted components.
    pub n: [i32; 3],
    /// Wave vectors in the class.
    pub modes: usize,
    /// |k|.
    pub k: f64,
    /// Measured S(k) = ⟨|a_k|²⟩/(N m²).
    pub s: f64,
    /// Its standard error.
    pub s_stderr: f64,
    /// The one-particle variance S(k) is held to.
    pub s_reference: f64,
    /// Allowed |S − reference|.
    pub s_tolerance: f64,
    /// Measured Γ(k).
    pub gamma: f64,
    /// Its standard error.
    pub gamma_stderr: f64,
    /// Γ of the discrete operator on the lattice (× the `generic` factor).
    pub gamma_lattice: f64,
    /// The continuum (D/ρ) k² (× the `generic` factor).
    pub gamma_continuum: f64,
    /// |Γ − Γ_lattice| that the linearised band allows (q σ_Γ + allowance; shown for
    /// comparison: the judged band is `gamma_bounds`).
    pub gamma_tolerance: f64,
    /// The range of Γ that passes: the band of the lag correlation r about the tested e^{−ΓLΔs}
    /// mapped through Γ = −ln r/(LΔs), longer upward ([`correlation_band`]). Absent in files
    /// written before 2026-12-23, which judged |Γ − Γ_lattice| ≤ `gamma_tolerance`.
    #[serde(default)]
    pub gamma_bounds: Option<[f64; 2]>,
    /// The standard error of S that Gaussian modes would have ([`gaussian_mode_errors`]; the
    /// judged error `s_stderr` comes from the run's own series, [`data_errors`]). Absent in
    /// files written before 2026-12-23, whose `s_stderr` was this one.
    #[serde(default)]
    pub s_stderr_gaussian: Option<f64>,
    /// The same for Γ.
    #[serde(default)]
    pub gamma_stderr_gaussian: Option<f64>,
    /// Independent samples n/τ behind the errors (the poorer of S's and the correlation's):
    /// the Student's t quantile has one fewer degrees of freedom.
    #[serde(default)]
    pub effective_samples: Option<f64>,
    /// The excess kurtosis of the class's quadratures (0 for Gaussian modes).
    #[serde(default)]
    pub kurtosis: Option<f64>,
    /// Relaxation times 1/Γ in the run.
    pub relaxations: f64,
    /// Whether this class is judged (enough relaxation times for five blocks).
    pub judged: bool,
    /// Both checks pass (true when not judged).
    pub pass: bool,
}

/// The report of the validation.
#[derive(Debug, Clone)]
pub struct StructureReport {
    /// Rows, case by case, shell by shell.
    pub rows: Vec<ShellRow>,
    /// The Markdown table.
    pub table_markdown: String,
    /// Every judged row passes.
    pub all_pass: bool,
}

/// The mode amplitudes of one run: per sample, per wave vector (class by class), (Re a_k, Im a_k).
struct Modes {
    /// cos and sin of k·r per particle (tag order), per wave vector.
    phases: Vec<Vec<(f64, f64)>>,
    /// The range of wave vectors of each class.
    classes: Vec<std::ops::Range<usize>>,
    /// Per wave vector, the share of |a_k|² in its real and imaginary parts, Σ cos²/N and
    /// Σ sin²/N (½ and ½, or 1 and 0 for a mode at the zone boundary, which is real).
    weights: Vec<(f64, f64)>,
    samples: Vec<Vec<(f64, f64)>>,
}

impl Modes {
    fn new(pos: &[[f64; 3]], k0: f64) -> Self {
        let mut phases = Vec::new();
        let mut classes = Vec::new();
        for class in CLASSES {
            let start = phases.len();
            for n in members(class) {
                let k = n.map(|v| k0 * v as f64);
                phases.push(
                    pos.iter()
                        .map(|r| {
                            let kr = k[0] * r[0] + k[1] * r[1] + k[2] * r[2];
                            (kr.cos(), kr.sin())
                        })
                        .collect(),
                );
            }
            classes.push(start..phases.len());
        }
        let weights = phases
            .iter()
            .map(|ph: &Vec<(f64, f64)>| {
                let n = ph.len() as f64;
                (
                    ph.iter().map(|p| p.0 * p.0).sum::<f64>() / n,
                    ph.iter().map(|p| p.1 * p.1).sum::<f64>() / n,
                )
            })
            .collect();
        Self {
            phases,
            classes,
            weights,
            samples: Vec::new(),
        }
    }

    fn sample(&mut self, m: &[f64], phi: &[f64], phi_bar: f64) {
        let row = self
            .phases
            .iter()
            .map(|ph| {
                ph.iter().zip(m.iter().zip(phi)).fold(
                    (0.0, 0.0),
                    |(re, im), (&(c, s), (&m, &p))| {
                        let w = m * (p - phi_bar);
                        (re + w * c, im - w * s)
                    },
                )
            })
            .collect();
        self.samples.push(row);
    }

    /// Per sample t, the class means over its wave vectors of |a(t)|² (every sample) and of
    /// Re a(t+lag) a*(t) (the samples with t + lag in the run): the series whose means give S
    /// and the lag correlation, and whose scatter gives their errors ([`data_errors`]).
    fn class_series(&self, c: usize, lag: usize) -> (Vec<f64>, Vec<f64>) {
        let n = self.samples.len();
        let range = self.classes[c].clone();
        let count = range.len() as f64;
        let power = |t: usize| {
            range
                .clone()
                .map(|v| {
                    let (re, im) = self.samples[t][v];
                    re * re + im * im
                })
                .sum::<f64>()
                / count
        };
        let product = |t: usize| {
            range
                .clone()
                .map(|v| {
                    let (re, im) = self.samples[t][v];
                    let (re2, im2) = self.samples[t + lag][v];
                    re2 * re + im2 * im
                })
                .sum::<f64>()
                / count
        };
        (
            (0..n).map(power).collect(),
            (0..n.saturating_sub(lag)).map(product).collect(),
        )
    }

    /// The excess kurtosis ⟨x⁴⟩/⟨x²⟩² − 3 of the real quadratures x of class `c` (those that
    /// carry a share > ¼ of |a_k|²), averaged over them: 0 for Gaussian modes.
    fn excess_kurtosis(&self, c: usize) -> f64 {
        let mut values = Vec::new();
        for v in self.classes[c].clone() {
            let (wc, ws) = self.weights[v];
            for (part, w) in [(0, wc), (1, ws)] {
                if w <= 0.25 {
                    continue;
                }
                let (mut m2, mut m4) = (0.0, 0.0);
                for row in &self.samples {
                    let x = if part == 0 { row[v].0 } else { row[v].1 };
                    m2 += x * x;
                    m4 += x * x * x * x;
                }
                let n = self.samples.len() as f64;
                values.push((m4 / n) / (m2 / n).powi(2) - 3.0);
            }
        }
        values.iter().sum::<f64>() / values.len().max(1) as f64
    }
}

/// The real quadratures a class's modes have (two per complex mode, one for a mode at the zone
/// boundary, which is real), from their weights (Σcos²/N, Σsin²/N).
pub(crate) fn weights_quadratures(weights: &[(f64, f64)]) -> usize {
    weights
        .iter()
        .map(|(c, sn)| usize::from(*c > 0.25) + usize::from(*sn > 0.25))
        .sum()
}

/// The standard errors of S(k) and Γ(k) of a class of Gaussian modes (the linearised dynamics:
/// each quadrature of a_k an Ornstein–Uhlenbeck process of rate Γ and variance S w, sampled
/// every `ds` for `samples` samples), under the hypothesis tested (S = `s`, Γ = `gamma`):
///
/// - S is the mean of |a_k|² = x² + y², whose variance is 2S²(w_c² + w_s²) per mode and whose
///   autocorrelation is e^{−2Γt}: var(Ŝ) = Σ_modes 2S²(w_c² + w_s²) τ / (T n_modes²), τ =
///   Δs coth(ΓΔs) the integrated correlation time of the samples, T = samples × Δs;
/// - Γ̂ = −ln r_L / (L Δs) from the pooled lag-L autocorrelation r_L of the quadratures (φ =
///   e^{−ΓΔs} per sample): Bartlett's variance of an AR(1) autocorrelation, var(r_L) = [(1 −
///   φ^{2L})(1 + φ²)/(1 − φ²) − 2Lφ^{2L}] / (samples × quadratures), and var(Γ̂) = var(r_L) /
///   (φ^L L Δs)².
pub(crate) fn gaussian_mode_errors(
    s: f64,
    gamma: f64,
    ds: f64,
    lag: usize,
    samples: usize,
    weights: &[(f64, f64)],
) -> (f64, f64) {
    let t = samples as f64 * ds;
    let n_modes = weights.len() as f64;
    let tau = ds / (gamma * ds).tanh();
    let var_s = weights
        .iter()
        .map(|(c, sn)| 2.0 * s * s * (c * c + sn * sn))
        .sum::<f64>()
        * tau
        / (t * n_modes * n_modes);
    let quadratures = weights_quadratures(weights) as f64;
    let phi = (-gamma * ds).exp();
    let l = lag as f64;
    let phi_2l = phi.powf(2.0 * l);
    let bartlett = (1.0 - phi_2l) * (1.0 + phi * phi) / (1.0 - phi * phi) - 2.0 * l * phi_2l;
    let var_r = bartlett / (samples as f64 * quadratures);
    let var_gamma = var_r / (phi.powf(l) * l * ds).powi(2);
    (var_s.sqrt(), var_gamma.sqrt())
}

/// The sampling errors of a class's S and lag correlation from the run's own series, with no
/// model of the modes' law (issue #22: the Gaussian-mode formulas of [`gaussian_mode_errors`]
/// were too small for the `paper` scheme at m = 25 and large k). `power[t]` is the class mean
/// of |a_k(t)|², `product[t]` that of Re a_k(t+L) a_k*(t), and `r` the lag correlation
/// measured from them:
///
/// - S̄ ∝ the mean of `power`, of variance var(power) τ/n with τ its integrated
///   autocorrelation time (in samples; Geyer's initial monotone sequence, [`pooled_tau`]);
/// - r̂ = mean(product)/mean(power) is a ratio: by the delta method its error is that of the
///   mean of z_t = (product_t − r power_t)/mean(power), again with z's own τ.
///
/// Returns (error of the mean of `power`, error of r̂, the effective number n/τ of independent
/// samples of the poorer of the two, which sets the degrees of freedom of the quantile). The
/// validation scales the first to the tested S (it uses the relative error) and divides the
/// second by the tested r, so that the errors are those under the hypothesis, as a test's are.
pub(crate) fn data_errors(power: &[f64], product: &[f64], r: f64) -> (f64, f64, f64) {
    let n_p = product.len();
    let mean_power = power.iter().sum::<f64>() / power.len().max(1) as f64;
    let z: Vec<f64> = product
        .iter()
        .zip(&power[..n_p.min(power.len())])
        .map(|(u, w)| (u - r * w) / mean_power)
        .collect();
    let tau_s = pooled_tau(&[power]);
    let tau_r = pooled_tau(&[&z]);
    let (_, s_err) = mean_and_error(power, tau_s);
    let (_, r_err) = mean_and_error(&z, tau_r);
    let n_eff = (power.len() as f64 / tau_s).min(z.len() as f64 / tau_r);
    (s_err, r_err, n_eff)
}

struct Job {
    scheme: &'static str,
    entropy: &'static str,
    m: MassCase,
    seed: u64,
    quick: bool,
}

fn case_text(job: &Job, sample_every: u64) -> String {
    let m = &job.m;
    let time = if job.quick { m.time / 10.0 } else { m.time };
    let steps = (time / m.dt).round() as u64 / sample_every * sample_every;
    let eq = (m.equilibration / m.dt).round() as u64;
    format!(
        r#"version = 1
[box]
lengths = [{l}, {l}, {l}]
[concentration]
scheme = "{scheme}"
entropy = "{entropy}"
mobility = "harmonic"
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [{l}, {l}, {l}]
cells = [{n}, {n}, {n}]
mass = {mass}
phi = {PHI}
smoothing_length = {h}
[run]
motion = "fixed"
dt = {dt}
equilibration_steps = {eq}
steps = {steps}
sample_every = {sample_every}
seed = {seed}
"#,
        l = m.box_len,
        n = m.cells,
        mass = m.mass,
        h = m.h,
        dt = m.dt,
        scheme = job.scheme,
        entropy = job.entropy,
        seed = job.seed,
    )
}

/// Run one case and make its rows; `checks` is the number of checks of the whole run (for the
/// family-wise tolerance).
fn run_case(job: &Job, checks: usize) -> Result<Vec<ShellRow>, ValidateError> {
    let m = &job.m;
    let a = m.box_len / m.cells as f64;
    let k0 = 2.0 * std::f64::consts::PI / m.box_len;
    let kernel = KernelKind::CubicSpline;
    let d = 1.0;
    let entropy = if job.entropy == "binomial" {
        Entropy::Binomial
    } else {
        Entropy::Stirling
    };
    let factor = if job.scheme == "generic" {
        generic_factor(entropy, m.mass, PHI)
    } else {
        1.0
    };
    let rates: Vec<(f64, f64)> = CLASSES
        .iter()
        .map(|n| lattice_rate(kernel, a, m.mass, m.h, d, n.map(|v| k0 * v as f64)))
        .collect();
    // Sample ten times per relaxation time of the fastest shell.
    let fastest = rates.iter().map(|r| r.0 * factor).fold(0.0, f64::max);
    let sample_every = ((0.1 / fastest / m.dt).floor() as u64).max(1);
    let ds = sample_every as f64 * m.dt;
    let label = format!("{}/{} m={}", job.scheme, job.entropy, m.mass);
    let cfg = case_config(&label, &case_text(job, sample_every))?;
    let mut run = start(&label, &cfg, |_| {})?;
    let eq = cfg.plan.equilibration_steps;
    advance(&mut run, &label, eq, &mut |_, _| {})?;
    let ps = run.sim().particles();
    let order = ps.indices_by_tag();
    let pos: Vec<[f64; 3]> = order.iter().map(|&i| ps.pos[i]).collect();
    let mass: Vec<f64> = order.iter().map(|&i| ps.mass[i]).collect();
    let n_part = order.len();
    let mut modes = Modes::new(&pos, k0);
    let mut phi = vec![0.0; n_part];
    let steps = cfg.plan.steps;
    advance(&mut run, &label, steps, &mut |sim, step| {
        if step > eq && (step - eq).is_multiple_of(sample_every) {
            // (Fixed particles keep their storage order; by tag all the same.)
            let ps = sim.particles();
            for (k, i) in ps.indices_by_tag().into_iter().enumerate() {
                phi[k] = ps.phi[i];
            }
            modes.sample(&mass, &phi, PHI);
        }
    })?;
    let predictions = stationary_groups(
        entropy,
        1.0,
        &[GroupSize {
            mass: m.mass,
            count: n_part,
        }],
        PHI * m.mass * n_part as f64,
    );
    let e31 = eq31_variance(PHI, m.mass, 1.0);
    let (s_reference, allowance) = if job.scheme == "paper" {
        let allowance = if m.mass < 50.0 { 0.01 } else { 0.003 };
        (e31 * (1.0 + paper_reported(m.mass, PHI)), allowance * e31)
    } else {
        (predictions[0].moments.variance, 0.0)
    };
    let time = modes.samples.len() as f64 * ds;
    let rows = CLASSES
        .iter()
        .enumerate()
        .map(|(s, &n)| {
            let (lat, rho) = rates[s];
            let gamma_lattice = lat * factor;
            let k = k0 * (n.iter().map(|v| (v * v) as f64).sum::<f64>()).sqrt();
            let gamma_continuum = factor * d / rho * k * k;
            let lag = ((0.7 / (gamma_lattice * ds)).round() as usize).max(1);
            let relaxations = gamma_lattice * time;
            let (power, product) = modes.class_series(s, lag);
            let mean_power = power.iter().sum::<f64>() / power.len() as f64;
            let mean_product = product.iter().sum::<f64>() / product.len() as f64;
            let s_mean = mean_power / (n_part as f64 * m.mass * m.mass);
            let quadratures = weights_quadratures(&modes.weights[modes.classes[s].clone()]);
            let r = unbiased_correlation(
                mean_product / mean_power,
                lag,
                modes.samples.len(),
                quadratures,
            );
            let gamma = -r.ln() / (lag as f64 * ds);
            let weights = &modes.weights[modes.classes[s].clone()];
            let (s_err_gaussian, gamma_err_gaussian) = gaussian_mode_errors(
                s_reference,
                gamma_lattice,
                ds,
                lag,
                modes.samples.len(),
                weights,
            );
            let (power_err, r_err, n_eff) = data_errors(&power, &product, r);
            // The errors under the tested values, as the Gaussian ones: the run gives the
            // relative error (the law's shape and τ), the hypothesis its scale — else a run whose
            // S came out low would get a smaller error and fail more often on that side
            // (var Ŝ ∝ S² for a law of given shape; Γ̂'s error is δr/(r L Δs) at r = e^{−ΓLΔs}).
            let s_err = power_err / mean_power * s_reference;
            let r_tested = (-gamma_lattice * lag as f64 * ds).exp();
            let gamma_err = r_err / (r_tested * lag as f64 * ds);
            let judged = relaxations >= JUDGED_RELAXATIONS;
            let q = student_quantile(checks, n_eff - 1.0);
            let s_tolerance = q * s_err + allowance;
            let gamma_tolerance = q * gamma_err + (1.0 - factor).abs() * gamma_lattice;
            let gamma_bounds = correlation_band(
                r_tested,
                q * r_err + r_tested * (1.0 - factor).abs() * gamma_lattice * lag as f64 * ds,
                lag as f64 * ds,
            );
            let pass = !judged
                || ((s_mean - s_reference).abs() <= s_tolerance
                    && (gamma_bounds[0]..=gamma_bounds[1]).contains(&gamma));
            ShellRow {
                scheme: job.scheme.into(),
                entropy: job.entropy.into(),
                mass: m.mass,
                n,
                modes: modes.classes[s].len(),
                k,
                s: s_mean,
                s_stderr: s_err,
                s_reference,
                s_tolerance,
                gamma,
                gamma_stderr: gamma_err,
                gamma_lattice,
                gamma_continuum,
                gamma_tolerance,
                gamma_bounds: Some(gamma_bounds),
                s_stderr_gaussian: Some(s_err_gaussian),
                gamma_stderr_gaussian: Some(gamma_err_gaussian),
                effective_samples: Some(n_eff),
                kurtosis: Some(modes.excess_kurtosis(s)),
                relaxations,
                judged,
                pass,
            }
        })
        .collect();
    Ok(rows)
}

/// The lag-`lag` autocorrelation `r` pooled over `series` independent Gaussian series of `n`
/// samples each with known (zero) mean, corrected for the bias of the ratio estimator: for AR(1)
/// series of coefficient φ, E[Σĉ_L/Σĉ_0] = φ^L (1 − 2L/(n·series)) + O(1/n²) (the delta method,
/// E[A/B] ≈ E[A]/E[B] − Cov(A,B)/E[B]² + E[A]Var(B)/E[B]³, with n Cov(ĉ_L, ĉ_0)/(2c₀²) =
/// φ^L (L + q) and n Var(ĉ_0)/(2c₀²) = q, q = (1+φ²)/(1−φ²), each divided by the number of
/// series pooled; White 1961 for one series at L = 1; checked against 4000 simulated series).
/// So Γ̂ = −ln r̂/(LΔs) is high by 2/(T·series) unless corrected.
pub(crate) fn unbiased_correlation(r: f64, lag: usize, n: usize, series: usize) -> f64 {
    r / (1.0 - 2.0 * lag as f64 / (n * series) as f64)
}

/// The two-sided normal quantile at a family-wise rate of 5 % over `checks` checks (Bonferroni:
/// each at 5 %/checks): 3.48 for 80 checks, 3.23 for 40.
pub(crate) fn normal_quantile(checks: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    let p = 1.0 - 0.05 / (2.0 * checks.max(1) as f64);
    Normal::new(0.0, 1.0)
        .map(|n| n.inverse_cdf(p))
        .unwrap_or(3.5)
}

/// The Γ that pass when the lag correlation r̂ (of which Γ̂ = −ln r̂ / `lag_time`) is judged
/// within `band` of the tested `r`: [−ln(r + band), −ln(r − band)] / `lag_time`. The estimate of r
/// is a ratio of means and close to normal; Γ̂ is its logarithm, whose distribution has a longer
/// upper tail (an r̂ low by 3σ of a 10 % error reads as Γ̂ high by 3.6σ of Γ's linearised
/// error), so a symmetric band in Γ failed correct runs on the high side: four of 25 quick runs
/// failed that way, each on a Γ too high by 26–44 % (docs/validation.md).
pub(crate) fn correlation_band(r: f64, band: f64, lag_time: f64) -> [f64; 2] {
    let low = -(r + band).ln() / lag_time;
    let high = -(r - band).max(f64::MIN_POSITIVE).ln() / lag_time;
    [low, high]
}

/// The two-sided Student's t quantile with `dof` degrees of freedom at a family-wise rate of
/// 5 % over `checks` checks (Bonferroni), for errors estimated from a run's own series of
/// `dof` + 1 effective samples; the normal quantile when `dof` is large or not finite.
pub(crate) fn student_quantile(checks: usize, dof: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    if !dof.is_finite() || dof > 1e6 {
        return normal_quantile(checks);
    }
    let p = 1.0 - 0.05 / (2.0 * checks.max(1) as f64);
    StudentsT::new(0.0, 1.0, dof.max(1.0))
        .map(|t| t.inverse_cdf(p))
        .unwrap_or(f64::INFINITY)
}

/// Run the validation (`quick`: a tenth of the length, shells judged only with enough
/// relaxation times; `masses`: which of m = 100, 25 to run, all when empty; 4 × `seed` added to every
/// case's seed, 0 for the runs of docs/validation.md) with `workers` concurrent cases, and write
/// `structure_factor.md`, `.json`, `.svg`, `.png` into `out`.
pub fn run(
    quick: bool,
    masses: &[f64],
    seed: u64,
    workers: usize,
    out: &Path,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<StructureReport, ValidateError> {
    let mut jobs = Vec::new();
    for (scheme, entropy) in SCHEMES {
        for m in MASSES {
            if masses.is_empty() || masses.contains(&m.mass) {
                // Four cases at most: a stride of 4 keeps the cases of different `seed`s on
                // different noise streams (with `+ seed` alone, case 1 of seed s was case 0 of
                // seed s + 1, and `--mass 25 --seed 1004` and `1005` failed as one run).
                let seed = 3000 + jobs.len() as u64 + 4 * seed;
                jobs.push(Job {
                    scheme,
                    entropy,
                    m,
                    seed,
                    quick,
                });
            }
        }
    }
    // Two checks (S and Γ) per shell per case.
    let checks = 2 * CLASSES.len() * jobs.len();
    log(&format!(
        "structure-factor: {} cases on {workers} workers ({})",
        jobs.len(),
        if quick { "quick" } else { "full" }
    ));
    let t0 = std::time::Instant::now();
    let log_lines = std::sync::Mutex::new(log);
    let results = run_jobs(&jobs, workers, &|job| {
        let rows = run_case(job, checks)?;
        if let Ok(mut f) = log_lines.lock() {
            f(&format!(
                "[{:>6.0} s] {}/{} m={}: done",
                t0.elapsed().as_secs_f64(),
                job.scheme,
                job.entropy,
                job.m.mass
            ));
        }
        Ok(rows)
    })?;
    report(out, results.into_iter().flatten().collect())
}

/// The report of `rows`, written into `out`: `structure_factor.md`, `.json`, `.svg`, `.png`.
fn report(out: &Path, rows: Vec<ShellRow>) -> Result<StructureReport, ValidateError> {
    let report = StructureReport {
        all_pass: rows.iter().all(|r| r.pass),
        table_markdown: table(&rows),
        rows,
    };
    crate::write_report(
        out,
        "structure_factor",
        &report.table_markdown,
        &report.rows,
        "structure_factor",
        (1200, 520),
        &StructureFigure { rows: &report.rows },
    )?;
    Ok(report)
}

/// Redraw the table and the plot from an earlier run's `structure_factor.json` in `out` (no
/// simulation).
pub fn replot(out: &Path) -> Result<StructureReport, ValidateError> {
    let path = out.join("structure_factor.json");
    let failed = |source: std::io::Error| {
        ValidateError::Output(mesomix_run::output::OutputError {
            path: path.clone(),
            source,
        })
    };
    let text = std::fs::read_to_string(&path).map_err(failed)?;
    let rows: Vec<ShellRow> =
        serde_json::from_str(&text).map_err(|e| failed(std::io::Error::other(e)))?;
    report(out, rows)
}

/// The Markdown table.
pub fn table(rows: &[ShellRow]) -> String {
    let mut t = String::from(
        "| scheme / entropy | m | n (modes) | k | S(k) / reference − 1 | Γ measured | Γ lattice | Γ continuum | Γ / lattice − 1 | relaxations | pass |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            t,
            "| {}/{} | {} | ({}, {}, {}) ({}) | {:.4} | {:+.2} % ± {:.2} (tol. {:.2}) | {:.5} ± {:.5} | {:.5} | {:.5} | {:+.1} % (tol. {}) | {:.0} | {} |",
            r.scheme,
            r.entropy,
            r.mass,
            r.n[0],
            r.n[1],
            r.n[2],
            r.modes,
            r.k,
            100.0 * (r.s / r.s_reference - 1.0),
            100.0 * r.s_stderr / r.s_reference,
            100.0 * r.s_tolerance / r.s_reference,
            r.gamma,
            r.gamma_stderr,
            r.gamma_lattice,
            r.gamma_continuum,
            100.0 * (r.gamma / r.gamma_lattice - 1.0),
            match r.gamma_bounds {
                Some([lo, hi]) => format!(
                    "−{:.1}/+{:.1}",
                    100.0 * (1.0 - lo / r.gamma_lattice),
                    100.0 * (hi / r.gamma_lattice - 1.0)
                ),
                None => format!("{:.1}", 100.0 * r.gamma_tolerance / r.gamma_lattice),
            },
            r.relaxations,
            match (r.judged, r.pass) {
                (false, _) => "not judged (< 50 relaxations)",
                (true, true) => "yes",
                (true, false) => "**no**",
            }
        );
    }
    t
}

struct StructureFigure<'a> {
    rows: &'a [ShellRow],
}

impl StructureFigure<'_> {
    /// The rows of one case (`scheme/entropy`, mass), in k order.
    fn rows_of(&self, name: &str, mass: f64) -> Vec<&ShellRow> {
        let mut mine: Vec<&ShellRow> = self
            .rows
            .iter()
            .filter(|r| format!("{}/{}", r.scheme, r.entropy) == name && r.mass == mass)
            .collect();
        mine.sort_by(|a, b| a.k.total_cmp(&b.k));
        mine
    }
}

impl Figure for StructureFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let (left, right) = root.split_horizontally(600);
        let cases: Vec<(String, f64)> = {
            let mut c: Vec<(String, f64)> = Vec::new();
            for r in self.rows {
                let key = (format!("{}/{}", r.scheme, r.entropy), r.mass);
                if !c.contains(&key) {
                    c.push(key);
                }
            }
            c
        };
        let kmax = self.rows.iter().map(|r| r.k).fold(0.0, f64::max) * 1.1;
        let dev = |r: &ShellRow| 100.0 * (r.s / r.s_reference - 1.0);
        let span = self
            .rows
            .iter()
            .map(|r| dev(r).abs() + 200.0 * r.s_stderr / r.s_reference)
            .fold(1.0, f64::max);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                "static: S(k) against the one-particle variance",
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..kmax, -span..span)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("k")
            .y_desc("S(k) / reference − 1 [%]")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        for (c, (name, mass)) in cases.iter().enumerate() {
            let col = PALETTE[c % PALETTE.len()];
            let off = (c as f64 - 1.5) * 0.004;
            let mine = self.rows_of(name, *mass);
            draw_error_bars(
                &mut chart,
                mine.iter()
                    .map(|r| (r.k + off, dev(r), 100.0 * r.s_stderr / r.s_reference)),
                col,
                format!("{name} m = {mass} (±1σ)"),
            )?;
        }
        draw_legend_at(&mut chart, SeriesLabelPosition::LowerRight)?;
        let gmax = self
            .rows
            .iter()
            .map(|r| r.gamma_continuum.max(r.gamma + r.gamma_stderr))
            .fold(0.0, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&right)
            .caption("dynamic: decay rate Γ(k) of each mode", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..kmax, 0.0..gmax)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("k")
            .y_desc("Γ(k)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        for (c, (name, mass)) in cases.iter().enumerate() {
            let col = PALETTE[c % PALETTE.len()];
            let mine = self.rows_of(name, *mass);
            draw_error_bars(
                &mut chart,
                mine.iter().map(|r| (r.k, r.gamma, r.gamma_stderr)),
                col,
                format!("{name} m = {mass} measured"),
            )?;
            chart
                .draw_series(LineSeries::new(
                    mine.iter().map(|r| (r.k, r.gamma_lattice)),
                    col,
                ))
                .map_err(|x| e(&x))?
                .label("lattice operator")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
            chart
                .draw_series(DashedLineSeries::new(
                    mine.iter().map(|r| (r.k, r.gamma_continuum)),
                    4,
                    4,
                    col.stroke_width(1),
                ))
                .map_err(|x| e(&x))?
                .label("continuum (D/ρ) k²")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.mix(0.5)));
        }
        draw_legend_at(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// MODEL §11: on a 10³ lattice, a = 5, h = 6, m = 100, D = 1, ρ = 0.80065 by summation and
    /// Γ(2π/50) = 0.01857 against the continuum 0.01972.
    #[test]
    fn the_lattice_rate_is_models_value() {
        let k = 2.0 * std::f64::consts::PI / 50.0;
        let (g, rho) = lattice_rate(KernelKind::CubicSpline, 5.0, 100.0, 6.0, 1.0, [k, 0.0, 0.0]);
        // Cubic symmetry: the same rate along y, and a class has 3 (100), 6 (110), 4 (111),
        // 12 (211) wave vectors.
        let (gy, _) = lattice_rate(KernelKind::CubicSpline, 5.0, 100.0, 6.0, 1.0, [0.0, k, 0.0]);
        assert!((g - gy).abs() < 1e-15);
        let counts: Vec<usize> = CLASSES.iter().map(|&c| members(c).len()).collect();
        assert_eq!(counts, [3, 6, 4, 3, 12, 6, 3, 4, 6, 3]);
        assert!((rho - 0.80065).abs() < 5e-6, "ρ = {rho}");
        assert!((g - 0.01857).abs() < 5e-6, "Γ = {g}");
        assert!((k * k / rho - 0.01972).abs() < 5e-6);
        // Stirling's linearised generic drift is the paper's; the binomial one is 1 − O(1/N).
        assert!((generic_factor(Entropy::Stirling, 100.0, 0.5) - 1.0).abs() < 1e-8);
        let f = generic_factor(Entropy::Binomial, 100.0, 0.5);
        assert!((0.98..1.0).contains(&f), "{f}");
    }

    /// The band of Γ is that of r mapped through −ln: at r = ½ ± 0.05 (lag time 1) it reaches
    /// 0.095 below ln 2 and 0.105 above, and contains exactly the Γ whose r is in the band.
    #[test]
    fn the_rate_band_is_the_correlation_band_through_the_logarithm() {
        let [lo, hi] = correlation_band(0.5, 0.05, 1.0);
        let g = 2f64.ln();
        assert!((g - lo - 0.0953).abs() < 1e-4, "{lo}");
        assert!((hi - g - 0.1054).abs() < 1e-4, "{hi}");
        for r in [0.449, 0.451, 0.549, 0.551] {
            let gamma = -f64::ln(r);
            assert_eq!(
                (lo..=hi).contains(&gamma),
                (0.45..=0.55).contains(&r),
                "{r}"
            );
        }
        // A band wider than r leaves no upper bound worth the name, and no NaN.
        assert!(correlation_band(0.1, 0.2, 1.0)[1] > 100.0);
    }

    /// Uniform draws in (0, 1) from SplitMix64 (a plain LCG's successive outputs are correlated
    /// enough to bias these estimators at the 3σ level).
    pub(crate) fn uniforms(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
    }

    /// Standard normal draws (Box–Muller on [`uniforms`]).
    pub(crate) fn normals(seed: u64) -> impl FnMut() -> f64 {
        let mut u = uniforms(seed);
        move || {
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
        }
    }

    /// The validation's estimates from one complex mode series: (Ŝ, Γ̂, data-based error of Ŝ,
    /// of Γ̂).
    fn estimates(series: &[(f64, f64)], lag: usize, ds: f64) -> (f64, f64, f64, f64) {
        let samples = series.len();
        let power: Vec<f64> = series.iter().map(|a| a.0 * a.0 + a.1 * a.1).collect();
        let product: Vec<f64> = (0..samples - lag)
            .map(|t| series[t].0 * series[t + lag].0 + series[t].1 * series[t + lag].1)
            .collect();
        let c0 = power.iter().sum::<f64>() / samples as f64;
        let cl = product.iter().sum::<f64>() / product.len() as f64;
        let r = unbiased_correlation(cl / c0, lag, samples, 2);
        let (s_err, r_err, _) = data_errors(&power, &product, r);
        let gamma = -r.ln() / (lag as f64 * ds);
        (c0, gamma, s_err, r_err / (r * lag as f64 * ds))
    }

    /// The four estimates of [`estimates`] over many series, as four columns.
    fn columns(rows: &[(f64, f64, f64, f64)]) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        (
            rows.iter().map(|r| r.0).collect(),
            rows.iter().map(|r| r.1).collect(),
            rows.iter().map(|r| r.2).collect(),
            rows.iter().map(|r| r.3).collect(),
        )
    }

    /// The sample standard deviation and the mean.
    fn sd_mean(x: &[f64]) -> (f64, f64) {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
        (v.sqrt(), m)
    }

    /// The errors of Gaussian modes are the scatter of the estimates over independent series:
    /// 400 complex Ornstein–Uhlenbeck series (Γ = 0.1, S = 1, sampled at Δs = 1, 5000 samples:
    /// 500 relaxation times), the estimators of the validation, against `gaussian_mode_errors`
    /// and against the mean of the 400 runs' own `data_errors`. The scatter of 400 values is
    /// known to 3.5 %, a mean of 400 data errors to better; the band is ±15 %.
    #[test]
    fn the_gaussian_mode_errors_are_the_scatter_of_the_estimates() {
        let (gamma, ds, samples, lag): (f64, f64, usize, usize) = (0.1, 1.0, 5000, 7);
        let phi = (-gamma * ds).exp();
        let kick = ((1.0 - phi * phi) * 0.5).sqrt();
        let mut normal = normals(7);
        let mut out = Vec::new();
        for _ in 0..400 {
            let mut z = (normal() * 0.5f64.sqrt(), normal() * 0.5f64.sqrt());
            let mut series = Vec::with_capacity(samples);
            for _ in 0..samples {
                series.push(z);
                z = (phi * z.0 + kick * normal(), phi * z.1 + kick * normal());
            }
            out.push(estimates(&series, lag, ds));
        }
        let (ss, gs, es_data, eg_data) = columns(&out);
        let (es, eg) = gaussian_mode_errors(1.0, gamma, ds, lag, samples, &[(0.5, 0.5)]);
        let (sd_s, _) = sd_mean(&ss);
        let (sd_g, mean_g) = sd_mean(&gs);
        for (what, scatter, predicted) in [
            ("S, Gaussian", sd_s, es),
            ("Γ, Gaussian", sd_g, eg),
            ("S, data", sd_s, sd_mean(&es_data).1),
            ("Γ, data", sd_g, sd_mean(&eg_data).1),
        ] {
            assert!(
                (scatter / predicted - 1.0).abs() < 0.15,
                "{what}: scatter {scatter} vs {predicted}"
            );
        }
        // Corrected for the ratio's bias (+2/(T·2) = +0.0002 here, 0.7 standard errors of the
        // mean of 400), unbiased within 3 of them.
        let bias = mean_g - gamma;
        assert!(bias.abs() < 3.0 * sd_g / 20.0, "bias {bias}");
    }

    /// Where the modes are not Gaussian the data errors still are the scatter and the Gaussian
    /// formulas are not: 400 series of the same OU process whose amplitude switches between
    /// ½ and 3/2 of its variance (a telegraph process of mean dwell 10 relaxation times, a
    /// slow change of a mode's strength that no Gaussian model holds). The scatter of Ŝ is then
    /// 1.85× the Gaussian formula's (measured: 0.083 against 0.045; the data errors average
    /// 0.077, Γ's 0.0066 against a scatter of 0.0063). The data errors must match the scatter
    /// within ±15 % (the band of the Gaussian test above), and the Gaussian formula must miss
    /// S's by more than 1.5× (so that the test sees the difference).
    #[test]
    fn the_data_errors_follow_modes_that_are_not_gaussian() {
        let (gamma, ds, samples, lag): (f64, f64, usize, usize) = (0.1, 1.0, 5000, 7);
        let phi = (-gamma * ds).exp();
        let kick = ((1.0 - phi * phi) * 0.5).sqrt();
        let switch = gamma / 10.0;
        let mut normal = normals(11);
        let mut uniform = uniforms(13);
        let mut out = Vec::new();
        for _ in 0..400 {
            let mut z = (normal() * 0.5f64.sqrt(), normal() * 0.5f64.sqrt());
            let mut high = uniform() < 0.5;
            let mut series = Vec::with_capacity(samples);
            for _ in 0..samples {
                let a = if high { 1.5f64.sqrt() } else { 0.5f64.sqrt() };
                series.push((a * z.0, a * z.1));
                z = (phi * z.0 + kick * normal(), phi * z.1 + kick * normal());
                if uniform() < switch * ds {
                    high = !high;
                }
            }
            out.push(estimates(&series, lag, ds));
        }
        let (ss, gs, es_data, eg_data) = columns(&out);
        let (es, eg) = gaussian_mode_errors(1.0, gamma, ds, lag, samples, &[(0.5, 0.5)]);
        let (sd_s, mean_s) = sd_mean(&ss);
        let (sd_g, _) = sd_mean(&gs);
        assert!((mean_s - 1.0).abs() < 4.0 * sd_s / 20.0, "S = {mean_s}");
        assert!(sd_s / es > 1.5, "S: scatter {sd_s}, Gaussian {es}");
        for (what, scatter, predicted) in [
            ("S, data", sd_s, sd_mean(&es_data).1),
            ("Γ, data", sd_g, sd_mean(&eg_data).1),
        ] {
            assert!(
                (scatter / predicted - 1.0).abs() < 0.15,
                "{what}: scatter {scatter} vs {predicted} (Gaussian Γ error {eg})"
            );
        }
    }
}
