//! The diffusion-between-walls harness of the paper's Sec. VI, shared by `diffusion-walls` (one
//! resolution, [`super::walls`]) and `multiscale-diffusion` (fine | coarse across a resolution
//! interface, [`super::multiscale_diffusion`]).
//!
//! Fluid between two walls along z (lower wall plane z = 20, upper plane z = 20 + L), φ = 0.4
//! everywhere; after `t_pre` time units the upper wall is switched to φ = 0.6. The binned φ(z)
//! is compared, at target times after the switch, with the exact series of MODEL §9
//! (D_F = D/ρ, span L), averaged over a window around each target and at the particles' own
//! positions (each particle's deviation φ_i − φ_exact(z_i, t) is binned). Independent replicas
//! (seeds) give the sampling error: the reported *excess* is √(max(0, RMS² − σ²_sampling)), the
//! part of the RMS difference that noise does not explain. A separate steady-state run starts from
//! the linear profile and measures its slope. A separate equilibrium run (both walls at 0.4)
//! compares the φ variance per bin with Eq. (31) (each particle's (φ_i − 0.4)² over Eq. (31) at its
//! own mass, so bins holding two masses are handled) and, for moving particles, the kinetic
//! temperature per bin with k_BT = 1. With a resolution interface ([`Band`]) the step of φ across
//! it is measured: the mean deviation from the exact profile of the coarse particles near the
//! interface minus that of the fine ones (the deviation, not φ itself, so that the local slope of
//! the profile does not enter), with its error from the replica scatter.

use crate::verdict::{
    Check, ErrorSource, Verdict, judge, mean_and_error, over_replicas, pooled_tau,
    scaled_to_scatter, summary,
};
use crate::{ValidateError, advance, case_config, run_jobs, start};
use mesomix_engine::particles::{Kind, Particles};
use mesomix_engine::theory::eq31_variance;
use mesomix_run::plot::{Figure, PlotError, draw_legend};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;
use std::fmt::Write as _;

/// Lower wall plane of the fine walls (four layers of m = 100 particles, 20 thick).
pub const WALL: f64 = 20.0;
/// Reference density ρ_0.
const RHO: f64 = 0.8;
/// φ of the fluid and the lower wall, and the switched upper wall's rise.
const PHI0: f64 = 0.4;
const DPHI: f64 = 0.2;

/// MODEL §9: φ(ξ, t) for the fluid at φ_0 = 0.4 with the upper wall raised to 0.6 at t = 0,
/// ξ = (z − 20)/L, averaged over t ∈ [t0, t1] (t0 = t1: the instantaneous value; t0 = ∞: the
/// linear steady state).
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
    PHI0 + DPHI * xi + 2.0 * DPHI / PI * s
}

/// A resolution interface across which the step of φ is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Interface centre along z.
    pub center: f64,
    /// Particles with |z − center| ≤ half_width are counted, fine ones (mass `fine_mass`) on one
    /// side of the comparison, the others on the other.
    pub half_width: f64,
    /// Mass of the fine particles.
    pub fine_mass: f64,
}

/// Config text of a set-up: walls at (φ_lower, φ_upper), with the `[run]` table appended.
pub type CaseText<'a> = &'a (dyn Fn((f64, f64), &str) -> String + Sync);

/// One diffusion-between-walls set-up: the geometry (as config text) and the schedule.
pub struct Setup<'a> {
    /// Name of the validation (labels, the figure's caption).
    pub name: String,
    /// First line of the table (what was run).
    pub title: String,
    /// The configuration text.
    pub text: CaseText<'a>,
    /// Index of the upper wall's lattice (its φ is switched).
    pub upper_wall: usize,
    /// The lower wall plane ([`WALL`] for the fine walls).
    pub lower: f64,
    /// Fluid span L above the lower wall plane.
    pub l: f64,
    /// Bin edges along z, increasing, from `lower` to `lower` + L.
    pub edges: Vec<f64>,
    /// Moving particles (else a fixed lattice).
    pub moving: bool,
    /// Time step of the transient and steady-state runs.
    pub dt: f64,
    /// Time step and length of the equilibrium run (its second half is sampled).
    pub dt_eq: f64,
    /// See `dt_eq`.
    pub t_eq: f64,
    /// Time at φ = 0.4 before the switch (the start lattice melts).
    pub t_pre: f64,
    /// Target times after the switch.
    pub targets: Vec<f64>,
    /// Steady state: relaxation from the linear profile, then the averaging time.
    pub t_relax: f64,
    /// See `t_relax`.
    pub t_steady: f64,
    /// Bins within this distance of a wall plane are left out of the variance check (the largest
    /// kernel support).
    pub support: f64,
    /// The interface whose step is measured, if any.
    pub band: Option<Band>,
}

/// Window around target t: ±min(0.1 t, 100).
pub fn window(t: f64) -> (f64, f64) {
    let h = (0.1 * t).min(100.0);
    (t - h, t + h)
}

/// One comparison time.
#[derive(Debug, Clone, Serialize)]
pub struct ProfileRow {
    /// Target time after the switch (the window is centred on it); ∞ for the steady state.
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
    /// RMS(measured − exact)/Δφ over the bins.
    pub rms: f64,
    /// RMS sampling error/Δφ.
    pub sampling: f64,
    /// √(max(0, rms² − sampling²)).
    pub excess: f64,
    /// Correlation length of the deviation along z, in bins (the integrated autocorrelation of
    /// the replicas' residuals from their mean across the bins): bins/τ_z independent bins.
    pub tau_z: f64,
    /// The largest excess that passes: √(1 %² + q σ(rms² − sampling²)).
    pub excess_allowed: f64,
    /// The check's verdict (see [`crate::verdict`]).
    pub verdict: Verdict,
    /// Not failed (the verdict is pass or not resolved).
    pub pass: bool,
}

