//! Wall validations (paper Sec. VI at one resolution; issue #4).
//!
//! `diffusion-walls`: fluid between two walls (z < 20, z > 180; box W × W × 200, periodic x, y),
//! all fine particles (m = 100, h = 6, a = 5), φ = 0.4 everywhere; after equilibration the upper
//! wall is switched to φ = 0.6. The binned φ(z) is compared, at t = 500 … 10000 after the switch,
//! with the exact series of MODEL §9 (D_F = D/ρ), averaged over the same time window and at the
//! same particle positions (each particle's deviation φ_i − φ_exact(z_i, t) is binned). Several
//! independent replicas (seeds) give the sampling error: the reported *excess* is
//! √(max(0, RMS² − σ²_sampling)), the part of the RMS difference that noise does not explain.
//! A separate steady-state run starts from the linear profile and measures its slope. During
//! equilibration (both walls at 0.4) the φ variance per bin is compared with Eq. (31) and, for
//! moving particles, the kinetic temperature per bin with k_BT = 1.
//!
//! `couette` and `poiseuille`: channel 20 < z < 20 + L between walls, L = 40, W = 25, moving
//! upper wall (U along x) or body force g along x. Two cases each: the large-mass limit
//! (k_BT = 0: no noise, on the simple-cubic start lattice, whose SDPD viscosity is 4–6 % above
//! the continuum one (see `flow`), so Poiseuille there is expected 4–6 % slow; Couette does not
//! depend on η), and with fluctuations (k_BT = 1, m = 100, melted, time averaged), where η is
//! the continuum one. Background pressure p_b = 0: at the paper's
//! p_b = c²ρ_0 the particles are elastic under shear (docs/validation.md, viscosity).

use super::{ValidateError, case_config, run_jobs, start, step, write_report};
use crate::plot::{Figure, PlotError, draw_legend};
use mesomix_engine::particles::{Kind, Particles};
use mesomix_engine::spec::Action;
use mesomix_engine::stats::correlated_stderr;
use mesomix_engine::theory::eq31_variance;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// Wall thickness (four layers of the m = 100 lattice).
const WALL: f64 = 20.0;
/// Lattice spacing of m = 100 particles at ρ = 0.8.
const A: f64 = 5.0;
/// Reference density ρ_0.
const RHO: f64 = 0.8;

/// Config text of a channel along z: walls [0, 20) and [20 + l, 40 + l), fluid between;
/// `extra` is appended (a `[run]` table and anything else).
#[allow(clippy::too_many_arguments)]
fn channel_text(
    width: f64,
    l: f64,
    temperature: f64,
    phi: (f64, f64),
    u_wall: f64,
    body_force: f64,
    background_pressure: f64,
    solute: bool,
    run: &str,
) -> String {
    let n = (width / A).round() as usize;
    let nz = (l / A).round() as usize;
    let top = WALL + l;
    let conc = if solute {
        "[concentration]\nscheme = \"paper\"\nentropy = \"stirling\"\n"
    } else {
        "[concentration]\nscheme = \"off\"\n"
    };
    let velocity = if temperature > 0.0 { "thermal" } else { "zero" };
    format!(
        r#"version = 1
[box]
lengths = [{width}, {width}, {zmax}]
periodic = [true, true, false]
[fluid]
temperature = {temperature}
diffusivity = 1.0
shear_viscosity = 1.9
bulk_viscosity = 0.9
body_force = [{body_force}, 0.0, 0.0]
[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8
background_pressure = {background_pressure}
{conc}
[[lattice]]
kind = "wall"
lo = [0.0, 0.0, 0.0]
hi = [{width}, {width}, {WALL}]
cells = [{n}, {n}, 4]
mass = 100.0
phi = {phi_lo}
smoothing_length = 6.0
[[lattice]]
lo = [0.0, 0.0, {WALL}]
hi = [{width}, {width}, {top}]
cells = [{n}, {n}, {nz}]
mass = 100.0
phi = {phi_lo}
smoothing_length = 6.0
velocity = "{velocity}"
[[lattice]]
kind = "wall"
lo = [0.0, 0.0, {top}]
hi = [{width}, {width}, {zmax}]
cells = [{n}, {n}, 4]
mass = 100.0
phi = {phi_hi}
smoothing_length = 6.0
wall_velocity = [{u_wall}, 0.0, 0.0]
{run}"#,
        zmax = top + WALL,
        phi_lo = phi.0,
        phi_hi = phi.1,
    )
}

fn run_text(motion: &str, dt: f64, steps: u64, seed: u64) -> String {
    format!(
        "[run]\nmotion = \"{motion}\"\ndt = {dt}\nequilibration_steps = 0\nsteps = {steps}\nsample_every = 1\nseed = {seed}\n"
    )
}

/// MODEL §9: φ(ξ, t) for the fluid at φ_0 = 0.4 with the upper wall raised to 0.6 at t = 0,
/// ξ = (z − 20)/L, averaged over t ∈ [t0, t1] (t0 = t1: the instantaneous value).
pub fn exact_profile(xi: f64, t0: f64, t1: f64, l: f64) -> f64 {
    let d_f = 1.0 / RHO;
    let mut s = 0.0;
    for n in 1..10_000 {
        let nf = n as f64;
        let lam = (nf * PI).powi(2) * d_f / (l * l);
        let decay = if t1 > t0 {
            ((-lam * t0).exp() - (-lam * t1).exp()) / (lam * (t1 - t0))
        } else {
            (-lam * t0).exp()
        };
        if decay < 1e-16 && n > 3 {
            break;
        }
        let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
        s += sign / nf * (nf * PI * xi).sin() * decay;
    }
    0.4 + 0.2 * xi + 0.4 / PI * s
}

/// Options of `validate diffusion-walls`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffusionOptions {
    /// Moving particles (SDPD, the paper's set-up) or a fixed lattice.
    pub moving: bool,
    /// Transverse box size W (the paper: 50).
    pub width: f64,
    /// Independent replicas (≥ 2 for a sampling error).
    pub replicas: usize,
    /// Shorter: targets up to t = 2000, shorter steady-state run.
    pub quick: bool,
}

