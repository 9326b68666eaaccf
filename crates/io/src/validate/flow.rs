//! Flow validations (paper Sec. III; issue #3).
//!
//! `taylor-green`: decay of a Taylor–Green vortex v = U(sin kx cos ky, −cos kx sin ky, 0) in a
//! periodic box in the non-fluctuating limit (k_BT = 0, i.e. infinite particle mass). The
//! incompressible Navier–Stokes solution decays as exp(−2νk²t), ν = η/ρ; the amplitude is the
//! projection of the particle velocities on the initial mode, and its decay rate comes from a
//! least-squares fit of ln A(t). Resolution: 20³ particles (a = 2.5, h = 3) per wavelength
//! L = 50, so kh = 0.38; the Mach number U/c = 0.002.

use super::{ValidateError, case_config};
use crate::output::{create_dir, write_text};
use crate::plot::{Figure, PlotError, draw_to};
use mesomix_engine::sim::Simulation;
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
    /// |error| ≤ 2 %.
    pub pass: bool,
    /// Markdown summary.
    pub table_markdown: String,
}

const L: f64 = 50.0;
const U: f64 = 0.01;
const ETA: f64 = 1.967;

fn config_text(cells: usize, dt: f64, steps: u64) -> String {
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
        h = 1.2 * a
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
    let cells = if quick { 12 } else { 20 };
    let dt = 0.01;
    let t_end = 12.0;
    let steps = (t_end / dt) as u64;
    let cfg = case_config("taylor-green", &config_text(cells, dt, steps))?;
    let k = 2.0 * std::f64::consts::PI / L;
    let mut sim = Simulation::new_with(cfg.sim.clone(), |ps| {
        for i in 0..ps.len() {
            let (x, y) = (ps.pos[i][0], ps.pos[i][1]);
            ps.vel[i] = [
                U * (k * x).sin() * (k * y).cos(),
                -U * (k * x).cos() * (k * y).sin(),
                0.0,
            ];
        }
    })
    .map_err(|e| ValidateError::Run {
        case: "taylor-green".into(),
        source: e.into(),
    })?;
    let mut samples = vec![(0.0, amplitude(&sim, k))];
    let mut rho_sum = 0.0;
    let mut rho_n = 0.0;
    for s in 1..=steps {
        sim.step().map_err(|error| ValidateError::Run {
            case: "taylor-green".into(),
            source: crate::runner::RunError::Step {
                error,
                frame: Box::new(sim.particles().clone()),
            },
        })?;
        if s % 10 == 0 {
            samples.push((sim.time(), amplitude(&sim, k)));
            let ps = sim.particles();
            rho_sum += ps.rho.iter().sum::<f64>() / ps.len() as f64;
            rho_n += 1.0;
        }
    }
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
    let mut table = String::from(
        "| particles | kh | Δt | measured rate | 2ηk²/ρ | error | pass (≤ 2 %) |\n|---|---|---|---|---|---|---|\n",
    );
    let _ = writeln!(
        table,
        "| {} | {:.2} | {dt} | {rate:.5} | {theory:.5} | {:+.2} % | {} |",
        sim.particles().len(),
        k * cfg.sim.lattices[0].smoothing_length,
        100.0 * error,
        if error.abs() <= 0.02 { "yes" } else { "**no**" }
    );
    let report = TaylorGreenReport {
        samples,
        rate,
        theory,
        error,
        pass: error.abs() <= 0.02,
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
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        Ok(())
    }
}
