//! Multiscale diffusion between walls (paper Sec. VI; issue #5):
//! `mesomix validate multiscale-diffusion`.
//!
//! Box W × W × 200, periodic in x and y. Fine particles (m = 100, a = 5, h = 6) fill
//! 20 < z < 100 above a fine wall (z < 20, four layers); coarse ones (m = 200, a = 6.25, h = 7.5)
//! fill 100 < z < 181.25 below a coarse wall (three layers, 184.375 … 196.875). The cell-centred
//! coarse lattice (the paper's 8 × 8 × 16 in z > 100) puts its last fluid layer at 178.125 and
//! its first wall layer at 184.375, so the upper wall plane is their midpoint 181.25, not the
//! paper's 180: the fluid spans L = 161.25 and the exact series is evaluated with that L. One
//! interface centred at z = 100, zones 3 + 3 + 3, fine below; h_i = 1.2 ν_i^(−1/3); moving
//! particles, `generic`/`binomial`, D = 1, k_BT = 1, ρ = 0.8, p_b = 0, Δt = 0.05. The comparison
//! with the exact series, the steady state, the equilibrium next to the walls and the step across
//! the interface are the shared harness of [`super::diffusion`]; bins are 5 wide on the fine side
//! and 6.25 on the coarse side (one lattice spacing), with an edge on the interface.
//!
//! Cost: the same fluid all fine (the `diffusion-walls` geometry, fluid 20 < z < 180, with the
//! same model and variable h) and the multiscale set-up are timed on one thread after melting,
//! in alternating blocks of 10 time units so that a changing machine load affects both alike:
//! particles, wall time per step, and the speed-up.

use crate::diffusion::{Band, DiffusionFigure, DiffusionReport, Setup, WALL};
use crate::walls::{Resolution, channel_text, run_text, wall_case_head};
use crate::{ValidateError, advance, run_jobs, start, write_report};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// How long `validate multiscale-diffusion` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Length {
    /// Targets t = 500, 1000, 2000, 5000; steady state averaged over 1000.
    Full,
    /// Targets t = 500, 1000; steady state averaged over 400 (minutes).
    Quick,
    /// Target t = 20 only, everything short (seconds; for tests: checks the plumbing and the
    /// early profile, not the acceptance).
    Smoke,
}

/// Options of `validate multiscale-diffusion`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultiscaleDiffusionOptions {
    /// Transverse box size W, a multiple of 25 (both lattices fit; the paper: 50).
    pub width: f64,
    /// Independent replicas (≥ 2).
    pub replicas: usize,
    /// Run length.
    pub length: Length,
    /// `[[interface]] split_placement`: "boltzmann" (the default) or "paper".
    pub placement: &'static str,
    /// `smoothing.grad_h` (both set-ups): the grad-h pressure force.
    pub grad_h: bool,
    /// `smoothing.fixed_point_iterations` (both set-ups; `None`: the configuration's default).
    pub fixed_point_iterations: Option<u32>,
    /// Independent sample: replica k runs seed k + 10⁶ × `seed` (0: the runs of
    /// docs/validation.md).
    pub seed: u64,
}

/// Timing of one set-up.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Cost {
    /// "multiscale" or "all fine".
    pub case: String,
    /// Fluid particles (mean over the timed steps).
    pub fluid_particles: f64,
    /// Wall particles.
    pub wall_particles: usize,
    /// Wall-clock seconds per step (one thread).
    pub seconds_per_step: f64,
    /// (fluid + wall particles) × steps / seconds.
    pub particle_steps_per_second: f64,
}

/// The cost comparison.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct CostReport {
    /// Steps timed (after the melting steps).
    pub steps: u64,
    /// Melting steps before the timing.
    #[serde(default)]
    pub warm: u64,
    /// The multiscale set-up.
    pub multiscale: Cost,
    /// The same fluid, all fine.
    pub all_fine: Cost,
    /// All-fine seconds per step / multiscale seconds per step.
    pub speedup: f64,
}