/// The step of φ across a resolution interface at one time.
#[derive(Debug, Clone, Serialize)]
pub struct StepRow {
    /// Target time (∞: steady state).
    pub time: f64,
    /// Fine side: mean φ and mean exact value at the particles' positions.
    pub fine: (f64, f64),
    /// Coarse side: the same.
    pub coarse: (f64, f64),
    /// (coarse − exact) − (fine − exact), mean over replicas.
    pub step: f64,
    /// Its standard error (replica scatter).
    pub stderr: f64,
    /// The largest |step| that passes: 1 % of Δφ + q σ (Student's t, replicas − 1 degrees of
    /// freedom).
    pub allowed: f64,
    /// The check's verdict.
    pub verdict: Verdict,
    /// Not failed.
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
    /// Mean over the bins beyond one support from the walls of the variance deviation, and its
    /// standard error.
    pub variance_mean: (f64, f64),
    /// Mean kinetic temperature over the bins and its standard error (moving).
    pub temperature_mean: (f64, f64),
    /// The replicas' scatter over the within-run error of the variance per bin, pooled over
    /// the judged bins (errors scaled by it where > 1).
    pub variance_scatter_ratio: f64,
    /// The same for the temperature per bin.
    pub temperature_scatter_ratio: f64,
    /// No variance check failed (per bin beyond one support from the walls: |dev| ≤ 1 % + q σ;
    /// their mean: the same with its own σ).
    pub variance_pass: bool,
    /// No temperature check failed (per bin and the mean: |T − 1| ≤ 1 % + q σ; moving).
    pub temperature_pass: bool,
}

/// Result of a diffusion-between-walls validation.
#[derive(Debug, Clone, Serialize)]
pub struct DiffusionReport {
    /// Options echo.
    pub moving: bool,
    /// Transverse width.
    pub width: f64,
    /// Fluid span L between the wall planes.
    pub length: f64,
    /// The lower wall plane.
    pub lower: f64,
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
    /// Step across the resolution interface at each target and at steady state (empty without
    /// an interface).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub interface_steps: Vec<StepRow>,
    /// Interface centre (for the figure).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interface_center: Option<f64>,
    /// Splits and merges per unit time (transient runs, mean over replicas).
    pub splits_merges_per_time: (f64, f64),
    /// Equilibrium next to the walls.
    pub equilibrium: EquilibriumBins,
    /// Wall crossings (all runs together), each reflected by the guard; reported, not judged
    /// (a thermal particle reaches a plane with probability ~e⁻¹⁰).
    pub wall_crossings: u64,
    /// Worst |Σmφ − Σmφ_0 − solute through walls| / Σmφ_0 over the runs.
    pub solute_balance: f64,
    /// Every check with its standard error, bound and verdict (the per-bin equilibrium checks
    /// included), by group.
    pub checks: Vec<Vec<Check>>,
    /// The validation's verdict: fail if any check failed (or a wall was crossed, or solute was
    /// not conserved), not resolved if some check could not be judged, else pass.
    pub verdict: Verdict,
    /// What each replica measured ([`Setup::rejudge`] reads it back).
    pub raw: Vec<Replica>,
    /// Not failed.
    pub pass: bool,
    /// Markdown table.
    #[serde(skip)]
    pub table_markdown: String,
}

/// Per bin: (Σ φ, Σ φ_exact, count).
type BinSums = Vec<(f64, f64, f64)>;
/// Fine and coarse side of the interface band: (Σ φ, Σ φ_exact, count) each.
type BandSums = [(f64, f64, f64); 2];

/// What one replica measured: kept in the report's JSON (`raw`) so that `--replot` judges a
/// run again without running it.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Replica {
    /// Per target window and bin: (Σ φ, Σ φ_exact, count) over the window's samples.
    targets: Vec<BinSums>,
    /// The same for the steady state.
    steady: BinSums,
    /// Per target: the interface band's fine and coarse sums.
    band_targets: Vec<BandSums>,
    /// The same for the steady state.
    band_steady: BandSums,
    /// Per-bin time series of the bin's φ variance / Eq. (31) (equilibrium run), and of T.
    var_series: Vec<Vec<f64>>,
    /// See `var_series`.
    temp_series: Vec<Vec<f64>>,
    /// Wall crossings of the replica's runs.
    crossings: u64,
    /// Worst relative solute balance of its runs.
    balance: f64,
    /// Splits and merges in the transient.
    splits_merges: (u64, u64),
}

