//! `mesomix validate structure-factor --motion moving`: the momentum modes of the moving SDPD
//! fluid (MODEL §11, issue #21 item 3) — how fluctuations of every wavelength carry momentum.
//!
//! The fluid is the paper's case 2 at m = 100 (1000 particles in a 50³ box, h = 6, η = 1.967,
//! ζ = 0.966, c = 5, T = 1, Δt = 0.01) with background pressure 0 (with the paper's p_b = 20 the
//! particles form a solid on these time scales: docs/validation.md, "viscosity at p_b = 20").
//! The current modes j(k) = Σ_i m v_i e^{−ik·r_i} on the box's reciprocal lattice (six classes,
//! (1,0,0) to (2,2,0), kh = 0.75–2.1), split into the longitudinal part j·k̂ and the two
//! transverse parts. Judged:
//!
//! - **equipartition**: S(k) = ⟨|j_α(k)|²⟩ / M = k_BT for every polarisation α and every k ≠ 0
//!   (the velocities of the canonical state are independent of the positions and of each other;
//!   momentum conservation correlates them by −1/(N−1), a 0.1 % effect below the errors). Held to
//!   the run's own one-particle temperature ⟨m v_α²⟩, so that the time-step error of T_kin
//!   (~0.1–0.4 %, reported) is not mistaken for a failure of equipartition.
//! - **the initial decay of the transverse modes** (fluctuation–dissipation at every k): for the
//!   SDE of MODEL §5 the correlation C(t) = ⟨j(t)·ê j*(0)·ê⟩ starts as −ln C(δ)/C(0) = Rδ −
//!   κ₂δ²/2 + O(δ³), exactly, with R = ⟨ψ|M|ψ⟩ the Rayleigh quotient of the SDPD viscous operator
//!   (dv_i/dt = −(Mv)_i, (Mv)_i = (1/m_i) Σ_j V_iV_jF_ij [a v_ij + b e_ij(e_ij·v_ij)], a = 5η/3 − ζ,
//!   b = 5(ζ + η/3)) for the plane wave ψ = ê e^{ik·r}, averaged over the sampled
//!   configurations (mass metric), and κ₂ = ⟨Mψ|Mψ⟩ − R² − ω², ω² the affine stiffness of the
//!   pressure forces for the same displacement wave. (Velocities are Maxwellian and independent
//!   of the positions, so neither the conservative force nor the noise enters at first order.)
//!   The integrator adds −RΔt/(2δ): velocity Verlet splits each random kick between two half
//!   kicks, so a sampled velocity holds half of a kick that the next sample holds whole.
//!   R holds the fluid's pair structure (g(r) ≈ 0.3–0.5 inside r < h) and the kernel smoothing;
//!   its continuum limit is ηk²/ρ, 25–40 % higher at these kh — the check tells them apart.
//!   δ = 0.5 (the sample interval): Rδ ≤ 0.11, and the third order, bounded by
//!   ⟨Mψ|Mψ⟩^{3/2}δ²/6, is added to the tolerance. The longitudinal initial rate (where ωδ ≈
//!   0.3–0.45 and the series converges slowly) is reported, not judged.
//!
//! Reported beside, not judged (no closed theory at the precision of the measurement):
//!
//! - the **hydrodynamic decay** of the transverse modes, Γ at lag ≈ 0.7/Γ, against R(k), ηk²/ρ
//!   and the Markov estimate R(k) + η_C k²/ρ with η_C the Green–Kubo viscosity of the
//!   non-dissipative stress (pressure forces' virial and the kinetic term) from the run's own
//!   stress series, (V/k_BT) ∫ ⟨σ_xy(t) σ_xy(0)⟩ dt. The stress memory τ₁ (its first-moment
//!   time, 5–8 time units) is not short against 1/Γ beyond (1,0,0), and the cross-correlations of
//!   the conservative and dissipative stresses are not in η_C: the measured Γ is R(k) × 1.03–1.05,
//!   7–12 % below the Markov estimate (docs/validation.md).
//! - **sound**: the frequency of the longitudinal current correlation (from its zero crossings)
//!   against the continuum c k Ŵ(k) of the summation density (Ŵ the kernel's Fourier transform),
//!   the affine (instantaneous) stiffness of the configurations, and the relaxed
//!   k √(k_BT/(m S_nn(k))) of the compressibility sum rule; the damping against
//!   (4η/3 + ζ) k²/ρ. The particle fluid is viscoelastic on the sound's time scale, so sound runs
//!   near the affine stiffness, 20 % above the relaxed one.
//!
//! **Errors** (issue #22): S at the tested value k_BT, with the integrated correlation time of
//! |j|² for Gaussian modes, 1 + 2Σ r(l)² (Sokal's window on the squared normalised correlation,
//! pooled over the class with the modes' known mean 0; it holds the cos² of sound); the initial
//! rate from each run's own series with no model of the modes' law (`ratio_error`: the delta
//! method on the lag product, Sokal's window for its τ), divided by the tested r = e^{−theory·δ}
//! (the regression residual (1 − r²)/(quadratures × samples) of independent Gaussian samples is
//! kept in the JSON beside it). Γ from Bartlett's variance of the lag correlation
//! (`structure_factor::gaussian_mode_errors`); η_C from the scatter of its estimates over blocks
//! of 100 time units. **Tolerance**: Student's t on the row's n/τ − 1 degrees of freedom at a
//! family-wise rate of 5 % over every judged check (Bonferroni).

use crate::structure_factor::{
    CLASSES, gaussian_mode_errors, members, student_quantile, unbiased_correlation,
};
use crate::{ValidateError, advance, case_config, run_jobs, start};
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_run::plot::{Figure, PALETTE, PlotError, draw_error_bars, draw_legend_at};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// Box side.
const L: f64 = 50.0;
/// Particle mass (10³ particles, mass density 0.8).
const MASS: f64 = 100.0;
/// Smoothing length.
const H: f64 = 6.0;
/// Shear viscosity.
const ETA: f64 = 1.967;
/// Bulk viscosity.
const ZETA: f64 = 0.966;
/// Sound speed of the linear equation of state (p_b = 0).
const SOUND: f64 = 5.0;
/// Time step.
const DT: f64 = 0.01;
/// Steps between samples (0.5 time units: ten per relaxation time of the fastest class judged).
const SAMPLE_EVERY: u64 = 50;
/// Equilibration (time units): the lattice start becomes a disordered fluid (as `validate
/// viscosity`).
const EQUILIBRATION: f64 = 60.0;
/// Independent runs (seeds), each of this production length (time units).
const RUNS: usize = 2;
/// Production per run of the full validation (time units); the quick one runs a fifth.
const TIME: f64 = 2000.0;
/// The classes of wave vectors measured (kh from 0.75 to 2.1).
const MOVING_CLASSES: usize = 6;
/// Window of the Green–Kubo integral (time units; the stress correlation has decayed to noise).
const GK_WINDOW: f64 = 25.0;
/// Blocks of this length (time units) give the error of η_C.
const GK_BLOCK: f64 = 100.0;
/// Pair sums (R, ⟨Mψ|Mψ⟩, the affine stiffness) are taken every this many samples.
const PAIR_SAMPLE_EVERY: usize = 20;