/// Result of `validate multiscale-diffusion`.
#[derive(Debug, Clone, Serialize)]
pub struct MultiscaleDiffusionReport {
    /// The comparison with the exact series.
    pub diffusion: DiffusionReport,
    /// The cost comparison with the all-fine run.
    pub cost: CostReport,
    /// The comparison passes (the cost is not judged).
    pub pass: bool,
    /// Markdown.
    #[serde(skip)]
    pub table_markdown: String,
}

/// Lattice spacings and masses of the two resolutions.
const A_FINE: f64 = 5.0;
const A_COARSE: f64 = 6.25;
/// Interface centre.
const Z_INTERFACE: f64 = 100.0;
/// Upper wall plane of the coarse lattice (see the module doc).
const Z_TOP: f64 = Z_INTERFACE + 13.0 * A_COARSE;
/// Time step (c Δt/h = 0.04 at h = 6).
const DT: f64 = 0.05;
/// The model of both set-ups (`[concentration]` and `[smoothing]`).
fn model_text(o: &MultiscaleDiffusionOptions) -> String {
    format!(
        "[concentration]\nscheme = \"generic\"\nentropy = \"binomial\"\n[smoothing]\nvariable = true\nh0 = 1.2\ngrad_h = {}\n{}",
        o.grad_h,
        crate::multiscale::rounds_line(o.fixed_point_iterations)
    )
}

/// Config text of the Sec. VI multiscale set-up (walls at (φ_lower, φ_upper)); lattice 3 is the
/// upper wall.
fn sec6_text(w: f64, walls: (f64, f64), o: &MultiscaleDiffusionOptions, run: &str) -> String {
    let (placement, model) = (o.placement, model_text(o));
    let n = (w / A_FINE).round() as usize;
    let nc = (w / A_COARSE).round() as usize;
    let (lo, hi) = walls;
    let head = wall_case_head(w, 200.0, 1.0, 0.0, 0.0);
    format!(
        r#"{head}{model}
[[lattice]]
kind = "wall"
lo = [0.0, 0.0, 0.0]
hi = [{w}, {w}, {WALL}]
cells = [{n}, {n}, 4]
mass = 100.0
phi = {lo}
[[lattice]]
lo = [0.0, 0.0, {WALL}]
hi = [{w}, {w}, {Z_INTERFACE}]
cells = [{n}, {n}, 16]
mass = 100.0
phi = 0.4
velocity = "thermal"
[[lattice]]
lo = [0.0, 0.0, {Z_INTERFACE}]
hi = [{w}, {w}, {Z_TOP}]
cells = [{nc}, {nc}, 13]
mass = 200.0
phi = 0.4
velocity = "thermal"
[[lattice]]
kind = "wall"
lo = [0.0, 0.0, {Z_TOP}]
hi = [{w}, {w}, 200.0]
cells = [{nc}, {nc}, 3]
mass = 200.0
phi = {hi}
[[interface]]
axis = "z"
center = {Z_INTERFACE}
widths = [3.0, 3.0, 3.0]
fine_side = "below"
fine_mass = 100.0
split = 2
split_placement = "{placement}"
{run}"#
    )
}

/// Config text of the same fluid all fine (fluid 20 < z < 180).
fn all_fine_text(w: f64, walls: (f64, f64), o: &MultiscaleDiffusionOptions, run: &str) -> String {
    let model = model_text(o);
    channel_text(
        Resolution::FINE,
        w,
        160.0,
        1.0,
        walls,
        0.0,
        0.0,
        0.0,
        &model,
        run,
    )
}

