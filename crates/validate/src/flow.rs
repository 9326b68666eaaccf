//! Flow validations (paper Sec. III; issue #3).
//!
//! `taylor-green`: decay of a Taylor–Green vortex v = U(sin kx cos ky, −cos kx sin ky, 0) in a
//! periodic box in the non-fluctuating limit (k_BT = 0, i.e. infinite particle mass). The
//! incompressible Navier–Stokes solution decays as exp(−2νk²t), ν = η/ρ; the amplitude is the
//! projection of the particle velocities on the initial mode, and its decay rate comes from a
//! least-squares fit of ln A(t). Mach number U/c = 0.002.
//!
//! The SDPD viscous operator reproduces η∇²v only for continuum sums; on the simple-cubic start
//! lattice its decay rate for a given mode is the lattice sum
//! λ = (1/ρ) Σ_j V F(r_j) (1 − cos q·r_j) [a + b (e_j·u)²] over the plane waves (q, u) of the
//! vortex, which differs from νq² by the lattice anisotropy at fixed h/a (h = 1.2a: +4 % at
//! 20³, +6 % as a → 0) and by kernel smoothing (∝ (qh)²). The validation reports both
//! comparisons: against the continuum (the acceptance: ≤ 2 %) and, as a diagnostic of the
//! implementation, against that single-wave lattice prediction (h = 1.2a, 12³: measured +0.17 %
//! from it; h = 1.5a, 20³: −1.25 %, not yet explained; probably couplings between the vortex's
//! plane waves through the lattice that the single-wave sum leaves out). The default case uses h = 1.5a at 20³
//! particles per wavelength.

use crate::verdict::{Check, ErrorSource, Verdict, judge, summary};
use crate::{ValidateError, advance, case_config, run_jobs, start, write_report};
use mesomix_engine::sim::Simulation;
use mesomix_run::output::{create_dir, write_text};
use mesomix_run::plot::{Figure, PlotError, draw_legend, draw_to};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// Result of the Taylor–Green validation.
#[derive(Debug, Clone)]
pub struct TaylorGreenReport {
    /// (time, amplitude/U) samples.
    pub samples: Vec<(f64, f64)>,
    /// Fitted decay rate.
    pub rate: f64,
    /// Theory 2ηk²/ρ with the measured mean density.
    pub theory: f64,
    /// rate/theory − 1.
    pub error: f64,
    /// Decay rate of the discrete SDPD operator on the start lattice (see the module docs).
    pub lattice_theory: f64,
    /// rate/lattice_theory − 1.
    pub lattice_error: f64,
    /// |error| ≤ 2 % (the acceptance of issue #3).
    pub pass: bool,
    /// Markdown summary.
    pub table_markdown: String,
}

const L: f64 = 50.0;
const U: f64 = 0.01;
const ETA: f64 = 1.967;

/// Decay rate of the transverse wave (q, u) under the discrete SDPD viscous operator on a
/// simple-cubic lattice of spacing `a` and smoothing length `h` (cubic spline), density ρ.
pub fn lattice_decay_rate(
    a: f64,
    h: f64,
    rho: f64,
    q: [f64; 3],
    u: [f64; 3],
    eta: f64,
    zeta: f64,
) -> f64 {
    let kernel = mesomix_engine::kernel::KernelKind::CubicSpline;
    let (ca, cb) = (5.0 * eta / 3.0 - zeta, 5.0 * (zeta + eta / 3.0));
    let reach = (kernel.support(h) / a).ceil() as i64 + 1;
    let mut lam = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            for l in -reach..=reach {
                let r = [i as f64 * a, j as f64 * a, l as f64 * a];
                let rr = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
                let f = kernel.f(rr, h);
                if rr == 0.0 || f == 0.0 {
                    continue;
                }
                let eu = (r[0] * u[0] + r[1] * u[1] + r[2] * u[2]) / rr;
                let qr = q[0] * r[0] + q[1] * r[1] + q[2] * r[2];
                lam += a * a * a * f * (1.0 - qr.cos()) * (ca + cb * eu * eu);
            }
        }
    }
    lam / rho
}

