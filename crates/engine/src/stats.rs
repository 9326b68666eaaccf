//! Accumulators of φ statistics per mass group, with block averages for sampling errors.
//!
//! Writers and analyzers read the state and never change it. A group is the set of fluid particles
//! of one mass (compared with exact bit equality, as masses are copied, never recomputed).

use crate::comm::Comm;
use crate::exact::{Tally, TallyReader};
use crate::particles::{Kind, Particles};

/// The fluid masses among the first `owned` particles of every rank that are not in `known`,
/// in the order of their smallest tag: the order in which a sweep over the whole system in tag
/// order meets them (masses compared with bit equality). Collective in a decomposed run (one
/// `any`, and a gather only when some rank met a new mass).
pub fn new_masses(particles: &Particles, owned: usize, known: &[f64], comm: &dyn Comm) -> Vec<f64> {
    // (mass, smallest tag) of the masses new here.
    let mut found: Vec<(f64, u64)> = Vec::new();
    for i in 0..owned {
        let m = particles.mass[i];
        if particles.kind[i] != Kind::Fluid || known.contains(&m) {
            continue;
        }
        let tag = particles.tag[i];
        match found.iter_mut().find(|f| f.0 == m) {
            Some(f) => f.1 = f.1.min(tag),
            None => found.push((m, tag)),
        }
    }
    if comm.ranks() > 1 && comm.any(!found.is_empty()) {
        let bytes = found
            .iter()
            .flat_map(|(m, t)| m.to_le_bytes().into_iter().chain(t.to_le_bytes()))
            .collect();
        let mut all: Vec<(f64, u64)> = Vec::new();
        for from in comm.all_gather(bytes) {
            for rec in from.chunks_exact(16) {
                let m = f64::from_le_bytes(rec[..8].try_into().expect("8 bytes"));
                let t = u64::from_le_bytes(rec[8..].try_into().expect("8 bytes"));
                match all.iter_mut().find(|f| f.0 == m) {
                    Some(f) => f.1 = f.1.min(t),
                    None => all.push((m, t)),
                }
            }
        }
        found = all;
    }
    found.sort_by_key(|f| f.1);
    found.into_iter().map(|f| f.0).collect()
}

/// What a [`Series`] holds per entry: a value that can be added and divided (a scalar, or the
/// pair (mean φ, mean φ²) of a group).
pub trait SeriesEntry: Copy + Default {
    /// `self + other`, component by component.
    fn plus(self, other: Self) -> Self;
    /// `self / w`, component by component.
    fn over(self, w: f64) -> Self;
    /// `0.5 × self`, component by component.
    fn half(self) -> Self;
}

impl SeriesEntry for f64 {
    fn plus(self, other: Self) -> Self {
        self + other
    }
    fn over(self, w: f64) -> Self {
        self / w
    }
    fn half(self) -> Self {
        0.5 * self
    }
}

impl SeriesEntry for (f64, f64) {
    fn plus(self, other: Self) -> Self {
        (self.0 + other.0, self.1 + other.1)
    }
    fn over(self, w: f64) -> Self {
        (self.0 / w, self.1 / w)
    }
    fn half(self) -> Self {
        (0.5 * self.0, 0.5 * self.1)
    }
}

/// A time series of per-sample values, kept at bounded memory by merging neighbouring entries
/// pairwise (doubling the bin width) whenever it reaches [`Series::CAP`] entries: each entry is
/// the mean of `width` consecutive samples (a block average), the last partial block is held
/// apart until it fills.
#[derive(Debug, Clone, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Series<T> {
    /// Per bin: the mean of the bin's samples.
    bins: Vec<T>,
    /// Samples per bin (a power of two; 0 before the first sample).
    width: usize,
    /// Partial bin being filled: sum and count.
    open: (T, usize),
}

impl<T: SeriesEntry> Series<T> {
    /// Entries at which the bins are merged pairwise.
    pub const CAP: usize = 1 << 16;