/// Time the set-ups of `cases` on the calling thread: `warm` steps each, then `steps` timed steps
/// each, in alternating blocks of `block` steps (so that a changing load of the machine affects
/// all of them alike). Each case's configuration plans at least `warm + steps` steps; the time is
/// that of `Run::advance`, the runner's bookkeeping included.
fn time_cases(
    cases: &[(&str, String)],
    warm: u64,
    steps: u64,
    block: u64,
) -> Result<Vec<Cost>, ValidateError> {
    let mut runs = Vec::new();
    for (case, text) in cases {
        let cfg = super::case_config(case, text)?;
        let mut run = start(case, &cfg, |_| {})?;
        advance(&mut run, case, warm, &mut |_, _| {})?;
        runs.push(run);
    }
    let mut secs = vec![0.0; cases.len()];
    let mut fluid = vec![0.0; cases.len()];
    let mut done = 0;
    while done < steps {
        let n = block.min(steps - done);
        for (k, run) in runs.iter_mut().enumerate() {
            let t0 = std::time::Instant::now();
            advance(run, cases[k].0, n, &mut |_, _| {})?;
            secs[k] += t0.elapsed().as_secs_f64();
            fluid[k] += n as f64 * run.sim().particles().fluid_indices().count() as f64;
        }
        done += n;
    }
    Ok(runs
        .iter()
        .enumerate()
        .map(|(k, run)| {
            let ps = run.sim().particles();
            let walls = ps.len() - ps.fluid_indices().count();
            let fluid = fluid[k] / steps as f64;
            Cost {
                case: cases[k].0.to_owned(),
                fluid_particles: fluid,
                wall_particles: walls,
                seconds_per_step: secs[k] / steps as f64,
                particle_steps_per_second: (fluid + walls as f64) * steps as f64 / secs[k],
            }
        })
        .collect())
}

/// Build the Sec. VI set-up of `o` and hand it to `f` (the run and `--replot` share it).
fn with_setup<T>(
    o: &MultiscaleDiffusionOptions,
    f: impl FnOnce(&Setup, usize) -> T,
) -> Result<T, ValidateError> {
    let w = o.width;
    if !(w >= 25.0 && (w / 25.0).fract() == 0.0) {
        return Err(ValidateError::Config {
            case: "multiscale-diffusion".into(),
            message: format!(
                "--width {w}: must be a multiple of 25 (5 and 6.25, both lattice spacings, divide it)"
            ),
        });
    }
    let text = |walls: (f64, f64), run: &str| sec6_text(w, walls, o, run);
    let (targets, t_eq, t_pre, t_relax, t_steady) = match o.length {
        Length::Full => (
            vec![500.0, 1000.0, 2000.0, 5000.0],
            400.0,
            100.0,
            200.0,
            1000.0,
        ),
        // The quick equilibrium run as long as the full one: sampled over 100–200 the lattice's
        // melting heat was still there (T_kin 1.02–1.11 per bin, mean 1.035, at W = 25).
        Length::Quick => (vec![500.0, 1000.0], 400.0, 100.0, 200.0, 400.0),
        Length::Smoke => (vec![20.0], 5.0, 10.0, 5.0, 15.0),
    };
    let l = Z_TOP - WALL;
    let edges: Vec<f64> = (0..16)
        .map(|k| WALL + A_FINE * f64::from(k))
        .chain((0..=13).map(|k| Z_INTERFACE + A_COARSE * f64::from(k)))
        .collect();
    let replicas = o.replicas.max(2);
    let setup = Setup {
        name: "multiscale-diffusion".into(),
        title: format!(
            "Multiscale diffusion between walls (paper Sec. VI): box {w}×{w}×200, fine m = 100 in 20 < z < 100, coarse m = 200 in 100 < z < {Z_TOP} (upper wall plane {Z_TOP}: L = {l}), interface at z = 100 (3 + 3 + 3), h = 1.2 ν^(−1/3), generic/binomial, p_b = 0, {replicas} replicas, Δt = {DT}"
        ),
        text: &text,
        upper_wall: 3,
        lower: WALL,
        l,
        edges,
        moving: true,
        dt: DT,
        dt_eq: DT,
        t_eq,
        t_pre,
        targets,
        t_relax,
        t_steady,
        // The coarse kernel support 2h = 15.
        support: 15.0,
        band: Some(Band {
            center: Z_INTERFACE,
            half_width: 2.0 * A_FINE,
            fine_mass: 100.0,
        }),
    };
    Ok(f(&setup, replicas))
}