fn config_text(cells: usize, h_over_a: f64, dt: f64, steps: u64) -> String {
    let a = L / cells as f64;
    let mass = 0.8 * a * a * a;
    format!(
        r#"version = 1
[box]
lengths = [{L}, {L}, {L}]
[fluid]
temperature = 0.0
shear_viscosity = {ETA}
bulk_viscosity = 0.966
[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8
background_pressure = 0.0
[concentration]
scheme = "off"
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [{L}, {L}, {L}]
cells = [{cells}, {cells}, {cells}]
mass = {mass}
phi = 0.5
smoothing_length = {h}
[run]
motion = "moving"
dt = {dt}
steps = {steps}
sample_every = 10
seed = 1
"#,
        h = h_over_a * a
    )
}

/// Projection of the velocities on the Taylor–Green mode at the current positions, divided by U.
fn amplitude(sim: &Simulation, k: f64) -> f64 {
    let ps = sim.particles();
    let (mut num, mut den) = (0.0, 0.0);
    for i in ps.fluid_indices() {
        let (x, y) = (ps.pos[i][0], ps.pos[i][1]);
        let u = [
            (k * x).sin() * (k * y).cos(),
            -(k * x).cos() * (k * y).sin(),
        ];
        num += ps.mass[i] * (ps.vel[i][0] * u[0] + ps.vel[i][1] * u[1]);
        den += ps.mass[i] * (u[0] * u[0] + u[1] * u[1]);
    }
    num / den / U
}

/// Run the Taylor–Green decay and write `taylor_green.{md,csv,svg,png}` into `out`.
pub fn taylor_green(quick: bool, out: &Path) -> Result<TaylorGreenReport, ValidateError> {
    let (cells, h_over_a) = if quick { (12, 1.2) } else { (20, 1.5) };
    let dt = 0.01;
    let t_end = 12.0;
    let steps = (t_end / dt) as u64;
    let cfg = case_config("taylor-green", &config_text(cells, h_over_a, dt, steps))?;
    let k = 2.0 * std::f64::consts::PI / L;
    let mut run = start("taylor-green", &cfg, |ps| {
        for i in 0..ps.len() {
            let (x, y) = (ps.pos[i][0], ps.pos[i][1]);
            ps.vel[i] = [
                U * (k * x).sin() * (k * y).cos(),
                -U * (k * x).cos() * (k * y).sin(),
                0.0,
            ];
        }
    })?;
    let mut samples = vec![(0.0, amplitude(run.sim(), k))];
    let mut rho_sum = 0.0;
    let mut rho_n = 0.0;
    advance(&mut run, "taylor-green", steps, &mut |sim, s| {
        if s > 0 && s % 10 == 0 {
            samples.push((sim.time(), amplitude(sim, k)));
            let ps = sim.particles();
            rho_sum += ps.rho.iter().sum::<f64>() / ps.len() as f64;
            rho_n += 1.0;
        }
    })?;
    // Fit ln A = c − r t over t ≥ 1 (after the pressure field has adjusted to the initial
    // velocities, a sound-crossing time of the vortex).
    let pts: Vec<(f64, f64)> = samples
        .iter()
        .filter(|(t, a)| *t >= 1.0 && *a > 0.0)
        .map(|&(t, a)| (t, a.ln()))
        .collect();
    let n = pts.len() as f64;
    let (st, sy) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), &(t, y)| (a + t, b + y));
    let (mt, my) = (st / n, sy / n);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), &(t, y)| {
        (a + (t - mt) * (y - my), b + (t - mt) * (t - mt))
    });
    let rate = -sxy / sxx;
    let rho = rho_sum / rho_n;
    let theory = 2.0 * ETA * k * k / rho;
    let error = rate / theory - 1.0;
    let a = L / cells as f64;
    let h = cfg.sim.lattices[0].smoothing_length;
    // The vortex is the sum of the transverse waves q = (±k, ±k, 0); by symmetry they all decay
    // alike on the lattice, so one suffices.
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let lattice_theory = lattice_decay_rate(a, h, rho, [k, k, 0.0], [s2, -s2, 0.0], ETA, 0.966);
    let lattice_error = rate / lattice_theory - 1.0;
    let pass = error.abs() <= 0.02;
    let mut table = String::from(
        "| particles | h/a | kh | Δt | measured rate | continuum 2ηk²/ρ | error | lattice single-wave operator | error | pass (continuum ≤ 2 %) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let _ = writeln!(
        table,
        "| {} | {h_over_a} | {:.2} | {dt} | {rate:.5} | {theory:.5} | {:+.2} % | {lattice_theory:.5} | {:+.2} % | {} |",
        run.sim().particles().len(),
        k * h,
        100.0 * error,
        100.0 * lattice_error,
        if pass { "yes" } else { "**no**" }
    );
    let report = TaylorGreenReport {
        samples,
        rate,
        theory,
        error,
        lattice_theory,
        lattice_error,
        pass,
        table_markdown: table,
    };
    create_dir(out)?;
    write_text(out, "taylor_green.md", &report.table_markdown)?;
    let mut csv = String::from("time,amplitude,theory\n");
    for &(t, a) in &report.samples {
        let _ = writeln!(csv, "{t:.4},{a:.8},{:.8}", (-theory * t).exp());
    }
    write_text(out, "taylor_green.csv", &csv)?;
    for ext in ["svg", "png"] {
        draw_to(
            &out.join(format!("taylor_green.{ext}")),
            (800, 500),
            &DecayFigure { report: &report },
        )
        .map_err(ValidateError::Plot)?;
    }
    Ok(report)
}

