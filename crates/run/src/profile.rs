//! Binned, time-averaged profiles along an axis (`[[profile]]`): particle count, density, φ (with
//! its standard error), velocity and smoothing length per bin, averaged over consecutive windows
//! of production time and written as `profiles/<axis>_<k>.csv`.
//!
//! # What is averaged
//!
//! A [`ProfileAccumulator`] is fed the particle state at every production sample (the cadence of
//! the run's other statistics, `run.sample_every`) together with the production time t of the
//! sample (time since the end of equilibration). Only fluid particles (`Kind::Fluid`) are binned:
//! `bins` equal bins span [0, L] along `axis`, L the box length; a particle outside [0, L]
//! (possible only along a non-periodic axis) counts in the nearest end bin. Per bin and window:
//!
//! - `count`: mean number of particles in the bin per sample (0 for a bin nobody visited);
//! - `density`: mean SPH mass density ρ_i over the particle-samples in the bin;
//! - `phi`: solute mass fraction of the bin, Σ m_i φ_i / Σ m_i over all particle-samples of the
//!   window (the mass-weighted mean; for equal masses, the plain mean). Mass-weighting makes the
//!   profile conservative: Σ_bins M_bin φ_bin is the window's time-averaged total solute;
//! - `phi_stderr`: standard error of `phi` by **batch means** (below);
//! - `vx`, `vy`, `vz`: centre-of-mass velocity of the bin, Σ m_i v_i / Σ m_i (mass-weighted, like
//!   `phi`);
//! - `h`: mean smoothing length over the particle-samples in the bin.
//!
//! A bin that no particle visited during the window has `count` 0 and `nan` in every other
//! column.
//!
//! # Standard error of φ (batch means)
//!
//! The consecutive samples of a window are grouped into batches of equal size b, a power of two
//! chosen as the window fills so that there are always between 10 and 19 complete batches once
//! the window has at least 20 samples (blocks of b samples are merged pairwise whenever 20
//! complete blocks exist, which doubles b). A batch's value is the bin's Σ m φ / Σ m over the
//! samples of the batch (b = 1: the per-sample bin mean). Then
//! `phi_stderr = sd(batch values) / √n_b × √(n_full / n)`, where sd has the n_b − 1 denominator,
//! n_full = n_b·b is the number of samples in complete batches and n the window's samples (the
//! last factor accounts for the fewer than b trailing samples that are in `phi` but in no
//! complete batch). With fewer than 20 samples every batch is one sample: the naive sd/√n of the
//! per-sample bin means. Batches in which the bin was empty are left out; with fewer than two
//! batch values the standard error is `nan`. Batches of ≥ 1/20 of the window absorb correlations
//! shorter than the batch length; for a window much longer than the correlation time of the bin
//! mean this is the usual batch-means estimate.
//!
//! # Windows
//!
//! With `window = W`, window k holds the samples with production time t in (kW, (k+1)W] (up to a
//! relative tolerance of 1e-9·W, so a sample at exactly t = W is the last one of window 0). A
//! window is closed when a sample beyond its end arrives, or at the end of the run; a last window
//! that the run ends inside is marked partial (its end time is then the end of the run). Windows
//! that received no sample (W shorter than the sampling interval) are skipped, so file numbers
//! are the window indices k and may have gaps only then. Without `window`, one window spans the
//! whole production run, [0, t_end].
//!
//! # Files
//!
//! [`write_profiles`] writes, under `profiles/` of the run's output directory, one CSV per window,
//! `<name>_<k>.csv`, and one plot `<name>.svg` / `<name>.png` per profile. The name is the axis
//! letter (`x`, `y`, `z`); when several `[[profile]]` entries share an axis, the first keeps the
//! plain letter and each later one appends `_p<i>`, i its 0-based position among the
//! `[[profile]]` entries (e.g. `z_0.csv` and `z_p1_0.csv`); see [`profile_names`]. Each CSV
//! starts with a `#` comment line giving the window and its production-time span, e.g.
//! `# window 0: t = 0 .. 500 (production time), 500 samples, axis z, 32 bins` (a partial window
//! says `(production time, partial window)`), then the column line [`CSV_COLUMNS`], then one row
//! per bin (x = bin centre). When the fluid has more than one particle mass (multiscale runs),
//! `<name>_<k>_by_mass.csv` beside it has the columns `x,count,count_m<mass>…` (mean number of
//! particles of each mass in the bin per sample, masses in order of first appearance).

use crate::files::{OutputError, create_dir, write_text};
use crate::plot::{Figure, PlotError, axis_range, draw_legend, draw_to};
use mesomix_engine::comm::Comm;
use mesomix_engine::exact::{Tally, TallyReader};
use mesomix_engine::particles::{Kind, Particles};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use mesomix_config::ProfileSpec;

/// Axis letters, by axis index.
pub const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// The column line of every profile CSV (after the `#` header line).
pub const CSV_COLUMNS: &str = "x,count,density,phi,phi_stderr,vx,vy,vz,h";

/// Complete batches kept at least (once a window has 2·MIN_BATCHES samples).
const MIN_BATCHES: usize = 10;

/// Relative tolerance on window boundaries.
const WINDOW_TOL: f64 = 1e-9;

/// Time-averaged values of one bin over one window (see the module docs for the definitions).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileBin {
    /// Bin centre along the axis.
    pub x: f64,
    /// Mean number of fluid particles in the bin per sample.
    pub count: f64,
    /// Mean SPH mass density of the particles in the bin (`nan` if none).
    pub density: f64,
    /// Mass-weighted mean φ (`nan` if none).
    pub phi: f64,
    /// Its standard error by batch means (`nan` if fewer than two batch values).
    pub phi_stderr: f64,
    /// Mass-weighted mean velocity (`nan` if none).
    pub velocity: [f64; 3],
    /// Mean smoothing length (`nan` if none).
    pub h: f64,
}