    /// Add one sample.
    pub fn push(&mut self, x: T) {
        if self.width == 0 {
            self.width = 1;
        }
        self.open.0 = self.open.0.plus(x);
        self.open.1 += 1;
        if self.open.1 == self.width {
            self.bins.push(self.open.0.over(self.width as f64));
            self.open = (T::default(), 0);
            if self.bins.len() == Self::CAP {
                self.bins = self
                    .bins
                    .chunks_exact(2)
                    .map(|c| c[0].plus(c[1]).half())
                    .collect();
                self.width *= 2;
            }
        }
    }

    /// The closed bins, oldest first (each the mean of [`Series::width`] samples).
    pub fn bins(&self) -> &[T] {
        &self.bins
    }

    /// Samples per bin.
    pub fn width(&self) -> usize {
        self.width.max(1)
    }
}

/// The mean of a series with its standard error from the integrated autocorrelation time
/// ([`correlated_stderr`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Mean over the closed bins.
    pub mean: f64,
    /// Its standard error (NaN with fewer than 8 bins).
    pub stderr: f64,
    /// τ_int in samples (bins × bin width; NaN with fewer than 8 bins).
    pub tau_samples: f64,
}

/// First half of a series against its second half: a stationary series has |z| ≲ 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    /// The first half's estimate.
    pub first: Estimate,
    /// The second half's estimate.
    pub second: Estimate,
    /// (second − first) / √(σ₁² + σ₂²).
    pub z: f64,
}

impl Series<f64> {
    /// Fewest bins per half for [`Series::drift`] to judge (each half's τ_int needs 8).
    pub const DRIFT_MIN_BINS: usize = 16;

    /// The mean over the closed bins with its correlated standard error.
    pub fn estimate(&self) -> Estimate {
        estimate(&self.bins, self.width() as f64)
    }

    /// The first half of the closed bins against the second (an odd last bin left out); `None`
    /// with fewer than [`Series::DRIFT_MIN_BINS`] bins per half, too short to tell.
    pub fn drift(&self) -> Option<Drift> {
        let half = self.bins.len() / 2;
        if half < Self::DRIFT_MIN_BINS {
            return None;
        }
        let w = self.width() as f64;
        let first = estimate(&self.bins[..half], w);
        let second = estimate(&self.bins[half..2 * half], w);
        let sigma = first.stderr.hypot(second.stderr);
        let z = if sigma > 0.0 {
            (second.mean - first.mean) / sigma
        } else if second.mean == first.mean {
            0.0
        } else {
            f64::INFINITY.copysign(second.mean - first.mean)
        };
        Some(Drift { first, second, z })
    }
}

/// The [`Estimate`] of block means `x` of `width` samples each.
fn estimate(x: &[f64], width: f64) -> Estimate {
    let mean = if x.is_empty() {
        f64::NAN
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    };
    let (stderr, tau) = correlated_stderr(x);
    Estimate {
        mean,
        stderr,
        tau_samples: tau * width,
    }
}

/// The deviations x − x̄ of a series from its mean.
pub fn deviations(x: &[f64]) -> Vec<f64> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    x.iter().map(|v| v - mean).collect()
}

/// The autocovariance at lag `k` of deviations `d` from the mean, Σ_t d_t d_{t+k} / n (the
/// biased estimate, which keeps the sequence positive definite); `k` < n.
pub fn autocovariance(d: &[f64], k: usize) -> f64 {
    let n = d.len();
    d[..n - k]
        .iter()
        .zip(&d[k..])
        .map(|(a, b)| a * b)
        .sum::<f64>()
        / n as f64
}

/// Standard error of the mean of a correlated series, with its integrated autocorrelation time
/// τ_int = 1 + 2 Σ_k ρ(k) estimated with Sokal's automatic window (sum up to the first lag
/// M ≥ 6 τ_int(M)). Returns (standard error, τ_int in entries). For fewer than 8 entries the
/// error is NaN.
pub fn correlated_stderr(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n < 8 {
        return (f64::NAN, f64::NAN);
    }
    let d = deviations(x);
    let c0 = d.iter().map(|v| v * v).sum::<f64>() / n as f64;
    if c0 <= 0.0 {
        return (0.0, 1.0);
    }
    let mut tau = 1.0;
    for k in 1..n / 2 {
        let ck = autocovariance(&d, k);
        tau += 2.0 * ck / c0;
        if k as f64 >= 6.0 * tau {
            break;
        }
    }
    let tau = tau.max(1.0);
    ((c0 * tau / n as f64).sqrt(), tau)
}

