//! Wall validations (paper Sec. VI at one resolution; issue #4).
//!
//! `diffusion-walls`: fluid between two walls (z < 20, z > 180; box W × W × 200, periodic x, y),
//! all fine particles (m = 100, h = 6, a = 5), `paper`/`stirling`, φ = 0.4 everywhere; after
//! equilibration the upper wall is switched to φ = 0.6 and φ(z) is compared with the exact series
//! at t = 500 … 10000 and at steady state. The harness (binning, replicas, sampling error,
//! equilibrium check, figure) is [`super::diffusion`].
//!
//! `couette` and `poiseuille`: channel 20 < z < 20 + L between walls, L = 40, W = 25, moving
//! upper wall (U along x) or body force g along x. Two cases each: the large-mass limit
//! (k_BT = 0: no noise, on the simple-cubic start lattice, whose SDPD viscosity is 4–6 % above
//! the continuum one (see `flow`), so Poiseuille there is expected 4–6 % slow; Couette does not
//! depend on η), and with fluctuations (k_BT = 1, m = 100, melted, time averaged), where η is
//! the continuum one. Background pressure p_b = 0: at the paper's
//! p_b = c²ρ_0 the particles are elastic under shear (docs/validation.md, viscosity).

use crate::diffusion::{COLORS, DiffusionFigure, Setup, WALL};
pub use crate::diffusion::{DiffusionReport, EquilibriumBins, ProfileRow, exact_profile};
use crate::verdict::{Check, ErrorSource, Verdict, judge, summary};
use crate::{ValidateError, advance, case_config, run_jobs, start, write_report};
use mesomix_engine::particles::Kind;
use mesomix_engine::stats::correlated_stderr;
use mesomix_run::plot::{Figure, PlotError, draw_legend};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// Lattice spacing of m = 100 particles at ρ = 0.8.
const A: f64 = 5.0;

/// The particles of a one-resolution channel: fluid and walls of one mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Resolution {
    /// Particle mass.
    pub mass: f64,
    /// Lattice spacing (m/ρ₀)^(1/3).
    pub spacing: f64,
    /// Smoothing length, 1.2 spacings.
    pub h: f64,
    /// Layers of each wall (thicker than the support 2h).
    pub wall_layers: usize,
}

impl Resolution {
    /// The paper's fine particles: m = 100, a = 5, h = 6, walls of 4 layers (20 thick).
    pub const FINE: Self = Self {
        mass: 100.0,
        spacing: A,
        h: 6.0,
        wall_layers: 4,
    };
    /// The coarse particles of Sec. VI: m = 200, a = 6.25, h = 7.5, walls of 3 layers (18.75
    /// thick, against the support 15).
    pub const COARSE: Self = Self {
        mass: 200.0,
        spacing: 6.25,
        h: 7.5,
        wall_layers: 3,
    };

    /// The wall thickness, and so the lower wall plane.
    pub fn wall(&self) -> f64 {
        self.wall_layers as f64 * self.spacing
    }
}
/// Reference density ρ_0.
const RHO: f64 = 0.8;

/// The `paper`/`stirling` solute model of `diffusion-walls`.
pub(super) const PAPER_SOLUTE: &str =
    "[concentration]\nscheme = \"paper\"\nentropy = \"stirling\"\n";
/// No solute (the shear flows).
const NO_SOLUTE: &str = "[concentration]\nscheme = \"off\"\n";

/// The head of a wall case's config text: the box (W × W × `zmax`, periodic in x and y) and the
/// fluid of the paper's Sec. VI (η = 1.9, ζ = 0.9, D = 1, linear EOS c = 5, ρ_0 = 0.8).
pub(super) fn wall_case_head(
    width: f64,
    zmax: f64,
    temperature: f64,
    body_force: f64,
    background_pressure: f64,
) -> String {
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
"#
    )
}