/// One closed averaging window of a profile.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileWindow {
    /// Window index k (window k spans (kW, (k+1)W] of production time; 0 without a window).
    pub index: usize,
    /// Production time at which the window starts.
    pub start: f64,
    /// Production time at which it ends (the end of the run for a partial window).
    pub end: f64,
    /// Samples averaged.
    pub samples: u64,
    /// True if the run ended inside the window.
    pub partial: bool,
    /// One entry per bin, in increasing x.
    pub bins: Vec<ProfileBin>,
    /// The particle masses seen so far in the run, in order of first appearance.
    pub masses: Vec<f64>,
    /// Per bin, per mass (`masses` order): mean number of fluid particles of that mass in the bin
    /// per sample (fine and coarse particles across a multiscale interface).
    pub count_by_mass: Vec<Vec<f64>>,
}

/// A finished profile: every window of one `[[profile]]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The request.
    pub spec: ProfileSpec,
    /// File stem (`z`, or `z_p1` for a second profile along z; see [`profile_names`]).
    pub name: String,
    /// Box length along the axis (the bins span [0, length]).
    pub length: f64,
    /// Closed windows, in time order.
    pub windows: Vec<ProfileWindow>,
}

/// File stems of a run's profiles, in input order: the axis letter for the first profile along an
/// axis, `<letter>_p<i>` (i the profile's 0-based index in `specs`) for later ones on the same
/// axis.
pub fn profile_names(specs: &[ProfileSpec]) -> Vec<String> {
    specs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let letter = AXIS_NAMES[s.axis.min(2)];
            if specs[..i].iter().any(|o| o.axis == s.axis) {
                format!("{letter}_p{i}")
            } else {
                letter.to_owned()
            }
        })
        .collect()
}

/// A time with at most 10 significant digits (`500`, `0.3`, `1234.5`).
fn fmt_time(t: f64) -> String {
    let rounded: f64 = format!("{t:.9e}").parse().unwrap_or(t);
    format!("{rounded}")
}

/// A CSV value: `nan` for NaN, else 10 significant digits in exponent form.
fn fmt_value(v: f64) -> String {
    if v.is_nan() {
        "nan".to_owned()
    } else {
        format!("{v:.9e}")
    }
}

impl Profile {
    /// File name of a window's CSV: `<name>_<k>.csv`.
    pub fn csv_name(&self, w: &ProfileWindow) -> String {
        format!("{}_{}.csv", self.name, w.index)
    }

    /// The CSV text of one window (header comment, column line, one row per bin).
    pub fn window_csv(&self, w: &ProfileWindow) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# window {}: t = {} .. {} (production time{}), {} samples, axis {}, {} bins",
            w.index,
            fmt_time(w.start),
            fmt_time(w.end),
            if w.partial { ", partial window" } else { "" },
            w.samples,
            AXIS_NAMES[self.spec.axis.min(2)],
            self.spec.bins
        );
        s.push_str(CSV_COLUMNS);
        s.push('\n');
        for b in &w.bins {
            let _ = write!(
                s,
                "{},{},{},{},{},{},{},{},{}",
                fmt_time(b.x),
                fmt_time(b.count),
                fmt_value(b.density),
                fmt_value(b.phi),
                fmt_value(b.phi_stderr),
                fmt_value(b.velocity[0]),
                fmt_value(b.velocity[1]),
                fmt_value(b.velocity[2]),
                fmt_value(b.h)
            );
            s.push('\n');
        }
        s
    }

    /// File name of a window's per-mass counts: `<name>_<k>_by_mass.csv`.
    pub fn counts_csv_name(&self, w: &ProfileWindow) -> String {
        format!("{}_{}_by_mass.csv", self.name, w.index)
    }

    /// The per-mass counts of one window when the fluid has more than one particle mass
    /// (multiscale): the header comment, then `x,count,count_m<mass>…` (mean particles per
    /// sample, masses in order of first appearance); `None` for a single mass.
    pub fn counts_csv(&self, w: &ProfileWindow) -> Option<String> {
        if w.masses.len() < 2 {
            return None;
        }
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# window {}: t = {} .. {} (production time{}), {} samples, axis {}: fluid \
             particles of each mass per bin",
            w.index,
            fmt_time(w.start),
            fmt_time(w.end),
            if w.partial { ", partial window" } else { "" },
            w.samples,
            AXIS_NAMES[self.spec.axis.min(2)],
        );
        s.push_str("x,count");
        for &m in &w.masses {
            let _ = write!(s, ",count_m{}", crate::files::mass_label(m));
        }
        s.push('\n');
        for (b, counts) in w.bins.iter().zip(&w.count_by_mass) {
            let _ = write!(s, "{},{}", fmt_time(b.x), fmt_time(b.count));
            for c in counts {
                let _ = write!(s, ",{}", fmt_time(*c));
            }
            s.push('\n');
        }
        Some(s)
    }
}

/// Per-bin sums over particle-samples.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct BinSums {
    count: u64,
    mass: f64,
    mphi: f64,
    rho: f64,
    h: f64,
    mv: [f64; 3],
}

impl BinSums {
    fn add(&mut self, o: &BinSums) {
        self.count += o.count;
        self.mass += o.mass;
        self.mphi += o.mphi;
        self.rho += o.rho;
        self.h += o.h;
        for k in 0..3 {
            self.mv[k] += o.mv[k];
        }
    }
}