impl Setup<'_> {
    fn bins(&self) -> usize {
        self.edges.len() - 1
    }

    fn bin_of(&self, z: f64) -> usize {
        let k = self.edges.partition_point(|&e| e <= z);
        k.clamp(1, self.bins()) - 1
    }

    fn centres(&self) -> Vec<f64> {
        self.edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect()
    }

    fn exact(&self, z: f64, t: f64) -> f64 {
        let xi = ((z - self.lower) / self.l).clamp(0.0, 1.0);
        exact_profile(xi, t, t, self.l)
    }

    /// Add the particles' φ and the exact value at time t (∞: steady) to the bin and band sums.
    fn accumulate(&self, ps: &Particles, t: f64, bins: &mut BinSums, band: &mut BandSums) {
        for i in ps.fluid_indices() {
            let z = ps.pos[i][2];
            let e = self.exact(z, t);
            let b = &mut bins[self.bin_of(z)];
            b.0 += ps.phi[i];
            b.1 += e;
            b.2 += 1.0;
            if let Some(f) = self.band
                && (z - f.center).abs() <= f.half_width
            {
                let s = &mut band[usize::from(ps.mass[i] != f.fine_mass)];
                s.0 += ps.phi[i];
                s.1 += e;
                s.2 += 1.0;
            }
        }
    }

    /// The case's configuration text: walls at φ = `walls`, a run of `steps` steps of `dt`, and
    /// `events` (`[[event]]` tables, or nothing) after the `[run]` table.
    fn text_with_run(
        &self,
        walls: (f64, f64),
        dt: f64,
        steps: u64,
        seed: u64,
        events: &str,
    ) -> String {
        let motion = if self.moving { "moving" } else { "fixed" };
        let run = super::walls::run_text(motion, dt, steps, seed) + events;
        (self.text)(walls, &run)
    }

    fn replica(&self, seed: u64) -> Result<Replica, ValidateError> {
        let label = format!("{} seed {seed}", self.name);
        let nb = self.bins();
        // Equilibrium next to the walls (both at 0.4), sampled over the second half.
        let n_eq = (self.t_eq / self.dt_eq).round() as u64;
        let text = self.text_with_run((PHI0, PHI0), self.dt_eq, n_eq, seed, "");
        let cfg = case_config(&label, &text)?;
        let mut run = start(&label, &cfg, |_| {})?;
        let every_eq = ((1.0 / self.dt_eq).round() as u64).max(1);
        let mut var_series = vec![Vec::new(); nb];
        let mut temp_series = vec![Vec::new(); nb];
        // The state after step k + 1 (k = 0, 1, …) for k ≥ n_eq/2 a multiple of `every_eq`.
        advance(&mut run, &label, n_eq, &mut |sim, done| {
            let Some(k) = done.checked_sub(1) else {
                return;
            };
            if k >= n_eq / 2 && k % every_eq == 0 {
                let ps = sim.particles();
                let mut acc = vec![(0.0, 0.0, 0.0); nb];
                for i in ps.fluid_indices() {
                    let b = self.bin_of(ps.pos[i][2]);
                    let v = ps.vel[i];
                    acc[b].0 += (ps.phi[i] - PHI0).powi(2) / eq31_variance(PHI0, ps.mass[i], 1.0);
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
        })?;
        let mut crossings = run.sim().counters().wall_crossings;
        // Transient: t_pre at φ = 0.4 (the lattice melts when moving), then the switch of the
        // upper wall (an event before step n_pre); t counts from there.
        let dt = self.dt;
        let n_pre = (self.t_pre / dt).round() as u64;
        let ts = &self.targets;
        let t_end = window(*ts.last().expect("targets")).1;
        let n = (t_end / dt).round() as u64;
        let switch = format!(
            "[[event]]\nat_step = {n_pre}\nset = {{ \"lattice.{}.phi\" = {} }}\n",
            self.upper_wall,
            PHI0 + DPHI
        );
        let text = self.text_with_run((PHI0, PHI0), dt, n_pre + n, seed, &switch);
        let cfg = case_config(&label, &text)?;
        let mut run = start(&label, &cfg, |_| {})?;
        let solute0 = run.sim().particles().solute();
        let every = ((1.0 / dt).round() as u64).max(1);
        advance(&mut run, &label, n_pre, &mut |_, _| {})?;
        let c0 = run.sim().counters();
        let mut acc = vec![vec![(0.0, 0.0, 0.0); nb]; ts.len()];
        let mut band = vec![[(0.0, 0.0, 0.0); 2]; ts.len()];
        // The state k = 1, …, n steps after the switch, for k a multiple of `every`.
        advance(&mut run, &label, n, &mut |sim, done| {
            let k = done - n_pre;
            if !k.is_multiple_of(every) {
                return;
            }
            let t = k as f64 * dt;
            for (j, &target) in ts.iter().enumerate() {
                let (t0, t1) = window(target);
                if t >= t0 && t <= t1 {
                    self.accumulate(sim.particles(), t, &mut acc[j], &mut band[j]);
                }
            }
        })?;
        let sim = run.sim();
        let c1 = sim.counters();
        let mut balance =
            (sim.particles().solute() - solute0 - sim.solute_through_walls()).abs() / solute0;
        crossings += c1.wall_crossings;
        // Steady state: start from the linear profile, relax, average.
        let n_relax = (self.t_relax / dt).round() as u64;
        let n_ss = (self.t_steady / dt).round() as u64;
        let text = self.text_with_run((PHI0, PHI0 + DPHI), dt, n_relax + n_ss, seed + 1000, "");
        let cfg = case_config(&label, &text)?;
        let (lower, l) = (self.lower, self.l);
        let mut run = start(&label, &cfg, |ps| {
            for i in 0..ps.len() {
                if ps.kind[i] == Kind::Fluid {
                    ps.phi[i] = PHI0 + DPHI * ((ps.pos[i][2] - lower) / l).clamp(0.0, 1.0);
                }
            }
        })?;
        let solute0 = run.sim().particles().solute();
        let mut steady = vec![(0.0, 0.0, 0.0); nb];
        let mut band_steady = [(0.0, 0.0, 0.0); 2];
        // The state after step k + 1 (k = 0, 1, …) for k ≥ n_relax a multiple of `every`.
        advance(&mut run, &label, n_relax + n_ss, &mut |sim, done| {
            let Some(k) = done.checked_sub(1) else {
                return;
            };
            if k >= n_relax && k % every == 0 {
                self.accumulate(
                    sim.particles(),
                    f64::INFINITY,
                    &mut steady,
                    &mut band_steady,
                );
            }
        })?;
        let sim = run.sim();
        balance = balance
            .max((sim.particles().solute() - solute0 - sim.solute_through_walls()).abs() / solute0);
        crossings += sim.counters().wall_crossings;
        Ok(Replica {
            targets: acc,
            steady,
            band_targets: band,
            band_steady,
            var_series,
            temp_series,
            crossings,
            balance,
            splits_merges: (c1.splits - c0.splits, c1.merges - c0.merges),
        })
    }

    /// Combine per-replica bin sums into a [`ProfileRow`] and its check.
    ///
    /// The check is on D = rms² − sampling², an unbiased estimate of the mean square excess
    /// (E[m_b²] = δ_b² + v_b and E[s_b²] = v_b for the replica mean m_b of bin b and its
    /// squared standard error s_b²): it passes when D ≤ (1 %)² + q σ_D, with
    /// σ_D² = (τ_z/n_b) [2 v̄² (1 + 1/(r − 1)) + 4 max(D, 0) v̄] for r replicas, v̄ the mean of
    /// s_b², and n_b/τ_z the number of independent bins (Var m_b² = 2v² + 4δ²v,
    /// Var s_b² = 2v²/(r − 1); τ_z, the integrated autocorrelation of the residuals along z, is
    /// an upper bound of the Σ ρ² that the correlated bins really need). It must catch an excess
    /// of 2 % of Δφ.
    fn profile_row(&self, time: f64, win: (f64, f64), reps: &[&BinSums]) -> (ProfileRow, Check) {
        let nb = self.bins();
        let r = reps.len() as f64;
        let mut phi = vec![0.0; nb];
        let mut exact = vec![0.0; nb];
        let mut stderr = vec![0.0; nb];
        let devs: Vec<Vec<f64>> = reps
            .iter()
            .map(|a| {
                (0..nb)
                    .map(|b| (a[b].0 - a[b].1) / a[b].2.max(1.0))
                    .collect()
            })
            .collect();
        for b in 0..nb {
            let (mean_dev, err) = over_replicas(&devs.iter().map(|d| d[b]).collect::<Vec<_>>());
            exact[b] = reps.iter().map(|a| a[b].1 / a[b].2.max(1.0)).sum::<f64>() / r;
            phi[b] = exact[b] + mean_dev;
            stderr[b] = err;
        }
        let residuals: Vec<Vec<f64>> = devs
            .iter()
            .map(|d| (0..nb).map(|b| d[b] - (phi[b] - exact[b])).collect())
            .collect();
        let tau_z = pooled_tau(&residuals.iter().map(|v| v.as_slice()).collect::<Vec<_>>());
        let rms2 =
            (0..nb).map(|b| (phi[b] - exact[b]).powi(2)).sum::<f64>() / nb as f64 / (DPHI * DPHI);
        let v = stderr.iter().map(|s| s * s).sum::<f64>() / nb as f64 / (DPHI * DPHI);
        let d = rms2 - v;
        let var_d = tau_z / nb as f64
            * (2.0 * v * v * (1.0 + 1.0 / (r - 1.0).max(1.0)) + 4.0 * d.max(0.0) * v);
        let check = Check::new(
            format!("profile t = {}", time_label(time)),
            d.max(0.0),
            var_d.sqrt(),
            1e-4,
            4e-4,
            ErrorSource::Series,
        );
        let row = ProfileRow {
            time,
            window: win,
            z: self.centres(),
            phi,
            exact,
            stderr,
            rms: rms2.sqrt(),
            sampling: v.sqrt(),
            excess: d.max(0.0).sqrt(),
            tau_z,
            excess_allowed: f64::NAN,
            verdict: Verdict::Unresolved,
            pass: false,
        };
        (row, check)
    }

    /// Run the replicas and compare; `width` is only echoed in the report. Replica k = 1 … r
    /// runs with seed k + 10⁶ × `seed` (its steady-state run with that + 1000), so `seed` = 0
    /// gives the runs of docs/validation.md and every other value an independent sample.
    pub fn run(
        &self,
        width: f64,
        replicas: usize,
        seed: u64,
        workers: usize,
        log: &(dyn Fn(&str) + Sync),
    ) -> Result<DiffusionReport, ValidateError> {
        let seeds: Vec<u64> = (1..=replicas.max(2) as u64)
            .map(|k| k + 1_000_000 * seed)
            .collect();
        let start_time = std::time::Instant::now();
        let reps = run_jobs(&seeds, workers, &|&seed| {
            let r = self.replica(seed)?;
            log(&format!(
                "[{:>6.0} s] {}: replica seed {seed} done",
                start_time.elapsed().as_secs_f64(),
                self.name
            ));
            Ok(r)
        })?;
        Ok(self.judge(width, reps))
    }

    /// Judge an earlier run again from its report's JSON (`raw`: what each replica measured),
    /// without running anything: `--replot`.
    pub fn rejudge(&self, width: f64, raw: &serde_json::Value) -> Result<DiffusionReport, String> {
        let reps: Vec<Replica> = serde_json::from_value(raw.clone()).map_err(|e| {
            format!(
                "the report holds no replica measurements (`raw`; written since issue #22): {e}"
            )
        })?;
        if reps.is_empty() || reps.iter().any(|r| r.targets.len() != self.targets.len()) {
            return Err(format!(
                "the report's replicas do not match this set-up ({} targets expected)",
                self.targets.len()
            ));
        }
        Ok(self.judge(width, reps))
    }

    /// Compare the replicas' measurements with theory and judge every check
    /// ([`crate::verdict`]).
    fn judge(&self, width: f64, reps: Vec<Replica>) -> DiffusionReport {
        let reps = reps.as_slice();
        let nb = self.bins();
        let nrep = reps.len();
        let (mut rows, mut profile_checks): (Vec<ProfileRow>, Vec<Check>) = self
            .targets
            .iter()
            .enumerate()
            .map(|(j, &t)| {
                let per: Vec<&BinSums> = reps.iter().map(|r| &r.targets[j]).collect();
                self.profile_row(t, window(t), &per)
            })
            .unzip();
        let per: Vec<&BinSums> = reps.iter().map(|r| &r.steady).collect();
        let (steady, steady_check) =
            self.profile_row(f64::INFINITY, (self.t_relax, f64::INFINITY), &per);
        rows.push(steady);
        profile_checks.push(steady_check);
        // Slope per replica by least squares over the bins, then mean and standard error.
        let zc = self.centres();
        let slopes: Vec<f64> = reps
            .iter()
            .map(|r| {
                let y: Vec<f64> = r.steady.iter().map(|a| a.0 / a.2.max(1.0)).collect();
                let (mz, my) = (
                    zc.iter().sum::<f64>() / nb as f64,
                    y.iter().sum::<f64>() / nb as f64,
                );
                let sxy: f64 = zc.iter().zip(&y).map(|(z, y)| (z - mz) * (y - my)).sum();
                let sxx: f64 = zc.iter().map(|z| (z - mz).powi(2)).sum();
                sxy / sxx / (DPHI / self.l) - 1.0
            })
            .collect();
        let (mean_slope, slope_err) = over_replicas(&slopes);
        // The slope's and the step's errors are replica scatters: the slow modes that carry them
        // (τ of hundreds of time units) leave too few independent samples in one run.
        let mut slope_check = [Check::new(
            "steady slope",
            mean_slope,
            slope_err,
            0.01,
            0.02,
            ErrorSource::Replicas(nrep),
        )];
        // Step across the interface.
        let step_row = |time: f64, sel: &dyn Fn(&Replica) -> &BandSums| {
            let side = |k: usize| {
                let m = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
                    over_replicas(&reps.iter().map(|r| f(&sel(r)[k])).collect::<Vec<_>>()).0
                };
                (m(&|s| s.0 / s.2.max(1.0)), m(&|s| s.1 / s.2.max(1.0)))
            };
            let steps: Vec<f64> = reps
                .iter()
                .map(|r| {
                    let [f, c] = sel(r);
                    (c.0 - c.1) / c.2.max(1.0) - (f.0 - f.1) / f.2.max(1.0)
                })
                .collect();
            let (s, e) = over_replicas(&steps);
            let check = Check::new(
                format!("interface step t = {}", time_label(time)),
                s / DPHI,
                e / DPHI,
                0.01,
                0.02,
                ErrorSource::Replicas(nrep),
            );
            let row = StepRow {
                time,
                fine: side(0),
                coarse: side(1),
                step: s,
                stderr: e,
                allowed: f64::NAN,
                verdict: Verdict::Unresolved,
                pass: false,
            };
            (row, check)
        };
        let (mut interface_steps, mut step_checks): (Vec<StepRow>, Vec<Check>) =
            if self.band.is_some() {
                self.targets
                    .iter()
                    .enumerate()
                    .map(|(j, &t)| step_row(t, &|r| &r.band_targets[j]))
                    .chain(std::iter::once(step_row(f64::INFINITY, &|r| {
                        &r.band_steady
                    })))
                    .unzip()
            } else {
                (Vec::new(), Vec::new())
            };
        let nr = nrep as f64;
        let (mut eqb, mut eq_checks) = self.equilibrium(reps);
        let wall_crossings: u64 = reps.iter().map(|r| r.crossings).sum();
        let solute_balance = reps.iter().map(|r| r.balance).fold(0.0, f64::max);
        let t_transient = window(*self.targets.last().expect("targets")).1;
        let splits_merges_per_time = (
            reps.iter().map(|r| r.splits_merges.0 as f64).sum::<f64>() / nr / t_transient,
            reps.iter().map(|r| r.splits_merges.1 as f64).sum::<f64>() / nr / t_transient,
        );
        let [var_bins, var_mean, t_bins, t_mean] = &mut eq_checks;
        // Solute is conserved exactly (to rounding): no error, allowance 10⁻¹⁰. Wall crossings
        // are reported, not judged: the walls' repulsion (10 k_BT at the plane) lets a thermal
        // particle reach the plane with probability ~e⁻¹⁰, so a long or wide run has a few, each
        // reflected by the guard (the W = 50 quick run: 2 in 4 replicas).
        let mut conservation = [Check::new(
            "solute balance",
            solute_balance,
            0.0,
            1e-10,
            1e-9,
            ErrorSource::Series,
        )];
        let verdict = judge(&mut [
            &mut profile_checks,
            &mut step_checks,
            &mut slope_check,
            var_bins,
            var_mean,
            t_bins,
            t_mean,
            &mut conservation,
        ]);
        for (row, c) in rows.iter_mut().zip(&profile_checks) {
            row.excess_allowed = c.bound.max(0.0).sqrt();
            row.verdict = c.verdict;
            row.pass = c.verdict != Verdict::Fail;
        }
        for (row, c) in interface_steps.iter_mut().zip(&step_checks) {
            row.allowed = c.bound * DPHI;
            row.verdict = c.verdict;
            row.pass = c.verdict != Verdict::Fail;
        }
        let no_fail = |g: &[Check]| g.iter().all(|c| c.verdict != Verdict::Fail);
        eqb.variance_pass = no_fail(var_bins) && no_fail(var_mean);
        eqb.temperature_pass = no_fail(t_bins) && no_fail(t_mean);
        let steady = rows.pop().expect("the steady row");
        let checks = vec![
            profile_checks,
            step_checks,
            slope_check.to_vec(),
            std::mem::take(var_bins),
            std::mem::take(var_mean),
            std::mem::take(t_bins),
            std::mem::take(t_mean),
            conservation.to_vec(),
        ];
        let mut report = DiffusionReport {
            moving: self.moving,
            width,
            length: self.l,
            lower: self.lower,
            replicas: nrep,
            dt: self.dt,
            rows,
            steady_slope_dev: (mean_slope, slope_err),
            steady,
            interface_steps,
            interface_center: self.band.map(|b| b.center),
            splits_merges_per_time,
            equilibrium: eqb,
            wall_crossings,
            solute_balance,
            checks,
            verdict,
            raw: reps.to_vec(),
            pass: verdict != Verdict::Fail,
            table_markdown: String::new(),
        };
        report.table_markdown = self.table(&report);
        report
    }

    /// The equilibrium per bin: φ variance against Eq. (31) in the bins beyond one support from
    /// the walls, and the kinetic temperature in every bin (moving), each with its within-run
    /// error: the replica's mean of its sample series with a τ_int pooled over the bin and its
    /// three neighbours on each side in every replica ([`pooled_tau`]: one bin's 200 samples
    /// are too few for its own), combined over the replicas, and scaled up to the replicas'
    /// scatter pooled over the bins where that is larger ([`scaled_to_scatter`]: a bin's φ²
    /// carries the box's slow φ modes, which no 200-sample series resolves). Returns the bins
    /// and the checks: [variance per bin, variance mean, T per bin, T mean] (allowance 1 %; a
    /// bin must catch a 15 % variance or 5 % T deviation, the means 3 % and 2 %).
    fn equilibrium(&self, reps: &[Replica]) -> (EquilibriumBins, [Vec<Check>; 4]) {
        let nr = reps.len() as f64;
        let zc = self.centres();
        let nb = zc.len();
        // Per bin: the replicas' means and the combined within-run error.
        let combined = |series: &dyn Fn(&Replica, usize) -> &[f64], b: usize| {
            let near: Vec<&[f64]> = reps
                .iter()
                .flat_map(|r| (b.saturating_sub(3)..(b + 4).min(nb)).map(move |k| series(r, k)))
                .collect();
            let tau = pooled_tau(&near);
            let mut e2 = 0.0;
            let mut means = Vec::new();
            for r in reps {
                let (mean, err) = mean_and_error(series(r, b), tau);
                means.push(mean);
                e2 += err * err / (nr * nr);
            }
            (means, e2.sqrt())
        };
        let mean_of = |m: &[f64]| m.iter().sum::<f64>() / nr;
        let inner: Vec<usize> = (0..nb).filter(|&b| self.inner(zc[b])).collect();
        let var: Vec<(Vec<f64>, f64)> = (0..nb)
            .map(|b| combined(&|r, k| &r.var_series[k], b))
            .collect();
        let (var_err, var_k) = {
            let (m, e): (Vec<Vec<f64>>, Vec<f64>) = inner.iter().map(|&b| var[b].clone()).unzip();
            let (scaled, k) = scaled_to_scatter(&m, &e);
            let mut all: Vec<f64> = var.iter().map(|v| v.1 * k.max(1.0)).collect();
            for (&b, s) in inner.iter().zip(scaled) {
                all[b] = s;
            }
            (all, k)
        };
        let temp: Vec<(Vec<f64>, f64)> = if self.moving {
            (0..nb)
                .map(|b| combined(&|r, k| &r.temp_series[k], b))
                .collect()
        } else {
            Vec::new()
        };
        let (temp_err, temp_k) = {
            let (m, e): (Vec<Vec<f64>>, Vec<f64>) = temp.iter().cloned().unzip();
            scaled_to_scatter(&m, &e)
        };
        let mut eqb = EquilibriumBins {
            z: zc.clone(),
            variance_dev: var.iter().map(|v| mean_of(&v.0) - 1.0).collect(),
            variance_err: var_err,
            temperature: temp.iter().map(|t| mean_of(&t.0)).collect(),
            temperature_err: temp_err,
            variance_mean: (f64::NAN, f64::NAN),
            temperature_mean: (f64::NAN, f64::NAN),
            variance_scatter_ratio: var_k,
            temperature_scatter_ratio: temp_k,
            variance_pass: true,
            temperature_pass: true,
        };
        let mut checks: [Vec<Check>; 4] = Default::default();
        for &b in &inner {
            checks[0].push(Check::new(
                "φ variance per bin",
                eqb.variance_dev[b],
                eqb.variance_err[b],
                0.01,
                0.15,
                ErrorSource::Series,
            ));
        }
        for (t, e) in eqb.temperature.iter().zip(&eqb.temperature_err) {
            checks[2].push(Check::new(
                "T per bin",
                t - 1.0,
                *e,
                0.01,
                0.05,
                ErrorSource::Series,
            ));
        }
        let mean = |g: &[Check]| {
            let n = g.len().max(1) as f64;
            (
                g.iter().map(|c| c.value).sum::<f64>() / n,
                g.iter().map(|c| c.stderr * c.stderr).sum::<f64>().sqrt() / n,
            )
        };
        let (vm, ve) = mean(&checks[0]);
        eqb.variance_mean = (vm, ve);
        checks[1].push(Check::new(
            "φ variance, mean over bins",
            vm,
            ve,
            0.01,
            0.03,
            ErrorSource::Series,
        ));
        if self.moving {
            let (tm, te) = mean(&checks[2]);
            eqb.temperature_mean = (1.0 + tm, te);
            checks[3].push(Check::new(
                "T, mean over bins",
                tm,
                te,
                0.01,
                0.02,
                ErrorSource::Series,
            ));
        }
        (eqb, checks)
    }

    /// More than one support from both wall planes.
    fn inner(&self, z: f64) -> bool {
        z - self.lower > self.support && self.lower + self.l - z > self.support
    }

    fn table(&self, r: &DiffusionReport) -> String {
        let mut table = format!(
            "{}\n\nProfiles: RMS over the bins of the replicas' mean φ − exact, the sampling error (replica scatter per bin, pooled), excess = √(RMS² − sampling²); pass: excess ≤ allowed = √(1 %² + q σ) with σ the error of RMS² − sampling² over the bins/τ_z independent bins\n\n\
             | t after switch | window | RMS(φ − exact)/Δφ | sampling | excess | allowed | τ_z (bins) | verdict |\n|---|---|---|---|---|---|---|---|\n",
            self.title
        );
        for r in r.rows.iter().chain(std::iter::once(&r.steady)) {
            let _ = writeln!(
                table,
                "| {} | {:.0}–{:.0} | {:.3} % | {:.3} % | {:.3} % | {:.3} % | {:.1} | {} |",
                time_label(r.time),
                r.window.0,
                r.window.1,
                100.0 * r.rms,
                100.0 * r.sampling,
                100.0 * r.excess,
                100.0 * r.excess_allowed,
                r.tau_z,
                r.verdict.word()
            );
        }
        let slope = &r.checks[2][0];
        let _ = writeln!(
            table,
            "\nSteady-state slope / (Δφ/L) − 1 = {:+.3} % ± {:.3} % ({} replicas' scatter; allowed ±{:.2} %: {})",
            100.0 * r.steady_slope_dev.0,
            100.0 * r.steady_slope_dev.1,
            r.replicas,
            100.0 * slope.bound,
            slope.verdict.word()
        );
        if let (Some(band), false) = (self.band, r.interface_steps.is_empty()) {
            let _ = writeln!(
                table,
                "\nStep across the interface at z = {}: particles within ±{} of it, mean φ and mean exact φ at their positions per side; step = (coarse − exact) − (fine − exact), error from the replica scatter (pass: |step| ≤ allowed = 1 % of Δφ + q σ, q from Student's t with replicas − 1 degrees of freedom)\n\n\
                 | t after switch | fine ⟨φ⟩ (exact) | coarse ⟨φ⟩ (exact) | step/Δφ | σ/Δφ | allowed | verdict |\n|---|---|---|---|---|---|---|",
                band.center, band.half_width
            );
            for s in &r.interface_steps {
                let _ = writeln!(
                    table,
                    "| {} | {:.4} ({:.4}) | {:.4} ({:.4}) | {:+.2} % | {:.2} % | ±{:.2} % | {} |",
                    time_label(s.time),
                    s.fine.0,
                    s.fine.1,
                    s.coarse.0,
                    s.coarse.1,
                    100.0 * s.step / DPHI,
                    100.0 * s.stderr / DPHI,
                    100.0 * s.allowed / DPHI,
                    s.verdict.word()
                );
            }
        }
        let eqb = &r.equilibrium;
        let nb = self.bins();
        let worst = |g: &[Check]| {
            g.iter()
                .map(|c| (c.value.abs(), c.value.abs() / c.stderr, c.verdict))
                .fold((0.0, 0.0, Verdict::Pass), |a, b| {
                    (f64::max(a.0, b.0), f64::max(a.1, b.1), a.2.and(b.2))
                })
        };
        let (wv, wz, vv) = worst(&r.checks[3]);
        let vmean = &r.checks[4][0];
        let _ = writeln!(
            table,
            "\nEquilibrium (both walls 0.4), within-run errors (τ_int pooled over neighbouring bins, scaled up to the replicas' scatter where larger: ×{:.2} for the variance, ×{:.2} for T): φ variance vs Eq. (31) beyond one support from the walls: mean {:+.2} % ± {:.2} % (allowed ±{:.2} %: {}); per bin worst |dev| = {:.2} %, worst |dev|/σ = {:.1} (allowed 1 % + {:.2} σ: {}); nearest the walls {:+.2} % and {:+.2} % (not judged)",
            eqb.variance_scatter_ratio.max(1.0),
            eqb.temperature_scatter_ratio.max(1.0),
            100.0 * eqb.variance_mean.0,
            100.0 * eqb.variance_mean.1,
            100.0 * vmean.bound,
            vmean.verdict.word(),
            100.0 * wv,
            wz,
            r.checks[3].first().map_or(f64::NAN, |c| c.quantile),
            vv.word(),
            100.0 * eqb.variance_dev[0],
            100.0 * eqb.variance_dev[nb - 1]
        );
        if self.moving {
            let (wt, wtz, tv) = worst(&r.checks[5]);
            let tmean = &r.checks[6][0];
            let _ = writeln!(
                table,
                "Kinetic temperature: mean over bins {:.4} ± {:.4} (allowed 1 ± {:.4}: {}); per bin worst |T − 1| = {:.2} %, worst |T − 1|/σ = {:.1} (allowed 1 % + {:.2} σ: {})",
                eqb.temperature_mean.0,
                eqb.temperature_mean.1,
                tmean.bound,
                tmean.verdict.word(),
                100.0 * wt,
                wtz,
                r.checks[5].first().map_or(f64::NAN, |c| c.quantile),
                tv.word()
            );
        }
        if self.band.is_some() {
            let _ = writeln!(
                table,
                "Splits, merges per unit time (transient): {:.3}, {:.3}",
                r.splits_merges_per_time.0, r.splits_merges_per_time.1
            );
        }
        let _ = writeln!(
            table,
            "Wall crossings: {} (reflected; not judged: the walls' 10 k_BT repulsion lets a thermal particle reach the plane with probability ~e⁻¹⁰); solute balance (Σmφ − Σmφ₀ − through walls)/Σmφ₀ ≤ {:.1e} (must be < 1e-10)",
            r.wall_crossings, r.solute_balance
        );
        let groups: Vec<&[Check]> = r.checks.iter().map(|g| g.as_slice()).collect();
        let _ = writeln!(table, "\n{}", summary(r.verdict, &groups));
        table
    }
}