/// Config text of a channel along z: walls [0, w) and [w + l, 2w + l) of thickness w =
/// `res.wall()`, fluid between, all particles of resolution `res`; `solute` is the
/// `[concentration]` table (and anything else that goes before the lattices), `run` is appended
/// (a `[run]` table and anything else).
#[allow(clippy::too_many_arguments)]
pub(super) fn channel_text(
    res: Resolution,
    width: f64,
    l: f64,
    temperature: f64,
    phi: (f64, f64),
    u_wall: f64,
    body_force: f64,
    background_pressure: f64,
    solute: &str,
    run: &str,
) -> String {
    let Resolution {
        mass,
        spacing,
        h,
        wall_layers: layers,
    } = res;
    let wall = res.wall();
    let n = (width / spacing).round() as usize;
    let nz = (l / spacing).round() as usize;
    let top = wall + l;
    let head = wall_case_head(
        width,
        top + wall,
        temperature,
        body_force,
        background_pressure,
    );
    let velocity = if temperature > 0.0 { "thermal" } else { "zero" };
    format!(
        r#"{head}{solute}
[[lattice]]
kind = "wall"
lo = [0.0, 0.0, 0.0]
hi = [{width}, {width}, {wall}]
cells = [{n}, {n}, {layers}]
mass = {mass}
phi = {phi_lo}
smoothing_length = {h}
[[lattice]]
lo = [0.0, 0.0, {wall}]
hi = [{width}, {width}, {top}]
cells = [{n}, {n}, {nz}]
mass = {mass}
phi = {phi_lo}
smoothing_length = {h}
velocity = "{velocity}"
[[lattice]]
kind = "wall"
lo = [0.0, 0.0, {top}]
hi = [{width}, {width}, {zmax}]
cells = [{n}, {n}, {layers}]
mass = {mass}
phi = {phi_hi}
smoothing_length = {h}
wall_velocity = [{u_wall}, 0.0, 0.0]
{run}"#,
        zmax = top + wall,
        phi_lo = phi.0,
        phi_hi = phi.1,
    )
}

/// A `[run]` table of `steps` steps with no equilibration (the validations advance their runs
/// phase by phase and sample the states through observers).
pub(super) fn run_text(motion: &str, dt: f64, steps: u64, seed: u64) -> String {
    format!(
        "[run]\nmotion = \"{motion}\"\ndt = {dt}\nequilibration_steps = 0\nsteps = {steps}\nsample_every = 1\nseed = {seed}\n"
    )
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
    /// Independent sample: replica k runs seed k + 10⁶ × `seed` (0: the runs of
    /// docs/validation.md).
    pub seed: u64,
    /// The coarse particles of Sec. VI (m = 200, walls at 18.75 and 181.25: L = 162.5) instead
    /// of the fine ones (m = 100, walls at 20 and 180: L = 160): the one-resolution coarse
    /// channel, to tell the multiscale steady slope's deficit (issue #21) from the coarse walls.
    pub coarse: bool,
}

/// Fluid span of `diffusion-walls` with fine particles (MODEL §9).
const L_DIFF: f64 = 160.0;

/// Fluid span with coarse particles: 26 layers of 6.25 between walls 18.75 thick (the same
/// 200-long box).
const L_DIFF_COARSE: f64 = 162.5;