/// Accumulates one [`ProfileSpec`] over a run (see the module docs).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ProfileAccumulator {
    spec: ProfileSpec,
    name: String,
    length: f64,
    /// Index of the window being filled (None before the first sample or after closing one).
    current: Option<usize>,
    samples: u64,
    sums: Vec<BinSums>,
    /// Samples per batch.
    batch_size: u64,
    /// Samples in the batch being filled.
    batch_samples: u64,
    /// (Σ m φ, Σ m) per bin of the batch being filled.
    batch: Vec<[f64; 2]>,
    /// Complete batches.
    batches: Vec<Vec<[f64; 2]>>,
    scratch: Vec<BinSums>,
    windows: Vec<ProfileWindow>,
    /// Masses seen so far, in order of first appearance.
    masses: Vec<f64>,
    /// Per bin, per mass: particle-samples in the current window.
    mass_counts: Vec<Vec<u64>>,
    /// Masses met for the first time by the sample being taken ([`ProfileAccumulator::prepare`]),
    /// joining `masses` when it is added (empty between samples).
    #[serde(skip)]
    incoming: Vec<f64>,
}

impl ProfileAccumulator {
    /// An empty accumulator for `spec`, writing as `name` (see [`profile_names`]), in a box of
    /// length `box_length` along `spec.axis`.
    pub fn new(spec: ProfileSpec, name: impl Into<String>, box_length: f64) -> Self {
        let bins = spec.bins.max(1);
        Self {
            spec,
            name: name.into(),
            length: box_length,
            current: None,
            samples: 0,
            sums: vec![BinSums::default(); bins],
            batch_size: 1,
            batch_samples: 0,
            batch: vec![[0.0; 2]; bins],
            batches: Vec::new(),
            scratch: vec![BinSums::default(); bins],
            masses: Vec::new(),
            mass_counts: vec![Vec::new(); bins],
            windows: Vec::new(),
            incoming: Vec::new(),
        }
    }

    /// What it accumulates.
    pub fn spec(&self) -> &ProfileSpec {
        &self.spec
    }

    /// The windows closed so far.
    pub fn windows(&self) -> &[ProfileWindow] {
        &self.windows
    }

    /// Bin index of a position along the axis.
    fn bin_of(&self, x: f64) -> usize {
        let n = self.sums.len();
        let b = (x / self.length * n as f64).floor();
        if b.is_nan() || b < 0.0 {
            0
        } else {
            (b as usize).min(n - 1)
        }
    }

    /// Window index of production time `t`.
    fn window_of(&self, t: f64) -> usize {
        match self.spec.window {
            Some(w) if w > 0.0 => {
                let k = (t / w - WINDOW_TOL).ceil() - 1.0;
                if k > 0.0 { k as usize } else { 0 }
            }
            _ => 0,
        }
    }

    /// Add one sample: the fluid particles of `ps` at production time `t` (time since the start
    /// of production), in one process. Closes the current window first if `t` lies beyond its
    /// end.
    pub fn sample(&mut self, ps: &Particles, t: f64) {
        let one = mesomix_engine::comm::SingleProcess;
        self.prepare(ps, ps.len(), &one);
        let mut tally = Tally::new();
        self.tally(ps, ps.len(), &mut tally);
        self.add(&mut TallyReader::new(&tally), t);
    }

    /// First of a sample's three parts (then [`ProfileAccumulator::tally`], the reduction and
    /// [`ProfileAccumulator::add`]): learn the particle masses that the first `owned` fluid
    /// particles of `ps` of every rank bring for the first time, in order of their smallest tag
    /// (`mesomix_engine::stats::new_masses`; collective in a decomposed run).
    pub fn prepare(&mut self, ps: &Particles, owned: usize, comm: &dyn Comm) {
        let mut known = self.masses.clone();
        known.extend_from_slice(&self.incoming);
        let new = mesomix_engine::stats::new_masses(ps, owned, &known, comm);
        self.incoming.extend(new);
    }

    /// Open this sample's slots in `tally` and add the fluid particles among the first `owned`
    /// of `ps` (a rank's own) to them: per bin Σ m, Σ m φ, Σ ρ, Σ h, Σ m v (exact sums), the
    /// count and the count of each mass. Summed over the ranks and read back by
    /// [`ProfileAccumulator::add`], the sample of the whole system, the same bits for any
    /// decomposition.
    pub fn tally(&self, ps: &Particles, owned: usize, tally: &mut Tally) {
        let bins = self.bins_len();
        let nm = self.masses.len() + self.incoming.len();
        let s0 = tally.open_sums(7 * bins);
        let c0 = tally.open_counts((1 + nm) * bins);
        for i in 0..owned {
            if ps.kind[i] != Kind::Fluid {
                continue;
            }
            let b = self.bin_of(ps.pos[i][self.spec.axis]);
            let m = ps.mass[i];
            let g = self
                .masses
                .iter()
                .chain(&self.incoming)
                .position(|&x| x == m)
                .expect("prepare met every mass");
            let s = &mut tally.sums[s0 + 7 * b..s0 + 7 * (b + 1)];
            s[0].add(m);
            s[1].add(m * ps.phi[i]);
            s[2].add(ps.rho[i]);
            s[3].add(ps.h[i]);
            for d in 0..3 {
                s[4 + d].add(m * ps.vel[i][d]);
            }
            let c = c0 + (1 + nm) * b;
            tally.counts[c] += 1;
            tally.counts[c + 1 + g] += 1;
        }
    }