struct DecayFigure<'a> {
    report: &'a TaylorGreenReport,
}

impl Figure for DecayFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let t_end = self.report.samples.last().map_or(1.0, |s| s.0);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Taylor–Green decay: rate {:.5} vs 2ηk²/ρ = {:.5} ({:+.2} %)",
                    self.report.rate,
                    self.report.theory,
                    100.0 * self.report.error
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (0.2f64..1.1).log_scale())
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time")
            .y_desc("amplitude / U")
            .draw()
            .map_err(|x| e(&x))?;
        let theory = self.report.theory;
        chart
            .draw_series(LineSeries::new(
                (0..=100).map(|i| {
                    let t = t_end * i as f64 / 100.0;
                    (t, (-theory * t).exp())
                }),
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label("exp(−2ηk²t/ρ)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        chart
            .draw_series(
                self.report
                    .samples
                    .iter()
                    .step_by(5)
                    .map(|&(t, a)| Circle::new((t, a), 3, RGBColor(214, 39, 40).filled())),
            )
            .map_err(|x| e(&x))?
            .label("SDPD, k_BT = 0")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(214, 39, 40).filled()));
        draw_legend(&mut chart)?;
        Ok(())
    }
}

/// Velocity-component histogram: (v, measured density, Maxwell density).
type MaxwellCurve = Vec<(f64, f64, f64)>;

/// One repeat of the wave regression: amplitude curves (t, A/U) per wave, and the mean density.
type WaveRun = (Vec<Vec<(f64, f64)>>, f64);

/// One time step of the equilibrium validation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EquilibriumRow {
    /// Time step.
    pub dt: f64,
    /// Production time averaged over.
    pub time: f64,
    /// Kinetic temperature per component.
    pub temperature_xyz: [f64; 3],
    /// Standard errors (integrated autocorrelation time).
    pub temperature_stderr: [f64; 3],
    /// Mean over samples of std(ρ)/mean(ρ).
    pub density_rel_std: f64,
    /// Mean density.
    pub density_mean: f64,
    /// Largest |T_k − T|/T over components.
    pub worst: f64,
}

/// Result of `validate flow-equilibrium`.
#[derive(Debug, Clone)]
pub struct EquilibriumReport {
    /// Rows, one per Δt (largest first).
    pub rows: Vec<EquilibriumRow>,
    /// Velocity-component histogram of the smallest Δt: (v, measured density, Maxwell density).
    pub maxwell: Vec<(f64, f64, f64)>,
    /// Markdown table.
    pub table_markdown: String,
    /// The smallest Δt's T per component within 0.5 % + q σ ([`crate::verdict`]).
    pub verdict: Verdict,
    /// Not failed.
    pub pass: bool,
}