/// One comparison time.
#[derive(Debug, Clone, Serialize)]
pub struct ProfileRow {
    /// Target time after the switch (the window is centred on it).
    pub time: f64,
    /// Averaging window [t0, t1].
    pub window: (f64, f64),
    /// Bin centres z.
    pub z: Vec<f64>,
    /// Mean measured φ per bin (over replicas).
    pub phi: Vec<f64>,
    /// Mean of the exact solution at the particles' positions and times, per bin.
    pub exact: Vec<f64>,
    /// Standard error per bin (replica scatter).
    pub stderr: Vec<f64>,
    /// RMS(measured − exact)/Δφ.
    pub rms: f64,
    /// RMS sampling error/Δφ.
    pub sampling: f64,
    /// √(max(0, rms² − sampling²)).
    pub excess: f64,
    /// excess ≤ 1 % of Δφ.
    pub pass: bool,
}

/// Per-bin equilibrium statistics next to the walls (before the switch).
#[derive(Debug, Clone, Serialize)]
pub struct EquilibriumBins {
    /// Bin centres.
    pub z: Vec<f64>,
    /// φ variance / Eq. (31) − 1 per bin.
    pub variance_dev: Vec<f64>,
    /// Its standard error.
    pub variance_err: Vec<f64>,
    /// Kinetic temperature per bin (moving particles; empty otherwise).
    pub temperature: Vec<f64>,
    /// Its standard error.
    pub temperature_err: Vec<f64>,
    /// Every bin beyond one support (12) from the walls has |variance dev| within 3σ + 1 %.
    pub variance_pass: bool,
    /// Every bin has |T − 1| within 1 % + 3σ (moving).
    pub temperature_pass: bool,
}

/// Result of `validate diffusion-walls`.
#[derive(Debug, Clone, Serialize)]
pub struct DiffusionReport {
    /// Options echo.
    pub moving: bool,
    /// Transverse width.
    pub width: f64,
    /// Replicas.
    pub replicas: usize,
    /// Time step.
    pub dt: f64,
    /// Comparisons with the transient.
    pub rows: Vec<ProfileRow>,
    /// Steady state: measured slope / (Δφ/L) − 1 and its standard error.
    pub steady_slope_dev: (f64, f64),
    /// Steady-state profile comparison.
    pub steady: ProfileRow,
    /// Equilibrium next to the walls.
    pub equilibrium: EquilibriumBins,
    /// Wall crossings (all runs together).
    pub wall_crossings: u64,
    /// Worst |Σmφ − Σmφ_0 − solute through walls| / Σmφ_0 over the runs.
    pub solute_balance: f64,
    /// Everything passes.
    pub pass: bool,
    /// Markdown table.
    #[serde(skip)]
    pub table_markdown: String,
}

const L_DIFF: f64 = 160.0;
const BINS: usize = 32;

/// Bin index of fluid coordinate z in [20, 180).
fn bin_of(z: f64) -> usize {
    (((z - WALL) / (L_DIFF / BINS as f64)).floor().max(0.0) as usize).min(BINS - 1)
}

fn bin_centres() -> Vec<f64> {
    (0..BINS)
        .map(|b| WALL + (b as f64 + 0.5) * L_DIFF / BINS as f64)
        .collect()
}

/// What one replica measured.
struct Replica {
    /// Per target: per-bin (Σ φ, Σ φ_exact, count).
    targets: Vec<Vec<(f64, f64, f64)>>,
    steady: Vec<(f64, f64, f64)>,
    /// Per-bin time series of the bin's φ variance (equilibration), and of T per bin.
    var_series: Vec<Vec<f64>>,
    temp_series: Vec<Vec<f64>>,
    crossings: u64,
    balance: f64,
}

fn accumulate(ps: &Particles, t0: f64, t1: f64, into: &mut [(f64, f64, f64)]) {
    // The window-averaged exact value is a function of z only: tabulate it per particle.
    for i in ps.fluid_indices() {
        let z = ps.pos[i][2];
        let b = bin_of(z);
        let e = exact_profile((z - WALL) / L_DIFF, t0, t1, L_DIFF);
        into[b].0 += ps.phi[i];
        into[b].1 += e;
        into[b].2 += 1.0;
    }
}

fn targets(quick: bool) -> Vec<f64> {
    if quick {
        vec![500.0, 1000.0, 2000.0]
    } else {
        vec![500.0, 1000.0, 2000.0, 5000.0, 10000.0]
    }
}

/// Window around target t: ±min(0.1 t, 100).
fn window(t: f64) -> (f64, f64) {
    let h = (0.1 * t).min(100.0);
    (t - h, t + h)
}