/// Build the `diffusion-walls` set-up of `o` and hand it to `f` (the run and `--replot` share
/// it).
fn with_diffusion_setup<T>(o: &DiffusionOptions, f: impl FnOnce(&Setup) -> T) -> T {
    // Fixed lattice: explicit SPH diffusion is accurate at Δt = 0.5 (MODEL §6's numbers are at
    // Δt = 1); moving: Δt = 0.05 (c Δt/h = 0.04).
    let dt = if o.moving { 0.05 } else { 0.5 };
    let temperature = if o.moving { 1.0 } else { 0.0 };
    let background_pressure = if o.moving { 0.0 } else { 20.0 };
    let (res, l) = if o.coarse {
        (Resolution::COARSE, L_DIFF_COARSE)
    } else {
        (Resolution::FINE, L_DIFF)
    };
    let text = |walls: (f64, f64), run: &str| {
        channel_text(
            res,
            o.width,
            l,
            temperature,
            walls,
            0.0,
            0.0,
            background_pressure,
            PAPER_SOLUTE,
            run,
        )
    };
    let setup = Setup {
        name: "diffusion-walls".into(),
        title: format!(
            "{} particles, box {w}×{w}×200, m = {}, walls at {} and {}, {} replicas, Δt = {dt}",
            if o.moving {
                "Moving (SDPD)"
            } else {
                "Fixed-lattice"
            },
            res.mass,
            res.wall(),
            res.wall() + l,
            o.replicas.max(2),
            w = o.width
        ),
        text: &text,
        upper_wall: 2,
        lower: res.wall(),
        l,
        // Bins of one fine lattice spacing (32 of 5), or of one coarse one (26 of 6.25).
        edges: {
            let nb = (l / res.spacing).round() as u32;
            (0..=nb)
                .map(|k| res.wall() + res.spacing * f64::from(k))
                .collect()
        },
        moving: o.moving,
        dt,
        // The equilibrium run at Δt ≤ 0.05, so that the Euler–Maruyama bias of the variance
        // (≈ λΔt/2 with a particle relaxation rate λ ≈ 0.25) is well below the 1 % asked.
        dt_eq: dt.min(0.05),
        // The same equilibrium run at both lengths: its second half (200 time units) is what
        // the per-bin checks need to be judged, and 200 is ~10 % of a quick replica.
        t_eq: 400.0,
        t_pre: 100.0,
        targets: if o.quick {
            vec![500.0, 1000.0, 2000.0]
        } else {
            vec![500.0, 1000.0, 2000.0, 5000.0, 10000.0]
        },
        t_relax: 200.0,
        t_steady: if o.quick { 400.0 } else { 1000.0 },
        support: 2.0 * res.h,
        band: None,
    };
    f(&setup)
}