/// `mesomix validate multiscale-diffusion`: writes `multiscale_diffusion.{md,json,svg,png}`.
pub fn multiscale_diffusion(
    o: &MultiscaleDiffusionOptions,
    workers: usize,
    out: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<MultiscaleDiffusionReport, ValidateError> {
    let w = o.width;
    let diffusion = with_setup(o, |setup, replicas| {
        setup.run(w, replicas, o.seed, workers, log)
    })??;
    // Cost: both set-ups side by side, one thread each.
    let (t_warm, t_time) = match o.length {
        Length::Full => (100.0, 200.0),
        Length::Quick => (50.0, 100.0),
        Length::Smoke => (2.0, 6.0),
    };
    let (warm, steps) = ((t_warm / DT).round() as u64, (t_time / DT).round() as u64);
    let run = run_text("moving", DT, warm + steps, 77);
    let cases = [
        ("multiscale", sec6_text(w, (0.4, 0.4), o, &run)),
        ("all fine", all_fine_text(w, (0.4, 0.4), o, &run)),
    ];
    // One job (on a one-thread pool), the two set-ups in alternating blocks of 10 time units.
    let block = (10.0 / DT).round() as u64;
    let costs = run_jobs(&[()], 1, &|_| time_cases(&cases, warm, steps, block))?;
    log("multiscale-diffusion: timing done");
    let [multiscale, all_fine]: [Cost; 2] = costs
        .into_iter()
        .next()
        .expect("one job")
        .try_into()
        .expect("two cases");
    let cost = CostReport {
        steps,
        warm,
        speedup: all_fine.seconds_per_step / multiscale.seconds_per_step,
        multiscale,
        all_fine,
    };
    finish(o, diffusion, cost, out)
}

/// `mesomix validate multiscale-diffusion --replot`: judge the run in `out` again from its
/// `multiscale_diffusion.json` (the replicas' measurements and the timing) and rewrite the
/// table and the figure; nothing is run. `o` must be the options of that run.
pub fn replot(
    o: &MultiscaleDiffusionOptions,
    out: &Path,
) -> Result<MultiscaleDiffusionReport, ValidateError> {
    let (json, bad) = crate::read_report(out, "multiscale_diffusion.json")?;
    let diffusion = with_setup(o, |setup, _| {
        setup.rejudge(o.width, &json["diffusion"]["raw"])
    })?
    .map_err(&bad)?;
    let cost: CostReport =
        serde_json::from_value(json["cost"].clone()).map_err(|e| bad(e.to_string()))?;
    finish(o, diffusion, cost, out)
}

/// The table with the cost, the report and its files.
fn finish(
    o: &MultiscaleDiffusionOptions,
    diffusion: DiffusionReport,
    cost: CostReport,
    out: &Path,
) -> Result<MultiscaleDiffusionReport, ValidateError> {
    let (w, steps, warm) = (o.width, cost.steps, cost.warm);
    let mut table = diffusion.table_markdown.clone();
    let _ = writeln!(
        table,
        "\nCost ({steps} steps of Δt = {DT} after {warm} melting steps, one thread, the two set-ups alternating every 10 time units; the all-fine fluid spans 20 < z < 180 on the a = 5 lattice):\n\n\
         | set-up | fluid particles | wall particles | ms per step | particle-steps/s |\n|---|---|---|---|---|"
    );
    for c in [&cost.multiscale, &cost.all_fine] {
        let _ = writeln!(
            table,
            "| {} | {:.0} | {} | {:.2} | {:.3e} |",
            c.case,
            c.fluid_particles,
            c.wall_particles,
            1e3 * c.seconds_per_step,
            c.particle_steps_per_second
        );
    }
    let _ = writeln!(
        table,
        "\nSpeed-up (all fine / multiscale, per step): {:.2}×",
        cost.speedup
    );
    let report = MultiscaleDiffusionReport {
        pass: diffusion.pass,
        diffusion,
        cost,
        table_markdown: table,
    };
    write_report(
        out,
        "multiscale_diffusion",
        &report.table_markdown,
        &report,
        "multiscale_diffusion",
        (900, 900),
        &DiffusionFigure {
            report: &report.diffusion,
            caption: format!(
                "φ(z) between walls (0.4 | 0.6), fine m = 100 | coarse m = 200, W = {w}"
            ),
        },
    )?;
    Ok(report)
}