fn diffusion_replica(o: &DiffusionOptions, dt: f64, seed: u64) -> Result<Replica, ValidateError> {
    let label = format!("diffusion-walls seed {seed}");
    let motion = if o.moving { "moving" } else { "fixed" };
    let temperature = if o.moving { 1.0 } else { 0.0 };
    let text = channel_text(
        o.width,
        L_DIFF,
        temperature,
        (0.4, 0.4),
        0.0,
        0.0,
        if o.moving { 0.0 } else { 20.0 },
        true,
        &run_text(motion, dt, 1, seed),
    );
    // Equilibrium next to the walls (both at 0.4): its own run at Δt ≤ 0.05, so that the
    // Euler–Maruyama bias of the variance (≈ λΔt/2 with a particle relaxation rate λ ≈ 0.25) is
    // well below the 1 % asked; sampled over the second half.
    let dt_eq = dt.min(0.05);
    let t_eq = if o.quick { 200.0 } else { 400.0 };
    let eq_text = text.replace(&format!("dt = {dt}\n"), &format!("dt = {dt_eq}\n"));
    let cfg = case_config(&label, &eq_text)?;
    let mut sim = start(&label, &cfg, |_| {})?;
    let n_eq = (t_eq / dt_eq).round() as u64;
    let every_eq = ((1.0 / dt_eq).round() as u64).max(1);
    let mut var_series = vec![Vec::new(); BINS];
    let mut temp_series = vec![Vec::new(); BINS];
    for k in 0..n_eq {
        step(&mut sim, &label)?;
        if k >= n_eq / 2 && k % every_eq == 0 {
            let ps = sim.particles();
            let mut acc = vec![(0.0, 0.0, 0.0); BINS];
            for i in ps.fluid_indices() {
                let b = bin_of(ps.pos[i][2]);
                let v = ps.vel[i];
                acc[b].0 += (ps.phi[i] - 0.4).powi(2);
                acc[b].1 += ps.mass[i] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 3.0;
                acc[b].2 += 1.0;
            }
            for (b, a) in acc.iter().enumerate() {
                if a.2 > 0.0 {
                    var_series[b].push(a.0 / a.2);
                    temp_series[b].push(a.1 / a.2);
                }
            }
        }
    }
    let mut crossings = sim.counters().wall_crossings;
    // Transient: 100 time units at φ = 0.4 (the lattice melts when moving), then the switch.
    let cfg = case_config(&label, &text)?;
    let mut sim = start(&label, &cfg, |_| {})?;
    let solute0 = sim.particles().solute();
    let every = ((1.0 / dt).round() as u64).max(1);
    for _ in 0..(100.0 / dt).round() as u64 {
        step(&mut sim, &label)?;
    }
    // Switch the upper wall; t counts from here.
    sim.apply(&Action::WallPhi {
        lattice: 2,
        phi: 0.6,
    });
    let ts = targets(o.quick);
    let mut acc: Vec<Vec<(f64, f64, f64)>> = vec![vec![(0.0, 0.0, 0.0); BINS]; ts.len()];
    let t_end = window(*ts.last().expect("targets")).1;
    let n = (t_end / dt).round() as u64;
    for k in 1..=n {
        step(&mut sim, &label)?;
        if k % every != 0 {
            continue;
        }
        let t = k as f64 * dt;
        for (j, &target) in ts.iter().enumerate() {
            let (t0, t1) = window(target);
            if t >= t0 && t <= t1 {
                accumulate(sim.particles(), t, t, &mut acc[j]);
            }
        }
    }
    let mut balance =
        (sim.particles().solute() - solute0 - sim.solute_through_walls()).abs() / solute0;
    crossings += sim.counters().wall_crossings;
    // Steady state: start from the linear profile, relax 200, average.
    let t_ss = if o.quick { 400.0 } else { 1000.0 };
    let text = channel_text(
        o.width,
        L_DIFF,
        temperature,
        (0.4, 0.6),
        0.0,
        0.0,
        if o.moving { 0.0 } else { 20.0 },
        true,
        &run_text(motion, dt, 1, seed + 1000),
    );
    let cfg = case_config(&label, &text)?;
    let mut sim = start(&label, &cfg, |ps| {
        for i in 0..ps.len() {
            if ps.kind[i] == Kind::Fluid {
                ps.phi[i] = 0.4 + 0.2 * (ps.pos[i][2] - WALL) / L_DIFF;
            }
        }
    })?;
    let solute0 = sim.particles().solute();
    let mut steady = vec![(0.0, 0.0, 0.0); BINS];
    let n_relax = (200.0 / dt).round() as u64;
    let n_ss = (t_ss / dt).round() as u64;
    for k in 0..n_relax + n_ss {
        step(&mut sim, &label)?;
        if k >= n_relax && k % every == 0 {
            accumulate(sim.particles(), f64::INFINITY, f64::INFINITY, &mut steady);
        }
    }
    balance = balance
        .max((sim.particles().solute() - solute0 - sim.solute_through_walls()).abs() / solute0);
    crossings += sim.counters().wall_crossings;
    Ok(Replica {
        targets: acc,
        steady,
        var_series,
        temp_series,
        crossings,
        balance,
    })
}