fn case2_text(dt: f64, steps: u64, equilibration: u64, seed: u64) -> String {
    format!(
        r#"version = 1
[box]
lengths = [50.0, 50.0, 50.0]
[fluid]
temperature = 1.0
shear_viscosity = 1.967
bulk_viscosity = 0.966
[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8
[concentration]
scheme = "off"
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [50.0, 50.0, 50.0]
cells = [10, 10, 10]
mass = 100.0
phi = 0.5
smoothing_length = 6.0
velocity = "thermal"
[run]
motion = "moving"
dt = {dt}
equilibration_steps = {equilibration}
steps = {steps}
sample_every = 1
seed = {seed}
"#
    )
}

/// Case 2 from a body-centred cubic start: the same fluid, mass, number density (0.008) and
/// smoothing length, 2 × 8³ = 1024 particles in a periodic box of 8 · 5 · 2^(1/3) = 50.397.
/// The paper's simple-cubic start is not where these particles rest under p_b = 20: it
/// rearranges, releases heat and ages like a glass for hundreds of time units, so T_kin after
/// 300 units of equilibration still drifted by run-dependent amounts (five quick runs scattered
/// 2× their own error bars); the bcc lattice has the lowest pressure energy of sc, fcc, bcc and
/// stays put (docs/equilibration.md).
fn case2_bcc_text(dt: f64, steps: u64, equilibration: u64, seed: u64) -> String {
    let side = 8.0 * 5.0 * 2f64.powf(1.0 / 3.0);
    case2_text(dt, steps, equilibration, seed)
        .replace(
            "lengths = [50.0, 50.0, 50.0]",
            &format!("lengths = [{side}, {side}, {side}]"),
        )
        .replace(
            "hi = [50.0, 50.0, 50.0]\ncells = [10, 10, 10]",
            &format!("hi = [{side}, {side}, {side}]\ncells = [8, 8, 8]\narrangement = \"bcc\""),
        )
}

/// Kinetic temperature per component with its sampling error, the velocity distribution against
/// Maxwell, and the density fluctuation of the paper's case 2 at m = 100 (η = 1.967, ζ = 0.966,
/// c = 5, h = 6, number density 0.008, p_b = 20) at Δt = 0.02, 0.01, 0.005, from a bcc start
/// ([`case2_bcc_text`], 1024 particles) after 100 time units of equilibration, then 400 time
/// units averaged (`quick`: 160, ≥ 50 τ_int of T_kin — shorter series give error bars that are
/// too small, docs/equilibration.md). Writes `flow_equilibrium.{md,json}` and
/// `maxwell.{svg,png}`.
pub fn flow_equilibrium(
    quick: bool,
    seed: u64,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<EquilibriumReport, ValidateError> {
    let dts = [0.02, 0.01, 0.005];
    let production = if quick { 160.0 } else { 400.0 };
    // From the bcc start the thermal kinetic energy first shares itself with the lattice's
    // vibrations (T_kin 0.88 over the first 10 time units) and returns to 1 as the longest
    // phonons thermalise: 0.977–0.990 from 10 to 60, 0.994–1.003 after (docs/equilibration.md).
    let equilibration = 100.0;
    let seeds: Vec<(f64, u64)> = dts
        .iter()
        .zip(40..)
        .map(|(&dt, s)| (dt, s + 1_000_000 * seed))
        .collect();
    let outs = run_jobs(&seeds, workers, &|&(dt, seed)| {
        let r = equilibrium_case(dt, production, equilibration, seed)?;
        log(&format!("flow-equilibrium: Δt = {dt} done"));
        Ok(r)
    })?;
    let mut rows = Vec::new();
    let mut maxwell = Vec::new();
    for (row, hist) in outs {
        rows.push(row);
        maxwell = hist;
    }
    // The smallest Δt: each component within 0.5 % + q σ (τ_int errors); a component must
    // catch a 2 % deviation.
    let last = rows.last().expect("three rows");
    let mut checks: Vec<Check> = (0..3)
        .map(|k| {
            Check::new(
                format!("T_{} at Δt = {}", ["x", "y", "z"][k], last.dt),
                last.temperature_xyz[k] - 1.0,
                last.temperature_stderr[k],
                0.005,
                0.02,
                ErrorSource::Series,
            )
        })
        .collect();
    let verdict = judge(&mut [&mut checks]);
    let pass = verdict != Verdict::Fail;
    let mut table = String::from(
        "| Δt | time averaged | T_x | T_y | T_z | δρ/ρ | ⟨ρ⟩ |\n|---|---|---|---|---|---|---|\n",
    );
    for r in &rows {
        let _ = writeln!(
            table,
            "| {} | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.4} | {:.4} |",
            r.dt,
            r.time,
            r.temperature_xyz[0],
            r.temperature_stderr[0],
            r.temperature_xyz[1],
            r.temperature_stderr[1],
            r.temperature_xyz[2],
            r.temperature_stderr[2],
            r.density_rel_std,
            r.density_mean
        );
    }
    let _ = writeln!(
        table,
        "\nΔt = {}: |T_k − 1| ≤ 0.5 % + {:.2} σ per component.\n\n{}",
        last.dt,
        checks[0].quantile,
        summary(verdict, &[&checks])
    );
    let report = EquilibriumReport {
        rows,
        maxwell,
        table_markdown: table,
        verdict,
        pass,
    };
    write_report(
        out,
        "flow_equilibrium",
        &report.table_markdown,
        &report.rows,
        "maxwell",
        (800, 500),
        &MaxwellFigure { report: &report },
    )?;
    Ok(report)
}

fn equilibrium_case(
    dt: f64,
    production: f64,
    equilibration: f64,
    seed: u64,
) -> Result<(EquilibriumRow, MaxwellCurve), ValidateError> {
    let label = format!("flow-equilibrium dt={dt}");
    let steps = (production / dt).round() as u64;
    let eq = (equilibration / dt).round() as u64;
    let cfg = case_config(&label, &case2_bcc_text(dt, steps, eq, seed))?;
    let mut run = start(&label, &cfg, |_| {})?;
    advance(&mut run, &label, eq, &mut |_, _| {})?;
    let mass = 100.0;
    let sigma_v = (1.0f64 / mass).sqrt();
    let bins = 60;
    let vmax = 5.0 * sigma_v;
    let mut hist = vec![0u64; bins];
    let mut outside = 0u64;
    let mut t_series: [Vec<f64>; 3] = Default::default();
    let (mut rel_std, mut rho_mean, mut samples) = (0.0, 0.0, 0.0);
    let every = ((0.1 / dt).round() as u64).max(1);
    // The state after production step s + 1 (s = 0, 1, …) for s a multiple of `every`.
    advance(&mut run, &label, steps, &mut |sim, done| {
        let s = done - eq - 1;
        if !s.is_multiple_of(every) {
            return;
        }
        let row = mesomix_run::runner::thermo_row(sim);
        for (series, t) in t_series.iter_mut().zip(row.temperature_xyz) {
            series.push(t);
        }
        rel_std += row.density_std / row.density_mean;
        rho_mean += row.density_mean;
        samples += 1.0;
        for v in &sim.particles().vel {
            for &c in v {
                let b = ((c + vmax) / (2.0 * vmax) * bins as f64).floor();
                if b >= 0.0 && (b as usize) < bins {
                    hist[b as usize] += 1;
                } else {
                    outside += 1;
                }
            }
        }
    })?;
    let total = hist.iter().sum::<u64>() + outside;
    let width = 2.0 * vmax / bins as f64;
    let maxwell = (0..bins)
        .map(|b| {
            let v = -vmax + (b as f64 + 0.5) * width;
            let measured = hist[b] as f64 / (total as f64 * width);
            let theory = (-(v * v) / (2.0 * sigma_v * sigma_v)).exp()
                / (2.0 * std::f64::consts::PI * sigma_v * sigma_v).sqrt();
            (v, measured, theory)
        })
        .collect();
    let temperature_xyz: [f64; 3] =
        std::array::from_fn(|k| t_series[k].iter().sum::<f64>() / t_series[k].len() as f64);
    let temperature_stderr: [f64; 3] =
        std::array::from_fn(|k| mesomix_engine::stats::correlated_stderr(&t_series[k]).0);
    let worst = temperature_xyz
        .iter()
        .map(|t| (t - 1.0).abs())
        .fold(0.0, f64::max);
    Ok((
        EquilibriumRow {
            dt,
            time: production,
            temperature_xyz,
            temperature_stderr,
            density_rel_std: rel_std / samples,
            density_mean: rho_mean / samples,
            worst,
        },
        maxwell,
    ))
}

struct MaxwellFigure<'a> {
    report: &'a EquilibriumReport,
}

impl Figure for MaxwellFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let pts = &self.report.maxwell;
        let vmax = pts.last().map_or(1.0, |p| p.0);
        let ymax = pts.iter().map(|p| p.1.max(p.2)).fold(0.0, f64::max) * 1.1;
        let dt = self.report.rows.last().map_or(0.0, |r| r.dt);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("velocity components, m = 100, T = 1, Δt = {dt}"),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-vmax..vmax, 0.0..ymax.max(1e-9))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("velocity component")
            .y_desc("probability density")
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.2)),
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label("Maxwell, k_BT/m = 0.01")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        chart
            .draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.0, p.1), 3, RGBColor(31, 119, 180).filled())),
            )
            .map_err(|x| e(&x))?
            .label("SDPD")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(31, 119, 180).filled()));
        draw_legend(&mut chart)?;
        Ok(())
    }
}