fn time_label(t: f64) -> String {
    if t.is_finite() {
        format!("{t}")
    } else {
        "steady".into()
    }
}

/// Plot colours.
pub const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(0, 0, 0),
];

/// φ(z) against the exact series at every target and at steady state (top), and the deviation
/// with its error bars (bottom).
pub struct DiffusionFigure<'a> {
    /// What to draw.
    pub report: &'a DiffusionReport,
    /// Caption of the top panel.
    pub caption: String,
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
        let (lower, l) = (self.report.lower, self.report.length);
        let zmax = lower + l;
        let mut chart = ChartBuilder::on(&top)
            .caption(&self.caption, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(lower..zmax, 0.39..0.61)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("z")
            .y_desc("φ")
            .draw()
            .map_err(|x| e(&x))?;
        if let Some(zc) = self.report.interface_center {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(zc, 0.39), (zc, 0.61)],
                    6,
                    4,
                    BLACK.mix(0.5).stroke_width(1),
                ))
                .map_err(|x| e(&x))?
                .label("interface")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        }
        for (k, r) in rows.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let exact: Vec<(f64, f64)> = (0..=400)
                .map(|i| {
                    let xi = i as f64 / 400.0;
                    let v = if r.time.is_finite() {
                        exact_profile(xi, r.window.0, r.window.1, l)
                    } else {
                        PHI0 + DPHI * xi
                    };
                    (lower + l * xi, v)
                })
                .collect();
            chart
                .draw_series(LineSeries::new(exact, c.stroke_width(1)))
                .map_err(|x| e(&x))?
                .label(format!("t = {}", time_label(r.time)))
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
                    .map(|(p, x)| ((p - x) / DPHI).abs() * 100.0)
            })
            .filter(|v| v.is_finite())
            .fold(0.5, f64::max)
            * 1.1;
        let mut dev = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(lower..zmax, -ymax..ymax)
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
                    .map(|(&z, (p, x))| (z, 100.0 * (p - x) / DPHI)),
                c.stroke_width(1),
            ))
            .map_err(|x| e(&x))?;
            dev.draw_series(
                r.z.iter()
                    .zip(&r.stderr)
                    .zip(r.phi.iter().zip(&r.exact))
                    .map(|((&z, &s), (p, x))| {
                        let y = 100.0 * (p - x) / DPHI;
                        let s = 100.0 * s / DPHI;
                        ErrorBar::new_vertical(z, y - s, y, y + s, c, 4)
                    }),
            )
            .map_err(|x| e(&x))?;
        }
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
        // t = ∞ is the linear steady state.
        assert!((exact_profile(0.3, f64::INFINITY, f64::INFINITY, 160.0) - 0.46).abs() < 1e-12);
    }

    #[test]
    fn bins_follow_the_edges_and_clamp_outside() {
        let text = |_: (f64, f64), _: &str| String::new();
        let s = Setup {
            name: "t".into(),
            title: String::new(),
            text: &text,
            upper_wall: 0,
            lower: WALL,
            l: 20.0,
            edges: vec![20.0, 25.0, 30.0, 40.0],
            moving: false,
            dt: 1.0,
            dt_eq: 1.0,
            t_eq: 1.0,
            t_pre: 1.0,
            targets: vec![1.0],
            t_relax: 1.0,
            t_steady: 1.0,
            support: 1.0,
            band: None,
        };
        let got: Vec<usize> = [10.0, 20.0, 24.9, 25.0, 31.0, 40.0, 50.0]
            .iter()
            .map(|&z| s.bin_of(z))
            .collect();
        assert_eq!(got, vec![0, 0, 0, 1, 2, 2, 2]);
        assert_eq!(s.centres(), vec![22.5, 27.5, 35.0]);
    }
}