/// Combine per-replica bin sums into a [`ProfileRow`].
fn profile_row(time: f64, win: (f64, f64), reps: &[&Vec<(f64, f64, f64)>]) -> ProfileRow {
    let r = reps.len() as f64;
    let mut phi = vec![0.0; BINS];
    let mut exact = vec![0.0; BINS];
    let mut stderr = vec![0.0; BINS];
    for b in 0..BINS {
        let devs: Vec<f64> = reps
            .iter()
            .map(|a| (a[b].0 - a[b].1) / a[b].2.max(1.0))
            .collect();
        let mean_dev = devs.iter().sum::<f64>() / r;
        exact[b] = reps.iter().map(|a| a[b].1 / a[b].2.max(1.0)).sum::<f64>() / r;
        phi[b] = exact[b] + mean_dev;
        let var = devs.iter().map(|d| (d - mean_dev).powi(2)).sum::<f64>() / (r - 1.0).max(1.0);
        stderr[b] = (var / r).sqrt();
    }
    let dphi = 0.2;
    let rms =
        ((0..BINS).map(|b| (phi[b] - exact[b]).powi(2)).sum::<f64>() / BINS as f64).sqrt() / dphi;
    let sampling = (stderr.iter().map(|s| s * s).sum::<f64>() / BINS as f64).sqrt() / dphi;
    let excess = (rms * rms - sampling * sampling).max(0.0).sqrt();
    ProfileRow {
        time,
        window: win,
        z: bin_centres(),
        phi,
        exact,
        stderr,
        rms,
        sampling,
        excess,
        pass: excess <= 0.01,
    }
}

/// `mesomix validate diffusion-walls`: writes `diffusion_walls.{md,json}` and
/// `diffusion_walls.{svg,png}`.
pub fn diffusion_walls(
    o: &DiffusionOptions,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<DiffusionReport, ValidateError> {
    // Fixed lattice: explicit SPH diffusion is accurate at Δt = 0.5 (MODEL §6's numbers are at
    // Δt = 1); moving: Δt = 0.05 (c Δt/h = 0.04).
    let dt = if o.moving { 0.05 } else { 0.5 };
    let seeds: Vec<u64> = (1..=o.replicas.max(2) as u64).collect();
    let start_time = std::time::Instant::now();
    let reps = run_jobs(&seeds, workers, &|&seed| {
        let r = diffusion_replica(o, dt, seed)?;
        log(&format!(
            "[{:>6.0} s] diffusion-walls: replica {seed} done",
            start_time.elapsed().as_secs_f64()
        ));
        Ok(r)
    })?;
    let ts = targets(o.quick);
    let rows: Vec<ProfileRow> = ts
        .iter()
        .enumerate()
        .map(|(j, &t)| {
            let per: Vec<&Vec<(f64, f64, f64)>> = reps.iter().map(|r| &r.targets[j]).collect();
            profile_row(t, window(t), &per)
        })
        .collect();
    let per: Vec<&Vec<(f64, f64, f64)>> = reps.iter().map(|r| &r.steady).collect();
    let steady = profile_row(f64::INFINITY, (200.0, f64::INFINITY), &per);
    // Slope per replica by least squares over the bins, then mean and standard error.
    let zc = bin_centres();
    let slopes: Vec<f64> = reps
        .iter()
        .map(|r| {
            let y: Vec<f64> = r.steady.iter().map(|a| a.0 / a.2.max(1.0)).collect();
            let (mz, my) = (
                zc.iter().sum::<f64>() / BINS as f64,
                y.iter().sum::<f64>() / BINS as f64,
            );
            let sxy: f64 = zc.iter().zip(&y).map(|(z, y)| (z - mz) * (y - my)).sum();
            let sxx: f64 = zc.iter().map(|z| (z - mz).powi(2)).sum();
            sxy / sxx / (0.2 / L_DIFF) - 1.0
        })
        .collect();
    let nr = slopes.len() as f64;
    let mean_slope = slopes.iter().sum::<f64>() / nr;
    let slope_err =
        (slopes.iter().map(|s| (s - mean_slope).powi(2)).sum::<f64>() / (nr - 1.0) / nr).sqrt();
    // Equilibrium per bin.
    let eq31 = eq31_variance(0.4, 100.0, 1.0);
    let mut eqb = EquilibriumBins {
        z: zc.clone(),
        variance_dev: vec![],
        variance_err: vec![],
        temperature: vec![],
        temperature_err: vec![],
        variance_pass: true,
        temperature_pass: true,
    };
    let support = 12.0;
    for (b, &zb) in zc.iter().enumerate() {
        let (mut m, mut e2, mut tm, mut te2) = (0.0, 0.0, 0.0, 0.0);
        for r in &reps {
            let s = &r.var_series[b];
            let mean = s.iter().sum::<f64>() / s.len().max(1) as f64;
            let (err, _) = correlated_stderr(s);
            m += mean / nr;
            e2 += err * err / (nr * nr);
            let t = &r.temp_series[b];
            let tmean = t.iter().sum::<f64>() / t.len().max(1) as f64;
            let (terr, _) = correlated_stderr(t);
            tm += tmean / nr;
            te2 += terr * terr / (nr * nr);
        }
        let dev = m / eq31 - 1.0;
        let err = e2.sqrt() / eq31;
        if zb - WALL > support && WALL + L_DIFF - zb > support && dev.abs() > 0.01 + 3.0 * err {
            eqb.variance_pass = false;
        }
        eqb.variance_dev.push(dev);
        eqb.variance_err.push(err);
        if o.moving {
            if (tm - 1.0).abs() > 0.01 + 3.0 * te2.sqrt() {
                eqb.temperature_pass = false;
            }
            eqb.temperature.push(tm);
            eqb.temperature_err.push(te2.sqrt());
        }
    }
    let wall_crossings: u64 = reps.iter().map(|r| r.crossings).sum();
    let solute_balance = reps.iter().map(|r| r.balance).fold(0.0, f64::max);
    let slope_pass = mean_slope.abs() <= 0.01 + 2.0 * slope_err;
    let pass = rows.iter().all(|r| r.pass)
        && steady.pass
        && slope_pass
        && eqb.variance_pass
        && eqb.temperature_pass
        && wall_crossings == 0
        && solute_balance < 1e-10;
    let mut table = format!(
        "{} particles, box {w}×{w}×200, m = 100, {} replicas, Δt = {dt}\n\n\
         | t after switch | window | RMS(φ − exact)/Δφ | sampling | excess | pass |\n|---|---|---|---|---|---|\n",
        if o.moving {
            "Moving (SDPD)"
        } else {
            "Fixed-lattice"
        },
        seeds.len(),
        w = o.width
    );
    for r in rows.iter().chain(std::iter::once(&steady)) {
        let _ = writeln!(
            table,
            "| {} | {:.0}–{:.0} | {:.3} % | {:.3} % | {:.3} % | {} |",
            if r.time.is_finite() {
                format!("{}", r.time)
            } else {
                "steady".into()
            },
            r.window.0,
            r.window.1,
            100.0 * r.rms,
            100.0 * r.sampling,
            100.0 * r.excess,
            if r.pass { "yes" } else { "NO" }
        );
    }
    let _ = writeln!(
        table,
        "\nSteady-state slope / (Δφ/L) − 1 = {:+.3} % ± {:.3} % ({})",
        100.0 * mean_slope,
        100.0 * slope_err,
        if slope_pass { "pass" } else { "FAIL" }
    );
    let inner: Vec<usize> = (0..BINS)
        .filter(|&b| zc[b] - WALL > support && WALL + L_DIFF - zc[b] > support)
        .collect();
    let worst_var = inner
        .iter()
        .map(|&b| eqb.variance_dev[b].abs())
        .fold(0.0, f64::max);
    let worst_z = inner
        .iter()
        .map(|&b| eqb.variance_dev[b].abs() / eqb.variance_err[b])
        .fold(0.0, f64::max);
    let mean_dev = inner.iter().map(|&b| eqb.variance_dev[b]).sum::<f64>() / inner.len() as f64;
    let _ = writeln!(
        table,
        "Equilibrium (both walls 0.4): φ variance vs Eq. (31) per bin beyond one support from the walls: mean {:+.2} %, worst |dev| = {:.2} %, worst |dev|/σ = {:.1} (pass: {}); nearest bins {:+.2} % and {:+.2} %",
        100.0 * mean_dev,
        100.0 * worst_var,
        worst_z,
        eqb.variance_pass,
        100.0 * eqb.variance_dev[0],
        100.0 * eqb.variance_dev[BINS - 1]
    );
    if o.moving {
        let worst_t = eqb
            .temperature
            .iter()
            .map(|t| (t - 1.0).abs())
            .fold(0.0, f64::max);
        let _ = writeln!(
            table,
            "Kinetic temperature per bin: worst |T − 1| = {:.2} % (pass: {})",
            100.0 * worst_t,
            eqb.temperature_pass
        );
    }
    let _ = writeln!(
        table,
        "Wall crossings: {wall_crossings}; solute balance (Σmφ − Σmφ₀ − through walls)/Σmφ₀ ≤ {solute_balance:.1e}"
    );
    let report = DiffusionReport {
        moving: o.moving,
        width: o.width,
        replicas: seeds.len(),
        dt,
        rows,
        steady_slope_dev: (mean_slope, slope_err),
        steady,
        equilibrium: eqb,
        wall_crossings,
        solute_balance,
        pass,
        table_markdown: table,
    };
    write_report(
        out,
        "diffusion_walls",
        &report.table_markdown,
        &report,
        "diffusion_walls",
        (900, 900),
        &DiffusionFigure { report: &report },
    )?;
    Ok(report)
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(0, 0, 0),
];

struct DiffusionFigure<'a> {
    report: &'a DiffusionReport,
}