/// Decay rate of the transverse wave (q ẑ, polarisation x̂) under the SDPD viscous operator with
/// continuum sums (a disordered fluid): λ = (1/ρ) ∫ F(r)(1 − cos q·r)[a + b (e·x̂)²] d³r, by
/// midpoint quadrature in spherical coordinates. → ηq²/ρ as qh → 0; smaller by the kernel
/// smoothing at finite qh (−3.7 % at qh = 0.75 for the cubic spline).
pub fn continuum_decay_rate(h: f64, q: f64, rho: f64, eta: f64, zeta: f64) -> f64 {
    let kernel = mesomix_engine::kernel::KernelKind::CubicSpline;
    let (ca, cb) = (5.0 * eta / 3.0 - zeta, 5.0 * (zeta + eta / 3.0));
    let (nr, nt, np) = (400, 200, 64);
    let rmax = kernel.support(h);
    let (dr, dth, dph) = (
        rmax / nr as f64,
        std::f64::consts::PI / nt as f64,
        std::f64::consts::TAU / np as f64,
    );
    let mut lam = 0.0;
    for ir in 0..nr {
        let r = (ir as f64 + 0.5) * dr;
        let f = kernel.f(r, h);
        for it in 0..nt {
            let th = (it as f64 + 0.5) * dth;
            let (st, ct) = th.sin_cos();
            for ip in 0..np {
                let ex = st * ((ip as f64 + 0.5) * dph).cos();
                lam += f * (1.0 - (q * r * ct).cos()) * (ca + cb * ex * ex) * r * r * st;
            }
        }
    }
    lam * dr * dth * dph / rho
}