/// The standard error of the mean of one correlated series, with what it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesError {
    /// Standard error of the mean.
    pub stderr: f64,
    /// Integrated autocorrelation time τ_int, in entries (≥ 1).
    pub tau: f64,
    /// Effective degrees of freedom of the error's own estimate, ν = n/(2M + 1) for a sum to lag
    /// M (Madras & Sokal, J. Stat. Phys. 50, 109 (1988): var(τ̂)/τ² ≈ 2(2M + 1)/n, so the
    /// estimated variance of the mean scatters like a χ²_ν/ν). A check |x̄ − μ| ≤ q σ̂ is
    /// calibrated with Student's t(ν) for q.
    pub dof: f64,
}

/// Standard error of the mean of a correlated series from Geyer's initial monotone sequence
/// (Geyer, Stat. Sci. 7, 473 (1992)): with autocovariances γ(k), the pair sums Γ_m = γ(2m) +
/// γ(2m + 1) are summed while positive, each capped by the one before (for a reversible process
/// they are positive and decreasing), and var(x̄) = C/n with C = 2 Σ Γ_m − γ(0), the sum over
/// lags |k| ≤ M, with Wolff's correction for the mean's subtraction. Returns (standard error,
/// τ_int in entries), τ_int = C/γ(0) ≥ 1; NaN for fewer than 8 entries.
/// [`monotone_sequence_error`] (which this calls) also gives the error's degrees of freedom.
///
/// Unlike the fixed window of [`correlated_stderr`] (lag M ≥ 6 τ_int) it keeps summing as long
/// as the correlation stays positive, so a slow tail of small weight behind a fast decay is
/// followed instead of cut, and its estimate scatters about half as much on the same series.
/// Used for the variance of φ over a mass group, where the window's cut was measured to matter
/// (Fig. 1 case 2 at m = 200: docs/validation.md, the seed table).
pub fn monotone_sequence_stderr(x: &[f64]) -> (f64, f64) {
    let e = monotone_sequence_error(x);
    (e.stderr, e.tau)
}

/// The whole estimate behind [`monotone_sequence_stderr`]: σ and τ_int with Wolff's correction
/// for the mean's subtraction, and the error's degrees of freedom ([`SeriesError::dof`]).
///
/// Each γ̂(k) about the sample mean is low by ≈ var(x̄) = C/n, so the sum over the 2M + 1 lags is
/// low by (2M + 1) C/n: C is estimated as Ĉ (1 + (2M + 1)/n) (Wolff, Comput. Phys. Commun. 156,
/// 143 (2004), Eq. (49)). On AR(1) series of the quick Fig. 1 runs' shape (n = 5000, τ_int =
/// 136: ν ≈ 12) the uncorrected var(x̄) is 0.95 of the truth, the corrected 1.07–1.11 (the
/// adaptive stop has a bias of its own); a check at the normal quantile fails 1.6× its rate at
/// 5 % and 3.3× at 0.28 %, one at Student's t(ν) with the corrected σ 1.0× and 0.7× (the test
/// `short_correlated_series_judged_at_their_dof_fail_at_the_promised_rate` in
/// `mesomix_validate::verdict`; docs/validation.md).
/// The lags are summed directly, O(n M) for a stop at lag M (the stop is a few τ_int for a
/// stationary series, n/2 at most). The sum is [`monotone_pair_sum`], which
/// `mesomix_validate::verdict::pooled_tau` also uses on the mean ρ(k) of several series.
pub fn monotone_sequence_error(x: &[f64]) -> SeriesError {
    let n = x.len();
    if n < 8 {
        return SeriesError {
            stderr: f64::NAN,
            tau: f64::NAN,
            dof: f64::NAN,
        };
    }
    let d = deviations(x);
    let gamma = |k: usize| autocovariance(&d, k);
    let c0 = gamma(0);
    if c0 <= 0.0 {
        return SeriesError {
            stderr: 0.0,
            tau: 1.0,
            dof: f64::INFINITY,
        };
    }
    // Lags up to n/2: the pairs (2m, 2m + 1) with 2m + 1 < n/2.
    let (sum, pairs) = monotone_pair_sum_counted((n / 2) / 2, gamma);
    let lags = (2 * pairs.max(1) - 1) as f64;
    let span = (2.0 * lags + 1.0) / n as f64;
    let tau = ((2.0 * sum - c0) / c0).max(1.0) * (1.0 + span);
    SeriesError {
        stderr: (c0 * tau / n as f64).sqrt(),
        tau,
        dof: 1.0 / span,
    }
}

