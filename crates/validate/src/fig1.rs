//! `mesomix validate fig1`: the paper's Fig. 1 (Sec. IV case 1) — concentration fluctuations on a
//! fixed lattice for m ∈ {25, 100, 200} × φ̄ ∈ {0.25, 0.5, 0.75}, for `paper`/`stirling` and
//! `generic`/`binomial`, compared with Eq. (31), with the exact stationary law (MODEL §4.4) and with
//! the values the paper reports.
//!
//! **Deviation** is measured variance / (Eq. (31) × finite-system factor) − 1, where the factor
//! 1 − m²σ²/Σ_k m_k²σ_k² (≈ 1 − 1/N) is the exact effect of fixing the total solute in a box of N
//! particles (MODEL §4.4); it removes a −0.2 % (N = 512) / −0.1 % (N = 1000) offset that is a
//! property of the finite box, not of the method. Its sampling error σ is from the integrated
//! autocorrelation time of the per-sample variance estimate (Geyer's monotone sequence), so it
//! stays honest for short runs.
//!
//! **Tolerances** (MODEL §4.4; judged by [`crate::verdict`]): `generic` is held to its exact law
//! within q σ; `paper` (no closed form) to the paper's reported value within q σ + 1 % (m = 25)
//! or q σ + 0.3 % (m ≥ 100), the allowance for its linearisation error; q is the rows' share of
//! the table's 5 % false-failure rate (Student's t at σ's own degrees of freedom) and σ is
//! pooled over the three φ̄ of a scheme and mass.
//!
//! **Run lengths** are chosen so that σ ≤ 0.3 % (full: 0.17–0.26 % measured) or ≈ 0.9 %
//! (`--quick`): the relative standard error of a variance is √(2τ/(N_p T)) with τ ≈ 1/(2k), k
//! the local relaxation rate (≈ 0.5, 0.2, 0.125 for m = 25, 100, 200, measured). Δt is chosen
//! so that the Euler–Maruyama bias kΔt/2 is 0.05 % for every mass.

use crate::verdict::{Check, ErrorSource, Verdict, judge, summary};
use crate::{ValidateError, case_config, run_cases};
use mesomix_run::output::{create_dir, write_text};
use mesomix_run::plot::{Figure, PlotError, draw_to};
use mesomix_run::runner::RunOutcome;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// Lattice and run parameters of one particle mass (paper Sec. IV, MODEL §9).
#[derive(Debug, Clone, Copy)]
struct MassCase {
    mass: f64,
    box_len: f64,
    cells: usize,
    h: f64,
    dt: f64,
    /// Production time of the full validation, sized so that every row's σ is ≤ 0.3 %
    /// (issue #21: σ ∝ time^(−1/2), from the σ of 0.22–0.38 % measured at 1000, 1300 and
    /// 4000 time units; 0.17–0.26 % at these).
    time: f64,
    /// Production time of `--quick` on the fixed lattice (the full time before it was
    /// lengthened, ÷ 10; the seed table of docs/validation.md was measured with these).
    quick_time: f64,
    /// Production time of `--motion moving --quick`: ≥ 50 local relaxation times 1/k for every
    /// mass (100, 260 and 800 time units at k ≈ 0.5, 0.2, 0.125). m = 100 had the fixed
    /// lattice's 130 (26 relaxation times), and over five seeds its pooled σ ranged 0.45–1.29 %
    /// for one case and the moving rows scattered 1.19× their σ: the window estimate of τ_int is
    /// rough and low on a series that short. m = 200 at 400 (50 relaxation times) scattered
    /// 1.34× its σ over five seeds; at 800 (100 relaxation times, σ ≈ 0.6 %) it still does
    /// (1.24× over ten seeds: φ̄ = 0.5 1.04×, φ̄ = 0.25 1.51×, 0.75 1.15×), so the length is not
    /// the cause (issue #22, docs/validation.md's seed table).
    moving_quick_time: f64,
    /// Equilibration time (≈ 20 relaxation times).
    equilibration: f64,
}