/// `mesomix validate diffusion-walls`: writes `diffusion_walls.{md,json}` and
/// `diffusion_walls.{svg,png}`.
pub fn diffusion_walls(
    o: &DiffusionOptions,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<DiffusionReport, ValidateError> {
    let report = with_diffusion_setup(o, |setup| {
        setup.run(o.width, o.replicas, o.seed, workers, log)
    })?;
    write_diffusion(o, report, out)
}

/// `mesomix validate diffusion-walls --replot`: judge the run in `out` again from its
/// `diffusion_walls.json` and rewrite the table and the figure; nothing is run. `o` must be the
/// options of that run.
pub fn diffusion_walls_replot(
    o: &DiffusionOptions,
    out: &Path,
) -> Result<DiffusionReport, ValidateError> {
    let (json, bad) = crate::read_report(out, "diffusion_walls.json")?;
    let report =
        with_diffusion_setup(o, |setup| setup.rejudge(o.width, &json["raw"])).map_err(bad)?;
    write_diffusion(o, report, out)
}

/// Write the report's table, JSON and figure.
fn write_diffusion(
    o: &DiffusionOptions,
    report: DiffusionReport,
    out: &Path,
) -> Result<DiffusionReport, ValidateError> {
    let caption = format!(
        "φ(z) between walls (0.4 | 0.6), {}, m = 100",
        if o.moving { "SDPD" } else { "fixed lattice" }
    );
    write_report(
        out,
        "diffusion_walls",
        &report.table_markdown,
        &report,
        "diffusion_walls",
        (900, 900),
        &DiffusionFigure {
            report: &report,
            caption,
        },
    )?;
    Ok(report)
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
    /// The checks, in two groups: each bulk bin's |u − analytic|/u_max and the two slips, each
    /// ≤ 2 % + q σ (σ: the bin's τ_int error; for the slips the largest bulk bin error; 0 in
    /// the large-mass limit), and each must catch a 5 % deviation.
    pub checks: [Vec<Check>; 2],
    /// No check failed (wall crossings are reported, not judged).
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
    let dt: f64 = 0.05;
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
    // The large-mass limit starts on the lattice (a melted arrangement frozen at k_BT = 0
    // reorders under shear: measured 2.8 % (Couette) and 8.6 % (Poiseuille) off).
    let n_melt = if fluctuating {
        (100.0 / dt).round() as u64
    } else {
        0
    };
    // Melt the start lattice at k_BT = 1 (both cases), with the flow drive off.
    let melt = case_config(
        &label,
        &channel_text(
            Resolution::FINE,
            width,
            l,
            1.0,
            (0.5, 0.5),
            0.0,
            0.0,
            0.0,
            NO_SOLUTE,
            &run_text("moving", dt, n_melt.max(1), seed),
        ),
    )?;
    let mut run = start(&label, &melt, |_| {})?;
    advance(&mut run, &label, n_melt, &mut |_, _| {})?;
    let melted: Vec<[f64; 3]> = {
        let ps = run.sim().particles();
        let mut by_tag = vec![[0.0; 3]; ps.len()];
        for i in 0..ps.len() {
            by_tag[ps.tag[i] as usize] = ps.pos[i];
        }
        by_tag
    };
    let mut crossings = run.sim().counters().wall_crossings;
    let temperature = if fluctuating { 1.0 } else { 0.0 };
    // Develop: slowest viscous mode τ = L²/(ν π²) = 68 (Couette) or L²/(4... ) ≤ 68: 8τ.
    let n_dev = (550.0 * (l / L_SHEAR).powi(2) / dt).round() as u64;
    let t_avg = if fluctuating {
        if quick { 400.0 } else { 1500.0 }
    } else {
        50.0
    };
    let n_avg = (t_avg / dt).round() as u64;
    let cfg = case_config(
        &label,
        &channel_text(
            Resolution::FINE,
            width,
            l,
            temperature,
            (0.5, 0.5),
            u_wall,
            g,
            0.0,
            NO_SOLUTE,
            &run_text("moving", dt, n_dev + n_avg, seed + 1),
        ),
    )?;
    let mut run = start(&label, &cfg, |ps| {
        for i in 0..ps.len() {
            ps.pos[i] = melted[ps.tag[i] as usize];
            if fluctuating && ps.kind[i] == Kind::Fluid {
                // keep the thermal start velocities of the lattice set-up
            } else if ps.kind[i] == Kind::Fluid {
                ps.vel[i] = [0.0; 3];
            }
        }
    })?;
    let every = ((1.0 / dt).round() as u64).max(1);
    let mut series: Vec<Vec<f64>> = vec![Vec::new(); bins];
    let mut sums = vec![(0.0f64, 0.0f64, 0.0f64); bins];
    let (mut tsum, mut tn) = (0.0f64, 0.0f64);
    // The state after step k + 1 (k = 0, 1, …) for k ≥ n_dev a multiple of `every`.
    advance(&mut run, &label, n_dev + n_avg, &mut |sim, done| {
        let Some(k) = done.checked_sub(1) else {
            return;
        };
        if k < n_dev || k % every != 0 {
            return;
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
    })?;
    crossings += run.sim().counters().wall_crossings;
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
    let label = if fluctuating {
        "fluctuating"
    } else {
        "k_BT = 0"
    };
    // The frozen lattice's Poiseuille profile is reported, not judged: its viscous operator is
    // not the continuum's (the lattice sum gives η_lat/η = 0.916 at the channel's fundamental
    // π/L for L = 40, 0.927 for L = 80), so the flow is 5–7 % fast, and no closed theory of the
    // lattice operator with the walls is at hand (the lattice η alone predicts 9 %). Couette
    // flow does not depend on η and is judged.
    let judged = fluctuating || flow == Shear::Couette;
    let bins_checks: Vec<Check> = (0..bins)
        .filter(|&b| judged && bulk(b))
        .map(|b| {
            Check::new(
                format!("{label}: bulk bin"),
                dev[b] / um,
                stderr[b] / um,
                0.02,
                0.05,
                ErrorSource::Series,
            )
        })
        .collect();
    let slip_checks: Vec<Check> = [("lower", slip.0), ("upper", slip.1)]
        .into_iter()
        .filter(|_| judged)
        .map(|(side, v)| {
            Check::new(
                format!("{label}: slip {side}"),
                v,
                bulk_err,
                0.02,
                0.05,
                ErrorSource::Series,
            )
        })
        .collect();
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
        checks: [bins_checks, slip_checks],
        pass: false,
    })
}