/// One (η, ζ) pair of the viscosity validation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ViscosityRow {
    /// Input shear viscosity.
    pub eta: f64,
    /// Input bulk viscosity.
    pub zeta: f64,
    /// Fitted decay rate Γ of the transverse waves (mean over repeats and axes).
    pub rate: f64,
    /// Its standard error (spread over the independent estimates).
    pub rate_stderr: f64,
    /// Number of independent estimates.
    pub estimates: usize,
    /// Γρ/k²: the viscosity read off with the continuum formula.
    pub eta_measured: f64,
    /// Its standard error.
    pub eta_measured_stderr: f64,
    /// η × Γ / λ_SPH: the viscosity with the kernel-smoothing factor of the SDPD operator removed.
    pub eta_corrected: f64,
    /// (eta_measured / eta − 1).
    pub error: f64,
    /// |error| ≤ 5 % + q σ, σ from the scatter of the estimates (Student's t); it must
    /// catch a 10 % error.
    pub verdict: Verdict,
    /// Not failed.
    pub pass: bool,
}

/// Result of `validate viscosity`.
#[derive(Debug, Clone)]
pub struct ViscosityReport {
    /// Rows per (η, ζ).
    pub rows: Vec<ViscosityRow>,
    /// Averaged amplitude A(t)/U per pair, for the plot: (t, A).
    pub curves: Vec<Vec<(f64, f64)>>,
    /// Markdown table.
    pub table_markdown: String,
    /// The table's verdict.
    pub verdict: Verdict,
    /// No row failed.
    pub pass: bool,
}

const VISCOSITY_PAIRS: [(f64, f64); 2] = [(1.967, 0.966), (3.0, 0.5)];

/// Background pressure of the viscosity runs. With the paper's p_b = c²ρ_0 = 20 the imposed
/// waves do not decay exponentially at all: the amplitude falls like a cosine, crosses zero near
/// t ≈ 15 and turns negative (docs/img/viscosity_pb20.png) — an elastic response with a shear
/// modulus G ≈ ρ(ω/k)² ≈ 0.5, i.e. at m = 100, T = 1 (k_BT ≪ p_b V) the particles under that
/// pressure form a jammed, solid-like arrangement on these time scales (an exponential fit then
/// reads η ≈ 8). With p_b = 0 the waves decay as exp(−ηk²t/ρ) with the input η, so the
/// validation measures the viscous and random terms there.
pub const VISCOSITY_PB: f64 = 0.0;