/// One class of wave vectors and one polarisation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CurrentRow {
    /// `transverse` or `longitudinal`.
    pub polarisation: String,
    /// The class of n (k = 2πn/L), as its sorted components.
    pub n: [i32; 3],
    /// Modes averaged: wave vectors × polarisations.
    pub modes: usize,
    /// |k|.
    pub k: f64,
    /// ⟨|j_α(k)|²⟩ / M.
    pub s: f64,
    /// Its standard error.
    pub s_stderr: f64,
    /// The one-particle ⟨m v_α²⟩ it is held to (k_BT measured).
    pub s_reference: f64,
    /// Allowed |S − reference|.
    pub s_tolerance: f64,
    /// The initial decay rate −ln[C(δ)/C(0)]/δ at the first sample, δ = 0.5.
    pub initial_rate: f64,
    /// Its standard error.
    pub initial_rate_stderr: f64,
    /// R(k) = ⟨ψ|M|ψ⟩: the SDPD viscous operator's Rayleigh quotient for the plane wave of this
    /// polarisation, averaged over the sampled configurations (the exact initial rate).
    pub operator: f64,
    /// The initial rate to second order in δ, with the integrator's O(Δt/δ) term:
    /// R(1 − Δt/(2δ)) − ½(⟨Mψ|Mψ⟩ − R² − ω²_affine) δ.
    pub initial_rate_theory: f64,
    /// Allowed |initial rate − theory|.
    pub initial_rate_tolerance: f64,
    /// Whether the initial rate is judged (transverse: the expansion in δ converges; not
    /// longitudinal, where ωδ ≈ 0.3–0.45).
    pub initial_rate_judged: bool,
    /// Transverse: the decay rate Γ at lag ≈ 0.7/Γ; longitudinal: the sound frequency ω₀.
    pub rate: f64,
    /// Transverse: the standard error of Γ (longitudinal: not estimated).
    pub rate_stderr: Option<f64>,
    /// Transverse: the Markov estimate R(k) + η_C k²/ρ (longitudinal: none).
    pub rate_markov: Option<f64>,
    /// Transverse: η k²/ρ; longitudinal: c k Ŵ(k).
    pub rate_continuum: f64,
    /// Longitudinal: the affine (instantaneous) frequency of the configurations.
    pub affine: Option<f64>,
    /// Longitudinal: the relaxed frequency k √(k_BT/(m S_nn)) of the compressibility sum rule.
    pub relaxed: Option<f64>,
    /// Longitudinal: the damping rate γ of the oscillation e^{−γt/2} (transverse: none).
    pub damping: Option<f64>,
    /// Longitudinal: the continuum (4η/3 + ζ) k²/ρ (transverse: none).
    pub damping_continuum: Option<f64>,
    /// Transverse: relaxation times 1/Γ in the runs; longitudinal: sound periods.
    pub relaxations: f64,
    /// Transverse: Γ τ₁, the stress memory against the decay.
    pub memory: Option<f64>,
    /// Both judged checks (S and the initial rate) pass.
    pub pass: bool,
    /// The initial rate's error from the regression residual, √((1 − r²)/terms)/(rδ), for
    /// independent Gaussian samples (the judged `initial_rate_stderr` comes from the series).
    #[serde(default)]
    pub initial_rate_stderr_regression: Option<f64>,
    /// Independent samples n/τ of the lag product's delta-method series, summed over the runs
    /// (`ratio_error`): the Student's t quantile has this − 1 degrees of freedom.
    #[serde(default)]
    pub effective_samples: Option<f64>,
}

/// The Green–Kubo part of the report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StressSummary {
    /// η_C, the viscosity of the non-dissipative stress.
    pub eta_c: f64,
    /// Its standard error.
    pub eta_c_stderr: f64,
    /// τ₁ = ∫ t C(t) dt / ∫ C(t) dt of its correlation.
    pub tau_1: f64,
    /// The run's one-particle temperature ⟨m v_α²⟩.
    pub temperature: f64,
    /// Its standard error.
    pub temperature_stderr: f64,
    /// Production time summed over the runs.
    pub time: f64,
}

/// The result of the moving-particle part.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CurrentReport {
    /// The stress and temperature of the runs.
    pub stress: StressSummary,
    /// Rows per class and polarisation.
    pub rows: Vec<CurrentRow>,
    /// The Markdown table.
    pub table_markdown: String,
    /// Every judged check passes.
    pub all_pass: bool,
}

fn case_text(seed: u64, steps: u64) -> String {
    let eq = (EQUILIBRATION / DT).round() as u64;
    format!(
        r#"version = 1
[box]
lengths = [{L}, {L}, {L}]
[fluid]
temperature = 1.0
shear_viscosity = {ETA}
bulk_viscosity = {ZETA}
[fluid.eos]
kind = "linear"
sound_speed = {SOUND}
density = 0.8
background_pressure = 0.0
[concentration]
scheme = "off"
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [{L}, {L}, {L}]
cells = [10, 10, 10]
mass = {MASS}
phi = 0.5
smoothing_length = {H}
velocity = "thermal"
[run]
motion = "moving"
dt = {DT}
equilibration_steps = {eq}
steps = {steps}
sample_every = {SAMPLE_EVERY}
seed = {seed}
"#
    )
}

/// One wave vector of a measured class: its class, k, and the polarisations (k̂, t̂₁, t̂₂).
#[derive(Debug, Clone, Copy)]
struct Wave {
    class: usize,
    k: [f64; 3],
    pols: [[f64; 3]; 3],
}