impl Figure for DiffusionFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let (top, bottom) = root.split_vertically(560);
        let rows: Vec<&ProfileRow> = self
            .report
            .rows
            .iter()
            .chain(std::iter::once(&self.report.steady))
            .collect();
        let mut chart = ChartBuilder::on(&top)
            .caption(
                format!(
                    "φ(z) between walls (0.4 | 0.6), {}, m = 100",
                    if self.report.moving {
                        "SDPD"
                    } else {
                        "fixed lattice"
                    }
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(20.0..180.0, 0.39..0.61)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("z")
            .y_desc("φ")
            .draw()
            .map_err(|x| e(&x))?;
        for (k, r) in rows.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let label = if r.time.is_finite() {
                format!("t = {}", r.time)
            } else {
                "steady".to_owned()
            };
            let exact: Vec<(f64, f64)> = (0..=160)
                .map(|i| {
                    let z = 20.0 + i as f64;
                    let xi = (z - 20.0) / L_DIFF;
                    let v = if r.time.is_finite() {
                        exact_profile(xi, r.window.0, r.window.1, L_DIFF)
                    } else {
                        0.4 + 0.2 * xi
                    };
                    (z, v)
                })
                .collect();
            chart
                .draw_series(LineSeries::new(exact, c.stroke_width(1)))
                .map_err(|x| e(&x))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            chart
                .draw_series(
                    r.z.iter()
                        .zip(&r.phi)
                        .map(|(&z, &p)| Circle::new((z, p), 3, c.filled())),
                )
                .map_err(|x| e(&x))?;
        }
        draw_legend(&mut chart)?;
        let ymax = rows
            .iter()
            .flat_map(|r| {
                r.phi
                    .iter()
                    .zip(&r.exact)
                    .map(|(p, x)| ((p - x) / 0.2).abs() * 100.0)
            })
            .fold(0.5, f64::max)
            * 1.1;
        let mut dev = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(20.0..180.0, -ymax..ymax)
            .map_err(|x| e(&x))?;
        dev.configure_mesh()
            .x_desc("z")
            .y_desc("(φ − exact)/Δφ  [%]")
            .draw()
            .map_err(|x| e(&x))?;
        for (k, r) in rows.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            dev.draw_series(LineSeries::new(
                r.z.iter()
                    .zip(r.phi.iter().zip(&r.exact))
                    .map(|(&z, (p, x))| (z, 100.0 * (p - x) / 0.2)),
                c.stroke_width(1),
            ))
            .map_err(|x| e(&x))?;
            dev.draw_series(
                r.z.iter()
                    .zip(&r.stderr)
                    .zip(r.phi.iter().zip(&r.exact))
                    .map(|((&z, &s), (p, x))| {
                        let y = 100.0 * (p - x) / 0.2;
                        ErrorBar::new_vertical(z, y - 100.0 * s / 0.2, y, y + 100.0 * s / 0.2, c, 4)
                    }),
            )
            .map_err(|x| e(&x))?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Couette and Poiseuille

/// Which shear flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Shear {
    /// Upper wall moving at U.
    Couette,
    /// Body force g between resting walls.
    Poiseuille,
}