/// The harness's verdicts on synthetic replicas: noise alone fails at most the family rate,
/// and a real excess fails.
#[cfg(test)]
mod verdict_tests {
    use super::*;
    use crate::verdict::{FAMILY_ALPHA, normals};

    /// A 29-bin set-up like multiscale-diffusion's (moving, no interface).
    fn with_setup<T>(f: impl FnOnce(&Setup) -> T) -> T {
        let text = |_: (f64, f64), _: &str| String::new();
        let s = Setup {
            name: "synthetic".into(),
            title: String::new(),
            text: &text,
            upper_wall: 0,
            lower: WALL,
            l: 145.0,
            edges: (0..=29).map(|k| WALL + 5.0 * f64::from(k)).collect(),
            moving: true,
            dt: 1.0,
            dt_eq: 1.0,
            t_eq: 1.0,
            t_pre: 1.0,
            targets: vec![500.0, 1000.0],
            t_relax: 1.0,
            t_steady: 1.0,
            support: 12.0,
            band: None,
        };
        f(&s)
    }

    /// One replica: bin deviations with standard deviation `sigma` (in units of Δφ) plus
    /// `excess` × a sine along z at the first target; equilibrium series of white noise with
    /// σ = 0.1 (variance ratio) and 0.05 (T) around their true values 1.
    fn replica(s: &Setup, seed: u64, sigma: f64, excess: f64) -> Replica {
        let nb = s.bins();
        let z = normals(seed, 4 * nb + 2 * nb * 200);
        let bins = |k: usize, extra: &dyn Fn(usize) -> f64| -> BinSums {
            (0..nb)
                .map(|b| {
                    let exact = PHI0 + DPHI * b as f64 / nb as f64;
                    let phi = exact + DPHI * (sigma * z[k * nb + b] + extra(b));
                    (25.0 * phi, 25.0 * exact, 25.0)
                })
                .collect()
        };
        let wave = |b: usize| excess * 2f64.sqrt() * (std::f64::consts::PI * b as f64 / 7.0).sin();
        let series = |k: usize, sd: f64| -> Vec<Vec<f64>> {
            (0..nb)
                .map(|b| {
                    (0..200)
                        .map(|i| 1.0 + sd * z[4 * nb + (k * nb + b) * 200 + i])
                        .collect()
                })
                .collect()
        };
        Replica {
            targets: vec![bins(0, &wave), bins(1, &|_| 0.0)],
            steady: bins(2, &|_| 0.0),
            band_targets: vec![[(0.0, 0.0, 1.0); 2]; 2],
            band_steady: [(0.0, 0.0, 1.0); 2],
            var_series: series(0, 0.1),
            temp_series: series(1, 0.05),
            crossings: 0,
            balance: 0.0,
            splits_merges: (0, 0),
        }
    }