/// Shear viscosity of the fluctuating fluid from the regression of transverse waves (Onsager:
/// a small imposed transverse wave decays like the equilibrium transverse-current
/// autocorrelation, exp(−ηk²t/ρ)). The paper's case 2 at m = 100 (1000 particles, 50³, but with
/// background pressure [`VISCOSITY_PB`]) is equilibrated at T = 1 for 60 time units (disordered
/// fluid), then three orthogonal waves U sin(k z) x̂, U sin(k x) ŷ, U sin(k y) ẑ (k = 2π/50,
/// U = 0.1: one particle's thermal speed, about 20 times the thermal amplitude of the mode) are
/// added and their projections followed for 30 time units; each repeat and axis gives
/// an independent decay rate from a least-squares fit of A₀e^{−Γt}. Writes
/// `viscosity.{md,json,svg,png}`.
pub fn viscosity(
    quick: bool,
    seed: u64,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<ViscosityReport, ValidateError> {
    let repeats = if quick { 2 } else { 8 };
    let jobs: Vec<(usize, u64)> = (0..VISCOSITY_PAIRS.len())
        .flat_map(|p| {
            (0..repeats).map(move |r| (p, 500 + 100 * p as u64 + r as u64 + 1_000_000 * seed))
        })
        .collect();
    let results = run_jobs(&jobs, workers, &|&(p, seed)| {
        let (eta, zeta) = VISCOSITY_PAIRS[p];
        let r = wave_decay(eta, zeta, seed)?;
        log(&format!(
            "viscosity: η = {eta}, ζ = {zeta}, seed {seed} done"
        ));
        Ok(r)
    })?;
    let k = std::f64::consts::TAU / 50.0;
    let mut rows = Vec::new();
    let mut curves = Vec::new();
    for (p, &(eta, zeta)) in VISCOSITY_PAIRS.iter().enumerate() {
        let mine: Vec<&WaveRun> = jobs
            .iter()
            .zip(&results)
            .filter(|((q, _), _)| *q == p)
            .map(|(_, r)| r)
            .collect();
        let rho = mine.iter().map(|r| r.1).sum::<f64>() / mine.len() as f64;
        let all: Vec<&Vec<(f64, f64)>> = mine.iter().flat_map(|r| r.0.iter()).collect();
        let rates: Vec<f64> = all.iter().map(|c| fit_decay(c)).collect();
        let n = rates.len() as f64;
        let rate = rates.iter().sum::<f64>() / n;
        let sd = (rates.iter().map(|r| (r - rate).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let rate_stderr = sd / n.sqrt();
        let lam = continuum_decay_rate(6.0, k, rho, eta, zeta);
        let eta_measured = rate * rho / (k * k);
        let error = eta_measured / eta - 1.0;
        rows.push(ViscosityRow {
            eta,
            zeta,
            rate,
            rate_stderr,
            estimates: rates.len(),
            eta_measured,
            eta_measured_stderr: rate_stderr * rho / (k * k),
            eta_corrected: eta * rate / lam,
            error,
            verdict: Verdict::Unresolved,
            pass: false,
        });
        let len = all.iter().map(|c| c.len()).min().unwrap_or(0);
        curves.push(
            (0..len)
                .map(|i| (all[0][i].0, all.iter().map(|c| c[i].1).sum::<f64>() / n))
                .collect(),
        );
    }
    let mut checks: Vec<Check> = rows
        .iter()
        .map(|r| {
            Check::new(
                format!("η = {}, ζ = {}", r.eta, r.zeta),
                r.error,
                r.eta_measured_stderr / r.eta,
                0.05,
                0.10,
                ErrorSource::Replicas(r.estimates),
            )
        })
        .collect();
    let verdict = judge(&mut [&mut checks]);
    for (r, c) in rows.iter_mut().zip(&checks) {
        r.verdict = c.verdict;
        r.pass = c.verdict != Verdict::Fail;
    }
    let mut table = String::from(
        "| η (input) | ζ | estimates | Γ | η measured = Γρ/k² | error | η with SPH smoothing removed | allowed | verdict |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for (r, c) in rows.iter().zip(&checks) {
        let _ = writeln!(
            table,
            "| {} | {} | {} | {:.5} ± {:.5} | {:.3} ± {:.3} | {:+.1} % | {:.3} | ±{:.1} % | {} |",
            r.eta,
            r.zeta,
            r.estimates,
            r.rate,
            r.rate_stderr,
            r.eta_measured,
            r.eta_measured_stderr,
            100.0 * r.error,
            r.eta_corrected,
            100.0 * c.bound,
            c.verdict.word()
        );
    }
    let _ = writeln!(table, "\n{}", summary(verdict, &[&checks]));
    let report = ViscosityReport {
        verdict,
        pass: verdict != Verdict::Fail,
        rows,
        curves,
        table_markdown: table,
    };
    write_report(
        out,
        "viscosity",
        &report.table_markdown,
        &report.rows,
        "viscosity",
        (800, 500),
        &ViscosityFigure { report: &report },
    )?;
    Ok(report)
}

/// Least-squares fit of A₀ e^{−Γt} to (t, A) over t ≤ 25; returns Γ (golden-section search,
/// A₀ solved in closed form for each Γ).
fn fit_decay(c: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = c.iter().copied().filter(|p| p.0 <= 25.0).collect();
    let sse = |g: f64| {
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for &(t, a) in &pts {
            let e = (-g * t).exp();
            sxy += a * e;
            sxx += e * e;
        }
        let a0 = sxy / sxx;
        pts.iter()
            .map(|&(t, a)| (a - a0 * (-g * t).exp()).powi(2))
            .sum::<f64>()
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..80 {
        let m1 = hi - phi * (hi - lo);
        let m2 = lo + phi * (hi - lo);
        if sse(m1) < sse(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    0.5 * (lo + hi)
}

/// One repeat: equilibrate, impose the three waves, follow their amplitudes. Returns the three
/// amplitude curves A(t)/U and the mean density.
fn wave_decay(eta: f64, zeta: f64, seed: u64) -> Result<WaveRun, ValidateError> {
    let dt = 0.01;
    let label = format!("viscosity η={eta} ζ={zeta} seed={seed}");
    let text = case2_text(dt, 3000, 6000, seed)
        .replace(
            "density = 0.8\n",
            &format!("density = 0.8\nbackground_pressure = {VISCOSITY_PB}\n"),
        )
        .replace(
            "shear_viscosity = 1.967",
            &format!("shear_viscosity = {eta}"),
        )
        .replace(
            "bulk_viscosity = 0.966",
            &format!("bulk_viscosity = {zeta}"),
        );
    let cfg = case_config(&label, &text)?;
    let mut run = start(&label, &cfg, |_| {})?;
    let eq = cfg.plan.equilibration_steps;
    advance(&mut run, &label, eq, &mut |_, _| {})?;
    let k = std::f64::consts::TAU / 50.0;
    let u = 0.1;
    // (wave axis, velocity component)
    let waves = [(2usize, 0usize), (0, 1), (1, 2)];
    run.add_velocity_field(|r| {
        let mut dv = [0.0; 3];
        for &(ax, comp) in &waves {
            dv[comp] += u * (k * r[ax]).sin();
        }
        dv
    });
    let amplitude = |sim: &Simulation, ax: usize, comp: usize| {
        let ps = sim.particles();
        let (mut num, mut den) = (0.0, 0.0);
        for i in ps.fluid_indices() {
            let s = (k * ps.pos[i][ax]).sin();
            num += ps.mass[i] * ps.vel[i][comp] * s;
            den += ps.mass[i] * s * s;
        }
        num / den / u
    };
    let mut curves: Vec<Vec<(f64, f64)>> = waves
        .iter()
        .map(|&(a, c)| vec![(0.0, amplitude(run.sim(), a, c))])
        .collect();
    let (mut rho, mut n) = (0.0, 0.0);
    advance(&mut run, &label, cfg.plan.steps, &mut |sim, done| {
        let s = done - eq;
        if s % 10 == 0 {
            for (w, &(a, c)) in waves.iter().enumerate() {
                curves[w].push((sim.time() - eq as f64 * dt, amplitude(sim, a, c)));
            }
            let ps = sim.particles();
            rho += ps.rho.iter().sum::<f64>() / ps.len() as f64;
            n += 1.0;
        }
    })?;
    Ok((curves, rho / n))
}

struct ViscosityFigure<'a> {
    report: &'a ViscosityReport,
}

impl Figure for ViscosityFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let t_end = self
            .report
            .curves
            .first()
            .and_then(|c| c.last())
            .map_or(1.0, |p| p.0);
        let mut chart = ChartBuilder::on(root)
            .caption(
                "transverse-wave regression, m = 100, T = 1",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, -0.1f64..1.1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time after the impulse")
            .y_desc("mean wave amplitude / U")
            .draw()
            .map_err(|x| e(&x))?;
        let k = std::f64::consts::TAU / 50.0;
        for (i, (row, curve)) in self.report.rows.iter().zip(&self.report.curves).enumerate() {
            let c = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)][i % 2];
            let rho = 0.8;
            let g = row.eta * k * k / rho;
            chart
                .draw_series(LineSeries::new(
                    (0..=100).map(|j| {
                        let t = t_end * j as f64 / 100.0;
                        (t, (-g * t).exp())
                    }),
                    c.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(format!("exp(−ηk²t/ρ), η = {}", row.eta))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            chart
                .draw_series(
                    curve
                        .iter()
                        .step_by(5)
                        .map(|&(t, a)| Circle::new((t, a), 2, c.filled())),
                )
                .map_err(|x| e(&x))?
                .label(format!("SDPD, η = {}, ζ = {}", row.eta, row.zeta))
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
    fn the_bcc_case_has_the_paper_density_and_1024_particles() {
        // `case2_bcc_text` edits case 2's text; an edit that no longer matches would silently
        // give back the simple-cubic start.
        let cfg = case_config("bcc", &case2_bcc_text(0.01, 10, 0, 1)).unwrap();
        let spec = &cfg.sim;
        let l = spec.sim_box.lengths;
        let n: usize = spec.lattices.iter().map(|lat| lat.count()).sum();
        assert_eq!(n, 1024);
        let density = n as f64 / (l[0] * l[1] * l[2]);
        assert!((density - 0.008).abs() < 1e-9, "number density {density}");
    }
}