/// One shear-flow case.
#[derive(Debug, Clone, Serialize)]
pub struct ShearRow {
    /// "large-mass limit" or "fluctuating".
    pub case: String,
    /// Bin centres.
    pub z: Vec<f64>,
    /// Measured mean u_x per bin (analytic + mean per-particle deviation).
    pub u: Vec<f64>,
    /// Analytic value at the particles' positions, per bin.
    pub analytic: Vec<f64>,
    /// Standard error per bin.
    pub stderr: Vec<f64>,
    /// Largest |u − analytic|/u_max over the bulk bins (beyond one support from the walls).
    pub bulk_dev: f64,
    /// Largest |u − analytic|/u_max over all bins.
    pub worst_dev: f64,
    /// Slip: fitted profile at the lower and upper wall planes minus the wall velocity, / u_max.
    pub slip: (f64, f64),
    /// Kinetic temperature (y, z components) averaged.
    pub temperature: f64,
    /// Analytic maximum velocity (the normalisation).
    pub u_max: f64,
    /// Wall crossings.
    pub wall_crossings: u64,
    /// bulk_dev ≤ 2 % (+ 2σ for fluctuating), |slip| < 2 %, no crossings.
    pub pass: bool,
}

/// Result of `validate couette` / `validate poiseuille`.
#[derive(Debug, Clone, Serialize)]
pub struct ShearReport {
    /// Which flow.
    pub flow: Shear,
    /// Channel width L.
    pub length: f64,
    /// Cases.
    pub rows: Vec<ShearRow>,
    /// All pass.
    pub pass: bool,
    /// Markdown.
    #[serde(skip)]
    pub table_markdown: String,
}

/// Default channel width L.
pub const L_SHEAR: f64 = 40.0;
const SHEAR_BINS: usize = 16;
const NU: f64 = 1.9 / RHO;

fn analytic(flow: Shear, z: f64, drive: f64, l: f64) -> f64 {
    let s = (z - WALL).clamp(0.0, l);
    match flow {
        Shear::Couette => drive * s / l,
        Shear::Poiseuille => drive / (2.0 * NU) * s * (l - s),
    }
}

fn u_max(flow: Shear, drive: f64, l: f64) -> f64 {
    match flow {
        Shear::Couette => drive,
        Shear::Poiseuille => drive / (2.0 * NU) * (l / 2.0).powi(2),
    }
}