    #[test]
    fn noise_alone_fails_at_most_the_family_rate_and_an_excess_fails() {
        with_setup(|s| {
            // 300 validations of 4 replicas with bin noise 0.5 % of Δφ and no excess: the
            // binomial σ of the failure rate is 1.3 % at 5 %.
            let trials = 300;
            let fails = (0..trials)
                .filter(|&t| {
                    let reps: Vec<Replica> = (0..4)
                        .map(|k| replica(s, 1000 * t + k, 0.005, 0.0))
                        .collect();
                    s.judge(25.0, reps).verdict == Verdict::Fail
                })
                .count();
            let rate = fails as f64 / trials as f64;
            assert!(rate <= FAMILY_ALPHA + 3.0 * 0.013, "false failures {rate}");
            // An RMS excess of 3 % of Δφ at t = 500 (three times the allowance) fails.
            let reps: Vec<Replica> = (0..4).map(|k| replica(s, 7 + k, 0.005, 0.03)).collect();
            let r = s.judge(25.0, reps);
            assert_eq!(r.rows[0].verdict, Verdict::Fail, "{}", r.table_markdown);
            assert_eq!(r.rows[1].verdict, Verdict::Pass, "{}", r.table_markdown);
            // With 2 replicas and bin noise of 3 % of Δφ (a sampling error of 2.1 %) a profile
            // is not resolved: its bound exceeds the 2 % excess the check must catch.
            let reps: Vec<Replica> = (0..2).map(|k| replica(s, 9 + k, 0.03, 0.0)).collect();
            let r = s.judge(25.0, reps);
            assert_eq!(
                r.rows[1].verdict,
                Verdict::Unresolved,
                "{}",
                r.table_markdown
            );
        });
    }
}