    /// Take the sample at production time `t` whose slots [`ProfileAccumulator::tally`]
    /// opened, from the reduced tally. Closes the current window first if `t` lies beyond its
    /// end.
    pub fn add(&mut self, r: &mut TallyReader<'_>, t: f64) {
        let k = self.window_of(t);
        let k = match self.current {
            Some(c) if k > c => {
                let w = self.spec.window.unwrap_or(f64::INFINITY);
                self.close(c as f64 * w, (c + 1) as f64 * w, false);
                k
            }
            Some(c) => c,
            None => k,
        };
        self.current = Some(k);
        let incoming = std::mem::take(&mut self.incoming);
        self.masses.extend(incoming);
        let nm = self.masses.len();

        for s in &mut self.scratch {
            let v: [f64; 7] = std::array::from_fn(|_| r.sum());
            *s = BinSums {
                count: 0,
                mass: v[0],
                mphi: v[1],
                rho: v[2],
                h: v[3],
                mv: [v[4], v[5], v[6]],
            };
        }
        for (s, counts) in self.scratch.iter_mut().zip(&mut self.mass_counts) {
            let c = r.counts(1 + nm);
            s.count = c[0];
            if counts.len() < nm {
                counts.resize(nm, 0);
            }
            for (a, b) in counts.iter_mut().zip(&c[1..]) {
                *a += b;
            }
        }
        for ((tot, s), bt) in self.sums.iter_mut().zip(&self.scratch).zip(&mut self.batch) {
            tot.add(s);
            bt[0] += s.mphi;
            bt[1] += s.mass;
        }
        self.samples += 1;
        self.batch_samples += 1;
        if self.batch_samples == self.batch_size {
            let bins = self.batch.len();
            let full = std::mem::replace(&mut self.batch, vec![[0.0; 2]; bins]);
            self.batches.push(full);
            self.batch_samples = 0;
            if self.batches.len() == 2 * MIN_BATCHES {
                let merged = self
                    .batches
                    .chunks(2)
                    .map(|pair| {
                        pair[0]
                            .iter()
                            .zip(&pair[1])
                            .map(|(a, b)| [a[0] + b[0], a[1] + b[1]])
                            .collect()
                    })
                    .collect();
                self.batches = merged;
                self.batch_size *= 2;
            }
        }
    }

    /// Close the current window as [start, end] and reset the sums.
    fn close(&mut self, start: f64, end: f64, partial: bool) {
        let Some(index) = self.current.take() else {
            return;
        };
        let n = self.bins_len();
        let width = self.length / n as f64;
        let samples = self.samples;
        let full_samples = self.batches.len() as u64 * self.batch_size;
        let bins = (0..n)
            .map(|b| {
                let s = &self.sums[b];
                let x = (b as f64 + 0.5) * width;
                let count = s.count as f64 / samples.max(1) as f64;
                if s.count == 0 {
                    return ProfileBin {
                        x,
                        count,
                        density: f64::NAN,
                        phi: f64::NAN,
                        phi_stderr: f64::NAN,
                        velocity: [f64::NAN; 3],
                        h: f64::NAN,
                    };
                }
                let values: Vec<f64> = self
                    .batches
                    .iter()
                    .filter(|bt| bt[b][1] > 0.0)
                    .map(|bt| bt[b][0] / bt[b][1])
                    .collect();
                let phi_stderr =
                    batch_stderr(&values) * (full_samples as f64 / samples.max(1) as f64).sqrt();
                ProfileBin {
                    x,
                    count,
                    density: s.rho / s.count as f64,
                    phi: s.mphi / s.mass,
                    phi_stderr,
                    velocity: std::array::from_fn(|d| s.mv[d] / s.mass),
                    h: s.h / s.count as f64,
                }
            })
            .collect();
        let nm = self.masses.len();
        let count_by_mass = self
            .mass_counts
            .iter()
            .map(|c| {
                (0..nm)
                    .map(|g| c.get(g).copied().unwrap_or(0) as f64 / samples.max(1) as f64)
                    .collect()
            })
            .collect();
        if samples > 0 {
            self.windows.push(ProfileWindow {
                index,
                start,
                end,
                samples,
                partial,
                bins,
                masses: self.masses.clone(),
                count_by_mass,
            });
        }
        for c in &mut self.mass_counts {
            c.clear();
        }
        self.samples = 0;
        for s in &mut self.sums {
            *s = BinSums::default();
        }
        for bt in &mut self.batch {
            *bt = [0.0; 2];
        }
        self.batch_size = 1;
        self.batch_samples = 0;
        self.batches.clear();
    }

    fn bins_len(&self) -> usize {
        self.sums.len()
    }

    /// Close the last window at production time `t_end` (the end of the run) and return the
    /// finished profile. The last window is partial if `t_end` is before its end; without a
    /// window length the single window spans [0, t_end].
    pub fn finish(mut self, t_end: f64) -> Profile {
        if let Some(c) = self.current {
            match self.spec.window {
                Some(w) if w > 0.0 => {
                    let end = (c + 1) as f64 * w;
                    let partial = t_end < end - WINDOW_TOL * w;
                    self.close(c as f64 * w, if partial { t_end } else { end }, partial);
                }
                _ => self.close(0.0, t_end, false),
            }
        }
        Profile {
            spec: self.spec,
            name: self.name,
            length: self.length,
            windows: self.windows,
        }
    }
}

/// Standard error of the mean of `values` (batch values): sd (n − 1 denominator) / √n; `nan`
/// for fewer than two values.
pub fn batch_stderr(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return f64::NAN;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (var / n as f64).sqrt()
}