/// Geyer's initial monotone sum of a correlation sequence `f` (autocovariances or
/// autocorrelations by lag): Σ_m Γ_m over the first `pairs` pairs Γ_m = f(2m) + f(2m + 1), up to
/// the first Γ_m ≤ 0, each capped by the one before (non-increasing).
pub fn monotone_pair_sum(pairs: usize, f: impl Fn(usize) -> f64) -> f64 {
    monotone_pair_sum_counted(pairs, f).0
}

/// [`monotone_pair_sum`] and the number of pairs it summed.
fn monotone_pair_sum_counted(pairs: usize, f: impl Fn(usize) -> f64) -> (f64, usize) {
    let mut sum = 0.0;
    let mut cap = f64::INFINITY;
    for m in 0..pairs {
        let pair = f(2 * m) + f(2 * m + 1);
        if pair <= 0.0 {
            return (sum, m);
        }
        cap = cap.min(pair);
        sum += cap;
    }
    (sum, pairs)
}

/// A fixed-range histogram.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Histogram {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Counts per bin.
    pub counts: Vec<u64>,
    /// Samples that fell outside [lo, hi).
    pub outside: u64,
}

impl Histogram {
    /// An empty histogram with `bins` bins over [lo, hi).
    pub fn new(lo: f64, hi: f64, bins: usize) -> Self {
        Self {
            lo,
            hi,
            counts: vec![0; bins.max(1)],
            outside: 0,
        }
    }

    /// Add one value.
    pub fn add(&mut self, x: f64) {
        match self.bin(x) {
            Some(b) => self.counts[b] += 1,
            None => self.outside += 1,
        }
    }

    /// The bin of `x` (`None`: outside [lo, hi), or NaN).
    pub fn bin(&self, x: f64) -> Option<usize> {
        let b = ((x - self.lo) / (self.hi - self.lo) * self.counts.len() as f64).floor();
        (b >= 0.0 && (b as usize) < self.counts.len()).then_some(b as usize)
    }

    /// Bin width.
    pub fn width(&self) -> f64 {
        (self.hi - self.lo) / self.counts.len() as f64
    }

    /// Centre of bin `k`.
    pub fn center(&self, k: usize) -> f64 {
        self.lo + (k as f64 + 0.5) * self.width()
    }

    /// Probability density of bin `k` (normalised by all samples, inside and outside).
    pub fn density(&self, k: usize) -> f64 {
        let total = self.counts.iter().sum::<u64>() + self.outside;
        if total == 0 {
            0.0
        } else {
            self.counts[k] as f64 / (total as f64 * self.width())
        }
    }
}

/// φ statistics of one mass group.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GroupAccumulator {
    /// Particle mass of the group.
    pub mass: f64,
    series: Series<(f64, f64)>,
    /// Histogram of φ over all samples.
    pub histogram: Histogram,
    last_count: usize,
}

/// Final statistics of one group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupResult {
    /// Particle mass.
    pub mass: f64,
    /// Particles in the group (at the last sample).
    pub count: usize,
    /// Mean φ over all samples and particles.
    pub phi_mean: f64,
    /// Standard error of the mean (correlated-series estimate, see [`correlated_stderr`]).
    pub phi_mean_stderr: f64,
    /// ⟨φ²⟩ − ⟨φ⟩² over all samples and particles.
    pub phi_variance: f64,
    /// Standard error of the variance (delta method on the series of per-sample moments, its
    /// correlation summed by [`monotone_sequence_stderr`]).
    pub phi_variance_stderr: f64,
    /// Integrated autocorrelation time of the variance estimator, in samples.
    pub variance_autocorrelation_samples: f64,
    /// Effective degrees of freedom of `phi_variance_stderr` ([`SeriesError::dof`]): judge the
    /// variance with Student's t at this ν.
    pub phi_variance_dof: f64,
    /// The histogram.
    pub histogram: Histogram,
}