/// `mesomix validate couette` / `poiseuille`: writes `<flow>.{md,json,svg,png}`.
pub fn shear_flow(
    flow: Shear,
    quick: bool,
    length: f64,
    seed: u64,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<ShearReport, ValidateError> {
    let cases = [(false, 21u64), (true, 31u64)].map(|(f, s)| (f, s + 1_000_000 * seed));
    let mut rows = run_jobs(&cases, workers, &|&(fluct, seed)| {
        let r = shear_case(flow, fluct, quick, length, seed)?;
        log(&format!("{flow:?}: {} done", r.case));
        Ok(r)
    })?;
    // Wall crossings are reported, not judged (see `diffusion`): each is reflected, and a
    // thermal particle reaches a plane with probability ~e⁻¹⁰.
    let verdict = {
        let mut groups: Vec<&mut [Check]> = rows
            .iter_mut()
            .flat_map(|r| r.checks.iter_mut().map(|g| g.as_mut_slice()))
            .collect();
        judge(&mut groups)
    };
    for r in &mut rows {
        r.pass = r
            .checks
            .iter()
            .flatten()
            .all(|c| c.verdict != Verdict::Fail);
    }
    let pass = verdict != Verdict::Fail;
    let mut table = format!(
        "{flow:?} flow, channel L = {length} between walls (β_max default), 25×25 cross-section, m = 100, p_b = 0, Δt = 0.05\n\n\
         | case | bulk max \\|u − analytic\\|/u_max | all bins | slip lower | slip upper | T (y,z) | crossings | verdict |\n|---|---|---|---|---|---|---|---|\n"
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
            if r.checks.iter().all(|g| g.is_empty()) {
                "reported, not judged (the lattice's η)"
            } else {
                r.checks
                    .iter()
                    .flatten()
                    .fold(Verdict::Pass, |v, c| v.and(c.verdict))
                    .word()
            }
        );
    }
    let groups: Vec<&[Check]> = rows
        .iter()
        .flat_map(|r| r.checks.iter().map(|g| g.as_slice()))
        .collect();
    let _ = writeln!(
        table,
        "\nEach bulk bin and each slip within 2 % of u_max + q σ (q = {:.2} for the fluctuating bins).\n\n{}",
        rows.last()
            .and_then(|r| r.checks[0].first())
            .map_or(f64::NAN, |c| c.quantile),
        summary(verdict, &groups)
    );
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

    /// The coarse channel fills the same 200-long box with 26 fluid layers of m = 200 between
    /// walls of three layers, their planes (derived by the configuration) at 18.75 and 181.25,
    /// where the harness puts them; the fine channel keeps its 20 and 180.
    #[test]
    fn both_resolutions_put_the_wall_planes_where_the_harness_measures_from() {
        for (res, l, fluid) in [
            (Resolution::FINE, L_DIFF, 10 * 10 * 32),
            (Resolution::COARSE, L_DIFF_COARSE, 8 * 8 * 26),
        ] {
            let text = channel_text(
                res,
                50.0,
                l,
                1.0,
                (0.4, 0.6),
                0.0,
                0.0,
                0.0,
                PAPER_SOLUTE,
                &run_text("moving", 0.05, 10, 1),
            );
            let cfg = case_config("t", &text).unwrap();
            let lat = &cfg.sim.lattices;
            assert_eq!(cfg.sim.sim_box.lengths[2], 200.0);
            assert_eq!(lat[1].cells.iter().product::<usize>(), fluid);
            assert!(lat.iter().all(|x| x.mass == res.mass));
            let planes: Vec<f64> = lat
                .iter()
                .filter_map(|x| x.wall.as_ref().map(|w| w.plane))
                .collect();
            assert_eq!(planes, vec![res.wall(), res.wall() + l]);
            assert!(res.wall() > 2.0 * res.h, "walls thicker than the support");
        }
    }
}