/// Write every window of every profile as `dir/profiles/<name>_<k>.csv` and a plot per profile
/// as `dir/profiles/<name>.svg` and `.png`. Returns the paths written (nothing, and no
/// `profiles/` directory, if `profiles` is empty).
pub fn write_profiles(dir: &Path, profiles: &[Profile]) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    if profiles.is_empty() {
        return Ok(written);
    }
    let sub = dir.join("profiles");
    create_dir(&sub)?;
    for p in profiles {
        for w in &p.windows {
            written.push(write_text(&sub, &p.csv_name(w), &p.window_csv(w))?);
            if let Some(text) = p.counts_csv(w) {
                written.push(write_text(&sub, &p.counts_csv_name(w), &text)?);
            }
        }
        if p.windows.is_empty() {
            continue;
        }
        for ext in ["svg", "png"] {
            let path = sub.join(format!("{}.{ext}", p.name));
            draw_to(&path, (900, 1100), &ProfileFigure { profile: p }).map_err(|e| {
                OutputError {
                    path: path.clone(),
                    source: std::io::Error::other(e),
                }
            })?;
            written.push(path);
        }
    }
    Ok(written)
}

// ----- plot -----

struct ProfileFigure<'a> {
    profile: &'a Profile,
}

/// One curve of a panel.
struct Curve {
    points: Vec<(f64, f64)>,
    /// Error half-widths, per point (φ panel).
    err: Option<Vec<f64>>,
    color: RGBColor,
    /// Dash pattern (length, gap) in pixels; None: solid.
    dash: Option<(u32, u32)>,
    label: Option<String>,
}

/// Colour of window `k` of `n`: blue (first) to red (last).
fn window_color(k: usize, n: usize) -> RGBColor {
    let f = if n > 1 {
        k as f64 / (n - 1) as f64
    } else {
        0.0
    };
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    RGBColor(mix(31, 214), mix(119, 39), mix(180, 40))
}

/// Finite y range of the curves (with error bars), padded; never empty.
fn y_range(curves: &[Curve]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in curves {
        for (k, &(_, y)) in c.points.iter().enumerate() {
            let e = c
                .err
                .as_ref()
                .map_or(0.0, |e| if e[k].is_finite() { e[k] } else { 0.0 });
            if y.is_finite() {
                lo = lo.min(y - e);
                hi = hi.max(y + e);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    axis_range(lo, hi, (0.05, 0.12))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    length: f64,
    curves: &[Curve],
) -> Result<(), PlotError> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (lo, hi) = y_range(curves);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..length, lo..hi)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|x| e(&x))?;
    for c in curves {
        let color = c.color;
        let pts: Vec<(f64, f64)> = c
            .points
            .iter()
            .copied()
            .filter(|p| p.1.is_finite())
            .collect();
        let anno = match c.dash {
            None => chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(|x| e(&x))?,
            Some((len, gap)) => chart
                .draw_series(DashedLineSeries::new(
                    pts.clone(),
                    len,
                    gap,
                    color.stroke_width(2),
                ))
                .map_err(|x| e(&x))?,
        };
        if let Some(label) = &c.label {
            let dash = c.dash;
            anno.label(label.as_str()).legend(move |(x, y)| {
                let style = color.stroke_width(2);
                match dash {
                    None => PathElement::new(vec![(x, y), (x + 20, y)], style),
                    Some(_) => PathElement::new(vec![(x, y), (x + 8, y)], style),
                }
            });
        }
        if let Some(err) = &c.err {
            chart
                .draw_series(
                    c.points
                        .iter()
                        .zip(err)
                        .filter(|((_, y), s)| y.is_finite() && s.is_finite())
                        .map(|(&(x, y), &s)| {
                            ErrorBar::new_vertical(x, y - s, y, y + s, color.filled(), 5)
                        }),
                )
                .map_err(|x| e(&x))?;
        }
    }
    if curves.iter().any(|c| c.label.is_some()) {
        draw_legend(&mut chart)?;
    }
    Ok(())
}