const MASSES: [MassCase; 3] = [
    MassCase {
        mass: 25.0,
        box_len: 25.0,
        cells: 8,
        h: 3.75,
        dt: 0.002,
        time: 2200.0,
        quick_time: 100.0,
        moving_quick_time: 100.0,
        equilibration: 40.0,
    },
    MassCase {
        mass: 100.0,
        box_len: 50.0,
        cells: 10,
        h: 6.0,
        dt: 0.005,
        time: 2400.0,
        quick_time: 130.0,
        moving_quick_time: 260.0,
        equilibration: 100.0,
    },
    MassCase {
        mass: 200.0,
        box_len: 50.0,
        cells: 8,
        h: 7.5,
        dt: 0.008,
        time: 6000.0,
        quick_time: 400.0,
        moving_quick_time: 800.0,
        equilibration: 160.0,
    },
];

const PHIS: [f64; 3] = [0.25, 0.5, 0.75];

/// The two model variants of the figure.
const SCHEMES: [(&str, &str); 2] = [("paper", "stirling"), ("generic", "binomial")];

/// Variance deviation from Eq. (31) that the paper reports (MODEL §4.4 table; 0.75 mirrors 0.25).
pub fn paper_reported(mass: f64, phi: f64) -> f64 {
    let edge = (phi - 0.5).abs() > 0.1;
    match (mass as u32, edge) {
        (25, true) => -0.065,
        (25, false) => -0.040,
        (100, true) => -0.017,
        (100, false) => -0.011,
        (200, true) => -0.008,
        _ => -0.005,
    }
}

/// One row of the Fig. 1 table.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Fig1Row {
    /// Scheme.
    pub scheme: String,
    /// Entropy.
    pub entropy: String,
    /// Particle mass.
    pub mass: f64,
    /// φ̄.
    pub phi: f64,
    /// Particles.
    pub particles: usize,
    /// Time step.
    pub dt: f64,
    /// Production steps.
    pub steps: u64,
    /// Measured mean φ.
    pub phi_mean: f64,
    /// Measured deviation from Eq. (31) (finite-system factor removed).
    pub deviation: f64,
    /// Its standard error.
    pub deviation_stderr: f64,
    /// The effective degrees of freedom of `deviation_stderr`
    /// ([`mesomix_engine::stats::SeriesError::dof`]); absent in a `fig1.json` written before
    /// it was recorded (then judged with the normal quantile, as it was).
    #[serde(default)]
    pub deviation_dof: Option<f64>,
    /// Exact-law prediction (infinite system) for the scheme's entropy.
    pub exact: f64,
    /// The paper's reported deviation.
    pub paper: f64,
    /// The reference the case is held to (exact law for generic, paper value for paper).
    pub reference: f64,
    /// Allowed |deviation − reference|: the allowance (0.3 %, or 1 % below m = 50, for the
    /// paper's scheme; 0 for the exact laws) + q σ at the row's share of the table's
    /// false-failure rate ([`crate::verdict`]).
    pub tolerance: f64,
    /// The row's verdict (a row must catch a deviation of 3 % beyond its allowance).
    #[serde(default = "unjudged")]
    pub verdict: Verdict,
    /// Not failed (pass or not resolved).
    pub pass: bool,
    /// Euler–Maruyama excursions refined by sub-steps.
    pub phi_out_of_bounds: u64,
    /// Wall seconds.
    pub wall_seconds: f64,
}

/// The verdict of a row read from an older `fig1.json` until it is judged again.
fn unjudged() -> Verdict {
    Verdict::Unresolved
}

/// The result of the validation.
#[derive(Debug, Clone)]
pub struct Fig1Report {
    /// Rows in case order.
    pub rows: Vec<Fig1Row>,
    /// The table as Markdown.
    pub table_markdown: String,
    /// The table's verdict.
    pub verdict: Verdict,
    /// No row failed.
    pub all_pass: bool,
}