/// The wave vectors of the measured classes, class by class.
fn wave_vectors() -> Vec<Wave> {
    let k0 = std::f64::consts::TAU / L;
    let mut out = Vec::new();
    for (c, class) in CLASSES.iter().take(MOVING_CLASSES).enumerate() {
        for n in members(*class) {
            let k = n.map(|v| k0 * f64::from(v));
            let kn = norm(k);
            let kh = k.map(|v| v / kn);
            let seed = if kh[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            let t1 = unit(cross(kh, seed));
            let t2 = cross(kh, t1);
            out.push(Wave {
                class: c,
                k,
                pols: [kh, t1, t2],
            });
        }
    }
    out
}

/// sig += w x ⊗ y.
fn add_outer(sig: &mut [[f64; 3]; 3], x: [f64; 3], y: [f64; 3], w: f64) {
    for (row, xa) in sig.iter_mut().zip(x) {
        for (s, yb) in row.iter_mut().zip(y) {
            *s += w * xa * yb;
        }
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    a.map(|v| v / n)
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// What one run samples.
#[derive(Default)]
struct Samples {
    /// Per sample, per wave vector: (longitudinal, transverse 1, transverse 2) current, complex.
    currents: Vec<Vec<[(f64, f64); 3]>>,
    /// Per wave vector: Σ |ρ_k|² over the samples (ρ_k = Σ e^{−ik·r}).
    density_sq: Vec<f64>,
    /// Per sample: the one-particle temperature ⟨m v_α²⟩.
    temperature: Vec<f64>,
    /// Per sample: the five shear components of the non-dissipative stress (times V).
    stress: Vec<[f64; 5]>,
    /// Per wave vector and polarisation, summed over the pair samples: the viscous operator's
    /// Rayleigh quotient R = ⟨ψ|M|ψ⟩, its second moment ⟨Mψ|Mψ⟩ and the affine stiffness ω²
    /// of the plane wave ψ = ê e^{ik·r} (mass metric, per unit mass).
    pair_sums: Vec<[PairSums; 3]>,
    /// Pair samples taken.
    pair_samples: usize,
}

/// Configuration sums of one plane wave (see [`Samples::pair_sums`]).
#[derive(Debug, Clone, Copy, Default)]
struct PairSums {
    operator: f64,
    second: f64,
    stiffness: f64,
}

/// (cos, sin) of k·r_i for every wave vector and particle (storage order).
fn phases(sim: &Simulation, vectors: &[Wave]) -> Vec<Vec<(f64, f64)>> {
    let ps = sim.particles();
    vectors
        .iter()
        .map(|w| {
            ps.pos
                .iter()
                .map(|r| {
                    let (s, c) = dot(w.k, *r).sin_cos();
                    (c, s)
                })
                .collect()
        })
        .collect()
}

/// The currents of every wave vector: (longitudinal, transverse 1, transverse 2), complex,
/// j = Σ m (v·ê) e^{−ik·r}, from the `phases`.
fn currents(
    sim: &Simulation,
    vectors: &[Wave],
    phases: &[Vec<(f64, f64)>],
) -> Vec<[(f64, f64); 3]> {
    let ps = sim.particles();
    vectors
        .iter()
        .zip(phases)
        .map(|(w, ph)| {
            let mut j = [(0.0f64, 0.0f64); 3];
            for (i, &(c, s)) in ph.iter().enumerate() {
                let m = ps.mass[i];
                for (a, e) in w.pols.iter().enumerate() {
                    let u = m * dot(ps.vel[i], *e);
                    j[a].0 += u * c;
                    j[a].1 -= u * s;
                }
            }
            j
        })
        .collect()
}

/// Sample the state: currents, density modes, temperature, stress, and (every
/// [`PAIR_SAMPLE_EVERY`]) the pair sums.
fn sample(sim: &Simulation, vectors: &[Wave], out: &mut Samples) {
    let ps = sim.particles();
    let n = ps.len();
    let spec = sim.spec();
    let kernel = spec.kernel;
    let mass_total: f64 = ps.mass.iter().sum();
    if out.density_sq.is_empty() {
        out.density_sq = vec![0.0; vectors.len()];
        out.pair_sums = vec![[PairSums::default(); 3]; vectors.len()];
    }
    // One evaluation of the phases per sample serves the currents, the density modes and the
    // pair sums.
    let phases = phases(sim, vectors);
    out.currents.push(currents(sim, vectors, &phases));
    for (v, ph) in phases.iter().enumerate() {
        let (mut re, mut im) = (0.0, 0.0);
        for &(c, s) in ph {
            re += c;
            im -= s;
        }
        out.density_sq[v] += re * re + im * im;
    }
    let kinetic: f64 = (0..n)
        .map(|i| ps.mass[i] * dot(ps.vel[i], ps.vel[i]))
        .sum::<f64>();
    out.temperature.push(kinetic / (3.0 * n as f64));
    // The non-dissipative stress (times V): Σ m v v + Σ_pairs r_ij ⊗ f_ij, f_ij the pressure force
    // of MODEL §5 on i, m_i m_j (p_i/ρ_i² + p_j/ρ_j²) F_ij r_ij.
    let mut sig = [[0.0f64; 3]; 3];
    for i in 0..n {
        add_outer(&mut sig, ps.vel[i], ps.vel[i], ps.mass[i]);
    }
    let pairs = sim.pairs();
    let p = sim.pressures();
    let support = kernel.support(H);
    let pair_sample = out.temperature.len() % PAIR_SAMPLE_EVERY == 1;
    let (ca, cb) = (5.0 * ETA / 3.0 - ZETA, 5.0 * (ZETA + ETA / 3.0));
    // Per (wave vector, polarisation, particle): (Mψ)_i (complex 3-vector: re, im per axis) and
    // δρ_i (complex), for the pair sums.
    let slots = if pair_sample {
        vectors.len() * 3 * n
    } else {
        0
    };
    let mut m_psi = vec![[0.0f64; 6]; slots];
    let mut drho = vec![(0.0f64, 0.0f64); slots];
    for q in 0..pairs.len() {
        let r = pairs.displacement(q, &ps.pos, &spec.sim_box);
        let d = norm(r);
        if d >= support || d == 0.0 {
            continue;
        }
        let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
        let f = kernel.f(d, H);
        let coef = ps.mass[i]
            * ps.mass[j]
            * (p[i] / (ps.rho[i] * ps.rho[i]) + p[j] / (ps.rho[j] * ps.rho[j]))
            * f;
        add_outer(&mut sig, r, r, coef);
        if pair_sample {
            let e = r.map(|x| x / d);
            // V_i V_j F_ij.
            let vvf = ps.mass[i] * ps.mass[j] / (ps.rho[i] * ps.rho[j]) * f;
            for (v, w) in vectors.iter().enumerate() {
                let (ci, si) = phases[v][i];
                let (cj, sj) = phases[v][j];
                let du = (ci - cj, si - sj);
                for (pol, eh) in w.pols.iter().enumerate() {
                    // (Mψ)_i += (1/m_i) V_iV_jF_ij [a ê + b e (e·ê)] (ψ_i − ψ_j), and the
                    // opposite for j (MODEL §5's viscous term, dv/dt = −Mv).
                    let ee = dot(e, *eh);
                    let dir: [f64; 3] = std::array::from_fn(|x| ca * eh[x] + cb * e[x] * ee);
                    let (si_, sj_) = ((v * 3 + pol) * n + i, (v * 3 + pol) * n + j);
                    let (wi, wj) = (vvf / ps.mass[i], vvf / ps.mass[j]);
                    for x in 0..3 {
                        m_psi[si_][2 * x] += wi * dir[x] * du.0;
                        m_psi[si_][2 * x + 1] += wi * dir[x] * du.1;
                        m_psi[sj_][2 * x] -= wj * dir[x] * du.0;
                        m_psi[sj_][2 * x + 1] -= wj * dir[x] * du.1;
                    }
                    // δρ_i = Σ_j m_j ∇W(r_ij)·(u_i − u_j) with ∇W = −F r, u = ê ψ; the same
                    // for j.
                    let g = -f * dot(r, *eh);
                    drho[si_].0 += ps.mass[j] * g * du.0;
                    drho[si_].1 += ps.mass[j] * g * du.1;
                    drho[sj_].0 += ps.mass[i] * g * du.0;
                    drho[sj_].1 += ps.mass[i] * g * du.1;
                }
            }
        }
    }
    out.stress.push([
        sig[0][1],
        sig[0][2],
        sig[1][2],
        0.5 * (sig[0][0] - sig[1][1]),
        0.5 * (sig[1][1] - sig[2][2]),
    ]);
    if pair_sample {
        for (v, w) in vectors.iter().enumerate() {
            for (pol, eh) in w.pols.iter().enumerate() {
                let mut sums = PairSums::default();
                for i in 0..n {
                    let slot = (v * 3 + pol) * n + i;
                    let m = ps.mass[i] / mass_total;
                    let mp = m_psi[slot];
                    let (c, s) = phases[v][i];
                    // Re ψ_i* ê·(Mψ)_i, ψ_i = e^{ik·r_i}.
                    let (re, im) = (
                        (0..3).map(|x| eh[x] * mp[2 * x]).sum::<f64>(),
                        (0..3).map(|x| eh[x] * mp[2 * x + 1]).sum::<f64>(),
                    );
                    sums.operator += m * (c * re + s * im);
                    sums.second += m * mp.iter().map(|x| x * x).sum::<f64>();
                    // ω² = Σ_i m e''(ρ_i) |δρ_i|² / M, e'' = c²/ρ² − 2p/ρ³ (the energy
                    // Σ m e(ρ) of the pressure forces; its p/ρ² Hessian term, O(p/(ρc²)) ≈ 1 %
                    // of it here, left out).
                    let rho = ps.rho[i];
                    let epp = SOUND * SOUND / (rho * rho) - 2.0 * p[i] / (rho * rho * rho);
                    let (dr, di) = drho[slot];
                    sums.stiffness += m * epp * (dr * dr + di * di);
                }
                let acc = &mut out.pair_sums[v][pol];
                acc.operator += sums.operator;
                acc.second += sums.second;
                acc.stiffness += sums.stiffness;
            }
        }
        out.pair_samples += 1;
    }
}

/// Pooled correlation of polarisation `pol` (0 longitudinal, 1 and 2 transverse; `pols` those
/// pooled) of class `c`, normalised: r(l) for l = 0..=max_lag, and C(0) = ⟨|j|²⟩.
fn correlation(
    runs: &[Samples],
    vectors: &[Wave],
    c: usize,
    pols: &[usize],
    max_lag: usize,
) -> (Vec<f64>, f64) {
    let mut sums = vec![0.0; max_lag + 1];
    let mut counts = vec![0.0; max_lag + 1];
    for run in runs {
        let n = run.currents.len();
        for (v, w) in vectors.iter().enumerate() {
            if w.class != c {
                continue;
            }
            for &a in pols {
                for lag in 0..=max_lag.min(n.saturating_sub(1)) {
                    let mut s = 0.0;
                    for t in 0..n - lag {
                        let (x0, y0) = run.currents[t][v][a];
                        let (x1, y1) = run.currents[t + lag][v][a];
                        s += x1 * x0 + y1 * y0;
                    }
                    sums[lag] += s;
                    counts[lag] += (n - lag) as f64;
                }
            }
        }
    }
    let c0 = sums[0] / counts[0];
    let r = sums
        .iter()
        .zip(&counts)
        .map(|(s, n)| if *n > 0.0 { s / n / c0 } else { 0.0 })
        .collect();
    (r, c0)
}

/// Per sample of `run`, the class means over the vectors of class `c` and the polarisations
/// `pols` of |j|² (`power`) and of Re j(t+1) j*(t) (`product`, one sample later: δ).
fn class_series(run: &Samples, vectors: &[Wave], c: usize, pols: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let mine: Vec<usize> = (0..vectors.len())
        .filter(|&v| vectors[v].class == c)
        .collect();
    let per = (mine.len() * pols.len()) as f64;
    let mean_over = |t: usize, u: usize| {
        let mut s = 0.0;
        for &v in &mine {
            for &a in pols {
                let (x0, y0) = run.currents[t][v][a];
                let (x1, y1) = run.currents[u][v][a];
                s += x1 * x0 + y1 * y0;
            }
        }
        s / per
    };
    let n = run.currents.len();
    let power = (0..n).map(|t| mean_over(t, t)).collect();
    let product = (0..n.saturating_sub(1))
        .map(|t| mean_over(t, t + 1))
        .collect();
    (power, product)
}

/// The error of the ratio r̂ = mean(`product`)/mean(`power`) (at the measured `r`) from the
/// series alone, and its effective samples n/τ: by the delta method, the error of the mean of
/// z_t = (product_t − r power_t)/mean(power), with z's τ by Sokal's window
/// (`stats::correlated_stderr`, τ ≥ 1). For a Markov mode z is nearly a martingale difference
/// (τ ≈ 1), so the window is short and the estimate unbiased at a quick run's length — unlike an
/// error of the mean of |j|² from its own autocorrelation, whose τ of 14–57 samples in 800 is
/// biased low by the subtracted mean (~2M/n of it for a window of M lags: −20 % for the sound
/// modes). A sound mode's z is anticorrelated (true τ < 1, which no window resolves from its oscillating
/// sum): the floor τ ≥ 1 makes that error conservative, ~30 % above the scatter — the
/// longitudinal rates are reported, not judged.
fn ratio_error(power: &[f64], product: &[f64], r: f64) -> (f64, f64) {
    let n_p = product.len().min(power.len());
    let mean_power = power.iter().sum::<f64>() / power.len().max(1) as f64;
    let z: Vec<f64> = product[..n_p]
        .iter()
        .zip(&power[..n_p])
        .map(|(u, w)| (u - r * w) / mean_power)
        .collect();
    let (r_err, tau) = mesomix_engine::stats::correlated_stderr(&z);
    (r_err, z.len() as f64 / tau)
}

/// The error of a class's lag-δ correlation `r` (pooled over the runs) from each run's own
/// series ([`ratio_error`]), the runs independent and of equal length, and the effective samples
/// summed over the runs.
fn run_errors(runs: &[Samples], vectors: &[Wave], c: usize, pols: &[usize], r: f64) -> (f64, f64) {
    let (mut var_r, mut n_eff) = (0.0, 0.0);
    for run in runs {
        let (power, product) = class_series(run, vectors, c, pols);
        let (r_err, n) = ratio_error(&power, &product, r);
        var_r += r_err * r_err;
        n_eff += n;
    }
    (var_r.sqrt() / runs.len().max(1) as f64, n_eff)
}

/// The integrated correlation time (in samples) of |j|² for Gaussian modes of normalised
/// correlation `r`: 1 + 2 Σ_{l ≥ 1} r(l)², summed to Sokal's window (the first W ≥ 5 τ(W)).
fn squared_tau(r: &[f64]) -> f64 {
    let mut tau = 1.0;
    for (l, v) in r.iter().enumerate().skip(1) {
        tau += 2.0 * v * v;
        if l as f64 >= 5.0 * tau {
            break;
        }
    }
    tau
}

/// η_C and its error (scatter over blocks), and τ₁, from the runs' stress series (times V),
/// sampled every `ds`, at temperature k_BT = 1.
fn green_kubo(runs: &[Samples], ds: f64) -> (f64, f64, f64) {
    let window = (GK_WINDOW / ds).round() as usize;
    let block = (GK_BLOCK / ds).round() as usize;
    let volume = L * L * L;
    let mut estimates = Vec::new();
    let mut acf_total = vec![0.0f64; window + 1];
    let mut acf_count = vec![0.0f64; window + 1];
    for run in runs {
        let s = &run.stress;
        let n = s.len();
        let mut start = 0;
        while start + block <= n {
            let mut acf = vec![0.0f64; window + 1];
            let mut cnt = vec![0.0f64; window + 1];
            for t in start..start + block {
                for lag in 0..=window {
                    if t + lag >= n {
                        break;
                    }
                    let prod: f64 = (0..5).map(|c| s[t][c] * s[t + lag][c]).sum::<f64>() / 5.0;
                    acf[lag] += prod;
                    cnt[lag] += 1.0;
                }
            }
            for lag in 0..=window {
                acf_total[lag] += acf[lag];
                acf_count[lag] += cnt[lag];
                acf[lag] /= cnt[lag].max(1.0);
            }
            estimates.push(trapezoid(&acf) * ds / volume);
            start += block;
        }
    }
    let acf: Vec<f64> = acf_total
        .iter()
        .zip(&acf_count)
        .map(|(a, n)| a / n.max(1.0))
        .collect();
    let integral = trapezoid(&acf);
    let moment = trapezoid(
        &acf.iter()
            .enumerate()
            .map(|(l, a)| l as f64 * ds * a)
            .collect::<Vec<_>>(),
    );
    let b = estimates.len() as f64;
    let mean = estimates.iter().sum::<f64>() / b;
    let sd = (estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (b - 1.0)).sqrt();
    (mean, sd / b.sqrt(), moment / integral)
}

fn trapezoid(y: &[f64]) -> f64 {
    match y.len() {
        0 => 0.0,
        1 => 0.0,
        n => y.iter().sum::<f64>() - 0.5 * (y[0] + y[n - 1]),
    }
}

/// The kernel's Fourier transform Ŵ(k) (Ŵ(0) = 1), by midpoint quadrature.
fn kernel_transform(kernel: KernelKind, h: f64, k: f64) -> f64 {
    let support = kernel.support(h);
    let n = 4000;
    let dr = support / n as f64;
    (0..n)
        .map(|i| {
            let r = (i as f64 + 0.5) * dr;
            let x = k * r;
            4.0 * std::f64::consts::PI * r * r * kernel.w(r, h) * x.sin() / x * dr
        })
        .sum()
}

/// The sound of a normalised longitudinal current correlation `r` sampled every `ds`: the
/// frequency from the interval between its first two zero crossings (π/ω) and the damping γ
/// from the ratio of its first two extrema (e^{−γπ/(2ω)}), for e^{−γt/2}[cos ωt − (γ/2ω) sin ωt].
fn sound(r: &[f64], ds: f64) -> Option<(f64, f64)> {
    let mut crossings = Vec::new();
    for l in 1..r.len() {
        if (r[l - 1] > 0.0) != (r[l] > 0.0) {
            crossings.push((l as f64 - 1.0 + r[l - 1] / (r[l - 1] - r[l])) * ds);
            if crossings.len() == 3 {
                break;
            }
        }
    }
    if crossings.len() < 3 {
        return None;
    }
    let omega = std::f64::consts::PI / (crossings[1] - crossings[0]);
    // The extrema between the crossings, by a parabola through the largest sample and its
    // neighbours.
    let extremum = |a: f64, b: f64| {
        let (la, lb) = ((a / ds).ceil() as usize, (b / ds).floor() as usize);
        let l = (la..=lb).max_by(|&x, &y| r[x].abs().total_cmp(&r[y].abs()))?;
        if l == 0 || l + 1 >= r.len() {
            return Some(r[l].abs());
        }
        let (y0, y1, y2) = (r[l - 1], r[l], r[l + 1]);
        let den = y0 - 2.0 * y1 + y2;
        let x = if den != 0.0 {
            0.5 * (y0 - y2) / den
        } else {
            0.0
        };
        Some((y1 - 0.25 * (y0 - y2) * x).abs())
    };
    let first = extremum(crossings[0], crossings[1])?;
    let second = extremum(crossings[1], crossings[2])?;
    let gamma = -(2.0 * omega / std::f64::consts::PI) * (second / first).ln();
    Some((omega, gamma))
}

/// One run: equilibrate, then sample every [`SAMPLE_EVERY`] steps.
fn run_one(seed: u64, quick: bool) -> Result<Samples, ValidateError> {
    let time = if quick { TIME / 5.0 } else { TIME };
    let steps = (time / DT).round() as u64 / SAMPLE_EVERY * SAMPLE_EVERY;
    let label = format!("structure-factor moving seed={seed}");
    let cfg = case_config(&label, &case_text(seed, steps))?;
    let mut run = start(&label, &cfg, |_| {})?;
    let eq = cfg.plan.equilibration_steps;
    advance(&mut run, &label, eq, &mut |_, _| {})?;
    let vectors = wave_vectors();
    let mut samples = Samples::default();
    advance(&mut run, &label, cfg.plan.steps, &mut |sim, step| {
        if step > eq && (step - eq).is_multiple_of(SAMPLE_EVERY) {
            sample(sim, &vectors, &mut samples);
        }
    })?;
    Ok(samples)
}

/// Run the moving-particle part (`quick`: a fifth of the length; `seed`: added to the runs'
/// seeds, 0 for docs/validation.md's) on `workers` concurrent runs and write
/// `structure_factor_moving.{md,json,svg,png}` into `out`.
pub fn run(
    quick: bool,
    seed: u64,
    workers: usize,
    out: &Path,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<CurrentReport, ValidateError> {
    let seeds: Vec<u64> = (0..RUNS as u64).map(|r| 4000 + 2 * seed + r).collect();
    log(&format!(
        "structure-factor (moving): {RUNS} runs of {} time units on {workers} workers",
        if quick { TIME / 5.0 } else { TIME }
    ));
    let t0 = std::time::Instant::now();
    let log_lines = std::sync::Mutex::new(log);
    let runs = run_jobs(&seeds, workers, &|&seed| {
        let s = run_one(seed, quick)?;
        if let Ok(mut f) = log_lines.lock() {
            f(&format!(
                "[{:>6.0} s] moving fluid, seed {seed}: done",
                t0.elapsed().as_secs_f64()
            ));
        }
        Ok(s)
    })?;
    let report = analyse(&runs);
    write(out, &report)?;
    Ok(report)
}

/// The rows of the runs.
fn analyse(runs: &[Samples]) -> CurrentReport {
    let vectors = wave_vectors();
    let ds = SAMPLE_EVERY as f64 * DT;
    let delta = ds;
    let kernel = KernelKind::CubicSpline;
    let samples: usize = runs.iter().map(|r| r.currents.len()).sum();
    let pair_samples: usize = runs.iter().map(|r| r.pair_samples).sum();
    let time = samples as f64 * ds;
    let n_part = 1000.0;
    let rho = n_part * MASS / (L * L * L);
    // The one-particle temperature, run by run.
    let temps: Vec<(f64, f64)> = runs
        .iter()
        .map(|r| {
            let m = r.temperature.iter().sum::<f64>() / r.temperature.len() as f64;
            (
                m,
                mesomix_engine::stats::correlated_stderr(&r.temperature).0,
            )
        })
        .collect();
    let temperature = temps.iter().map(|t| t.0).sum::<f64>() / temps.len() as f64;
    let temperature_stderr =
        temps.iter().map(|t| t.1 * t.1).sum::<f64>().sqrt() / temps.len() as f64;
    let (eta_c, eta_c_stderr, tau_1) = green_kubo(runs, ds);
    let max_lag = (150.0 / ds) as usize;
    let mut rows = Vec::new();
    for (c, class) in CLASSES.iter().enumerate().take(MOVING_CLASSES) {
        let mine: Vec<usize> = (0..vectors.len())
            .filter(|&v| vectors[v].class == c)
            .collect();
        let nv = mine.len();
        let k = norm(vectors[mine[0]].k);
        // Configuration averages of polarisations `pols` over the class's vectors.
        let average = |pols: &[usize], f: &dyn Fn(&PairSums) -> f64| {
            mine.iter()
                .flat_map(|&v| pols.iter().map(move |&p| (v, p)))
                .map(|(v, p)| runs.iter().map(|r| f(&r.pair_sums[v][p])).sum::<f64>())
                .sum::<f64>()
                / (pair_samples * nv * pols.len()) as f64
        };
        let s_nn = mine
            .iter()
            .map(|&v| runs.iter().map(|r| r.density_sq[v]).sum::<f64>())
            .sum::<f64>()
            / (samples as f64 * nv as f64 * n_part);
        for (name, pols) in [
            ("transverse", &[1usize, 2][..]),
            ("longitudinal", &[0usize][..]),
        ] {
            let modes = nv * pols.len();
            let operator = average(pols, &|p| p.operator);
            let second = average(pols, &|p| p.second);
            let stiffness = average(pols, &|p| p.stiffness);
            let (r, c0) = correlation(runs, &vectors, c, pols, max_lag);
            let s_mean = c0 / (n_part * MASS);
            // S's error at the tested S = k_BT (a run whose S came out high must not get a larger
            // error for it), τ of |j|² from the pooled correlation of the modes (known mean 0;
            // 1 + 2Σ r², which holds the cos² of sound): the modes are Gaussian sums over 1000
            // particles, and this τ, pooled over the class, is far better determined than one
            // from the |j|² series itself.
            let s_err = temperature * (squared_tau(&r) / (samples * modes) as f64).sqrt();
            // The initial rate and its theory to second order in δ: −ln C(δ)/C(0) = Rδ −
            // κ₂δ²/2 + O(δ³), κ₂ = ⟨Mψ|Mψ⟩ − R² − ω² (the dissipative drift twice, and the
            // conservative force's affine stiffness; the noise and the conservative force do not
            // touch the first order: velocities are Maxwellian and independent of positions).
            // The ratio's O(1/n) bias removed (`unbiased_correlation`; 0.1 % of Γ at (1,0,0)).
            let per_run = samples / runs.len();
            let r_delta = unbiased_correlation(r[1], 1, per_run, 2 * modes * runs.len());
            let terms = (2 * modes * samples) as f64;
            let initial_rate = -r_delta.ln() / delta;
            let rate_err_regression =
                ((1.0 - r_delta * r_delta) / terms).sqrt() / (r_delta * delta);
            let correction = 0.5 * (second - operator * operator - stiffness) * delta;
            // The integrator's share (MODEL §7, velocity Verlet): each step's random kick is
            // split between the two half kicks, so a sampled velocity holds half of the kick
            // that the next one holds whole, which raises C(δ)/C(0) by ½RΔt: the rate reads
            // R(1 − Δt/(2δ)) (−1 % at Δt/δ = 0.02).
            let integrator = operator * DT / (2.0 * delta);
            let initial_rate_theory = operator - integrator - correction;
            // The initial rate's judged error from each run's own series (issue #22: no model of
            // the modes' law; the delta method on the lag product), divided by the tested r =
            // e^{−theory·δ}, as a test's error is.
            let (r_err, n_eff) = run_errors(runs, &vectors, c, pols, r[1]);
            let r_tested = (-initial_rate_theory * delta).exp();
            let initial_rate_stderr = r_err / (r_tested * delta);
            let mut row = CurrentRow {
                polarisation: name.into(),
                n: *class,
                modes,
                k,
                s: s_mean,
                s_stderr: s_err,
                s_reference: temperature,
                s_tolerance: 0.0,
                initial_rate,
                initial_rate_stderr,
                operator,
                initial_rate_theory,
                // The third order, of the size ⟨Mψ|Mψ⟩^{3/2} δ²/6 (the operator's norm in the
                // wave); the sampling part is added below.
                initial_rate_tolerance: second.powf(1.5) * delta * delta / 6.0,
                initial_rate_judged: name == "transverse",
                rate: f64::NAN,
                rate_stderr: None,
                rate_markov: None,
                rate_continuum: 0.0,
                affine: None,
                relaxed: None,
                damping: None,
                damping_continuum: None,
                relaxations: 0.0,
                memory: None,
                pass: true,
                initial_rate_stderr_regression: Some(rate_err_regression),
                effective_samples: Some(n_eff),
            };
            if name == "transverse" {
                let markov = operator + eta_c * k * k / rho;
                let lag = ((0.7 / (markov * ds)).round() as usize).clamp(1, max_lag);
                let gamma = -unbiased_correlation(r[lag], lag, per_run, 2 * modes * runs.len())
                    .ln()
                    / (lag as f64 * ds);
                let weights = vec![(0.5, 0.5); modes];
                let (_, gamma_err) = gaussian_mode_errors(1.0, gamma, ds, lag, samples, &weights);
                row.rate = gamma;
                row.rate_stderr = Some(gamma_err);
                row.rate_markov = Some(markov);
                row.rate_continuum = ETA * k * k / rho;
                row.relaxations = gamma * time;
                row.memory = Some(gamma * tau_1);
            } else {
                let (omega, damping) = sound(&r, ds).unwrap_or((f64::NAN, f64::NAN));
                let omega0 = (omega * omega + 0.25 * damping * damping).sqrt();
                row.rate = omega0;
                row.rate_continuum = SOUND * k * kernel_transform(kernel, H, k);
                row.affine = Some(stiffness.sqrt());
                row.relaxed = Some(k * (temperature / (MASS * s_nn)).sqrt());
                row.damping = Some(damping);
                row.damping_continuum = Some((4.0 * ETA / 3.0 + ZETA) * k * k / rho);
                row.relaxations = omega0 * time / std::f64::consts::TAU;
            }
            rows.push(row);
        }
    }
    // The judged checks: S of every row, the initial rate of the transverse rows.
    // Each at its Bonferroni share of 5 %, Student's t on the row's n/τ − 1 degrees of freedom
    // (its errors come from n/τ effectively independent samples).
    let checks = rows.len() + rows.iter().filter(|r| r.initial_rate_judged).count();
    for r in &mut rows {
        let q = student_quantile(checks, r.effective_samples.unwrap_or(f64::INFINITY) - 1.0);
        r.s_tolerance = q * (r.s_stderr.powi(2) + temperature_stderr.powi(2)).sqrt();
        r.initial_rate_tolerance += q * r.initial_rate_stderr;
        r.pass = (r.s - r.s_reference).abs() <= r.s_tolerance
            && (!r.initial_rate_judged
                || (r.initial_rate - r.initial_rate_theory).abs() <= r.initial_rate_tolerance);
    }
    let stress = StressSummary {
        eta_c,
        eta_c_stderr,
        tau_1,
        temperature,
        temperature_stderr,
        time,
    };
    CurrentReport {
        all_pass: rows.iter().all(|r| r.pass),
        table_markdown: table(&stress, &rows),
        stress,
        rows,
    }
}

/// The serialised part of a report (what `--replot` reads back).
#[derive(Serialize, Deserialize)]
struct Saved {
    stress: StressSummary,
    rows: Vec<CurrentRow>,
}

fn write(out: &Path, report: &CurrentReport) -> Result<(), ValidateError> {
    crate::write_report(
        out,
        "structure_factor_moving",
        &report.table_markdown,
        &Saved {
            stress: report.stress.clone(),
            rows: report.rows.clone(),
        },
        "structure_factor_moving",
        (1300, 1000),
        &CurrentFigure { report },
    )
}

/// Redraw the table and the plot from an earlier run's `structure_factor_moving.json` in
/// `out`; `None` when there is none.
pub fn replot(out: &Path) -> Result<Option<CurrentReport>, ValidateError> {
    let path = out.join("structure_factor_moving.json");
    if !path.exists() {
        return Ok(None);
    }
    let failed = |source: std::io::Error| {
        ValidateError::Output(mesomix_run::output::OutputError {
            path: path.clone(),
            source,
        })
    };
    let text = std::fs::read_to_string(&path).map_err(failed)?;
    let saved: Saved = serde_json::from_str(&text).map_err(|e| failed(std::io::Error::other(e)))?;
    let report = CurrentReport {
        all_pass: saved.rows.iter().all(|r| r.pass),
        table_markdown: table(&saved.stress, &saved.rows),
        stress: saved.stress,
        rows: saved.rows,
    };
    write(out, &report)?;
    Ok(Some(report))
}

/// The Markdown tables: the judged checks (equipartition and the initial decay, both
/// polarisations), then the hydrodynamic rates (reported).
pub fn table(stress: &StressSummary, rows: &[CurrentRow]) -> String {
    let mut t = format!(
        "Moving particles (m = {MASS}, 1000 particles, p_b = 0, {:.0} time units in all): one-particle \
         k_BT = ⟨m v_α²⟩ = {:.4} ± {:.4}.\n\n\
         | polarisation | n (modes) | k | S(k) / k_BT − 1 | initial rate (δ = {}) | theory R(1 − Δt/2δ) − ½(⟨Mψ,Mψ⟩ − R² − ω²)δ | R(k) | rate / theory − 1 | pass |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        stress.time,
        stress.temperature,
        stress.temperature_stderr,
        SAMPLE_EVERY as f64 * DT,
    );
    for r in rows {
        let _ = writeln!(
            t,
            "| {} | ({}, {}, {}) ({}) | {:.4} | {:+.2} % ± {:.2} (tol. {:.2}) | {:.5} ± {:.5} | {:.5} | {:.5} | {:+.2} % (tol. {:.2}) | {} |",
            r.polarisation,
            r.n[0],
            r.n[1],
            r.n[2],
            r.modes,
            r.k,
            100.0 * (r.s / r.s_reference - 1.0),
            100.0 * r.s_stderr / r.s_reference,
            100.0 * r.s_tolerance / r.s_reference,
            r.initial_rate,
            r.initial_rate_stderr,
            r.initial_rate_theory,
            r.operator,
            100.0 * (r.initial_rate / r.initial_rate_theory - 1.0),
            100.0 * r.initial_rate_tolerance / r.initial_rate_theory,
            match (r.pass, r.initial_rate_judged) {
                (false, _) => "**no**",
                (true, true) => "yes",
                (true, false) => "yes (S; rate reported)",
            },
        );
    }
    let _ = write!(
        t,
        "\nHydrodynamic rates (reported, not judged): Green–Kubo η_C = {:.4} ± {:.4} of the \
         non-dissipative stress (τ₁ = {:.2}) beside η = {ETA}.\n\n\
         | transverse | k | Γ at lag ≈ 0.7/Γ | R(k) | R(k) + η_C k²/ρ | η k²/ρ | Γτ₁ | relaxations |\n\
         |---|---|---|---|---|---|---|---|\n",
        stress.eta_c, stress.eta_c_stderr, stress.tau_1,
    );
    for r in rows.iter().filter(|r| r.polarisation == "transverse") {
        let _ = writeln!(
            t,
            "| ({}, {}, {}) | {:.4} | {:.5} ± {:.5} | {:.5} | {:.5} | {:.5} | {:.2} | {:.0} |",
            r.n[0],
            r.n[1],
            r.n[2],
            r.k,
            r.rate,
            r.rate_stderr.unwrap_or(f64::NAN),
            r.operator,
            r.rate_markov.unwrap_or(f64::NAN),
            r.rate_continuum,
            r.memory.unwrap_or(f64::NAN),
            r.relaxations,
        );
    }
    t.push_str(
        "\n| longitudinal | k | ω measured | affine | relaxed (sum rule) | c k Ŵ(k) | γ measured | (4η/3 + ζ) k²/ρ | periods |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows.iter().filter(|r| r.polarisation == "longitudinal") {
        let _ = writeln!(
            t,
            "| ({}, {}, {}) | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.0} |",
            r.n[0],
            r.n[1],
            r.n[2],
            r.k,
            r.rate,
            r.affine.unwrap_or(f64::NAN),
            r.relaxed.unwrap_or(f64::NAN),
            r.rate_continuum,
            r.damping.unwrap_or(f64::NAN),
            r.damping_continuum.unwrap_or(f64::NAN),
            r.relaxations,
        );
    }
    t
}

struct CurrentFigure<'a> {
    report: &'a CurrentReport,
}

impl CurrentFigure<'_> {
    fn rows(&self, polarisation: &str) -> Vec<&CurrentRow> {
        let mut mine: Vec<&CurrentRow> = self
            .report
            .rows
            .iter()
            .filter(|r| r.polarisation == polarisation)
            .collect();
        mine.sort_by(|a, b| a.k.total_cmp(&b.k));
        mine
    }
}

/// The validation figures' panel on `area`: `caption`, the x axis k over `x`, `y_desc` over `y`.
fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    y_desc: &str,
) -> Result<Chart<'a, DB>, PlotError> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x, y)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("k")
        .y_desc(y_desc)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    Ok(chart)
}