/// Per-group φ statistics over a run.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PhiStats {
    /// Groups in order of first appearance of their mass (by tag order at creation).
    pub groups: Vec<GroupAccumulator>,
    taken: u64,
}

impl PhiStats {
    /// Accumulators for the masses present in `particles` (one process); each group's histogram
    /// range comes from `range(mass)` with `bins` bins.
    pub fn new(particles: &Particles, bins: usize, range: impl Fn(f64) -> (f64, f64)) -> Self {
        let masses = new_masses(particles, particles.len(), &[], &crate::comm::SingleProcess);
        Self::with_masses(&masses, bins, range)
    }

    /// Accumulators for the groups of `masses`, in that order (a decomposed run: the masses of
    /// every rank, [`new_masses`]).
    pub fn with_masses(masses: &[f64], bins: usize, range: impl Fn(f64) -> (f64, f64)) -> Self {
        let groups = masses
            .iter()
            .map(|&mass| {
                let (lo, hi) = range(mass);
                GroupAccumulator {
                    mass,
                    series: Series::default(),
                    histogram: Histogram::new(lo, hi, bins),
                    last_count: 0,
                }
            })
            .collect();
        Self { groups, taken: 0 }
    }

    /// Record one sample of every fluid particle's φ (one process).
    pub fn sample(&mut self, particles: &Particles) {
        let mut tally = Tally::new();
        self.tally(particles, particles.len(), &mut tally);
        self.add(&mut TallyReader::new(&tally));
    }

    /// Open this sample's slots in `tally` and add the first `owned` particles of `particles`
    /// (a rank's own; ghosts are stored after them) to them: per group Σφ, Σφ², the count and
    /// the histogram's counts. Summed over the ranks ([`crate::comm::Comm::sum_tally`]) and read
    /// back by [`PhiStats::add`], it is the sample of the whole system, the same bits for any
    /// decomposition.
    pub fn tally(&self, particles: &Particles, owned: usize, tally: &mut Tally) {
        let bins = |g: &GroupAccumulator| g.histogram.counts.len() + 1;
        let sums = tally.open_sums(2 * self.groups.len());
        let counts = tally.open_counts(self.groups.iter().map(|g| 1 + bins(g)).sum());
        let mut first_count = Vec::with_capacity(self.groups.len());
        let mut at = counts;
        for g in &self.groups {
            first_count.push(at);
            at += 1 + bins(g);
        }
        for i in 0..owned {
            if particles.kind[i] != Kind::Fluid {
                continue;
            }
            let m = particles.mass[i];
            let Some(k) = self.groups.iter().position(|g| g.mass == m) else {
                continue;
            };
            let phi = particles.phi[i];
            tally.sums[sums + 2 * k].add(phi);
            tally.sums[sums + 2 * k + 1].add(phi * phi);
            let c = first_count[k];
            tally.counts[c] += 1;
            let h = &self.groups[k].histogram;
            let slot = h.bin(phi).unwrap_or(h.counts.len());
            tally.counts[c + 1 + slot] += 1;
        }
    }

    /// Take the sample whose sums [`PhiStats::tally`] opened, from the reduced tally (read in
    /// the order the slots were opened).
    pub fn add(&mut self, r: &mut TallyReader<'_>) {
        let moments: Vec<(f64, f64)> = self.groups.iter().map(|_| (r.sum(), r.sum())).collect();
        for (g, (s1, s2)) in self.groups.iter_mut().zip(moments) {
            let n = r.count() as usize;
            let bins = g.histogram.counts.len();
            let counts = r.counts(bins + 1);
            for (c, add) in g.histogram.counts.iter_mut().zip(counts) {
                *c += add;
            }
            g.histogram.outside += counts[bins];
            g.last_count = n;
            if n > 0 {
                g.series.push((s1 / n as f64, s2 / n as f64));
            }
        }
        self.taken += 1;
    }

    /// Samples taken so far.
    pub fn samples(&self) -> u64 {
        self.taken
    }