/// Judge the rows as one family ([`crate::verdict::judge`]): row k's check is
/// |deviation − reference| ≤ allowance + q σ; it must catch a variance off by allowance + 3 %
/// (the full table's σ ≈ 0.3 % resolves 1 %; the quick one's 0.6–0.9 % at q ≈ 3 resolves 3 %).
///
/// σ is pooled over the three φ̄ of one scheme and mass: the relative error of a variance is
/// √(2τ/(N_p T)), and τ, the relaxation time of the φ fluctuations, does not depend on φ̄
/// (drift and noise both scale with φ̄(1 − φ̄)), so the three rows estimate one σ. A single
/// short series' τ_int is rough (the quick runs hold ~50 τ): over five seeds of `--quick` the
/// rows scattered 1.1–1.3× their own errors and the lowest of them failed 2 runs in 5. Each
/// row's σ sums its correlation by Geyer's monotone sequence
/// ([`mesomix_engine::stats::monotone_sequence_stderr`]): with the 6τ window the moving m = 200
/// rows scattered 1.24× their σ over ten seeds, with it 1.14× over fourteen, and its σ scatters
/// about half as much from run to run (docs/validation.md, the seed table). q is Student's t at
/// the pooled σ's degrees of freedom (each row's ν = n/(2M + 1), combined by
/// Welch–Satterthwaite; `ErrorSource::Correlated`): a quick row's σ is itself uncertain by
/// ±20–30 %, and the normal quantile then fails correct rows several times its share.
fn judged(mut rows: Vec<Fig1Row>) -> Fig1Report {
    // σ² averaged over the rows of one scheme and mass; its degrees of freedom by
    // Welch–Satterthwaite, (Σ σ_k²)² / Σ (σ_k⁴/ν_k).
    let pooled = |r: &Fig1Row| {
        let same: Vec<(f64, Option<f64>)> = rows
            .iter()
            .filter(|o| o.scheme == r.scheme && o.mass == r.mass)
            .map(|o| (o.deviation_stderr.powi(2), o.deviation_dof))
            .collect();
        let sum: f64 = same.iter().map(|s| s.0).sum();
        let source = same
            .iter()
            .map(|&(v, dof)| dof.map(|nu| v * v / nu))
            .sum::<Option<f64>>()
            .map_or(ErrorSource::Series, |d| {
                ErrorSource::Correlated(sum * sum / d)
            });
        ((sum / same.len().max(1) as f64).sqrt(), source)
    };
    let mut checks: Vec<Check> = rows
        .iter()
        .map(|r| {
            let allowance = if r.scheme == "paper" {
                if r.mass < 50.0 { 0.01 } else { 0.003 }
            } else {
                0.0
            };
            let (stderr, source) = pooled(r);
            Check::new(
                format!("{}/{} m = {} φ̄ = {}", r.scheme, r.entropy, r.mass, r.phi),
                r.deviation - r.reference,
                stderr,
                allowance,
                allowance + 0.03,
                source,
            )
        })
        .collect();
    let verdict = judge(&mut [&mut checks]);
    for (r, c) in rows.iter_mut().zip(&checks) {
        r.tolerance = c.bound;
        r.verdict = c.verdict;
        r.pass = c.verdict != Verdict::Fail;
    }
    let mut table_markdown = table(&rows);
    let _ = writeln!(table_markdown, "\n{}", summary(verdict, &[&checks]));
    Fig1Report {
        table_markdown,
        verdict,
        all_pass: verdict != Verdict::Fail,
        rows,
    }
}

/// Fixed lattice (case 1) or moving particles (case 2: η = 1.967, ζ = 0.966, c = 5, thermal).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fig1Motion {
    /// The paper's case 1.
    Fixed,
    /// The paper's case 2.
    Moving,
}