/// A chart of the figure: f64 on both axes.
type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A line through `(k, y)` points on `chart`, labelled.
fn curve<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    dashed: bool,
    label: &str,
) -> Result<(), PlotError> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let legend_style = style;
    if dashed {
        chart
            .draw_series(DashedLineSeries::new(points, 5, 4, style))
            .map_err(|x| e(&x))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend_style));
    } else {
        chart
            .draw_series(LineSeries::new(points, style))
            .map_err(|x| e(&x))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend_style));
    }
    Ok(())
}

impl Figure for CurrentFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let panels = root.split_evenly((2, 2));
        let transverse = self.rows("transverse");
        let longitudinal = self.rows("longitudinal");
        let kmax = self.report.rows.iter().map(|r| r.k).fold(0.0, f64::max) * 1.1;
        // Equipartition.
        let dev = |r: &CurrentRow| 100.0 * (r.s / r.s_reference - 1.0);
        let span = self
            .report
            .rows
            .iter()
            .map(|r| dev(r).abs() + 200.0 * r.s_stderr / r.s_reference)
            .fold(1.0, f64::max);
        let mut chart = panel(
            &panels[0],
            "equipartition: ⟨|j(k)|²⟩ / (M k_BT)",
            0.0..kmax,
            -span..span,
            "S(k) / k_BT − 1 [%]",
        )?;
        for (c, (name, rows, off)) in [
            ("transverse", &transverse, -0.003),
            ("longitudinal", &longitudinal, 0.003),
        ]
        .into_iter()
        .enumerate()
        {
            let col = PALETTE[c % PALETTE.len()];
            draw_error_bars(
                &mut chart,
                rows.iter()
                    .map(|r| (r.k + off, dev(r), 100.0 * r.s_stderr / r.s_reference)),
                col,
                format!("{name} (±1σ)"),
            )?;
        }
        chart
            .draw_series(LineSeries::new(vec![(0.0, 0.0), (kmax, 0.0)], BLACK))
            .map_err(|x| e(&x))?;
        draw_legend_at(&mut chart, SeriesLabelPosition::LowerRight)?;
        // The initial decay rates, judged.
        let imax = self
            .report
            .rows
            .iter()
            .map(|r| r.initial_rate + r.initial_rate_stderr)
            .fold(0.0, f64::max)
            * 1.1;
        let mut chart = panel(
            &panels[1],
            "initial decay rate −ln[C(δ)/C(0)]/δ",
            0.0..kmax,
            0.0..imax.max(1e-3),
            "rate",
        )?;
        for (c, (name, rows)) in [("transverse", &transverse), ("longitudinal", &longitudinal)]
            .into_iter()
            .enumerate()
        {
            let col = PALETTE[c % PALETTE.len()];
            draw_error_bars(
                &mut chart,
                rows.iter()
                    .map(|r| (r.k, r.initial_rate, r.initial_rate_stderr)),
                col,
                format!("{name} measured (±1σ)"),
            )?;
            curve(
                &mut chart,
                rows.iter().map(|r| (r.k, r.initial_rate_theory)).collect(),
                col.stroke_width(2),
                false,
                &format!(
                    "{name}: R(k) to second order in δ{}",
                    if c == 0 { " (judged)" } else { " (reported)" }
                ),
            )?;
        }
        draw_legend_at(&mut chart, SeriesLabelPosition::UpperLeft)?;
        // Transverse decay.
        let gmax = transverse
            .iter()
            .map(|r| r.rate_continuum.max(r.rate + r.rate_stderr.unwrap_or(0.0)))
            .fold(0.0, f64::max)
            * 1.1;
        let mut chart = panel(
            &panels[2],
            "transverse: decay rate Γ(k) at lag ≈ 0.7/Γ",
            0.0..kmax,
            0.0..gmax,
            "Γ(k)",
        )?;
        let col = PALETTE[0];
        draw_error_bars(
            &mut chart,
            transverse
                .iter()
                .map(|r| (r.k, r.rate, r.rate_stderr.unwrap_or(0.0))),
            col,
            "measured (±1σ)",
        )?;
        curve(
            &mut chart,
            transverse
                .iter()
                .map(|r| (r.k, r.rate_markov.unwrap_or(f64::NAN)))
                .collect(),
            BLACK.stroke_width(2),
            false,
            "Markov: R(k) + η_C k²/ρ",
        )?;
        curve(
            &mut chart,
            transverse.iter().map(|r| (r.k, r.operator)).collect(),
            PALETTE[1].stroke_width(1),
            true,
            "R(k): viscous operator",
        )?;
        curve(
            &mut chart,
            transverse.iter().map(|r| (r.k, r.rate_continuum)).collect(),
            PALETTE[2].stroke_width(1),
            true,
            "η k²/ρ",
        )?;
        draw_legend_at(&mut chart, SeriesLabelPosition::UpperLeft)?;
        // Sound.
        let wmax = longitudinal
            .iter()
            .map(|r| r.rate_continuum.max(r.rate).max(r.affine.unwrap_or(0.0)))
            .filter(|w| w.is_finite())
            .fold(0.0, f64::max)
            * 1.15;
        let mut chart = panel(
            &panels[3],
            "longitudinal: sound frequency ω(k)",
            0.0..kmax,
            0.0..wmax.max(1e-3),
            "ω(k)",
        )?;
        chart
            .draw_series(
                longitudinal
                    .iter()
                    .filter(|r| r.rate.is_finite())
                    .map(|r| Circle::new((r.k, r.rate), 4, col.filled())),
            )
            .map_err(|x| e(&x))?
            .label("measured")
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, col.filled()));
        curve(
            &mut chart,
            longitudinal
                .iter()
                .map(|r| (r.k, r.affine.unwrap_or(f64::NAN)))
                .collect(),
            BLACK.stroke_width(2),
            false,
            "affine stiffness of the configurations",
        )?;
        curve(
            &mut chart,
            longitudinal
                .iter()
                .map(|r| (r.k, r.relaxed.unwrap_or(f64::NAN)))
                .collect(),
            PALETTE[1].stroke_width(1),
            true,
            "relaxed: k √(k_BT / (m S_nn(k)))",
        )?;
        curve(
            &mut chart,
            longitudinal
                .iter()
                .map(|r| (r.k, r.rate_continuum))
                .collect(),
            PALETTE[2].stroke_width(1),
            true,
            "continuum c k Ŵ(k)",
        )?;
        draw_legend_at(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ŵ(0) = 1 (the kernel's normalisation), and at k = 2π/50, h = 6 the value an independent
    /// quadrature (2×10⁵ radial points, in Python) gives, 0.9179.
    #[test]
    fn the_kernel_transform_is_normalised_and_right_at_the_first_class() {
        let w0 = kernel_transform(KernelKind::CubicSpline, H, 1e-9);
        assert!((w0 - 1.0).abs() < 1e-6, "{w0}");
        let w1 = kernel_transform(KernelKind::CubicSpline, H, std::f64::consts::TAU / 50.0);
        assert!((w1 - 0.9179).abs() < 1e-4, "{w1}");
    }

    /// The sound estimator recovers ω and γ of an exact e^{−γt/2}[cos ωt − (γ/2ω) sin ωt]
    /// sampled as the validation samples it.
    #[test]
    fn the_sound_estimator_recovers_a_damped_oscillation() {
        let (omega, gamma, ds) = (0.56, 0.09, 0.5);
        let r: Vec<f64> = (0..300)
            .map(|l| {
                let t = l as f64 * ds;
                (-gamma * t / 2.0).exp()
                    * ((omega * t).cos() - gamma / (2.0 * omega) * (omega * t).sin())
            })
            .collect();
        let (w, g) = sound(&r, ds).unwrap();
        assert!((w / omega - 1.0).abs() < 2e-3, "ω = {w}");
        assert!((g / gamma - 1.0).abs() < 0.05, "γ = {g}");
    }

    /// The mean of `x`.
    fn mean(x: &[f64]) -> f64 {
        x.iter().sum::<f64>() / x.len() as f64
    }

    /// The sample standard deviation of `x`.
    fn sd(x: &[f64]) -> f64 {
        let m = mean(x);
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
    }

    /// For a mode that carries sound the validation's errors are the scatter of its estimates
    /// too: 300 complex modes whose quadratures are the velocities of noisy damped oscillators
    /// (x″ = −ω₀²x − γx′ + noise: the velocity's correlation is e^{−γt/2}[cos ω₁t − (γ/2ω₁)
    /// sin ω₁t], the longitudinal current's form), ω₀ = 0.75, γ = 0.15 as the (1,1,0) sound, 800
    /// samples at Δs = 0.5 (a quick run), 20 Euler steps a sample. The autocorrelation of |j|² is
    /// e^{−γt}cos²(…), back to ~0 every half period: S's error holds it through 1 + 2Σ r². (An
    /// error from the |j|² series' own autocorrelation came out 17 % low with Sokal's window —
    /// the subtracted mean — and 1.8× low with Geyer's monotone sequence, which stops at the first
    /// trough.) The scatter of 300 values is known to 4 %; the band is ±15 %. The initial rate's
    /// error is held to be conservative (0.85–1.5× the scatter; measured 1.30×).
    #[test]
    fn the_errors_of_a_sound_mode_are_the_scatter_of_the_estimates() {
        let (omega0, gamma, ds, samples, sub) = (0.75f64, 0.15f64, 0.5f64, 800usize, 20usize);
        let h = ds / sub as f64;
        let kick = (2.0 * gamma * h).sqrt(); // unit ⟨v²⟩ per quadrature
        let mut normal = crate::structure_factor::tests::normals(29);
        let waves = [Wave {
            class: 0,
            k: [1.0, 0.0, 0.0],
            pols: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }];
        let (mut ss, mut s_errs, mut rates, mut rate_errs) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..300 {
            // Quadratures from the stationary law: x ~ N(0, 1/ω₀²), v ~ N(0, 1).
            let mut q = [(normal() / omega0, normal()), (normal() / omega0, normal())];
            let mut run = Samples::default();
            for _ in 0..samples {
                for _ in 0..sub {
                    for (x, v) in &mut q {
                        *v += (-omega0 * omega0 * *x - gamma * *v) * h + kick * normal();
                        *x += *v * h;
                    }
                }
                run.currents
                    .push(vec![[(q[0].1, q[1].1), (0.0, 0.0), (0.0, 0.0)]]);
            }
            let (r, c0) = correlation(std::slice::from_ref(&run), &waves, 0, &[0], 300);
            ss.push(c0);
            // At the tested S: the Euler scheme's stationary ⟨v²⟩ per quadrature is 1 + O(h).
            s_errs.push(2.0 * (squared_tau(&r) / samples as f64).sqrt());
            let r1 = unbiased_correlation(r[1], 1, samples, 2);
            rates.push(-r1.ln() / ds);
            let (r_err, _) = run_errors(std::slice::from_ref(&run), &waves, 0, &[0], r[1]);
            rate_errs.push(r_err / (r1 * ds));
        }
        let (s_sd, s_err) = (sd(&ss), mean(&s_errs));
        assert!(
            (s_sd / s_err - 1.0).abs() < 0.15,
            "S: scatter {s_sd} vs {s_err}"
        );
        // The rate's error is conservative here (z anticorrelated, τ floored at 1; the
        // longitudinal rates are not judged): never below the scatter, at most 1.5× it.
        let (rate_sd, rate_err) = (sd(&rates), mean(&rate_errs));
        assert!(
            (0.85..1.5).contains(&(rate_err / rate_sd)),
            "rate: scatter {rate_sd} vs {rate_err}"
        );
    }

    /// The errors of the initial rate and of S are the scatter of the estimates over independent
    /// series: 400 complex Ornstein–Uhlenbeck series (Γ = 0.05, S = 1, sampled at Δs = 0.5,
    /// 4000 samples), the validation's estimators (r at one sample, Sokal's window on r²)
    /// against var(r) = (1 − r²)/(2 × samples) and S² τ/samples, and the judged rate error from
    /// each series' own data (`run_errors`). The scatter of 400 values is known to 3.5 %; the
    /// band is ±15 %.
    #[test]
    fn the_initial_rate_and_s_errors_are_the_scatter_of_the_estimates() {
        let (gamma, ds, samples) = (0.05f64, 0.5f64, 4000usize);
        let phi = (-gamma * ds).exp();
        let kick = ((1.0 - phi * phi) * 0.5).sqrt();
        // SplitMix64 (a plain LCG's successive outputs are correlated enough to bias this test).
        let mut normal = crate::structure_factor::tests::normals(11);
        let (mut rates, mut ss, mut rate_errs, mut s_errs) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut data_rate_errs, mut effective) = (Vec::new(), Vec::new());
        for _ in 0..400 {
            let mut z = (normal() * 0.5f64.sqrt(), normal() * 0.5f64.sqrt());
            let mut run = Samples::default();
            for _ in 0..samples {
                run.currents.push(vec![[z, (0.0, 0.0), (0.0, 0.0)]]);
                z = (phi * z.0 + kick * normal(), phi * z.1 + kick * normal());
            }
            let waves = [Wave {
                class: 0,
                k: [1.0, 0.0, 0.0],
                pols: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            }];
            let (r, c0) = correlation(std::slice::from_ref(&run), &waves, 0, &[0], 600);
            let r1 = unbiased_correlation(r[1], 1, samples, 2);
            rates.push(-r1.ln() / ds);
            rate_errs.push(((1.0 - r[1] * r[1]) / (2 * samples) as f64).sqrt() / (r[1] * ds));
            ss.push(c0);
            s_errs.push(c0 * (squared_tau(&r) / samples as f64).sqrt());
            // The judged rate error: from the series itself (`run_errors`).
            let (r_err, n_eff) = run_errors(std::slice::from_ref(&run), &waves, 0, &[0], r[1]);
            data_rate_errs.push(r_err / (r1 * ds));
            effective.push(n_eff);
        }
        let (rate_sd, rate_err) = (sd(&rates), mean(&rate_errs));
        assert!(
            (rate_sd / rate_err - 1.0).abs() < 0.15,
            "rate: scatter {rate_sd} vs {rate_err}"
        );
        let (s_sd, s_err) = (sd(&ss), mean(&s_errs));
        assert!(
            (s_sd / s_err - 1.0).abs() < 0.15,
            "S: scatter {s_sd} vs {s_err}"
        );
        // The judged rate error, from the series, agrees with the scatter as well, and its
        // series is nearly white (for an AR(1) mode z_t = x_t ε_{t+1}, a martingale difference):
        // n/τ ≈ samples.
        let data_rate = mean(&data_rate_errs);
        assert!(
            (rate_sd / data_rate - 1.0).abs() < 0.15,
            "rate: scatter {rate_sd} vs data errors {data_rate}"
        );
        let n_eff = mean(&effective);
        assert!(
            (n_eff / samples as f64 - 1.0).abs() < 0.3,
            "effective samples {n_eff} of {samples}"
        );
        // And the estimators are unbiased at this length.
        let bias = mean(&rates) - gamma;
        assert!(
            bias.abs() < 4.0 * rate_sd / 20.0,
            "bias {bias}, sd {rate_sd}"
        );
    }
}