    /// Final statistics per group.
    pub fn results(&self) -> Vec<GroupResult> {
        self.groups.iter().map(GroupAccumulator::result).collect()
    }
}

impl GroupAccumulator {
    fn result(&self) -> GroupResult {
        let bins = &self.series.bins;
        let n = bins.len().max(1) as f64;
        let mean = bins.iter().map(|b| b.0).sum::<f64>() / n;
        let m2 = bins.iter().map(|b| b.1).sum::<f64>() / n;
        // Delta method: V = ⟨φ²⟩ − ⟨φ⟩² is linearised as u_t = m2_t − 2⟨φ⟩ m1_t.
        let u: Vec<f64> = bins.iter().map(|b| b.1 - 2.0 * mean * b.0).collect();
        let m1: Vec<f64> = bins.iter().map(|b| b.0).collect();
        let var_err = monotone_sequence_error(&u);
        let w = self.series.width as f64;
        GroupResult {
            mass: self.mass,
            count: self.last_count,
            phi_mean: mean,
            phi_mean_stderr: correlated_stderr(&m1).0,
            phi_variance: m2 - mean * mean,
            phi_variance_stderr: var_err.stderr,
            variance_autocorrelation_samples: var_err.tau * w,
            phi_variance_dof: var_err.dof,
            histogram: self.histogram.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlated_stderr_recovers_the_ar1_value() {
        // AR(1) x_t = a x_{t-1} + e_t has τ_int = (1+a)/(1−a) = 9 for a = 0.8 and
        // var(mean) = σ_x² τ/n. With n = 2×10⁵ the estimate of the error is good to ~5 %.
        let a = 0.8;
        let mut x = 0.0;
        let mut s = 12345u64;
        let mut xs = Vec::new();
        for _ in 0..200_000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt();
            x = a * x + u;
            xs.push(x);
        }
        let (err, tau) = correlated_stderr(&xs);
        let var_x = 1.0 / (1.0 - a * a);
        let expect = (var_x * 9.0 / xs.len() as f64).sqrt();
        assert!((tau / 9.0 - 1.0).abs() < 0.15, "τ = {tau}");
        assert!((err / expect - 1.0).abs() < 0.1, "err {err} vs {expect}");
    }

    /// An AR(1) series with τ_int = 9 and unit innovations (uniform, variance 1).
    fn ar1(n: usize, seed: u64) -> Vec<f64> {
        let a = 0.8;
        let mut x = 0.0;
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt();
                x = a * x + u;
                x
            })
            .collect()
    }

    /// A fast AR(1) (a = 0.5, unit variance, τ_int = 3) plus a slow one of weight 0.05
    /// (a = 0.99, τ_int = 199): the mixture's τ_int = (3 + 0.05 × 199) / 1.05 = 12.3.
    fn fast_and_slow(n: usize, seed: u64) -> Vec<f64> {
        let (a, b) = (0.5f64, 0.99f64);
        let (sa, sb) = ((1.0 - a * a).sqrt(), (0.05 * (1.0 - b * b)).sqrt());
        let mut s = seed;
        let mut unit = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt()
        };
        let (mut f, mut g) = (0.0, 0.0);
        (0..n)
            .map(|_| {
                f = a * f + sa * unit();
                g = b * g + sb * unit();
                f + g
            })
            .collect()
    }

    #[test]
    fn monotone_sequence_recovers_the_ar1_value() {
        // As for the window: τ_int = 9, n = 2×10⁵, the estimate good to ~5 %.
        let xs = ar1(200_000, 12345);
        let (err, tau) = monotone_sequence_stderr(&xs);
        let expect = (9.0 / (1.0 - 0.64) / xs.len() as f64).sqrt();
        assert!((tau / 9.0 - 1.0).abs() < 0.15, "τ = {tau}");
        assert!((err / expect - 1.0).abs() < 0.1, "err {err} vs {expect}");
        assert!(monotone_sequence_stderr(&xs[..7]).0.is_nan());
    }

    #[test]
    fn monotone_sequence_follows_a_slow_tail_that_the_window_cuts() {
        // τ_int = 12.3 (see `fast_and_slow`). The 6τ window stops near lag 32, where the running
        // sum is ≈ 5.4: its error is ≈ √(5.4/12.3) = 0.66 of the truth. The monotone sequence
        // sums until the tail's ρ(k) = 0.048 × 0.99^k sinks into the noise of ρ̂ (≈ √(2τ/n) =
        // 0.011 at n = 2×10⁵, lag ≈ 150), so it keeps ≈ 77 % of the slow part: ≈ 0.91 of the
        // truth, less a little where a noisy pair ends the sum early. Over 8 series the mean
        // ratio scatters by ≈ 0.04 (the estimates' own ≈ 10 % over √8); the bands sit 3 of those
        // from the expected values, and the two can't overlap.
        let truth = |n: usize| (12.3 * 1.05 / n as f64).sqrt();
        let (mut window, mut monotone) = (0.0, 0.0);
        for k in 0..8 {
            let xs = fast_and_slow(200_000, 77 + k);
            window += correlated_stderr(&xs).0 / truth(xs.len()) / 8.0;
            monotone += monotone_sequence_stderr(&xs).0 / truth(xs.len()) / 8.0;
        }
        assert!(window < 0.78, "window: {window} of the truth");
        assert!(
            (0.78..1.05).contains(&monotone),
            "monotone: {monotone} of the truth"
        );
    }

    #[test]
    fn drift_tells_a_stationary_series_from_a_relaxing_one() {
        // Stationary AR(1) (τ_int = 9 samples, σ_x = 1.67): over 40 independent series the
        // halves' z is a standard normal if the errors are right; a relaxing series (an
        // exponential decay of amplitude 2 and time constant n/4 added: half means 0.865 and
        // 0.117) drifts by (0.117 − 0.865)/√2 σ(half) = −0.748/0.071 ≈ −10.6σ, σ(half) =
        // √(σ_x² τ / (n/2)) = √(2.78 × 9 / 10⁴).
        let n = 20_000;
        let zs: Vec<f64> = (0..40)
            .map(|k| {
                let mut s = Series::<f64>::default();
                for x in ar1(n, 1000 + k) {
                    s.push(x);
                }
                s.drift().expect("long enough").z
            })
            .collect();
        let mean_sq = zs.iter().map(|z| z * z).sum::<f64>() / zs.len() as f64;
        // ⟨z²⟩ = 1 ± √(2/40) = 1 ± 0.22 for correct errors; the band is ±3 of those σ (an error
        // bar off by 1.4× in either direction fails).
        assert!((mean_sq - 1.0).abs() < 0.67, "⟨z²⟩ = {mean_sq}");
        assert!(zs.iter().all(|z| z.abs() < 4.0), "{zs:?}");
        let mut s = Series::<f64>::default();
        for (t, x) in ar1(n, 7).into_iter().enumerate() {
            s.push(x + 2.0 * (-(t as f64) / (n as f64 / 4.0)).exp());
        }
        let d = s.drift().unwrap();
        assert!(d.z < -5.0, "z = {}", d.z);
        // Too short to tell: fewer than 16 bins per half.
        let mut short = Series::<f64>::default();
        for x in ar1(31, 3) {
            short.push(x);
        }
        assert!(short.drift().is_none());
    }

    #[test]
    fn series_estimate_is_the_correlated_error_of_its_samples() {
        let xs = ar1(50_000, 11);
        let mut s = Series::<f64>::default();
        for &x in &xs {
            s.push(x);
        }
        let e = s.estimate();
        let (err, tau) = correlated_stderr(&xs);
        assert_eq!(e.mean, xs.iter().sum::<f64>() / xs.len() as f64);
        assert_eq!(e.stderr, err);
        assert_eq!(e.tau_samples, tau);
    }

    #[test]
    fn series_merges_pairs_at_capacity() {
        let mut s = Series::<(f64, f64)>::default();
        for k in 0..(Series::<(f64, f64)>::CAP + 10) {
            s.push((k as f64, 0.0));
        }
        assert_eq!(s.width, 2);
        assert_eq!(s.bins.len(), Series::<(f64, f64)>::CAP / 2 + 5);
        assert_eq!(s.bins[0].0, 0.5);
    }
}