/// Flow keys of case 2 (the equilibration is at least 60 time units there: the start lattice
/// melts and its heat has to be removed by the thermostat).
const CASE2_FLOW: &str = r#"[fluid]
shear_viscosity = 1.967
bulk_viscosity = 0.966
[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8
"#;

fn case_text(
    m: &MassCase,
    phi: f64,
    (scheme, entropy): (&str, &str),
    motion: Fig1Motion,
    quick: bool,
    seed: u64,
) -> String {
    let time = match (quick, motion) {
        (false, _) => m.time,
        (true, Fig1Motion::Fixed) => m.quick_time,
        (true, Fig1Motion::Moving) => m.moving_quick_time,
    };
    let steps = (time / m.dt).round() as u64;
    let (equilibration, flow, velocity, motion) = match motion {
        Fig1Motion::Fixed => (m.equilibration, "", "zero", "fixed"),
        Fig1Motion::Moving => (m.equilibration.max(60.0), CASE2_FLOW, "thermal", "moving"),
    };
    let eq = (equilibration / m.dt).round() as u64;
    format!(
        r#"version = 1
[box]
lengths = [{l}, {l}, {l}]
{flow}[concentration]
scheme = "{scheme}"
entropy = "{entropy}"
mobility = "harmonic"
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [{l}, {l}, {l}]
cells = [{n}, {n}, {n}]
mass = {mass}
phi = {phi}
smoothing_length = {h}
velocity = "{velocity}"
[run]
motion = "{motion}"
dt = {dt}
equilibration_steps = {eq}
steps = {steps}
sample_every = 10
seed = {seed}
"#,
        l = m.box_len,
        n = m.cells,
        mass = m.mass,
        h = m.h,
        dt = m.dt,
    )
}

fn row(out: &RunOutcome, scheme: &str, entropy: &str, m: &MassCase, phi: f64) -> Fig1Row {
    let g = &out.groups[0];
    let p = &out.predictions[0];
    let e31 = out.eq31[0];
    let finite = p.variance_finite / p.moments.variance;
    let reference_var = e31 * finite;
    let deviation = g.phi_variance / reference_var - 1.0;
    let deviation_stderr = g.phi_variance_stderr / reference_var;
    let exact = p.moments.variance / e31 - 1.0;
    let paper = paper_reported(m.mass, phi);
    let (reference, tolerance) = if scheme == "paper" {
        (paper, f64::NAN)
    } else {
        (exact, f64::NAN)
    };
    let spec = out.sim.spec();
    Fig1Row {
        scheme: scheme.into(),
        entropy: entropy.into(),
        mass: m.mass,
        phi,
        particles: out.sim.particles().len(),
        dt: spec.run.dt,
        steps: out.plan.steps,
        phi_mean: g.phi_mean,
        deviation,
        deviation_stderr,
        deviation_dof: Some(g.phi_variance_dof),
        exact,
        paper,
        reference,
        tolerance,
        verdict: Verdict::Unresolved,
        pass: false,
        phi_out_of_bounds: out.counters.phi_out_of_bounds,
        wall_seconds: out.wall_seconds,
    }
}

/// One row's case: its label, its input text and what the row is.
struct TableCase {
    label: String,
    text: String,
    scheme: &'static str,
    entropy: &'static str,
    mass: MassCase,
    phi: f64,
}

/// The cases of the table's rows with mass in `masses` (empty: all), in the table's order.
fn table_cases(quick: bool, motion: Fig1Motion, seed: u64, masses: &[f64]) -> Vec<TableCase> {
    // With flow, the exact GENERIC scheme only: the paper's scheme differs in the solute drift,
    // which the motion does not touch, and case 2 costs three times case 1.
    let schemes: &[(&'static str, &'static str)] = match motion {
        Fig1Motion::Fixed => &SCHEMES,
        Fig1Motion::Moving => &SCHEMES[1..],
    };
    let mut cases = Vec::new();
    let mut index = 0u64;
    for &(scheme, entropy) in schemes {
        for m in &MASSES {
            for phi in PHIS {
                // Every case has its own seed, so no two cases share noise; `seed` ≠ 0 gives
                // an independent sample of the table. The seed is the row's place in the whole
                // table, so a row is the same whichever others run with it.
                let case_seed = 1000 + index + 1_000_000 * seed;
                index += 1;
                if !masses.is_empty() && !masses.contains(&m.mass) {
                    continue;
                }
                cases.push(TableCase {
                    label: format!("{scheme}/{entropy} m={} φ̄={phi}", m.mass),
                    text: case_text(m, phi, (scheme, entropy), motion, quick, case_seed),
                    scheme,
                    entropy,
                    mass: *m,
                    phi,
                });
            }
        }
    }
    cases
}

/// The particle masses of the figure (25, 100, 200), for `--mass`.
pub const FIG1_MASSES: [f64; 3] = [MASSES[0].mass, MASSES[1].mass, MASSES[2].mass];

/// Run the validation with `workers` concurrent cases and write `fig1.md`, `fig1.csv`,
/// `fig1.json`, `fig1.svg` and `fig1.png` into `out`.
///
/// `masses` picks rows of the table (empty: all of [`FIG1_MASSES`]). Each case keeps the seed of
/// its place in the whole table, so the rows of a run with `masses` are bit for bit those of the
/// whole table with the same `seed`; only the verdict's share of the 5 % family rate differs (it
/// is split over the rows run).
pub fn run(
    quick: bool,
    motion: Fig1Motion,
    seed: u64,
    masses: &[f64],
    workers: usize,
    out: &Path,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<Fig1Report, ValidateError> {
    if let Some(m) = masses.iter().find(|m| !FIG1_MASSES.contains(m)) {
        return Err(ValidateError::Config {
            case: "fig1".into(),
            message: format!("--mass {m}: fig1's masses are 25, 100 and 200"),
        });
    }
    let mut cases = Vec::new();
    let mut meta = Vec::new();
    for c in table_cases(quick, motion, seed, masses) {
        cases.push((c.label.clone(), case_config(&c.label, &c.text)?));
        meta.push((c.scheme, c.entropy, c.mass, c.phi));
    }
    log(&format!(
        "fig1: {} cases on {workers} workers ({}, {motion:?})",
        cases.len(),
        if quick { "quick" } else { "full" }
    ));
    let log_lines = std::sync::Mutex::new(log);
    let outcomes = run_cases(&cases, workers, &|l| {
        if let Ok(mut f) = log_lines.lock() {
            f(l)
        }
    })?;
    let rows: Vec<Fig1Row> = outcomes
        .iter()
        .zip(&meta)
        .map(|(o, (s, e, m, phi))| row(o, s, e, m, *phi))
        .collect();
    let report = judged(rows);
    write(out, &report)?;
    Ok(report)
}

/// Redraw the table and the plot from an earlier run's `fig1.json` in `out` (no simulation).
pub fn replot(out: &Path) -> Result<Fig1Report, ValidateError> {
    let path = out.join("fig1.json");
    let text = std::fs::read_to_string(&path).map_err(|source| {
        ValidateError::Output(mesomix_run::output::OutputError {
            path: path.clone(),
            source,
        })
    })?;
    let rows: Vec<Fig1Row> = serde_json::from_str(&text).map_err(|e| {
        ValidateError::Output(mesomix_run::output::OutputError {
            path: path.clone(),
            source: std::io::Error::other(e),
        })
    })?;
    let report = judged(rows);
    write(out, &report)?;
    Ok(report)
}

/// The Markdown table.
pub fn table(rows: &[Fig1Row]) -> String {
    let mut t = String::from(
        "| scheme / entropy | m | φ̄ | Δt | steps | ⟨φ⟩ | deviation from Eq. (31) | exact law | paper | held to | verdict |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            t,
            "| {}/{} | {} | {} | {} | {} | {:.4} | {:+.2} % ± {:.2} | {:+.2} % | {:+.1} % | {:+.2} % ± {:.2} | {} |",
            r.scheme,
            r.entropy,
            r.mass,
            r.phi,
            r.dt,
            r.steps,
            r.phi_mean,
            100.0 * r.deviation,
            100.0 * r.deviation_stderr,
            100.0 * r.exact,
            100.0 * r.paper,
            100.0 * r.reference,
            100.0 * r.tolerance,
            r.verdict.word()
        );
    }
    t
}

fn write(out: &Path, report: &Fig1Report) -> Result<(), ValidateError> {
    create_dir(out)?;
    write_text(out, "fig1.md", &report.table_markdown)?;
    let mut csv = String::from(
        "scheme,entropy,mass,phi,particles,dt,steps,phi_mean,deviation,deviation_stderr,exact,paper,reference,tolerance,pass\n",
    );
    for r in &report.rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.4},{:.6},{:.6},{}",
            r.scheme,
            r.entropy,
            r.mass,
            r.phi,
            r.particles,
            r.dt,
            r.steps,
            r.phi_mean,
            r.deviation,
            r.deviation_stderr,
            r.exact,
            r.paper,
            r.reference,
            r.tolerance,
            r.pass
        );
    }
    write_text(out, "fig1.csv", &csv)?;
    write_text(
        out,
        "fig1.json",
        &serde_json::to_string_pretty(&report.rows).expect("rows serialise"),
    )?;
    for ext in ["svg", "png"] {
        let path = out.join(format!("fig1.{ext}"));
        draw_to(&path, (1200, 520), &Fig1Figure { rows: &report.rows })
            .map_err(ValidateError::Plot)?;
    }
    Ok(())
}