impl Figure for ProfileFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let p = self.profile;
        let axis = AXIS_NAMES[p.spec.axis.min(2)];
        let n = p.windows.len();
        // Label at most ~8 windows in the legend.
        let every = n.div_ceil(8).max(1);
        let label = |k: usize, w: &ProfileWindow| {
            (k.is_multiple_of(every) || k + 1 == n).then(|| {
                format!(
                    "t = {} .. {}{}",
                    fmt_time(w.start),
                    fmt_time(w.end),
                    if w.partial { " (partial)" } else { "" }
                )
            })
        };
        let panels = root.split_evenly((3, 1));
        let x_desc = format!("{axis} (bin centre)");

        let phi: Vec<Curve> = p
            .windows
            .iter()
            .enumerate()
            .map(|(k, w)| Curve {
                points: w.bins.iter().map(|b| (b.x, b.phi)).collect(),
                err: Some(w.bins.iter().map(|b| b.phi_stderr).collect()),
                color: window_color(k, n),
                dash: None,
                label: label(k, w),
            })
            .collect();
        draw_panel(
            &panels[0],
            &format!("profile along {axis}: φ per window (±1 standard error)"),
            &x_desc,
            "solute mass fraction φ",
            p.length,
            &phi,
        )?;

        // Velocity: the components that are not negligible against the largest one.
        let vmax: [f64; 3] = std::array::from_fn(|d| {
            p.windows
                .iter()
                .flat_map(|w| w.bins.iter().map(move |b| b.velocity[d].abs()))
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max)
        });
        let top = vmax.iter().cloned().fold(0.0, f64::max);
        let comps: Vec<usize> = if top > 0.0 {
            (0..3).filter(|&d| vmax[d] >= 0.1 * top).collect()
        } else {
            vec![0]
        };
        let dashes = [None, Some((8, 5)), Some((2, 4))];
        let names = ["vx", "vy", "vz"];
        let mut vel = Vec::new();
        for (j, &d) in comps.iter().enumerate() {
            for (k, w) in p.windows.iter().enumerate() {
                vel.push(Curve {
                    points: w.bins.iter().map(|b| (b.x, b.velocity[d])).collect(),
                    err: None,
                    color: window_color(k, n),
                    dash: dashes[j],
                    label: (k + 1 == n)
                        .then(|| format!("{} ({})", names[d], ["solid", "dashed", "dotted"][j])),
                });
            }
        }
        let comp_names: Vec<&str> = comps.iter().map(|&d| names[d]).collect();
        draw_panel(
            &panels[1],
            &format!(
                "mass-weighted velocity {} per window",
                comp_names.join(", ")
            ),
            &x_desc,
            "velocity",
            p.length,
            &vel,
        )?;

        let rho: Vec<Curve> = p
            .windows
            .iter()
            .enumerate()
            .map(|(k, w)| Curve {
                points: w.bins.iter().map(|b| (b.x, b.density)).collect(),
                err: None,
                color: window_color(k, n),
                dash: None,
                label: None,
            })
            .collect();
        draw_panel(
            &panels[2],
            "mean SPH mass density per window",
            &x_desc,
            "density ρ",
            p.length,
            &rho,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mesomix_engine::particles::NewParticle;

    fn particle(kind: Kind, z: f64, mass: f64, phi: f64) -> NewParticle {
        NewParticle {
            kind,
            pos: [0.5, 0.5, z],
            vel: [z, 2.0 * z, -1.0],
            mass,
            phi,
            h: 0.1 * z,
            group: 0,
        }
    }

    fn spec(window: Option<f64>) -> ProfileSpec {
        ProfileSpec {
            axis: 2,
            bins: 4,
            window,
        }
    }

    /// Four bins over z ∈ [0, 4]: two fluid particles in bin 0, one in bin 2, a wall particle in
    /// bin 3 (ignored), bin 1 and 3 empty.
    fn particles() -> Particles {
        let mut ps = Particles::new();
        ps.push(particle(Kind::Fluid, 0.25, 1.0, 0.2));
        ps.push(particle(Kind::Fluid, 0.75, 3.0, 0.6));
        ps.push(particle(Kind::Fluid, 2.5, 2.0, 0.4));
        ps.push(particle(Kind::Wall, 3.5, 5.0, 1.0));
        ps.rho = vec![0.8, 1.0, 0.9, 7.0];
        ps
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
    }

    #[test]
    fn names_suffix_later_profiles_on_the_same_axis() {
        let s = |axis| ProfileSpec {
            axis,
            bins: 4,
            window: None,
        };
        assert_eq!(
            profile_names(&[s(2), s(0), s(2), s(2)]),
            ["z", "x", "z_p2", "z_p3"]
        );
    }

    /// A sample tallied in two parts (two ranks' particles) and merged gives the bits of the
    /// sample of all particles at once: the sums are exact.
    #[test]
    fn a_sample_in_parts_is_the_sample_of_the_whole() {
        let ps = particles();
        let mut whole = ProfileAccumulator::new(spec(None), "z", 4.0);
        whole.sample(&ps, 1.0);
        let mut parts = ProfileAccumulator::new(spec(None), "z", 4.0);
        parts.prepare(&ps, ps.len(), &mesomix_engine::comm::SingleProcess);
        let mut rest = Particles::new();
        for i in [3, 2] {
            rest.push(particle(ps.kind[i], ps.pos[i][2], ps.mass[i], ps.phi[i]));
        }
        rest.rho = vec![ps.rho[3], ps.rho[2]];
        let (mut a, mut b) = (Tally::new(), Tally::new());
        parts.tally(&ps, 2, &mut a);
        parts.tally(&rest, 2, &mut b);
        a.merge(&b);
        parts.add(&mut TallyReader::new(&a), 1.0);
        let (w, p) = (whole.finish(1.0), parts.finish(1.0));
        assert_eq!(format!("{:?}", w.windows), format!("{:?}", p.windows));
    }

    #[test]
    fn bins_fluid_particles_with_counts_means_and_nan_bins() {
        let mut acc = ProfileAccumulator::new(spec(None), "z", 4.0);
        let ps = particles();
        acc.sample(&ps, 1.0);
        acc.sample(&ps, 2.0);
        let p = acc.finish(2.0);
        assert_eq!(p.windows.len(), 1);
        let w = &p.windows[0];
        assert_eq!((w.index, w.samples, w.partial), (0, 2, false));
        assert_eq!((w.start, w.end), (0.0, 2.0));
        let b = &w.bins;
        assert_eq!(b.len(), 4);
        let xs: Vec<f64> = b.iter().map(|b| b.x).collect();
        assert_eq!(xs, [0.5, 1.5, 2.5, 3.5]);
        assert_eq!(b[0].count, 2.0);
        assert_eq!(b[2].count, 1.0);
        // Mass-weighted φ and velocity, plain mean ρ and h.
        assert!(close(b[0].phi, (1.0 * 0.2 + 3.0 * 0.6) / 4.0));
        assert!(close(b[0].velocity[0], (0.25 + 3.0 * 0.75) / 4.0));
        assert!(close(b[0].velocity[1], 2.0 * (0.25 + 3.0 * 0.75) / 4.0));
        assert!(close(b[0].velocity[2], -1.0));
        assert!(close(b[0].density, 0.9));
        assert!(close(b[0].h, 0.05));
        assert!(close(b[2].phi, 0.4));
        assert!(close(b[2].density, 0.9));
        // Identical samples: zero spread.
        assert_eq!(b[0].phi_stderr, 0.0);
        // Bin 1 was never visited; bin 3 only by a wall particle.
        for e in [&b[1], &b[3]] {
            assert_eq!(e.count, 0.0);
            assert!(e.density.is_nan() && e.phi.is_nan() && e.phi_stderr.is_nan());
            assert!(e.velocity.iter().all(|v| v.is_nan()) && e.h.is_nan());
        }
    }

    #[test]
    fn counts_per_mass_and_their_csv_columns() {
        // particles(): masses 1 and 3 in bin 0, mass 2 in bin 2 (the wall's mass 5 is ignored).
        let mut acc = ProfileAccumulator::new(spec(None), "z", 4.0);
        let ps = particles();
        acc.sample(&ps, 1.0);
        let mut fewer = ps.clone();
        fewer.swap_remove(1); // drop the mass-3 particle for the second sample
        acc.sample(&fewer, 2.0);
        let p = acc.finish(2.0);
        let w = &p.windows[0];
        assert_eq!(w.masses, [1.0, 3.0, 2.0]);
        assert_eq!(w.count_by_mass[0], [1.0, 0.5, 0.0]);
        assert_eq!(w.count_by_mass[2], [0.0, 0.0, 1.0]);
        for (b, c) in w.bins.iter().zip(&w.count_by_mass) {
            assert_eq!(b.count, c.iter().sum::<f64>());
        }
        assert_eq!(p.counts_csv_name(w), "z_0_by_mass.csv");
        let csv = p.counts_csv(w).unwrap();
        let mut lines = csv.lines().skip(1);
        assert_eq!(lines.next(), Some("x,count,count_m1,count_m3,count_m2"));
        assert_eq!(lines.next(), Some("0.5,1.5,1,0.5,0"));
        // The contract CSV keeps its columns.
        assert_eq!(p.window_csv(w).lines().nth(1), Some(CSV_COLUMNS));
        // One mass: no per-mass file.
        let mut acc = ProfileAccumulator::new(spec(None), "z", 4.0);
        let mut one = Particles::new();
        one.push(particle(Kind::Fluid, 0.25, 1.0, 0.2));
        acc.sample(&one, 1.0);
        let p = acc.finish(1.0);
        assert!(p.counts_csv(&p.windows[0]).is_none());
    }

    #[test]
    fn positions_at_the_box_edges_go_to_the_end_bins() {
        let mut ps = Particles::new();
        ps.push(particle(Kind::Fluid, 0.0, 1.0, 0.5));
        ps.push(particle(Kind::Fluid, 4.0, 1.0, 0.5));
        ps.push(particle(Kind::Fluid, -0.1, 1.0, 0.5));
        ps.push(particle(Kind::Fluid, 1.0, 1.0, 0.5));
        ps.rho = vec![1.0; 4];
        let mut acc = ProfileAccumulator::new(spec(None), "z", 4.0);
        acc.sample(&ps, 1.0);
        let p = acc.finish(1.0);
        let counts: Vec<f64> = p.windows[0].bins.iter().map(|b| b.count).collect();
        assert_eq!(counts, [2.0, 1.0, 0.0, 1.0]);
    }

    /// One particle in bin 0 whose φ follows `phis`, one sample each at t = 1, 2, …
    fn phi_series(phis: &[f64], window: Option<f64>) -> Profile {
        let mut acc = ProfileAccumulator::new(spec(window), "z", 4.0);
        let mut ps = Particles::new();
        ps.push(particle(Kind::Fluid, 0.5, 2.0, 0.0));
        ps.rho = vec![1.0];
        for (k, &phi) in phis.iter().enumerate() {
            ps.phi[0] = phi;
            acc.sample(&ps, (k + 1) as f64);
        }
        acc.finish(phis.len() as f64)
    }

    fn sd_over_sqrt_n(v: &[f64]) -> f64 {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
    }

    #[test]
    fn stderr_is_naive_below_twenty_samples() {
        let phis = [0.1, 0.4, 0.2, 0.35, 0.3];
        let p = phi_series(&phis, None);
        let b = &p.windows[0].bins[0];
        assert!(close(b.phi, 1.35 / 5.0));
        assert!(close(b.phi_stderr, sd_over_sqrt_n(&phis)));
        // One sample: no spread estimate.
        let p = phi_series(&[0.3], None);
        assert!(p.windows[0].bins[0].phi_stderr.is_nan());
        assert_eq!(p.windows[0].bins[0].phi, 0.3);
    }

    fn phis_n(n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| 0.5 + 0.3 * ((k * k) as f64 * 0.37).sin())
            .collect()
    }

    #[test]
    fn stderr_uses_batch_means_of_consecutive_samples() {
        // 40 samples → 10 batches of 4.
        let phis: Vec<f64> = (0..40)
            .map(|k| 0.5 + 0.3 * ((k * k) as f64 * 0.37).sin())
            .collect();
        let p = phi_series(&phis, None);
        let b = &p.windows[0].bins[0];
        let batches: Vec<f64> = phis
            .chunks(4)
            .map(|c| c.iter().sum::<f64>() / 4.0)
            .collect();
        assert!(close(b.phi, phis.iter().sum::<f64>() / 40.0));
        assert!(close(b.phi_stderr, sd_over_sqrt_n(&batches)));
        // 43 samples: the same 10 batches of 4, 3 trailing samples, scaled by √(40/43).
        let phis: Vec<f64> = (0..43)
            .map(|k| 0.5 + 0.3 * ((k * k) as f64 * 0.37).sin())
            .collect();
        let p = phi_series(&phis, None);
        let b = &p.windows[0].bins[0];
        let batches: Vec<f64> = phis[..40]
            .chunks(4)
            .map(|c| c.iter().sum::<f64>() / 4.0)
            .collect();
        assert!(close(b.phi, phis.iter().sum::<f64>() / 43.0));
        assert!(close(
            b.phi_stderr,
            sd_over_sqrt_n(&batches) * (40.0f64 / 43.0).sqrt()
        ));
        // 44 samples: 11 batches of 4, none trailing.
        let p = phi_series(&phis_n(44), None);
        let batches: Vec<f64> = phis_n(44)
            .chunks(4)
            .map(|c| c.iter().sum::<f64>() / 4.0)
            .collect();
        assert_eq!(batches.len(), 11);
        assert!(close(
            p.windows[0].bins[0].phi_stderr,
            sd_over_sqrt_n(&batches)
        ));
    }

    #[test]
    fn windows_close_at_multiples_and_the_last_is_partial() {
        // Samples at t = 1..=11, window 4: (0, 4], (4, 8], (8, 12] (partial, ends at 11).
        let phis: Vec<f64> = (0..11).map(|k| k as f64 / 20.0).collect();
        let p = phi_series(&phis, Some(4.0));
        let w = &p.windows;
        assert_eq!(w.len(), 3);
        let spans: Vec<(usize, f64, f64, u64, bool)> = w
            .iter()
            .map(|w| (w.index, w.start, w.end, w.samples, w.partial))
            .collect();
        assert_eq!(
            spans,
            [
                (0, 0.0, 4.0, 4, false),
                (1, 4.0, 8.0, 4, false),
                (2, 8.0, 11.0, 3, true)
            ]
        );
        // Window 1 averages the samples at t = 5..=8.
        assert!(close(w[1].bins[0].phi, (4.0 + 5.0 + 6.0 + 7.0) / 80.0));
        // A run that ends exactly at a multiple: the last window is complete.
        let p = phi_series(&phis[..8], Some(4.0));
        assert_eq!(p.windows.len(), 2);
        assert!(!p.windows[1].partial);
        assert_eq!(p.windows[1].end, 8.0);
    }

    #[test]
    fn window_boundaries_tolerate_round_off() {
        // t = 3 × 0.1 is 0.30000000000000004: still in window 0 of length 0.3.
        let mut acc = ProfileAccumulator::new(spec(Some(0.3)), "z", 4.0);
        let ps = particles();
        for k in 1..=6 {
            acc.sample(&ps, k as f64 * 0.1);
        }
        let p = acc.finish(0.6000000000000001);
        let s: Vec<u64> = p.windows.iter().map(|w| w.samples).collect();
        assert_eq!(s, [3, 3]);
        assert!(!p.windows[1].partial);
    }

    #[test]
    fn csv_has_the_header_comment_and_the_columns() {
        let mut acc = ProfileAccumulator::new(spec(Some(500.0)), "z", 4.0);
        let ps = particles();
        for k in 1..=700 {
            acc.sample(&ps, k as f64);
        }
        let p = acc.finish(700.0);
        assert_eq!(p.windows.len(), 2);
        assert_eq!(p.csv_name(&p.windows[1]), "z_1.csv");
        let text = p.window_csv(&p.windows[0]);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "# window 0: t = 0 .. 500 (production time), 500 samples, axis z, 4 bins"
        );
        assert_eq!(lines[1], "x,count,density,phi,phi_stderr,vx,vy,vz,h");
        assert_eq!(lines.len(), 2 + 4);
        let row: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(row.len(), 9);
        assert_eq!((row[0], row[1]), ("0.5", "2"));
        assert!(close(row[3].parse::<f64>().unwrap(), 0.5));
        assert_eq!(lines[3], "1.5,0,nan,nan,nan,nan,nan,nan,nan");
        let text = p.window_csv(&p.windows[1]);
        assert!(text.starts_with(
            "# window 1: t = 500 .. 700 (production time, partial window), 200 samples, axis z, 4 bins\n"
        ));
    }

    #[test]
    fn writes_csvs_and_plots() {
        let dir = tempfile::tempdir().unwrap();
        let mut accs: Vec<ProfileAccumulator> = profile_names(&[spec(Some(2.0)), spec(None)])
            .into_iter()
            .zip([spec(Some(2.0)), spec(None)])
            .map(|(n, s)| ProfileAccumulator::new(s, n, 4.0))
            .collect();
        let mut ps = particles();
        for k in 1..=5 {
            ps.phi[0] = 0.1 * k as f64;
            for a in &mut accs {
                a.sample(&ps, k as f64);
            }
        }
        let profiles: Vec<Profile> = accs.into_iter().map(|a| a.finish(5.0)).collect();
        let written = write_profiles(dir.path(), &profiles).unwrap();
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            // particles() has three masses: per-mass counts beside every window.
            [
                "z_0.csv",
                "z_0_by_mass.csv",
                "z_1.csv",
                "z_1_by_mass.csv",
                "z_2.csv",
                "z_2_by_mass.csv",
                "z.svg",
                "z.png",
                "z_p1_0.csv",
                "z_p1_0_by_mass.csv",
                "z_p1.svg",
                "z_p1.png"
            ]
        );
        for p in &written {
            assert!(p.starts_with(dir.path().join("profiles")));
            assert!(std::fs::metadata(p).unwrap().len() > 0);
        }
        assert!(write_profiles(dir.path(), &[]).unwrap().is_empty());
    }
}