fn shear_case(
    flow: Shear,
    fluctuating: bool,
    quick: bool,
    l: f64,
    seed: u64,
) -> Result<ShearRow, ValidateError> {
    let bins = ((l / L_SHEAR * SHEAR_BINS as f64).round() as usize).max(4);
    let label = format!(
        "{flow:?} {}",
        if fluctuating {
            "fluctuating"
        } else {
            "large-mass limit"
        }
    );
    let width = 25.0;
    let dt = 0.05;
    // Drives: u_max ≈ 0.8 (Mach 0.16) with fluctuations (thermal speed 0.1), 0.08 without.
    let drive = match (flow, fluctuating) {
        (Shear::Couette, true) => 1.0,
        (Shear::Couette, false) => 0.1,
        (Shear::Poiseuille, true) => 1e-2 * (L_SHEAR / l).powi(2),
        (Shear::Poiseuille, false) => 1e-3 * (L_SHEAR / l).powi(2),
    };
    let (u_wall, g) = match flow {
        Shear::Couette => (drive, 0.0),
        Shear::Poiseuille => (0.0, drive),
    };
    // Melt the start lattice at k_BT = 1 (both cases), with the flow drive off.
    let melt = case_config(
        &label,
        &channel_text(
            width,
            l,
            1.0,
            (0.5, 0.5),
            0.0,
            0.0,
            0.0,
            false,
            &run_text("moving", dt, 1, seed),
        ),
    )?;
    let mut sim = start(&label, &melt, |_| {})?;
    // The large-mass limit starts on the lattice (a melted arrangement frozen at k_BT = 0
    // reorders under shear: measured 2.8 % (Couette) and 8.6 % (Poiseuille) off).
    let n_melt = if fluctuating {
        (100.0 / dt).round() as u64
    } else {
        0
    };
    for _ in 0..n_melt {
        step(&mut sim, &label)?;
    }
    let melted: Vec<[f64; 3]> = {
        let ps = sim.particles();
        let mut by_tag = vec![[0.0; 3]; ps.len()];
        for i in 0..ps.len() {
            by_tag[ps.tag[i] as usize] = ps.pos[i];
        }
        by_tag
    };
    let mut crossings = sim.counters().wall_crossings;
    let temperature = if fluctuating { 1.0 } else { 0.0 };
    let cfg = case_config(
        &label,
        &channel_text(
            width,
            l,
            temperature,
            (0.5, 0.5),
            u_wall,
            g,
            0.0,
            false,
            &run_text("moving", dt, 1, seed + 1),
        ),
    )?;
    let mut sim = start(&label, &cfg, |ps| {
        for i in 0..ps.len() {
            ps.pos[i] = melted[ps.tag[i] as usize];
            if fluctuating && ps.kind[i] == Kind::Fluid {
                // keep the thermal start velocities of the lattice set-up
            } else if ps.kind[i] == Kind::Fluid {
                ps.vel[i] = [0.0; 3];
            }
        }
    })?;
    // Develop: slowest viscous mode τ = L²/(ν π²) = 68 (Couette) or L²/(4... ) ≤ 68: 8τ.
    let n_dev = (550.0 * (l / L_SHEAR).powi(2) / dt).round() as u64;
    let t_avg = if fluctuating {
        if quick { 400.0 } else { 1500.0 }
    } else {
        50.0
    };
    let n_avg = (t_avg / dt).round() as u64;
    let every = ((1.0 / dt).round() as u64).max(1);
    let mut series: Vec<Vec<f64>> = vec![Vec::new(); bins];
    let mut sums = vec![(0.0f64, 0.0f64, 0.0f64); bins];
    let (mut tsum, mut tn) = (0.0f64, 0.0f64);
    for k in 0..n_dev + n_avg {
        step(&mut sim, &label)?;
        if k < n_dev || k % every != 0 {
            continue;
        }
        let ps = sim.particles();
        let mut per = vec![(0.0, 0.0); bins];
        for i in ps.fluid_indices() {
            let z = ps.pos[i][2];
            let b = (((z - WALL) / l * bins as f64).floor().max(0.0) as usize).min(bins - 1);
            let want = analytic(flow, z, drive, l);
            per[b].0 += ps.vel[i][0] - want;
            per[b].1 += 1.0;
            sums[b].0 += ps.vel[i][0] - want;
            sums[b].1 += want;
            sums[b].2 += 1.0;
            tsum += ps.mass[i] * (ps.vel[i][1].powi(2) + ps.vel[i][2].powi(2)) / 2.0;
            tn += 1.0;
        }
        for (s, p) in series.iter_mut().zip(&per) {
            if p.1 > 0.0 {
                s.push(p.0 / p.1);
            }
        }
    }
    crossings += sim.counters().wall_crossings;
    let um = u_max(flow, drive, l);
    let z: Vec<f64> = (0..bins)
        .map(|b| WALL + (b as f64 + 0.5) * l / bins as f64)
        .collect();
    // Bins no particle visited (the lattice layers of the large-mass limit are 5 apart, the bins
    // 2.5 wide) are NaN and left out of every statistic.
    let dev: Vec<f64> = sums
        .iter()
        .map(|s| if s.2 > 0.0 { s.0 / s.2 } else { f64::NAN })
        .collect();
    let an: Vec<f64> = sums
        .iter()
        .map(|s| if s.2 > 0.0 { s.1 / s.2 } else { f64::NAN })
        .collect();
    let u: Vec<f64> = dev.iter().zip(&an).map(|(d, a)| d + a).collect();
    let stderr: Vec<f64> = series
        .iter()
        .map(|s| {
            if fluctuating {
                correlated_stderr(s).0
            } else {
                0.0
            }
        })
        .collect();
    let bulk = |b: usize| z[b] - WALL > 12.0 && WALL + l - z[b] > 12.0 && dev[b].is_finite();
    let bulk_dev = (0..bins)
        .filter(|&b| bulk(b))
        .map(|b| dev[b].abs() / um)
        .fold(0.0, f64::max);
    let worst_dev = dev
        .iter()
        .filter(|d| d.is_finite())
        .map(|d| d.abs() / um)
        .fold(0.0, f64::max);
    let bulk_err = (0..bins)
        .filter(|&b| bulk(b))
        .map(|b| stderr[b] / um)
        .fold(0.0, f64::max);
    // Slip: least-squares fit of the deviation near each wall (first three bins) by a line,
    // evaluated at the wall plane. The deviation is relative to a no-slip analytic profile, so
    // its value at the plane is the slip velocity.
    let fit_at = |bins: &[usize], z0: f64| {
        let bins: Vec<usize> = bins
            .iter()
            .copied()
            .filter(|&b| dev[b].is_finite())
            .collect();
        let n = bins.len() as f64;
        if bins.len() < 2 {
            return bins.first().map_or(f64::NAN, |&b| dev[b] / um);
        }
        let mz = bins.iter().map(|&b| z[b]).sum::<f64>() / n;
        let md = bins.iter().map(|&b| dev[b]).sum::<f64>() / n;
        let sxy: f64 = bins.iter().map(|&b| (z[b] - mz) * (dev[b] - md)).sum();
        let sxx: f64 = bins.iter().map(|&b| (z[b] - mz).powi(2)).sum();
        (md + sxy / sxx * (z0 - mz)) / um
    };
    let slip = (
        fit_at(&[0, 1, 2], WALL),
        fit_at(&[bins - 3, bins - 2, bins - 1], WALL + l),
    );
    let tol = 0.02 + if fluctuating { 2.0 * bulk_err } else { 0.0 };
    let pass = bulk_dev <= tol
        && slip.0.abs() < 0.02 + 2.0 * bulk_err
        && slip.1.abs() < 0.02 + 2.0 * bulk_err
        && crossings == 0;
    Ok(ShearRow {
        case: if fluctuating {
            "fluctuating (k_BT = 1)".into()
        } else {
            "large-mass limit (k_BT = 0)".into()
        },
        z,
        u,
        analytic: an,
        stderr,
        bulk_dev,
        worst_dev,
        slip,
        temperature: tsum / tn.max(1.0),
        u_max: um,
        wall_crossings: crossings,
        pass,
    })
}