struct Fig1Figure<'a> {
    rows: &'a [Fig1Row],
}

const COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

impl Figure for Fig1Figure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let present: Vec<(&str, &str)> = SCHEMES
            .into_iter()
            .filter(|(s, _)| self.rows.iter().any(|r| r.scheme == *s))
            .collect();
        let panels = root.split_evenly((1, present.len().max(1)));
        for (panel, (scheme, entropy)) in panels.iter().zip(present) {
            let rows: Vec<&Fig1Row> = self.rows.iter().filter(|r| r.scheme == scheme).collect();
            let lo = rows
                .iter()
                .map(|r| {
                    (r.deviation - 2.0 * r.deviation_stderr)
                        .min(r.paper)
                        .min(r.exact)
                })
                .fold(0.0f64, f64::min);
            let hi = rows
                .iter()
                .map(|r| (r.deviation + 2.0 * r.deviation_stderr).max(r.exact))
                .fold(0.0f64, f64::max);
            // Extra room below the data for the legend.
            let pad = 0.1 * (hi - lo).max(0.01);
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{scheme} / {entropy}: variance vs Eq. (31)"),
                    ("sans-serif", 18),
                )
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0.15f64..0.85, 100.0 * (lo - 8.0 * pad)..100.0 * (hi + pad))
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .x_desc("mean solute mass fraction <φ>")
                .y_desc("deviation of variance from Eq. (31) [%]")
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|x| e(&x))?;
            for (k, m) in MASSES.iter().enumerate() {
                let c = COLORS[k];
                let off = (k as f64 - 1.0) * 0.015;
                let mine: Vec<&&Fig1Row> = rows.iter().filter(|r| r.mass == m.mass).collect();
                chart
                    .draw_series(mine.iter().map(|r| {
                        ErrorBar::new_vertical(
                            r.phi + off,
                            100.0 * (r.deviation - r.deviation_stderr),
                            100.0 * r.deviation,
                            100.0 * (r.deviation + r.deviation_stderr),
                            c.filled(),
                            6,
                        )
                    }))
                    .map_err(|x| e(&x))?
                    .label(format!("m = {} measured (±1σ)", m.mass))
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
                chart
                    .draw_series(LineSeries::new(
                        mine.iter().map(|r| (r.phi + off, 100.0 * r.exact)),
                        c.stroke_width(1),
                    ))
                    .map_err(|x| e(&x))?
                    .label(format!("m = {} exact law ({entropy})", m.mass))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
                if scheme == "paper" {
                    chart
                        .draw_series(mine.iter().map(|r| {
                            Cross::new((r.phi + off, 100.0 * r.paper), 5, c.stroke_width(2))
                        }))
                        .map_err(|x| e(&x))?
                        .label(format!("m = {} paper", m.mass))
                        .legend(move |(x, y)| Cross::new((x + 10, y), 5, c.stroke_width(2)));
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerMiddle)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 11))
                .draw()
                .map_err(|x| e(&x))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_subset_of_masses_runs_the_whole_tables_cases_unchanged() {
        for motion in [Fig1Motion::Fixed, Fig1Motion::Moving] {
            let all = table_cases(true, motion, 3, &[]);
            assert_eq!(all.len(), if motion == Fig1Motion::Fixed { 18 } else { 9 });
            for picked in [&[200.0][..], &[25.0, 200.0][..]] {
                let some = table_cases(true, motion, 3, picked);
                let expected: Vec<&TableCase> = all
                    .iter()
                    .filter(|c| picked.contains(&c.mass.mass))
                    .collect();
                assert_eq!(some.len(), expected.len());
                for (s, e) in some.iter().zip(expected) {
                    assert_eq!((&s.label, &s.text), (&e.label, &e.text));
                }
            }
            // Different seeds, different cases: no two rows share a seed line.
            let seeds: std::collections::HashSet<&str> = all
                .iter()
                .filter_map(|c| c.text.lines().find(|l| l.starts_with("seed")))
                .collect();
            assert_eq!(seeds.len(), all.len());
        }
    }
}