/// `mesomix validate couette` / `poiseuille`: writes `<flow>.{md,json,svg,png}`.
pub fn shear_flow(
    flow: Shear,
    quick: bool,
    length: f64,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<ShearReport, ValidateError> {
    let cases = [(false, 21u64), (true, 31u64)];
    let rows = run_jobs(&cases, workers, &|&(fluct, seed)| {
        let r = shear_case(flow, fluct, quick, length, seed)?;
        log(&format!("{flow:?}: {} done", r.case));
        Ok(r)
    })?;
    let pass = rows.iter().all(|r| r.pass);
    let mut table = format!(
        "{flow:?} flow, channel L = {length} between walls (β_max default), 25×25 cross-section, m = 100, p_b = 0, Δt = 0.05\n\n\
         | case | bulk max \\|u − analytic\\|/u_max | all bins | slip lower | slip upper | T (y,z) | crossings | pass |\n|---|---|---|---|---|---|---|---|\n"
    );
    for r in &rows {
        let _ = writeln!(
            table,
            "| {} | {:.2} % | {:.2} % | {:+.2} % | {:+.2} % | {:.3} | {} | {} |",
            r.case,
            100.0 * r.bulk_dev,
            100.0 * r.worst_dev,
            100.0 * r.slip.0,
            100.0 * r.slip.1,
            r.temperature,
            r.wall_crossings,
            if r.pass { "yes" } else { "NO" }
        );
    }
    let report = ShearReport {
        flow,
        length,
        rows,
        pass,
        table_markdown: table,
    };
    let stem = match flow {
        Shear::Couette => "couette",
        Shear::Poiseuille => "poiseuille",
    };
    write_report(
        out,
        stem,
        &report.table_markdown,
        &report,
        stem,
        (900, 560),
        &ShearFigure { report: &report },
    )?;
    Ok(report)
}

struct ShearFigure<'a> {
    report: &'a ShearReport,
}

impl Figure for ShearFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{:?} flow: u_x(z)/u_max", self.report.flow),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(WALL..WALL + self.report.length, -0.05..1.1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("z")
            .y_desc("u_x / u_max")
            .draw()
            .map_err(|x| e(&x))?;
        let flow = self.report.flow;
        chart
            .draw_series(LineSeries::new(
                (0..=200).map(|i| {
                    let l = self.report.length;
                    let z = WALL + l * i as f64 / 200.0;
                    (z, analytic(flow, z, 1.0, l) / u_max(flow, 1.0, l))
                }),
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label("analytic (no slip)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        for (k, r) in self.report.rows.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let norm = r.u_max;
            chart
                .draw_series(
                    r.z.iter()
                        .zip(&r.u)
                        .zip(&r.stderr)
                        .filter(|((_, u), _)| u.is_finite())
                        .map(|((&z, &u), &s)| {
                            ErrorBar::new_vertical(
                                z,
                                (u - s) / norm,
                                u / norm,
                                (u + s) / norm,
                                c,
                                5,
                            )
                        }),
                )
                .map_err(|x| e(&x))?;
            chart
                .draw_series(
                    r.z.iter()
                        .zip(&r.u)
                        .filter(|(_, u)| u.is_finite())
                        .map(|(&z, &u)| Circle::new((z, u / norm), 3, c.filled())),
                )
                .map_err(|x| e(&x))?
                .label(r.case.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
        }
        draw_legend(&mut chart)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_series_matches_the_tabulated_values_of_model_9() {
        // MODEL §9: z = 20, 60, 100, 140, 160, 170, 180 at t = 1000 and 5000.
        let z = [20.0, 60.0, 100.0, 140.0, 160.0, 170.0, 180.0];
        let t1000 = [0.400, 0.403, 0.422, 0.485, 0.538, 0.568, 0.600];
        let t5000 = [0.400, 0.442, 0.489, 0.542, 0.571, 0.585, 0.600];
        for (k, &zk) in z.iter().enumerate() {
            let xi = (zk - 20.0) / 160.0;
            assert!((exact_profile(xi, 1000.0, 1000.0, 160.0) - t1000[k]).abs() < 6e-4);
            assert!((exact_profile(xi, 5000.0, 5000.0, 160.0) - t5000[k]).abs() < 6e-4);
        }
        // A window average lies between the end values and tends to the point value.
        let a = exact_profile(0.5, 900.0, 1100.0, 160.0);
        let p = exact_profile(0.5, 1000.0, 1000.0, 160.0);
        assert!((a - p).abs() < 1e-3);
    }
}
