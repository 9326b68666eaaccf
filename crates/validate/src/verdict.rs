//! Verdicts sized to a run's own sampling error (issue #22).
//!
//! A check compares a measured deviation `d` from theory with its *allowance* `a` (what the
//! physics tolerates, e.g. 1 % of Δφ) and a standard error σ estimated from the run itself. It
//! passes when |d| ≤ a + q σ, where q is the two-sided quantile at the check's share of the
//! validation's false-failure rate α = [`FAMILY_ALPHA`]: the rate is split evenly over the
//! validation's groups of checks and, within a group, over its checks (Bonferroni), so that correct
//! code fails the whole validation at most α of the time, whatever the length and the replica
//! count. q is normal when σ comes from long series (τ_int errors) or a sum of many terms, and
//! Student's t with r − 1 degrees of freedom when σ is the scatter of r replicas.
//!
//! A check is **resolved** when it could also fail wrong code: a deviation of `resolve` (the size
//! of deviation it exists to catch, larger than `a`) must lie beyond a + q σ. A check that is not
//! resolved is neither passed nor failed — the run was too short or had too few replicas for it —
//! and the report says so instead of printing FAIL (or a PASS that means nothing). A deviation
//! beyond a + q σ fails whether or not the check is resolved.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// The largest rate at which a validation run on correct code may report a failure.
pub const FAMILY_ALPHA: f64 = 0.05;

/// The outcome of one check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Within its allowance plus the sampling error, and resolved.
    Pass,
    /// Beyond its allowance plus the sampling error.
    Fail,
    /// Within, but the sampling error is too large for the check to catch the deviation it
    /// exists for (or could not be estimated).
    Unresolved,
}

impl Verdict {
    /// "yes", "NO", "not resolved": the table's word.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Pass => "yes",
            Verdict::Fail => "NO",
            Verdict::Unresolved => "not resolved",
        }
    }

    /// The worse of two verdicts (Fail over Unresolved over Pass).
    pub fn and(self, other: Verdict) -> Verdict {
        use Verdict::*;
        match (self, other) {
            (Fail, _) | (_, Fail) => Fail,
            (Unresolved, _) | (_, Unresolved) => Unresolved,
            _ => Pass,
        }
    }
}

/// Where a check's standard error comes from (decides the quantile).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorSource {
    /// A long series (τ_int errors) or a sum of many terms: the normal quantile.
    Series,
    /// The scatter of this many replicas: Student's t with one fewer degrees of freedom.
    Replicas(usize),
    /// A τ_int error from a correlated series whose own estimate has this many effective
    /// degrees of freedom ν ([`mesomix_engine::stats::SeriesError::dof`], n/(2M + 1) for a sum
    /// to lag M): Student's t(ν), the normal quantile for ν = ∞ (a series far longer than its
    /// correlation). A short series' σ̂ scatters, and the normal quantile then fails correct
    /// code more often than it promises (3.3× at ν ≈ 12, the quick Fig. 1 runs).
    Correlated(f64),
}

/// One check, judged by [`judge`].
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What is checked (for the table and the JSON).
    pub label: String,
    /// The measured deviation from theory.
    pub value: f64,
    /// Its standard error.
    pub stderr: f64,
    /// The deviation the physics tolerates.
    pub allowance: f64,
    /// The deviation the check must be able to catch (> allowance).
    pub resolve: f64,
    /// Where `stderr` comes from.
    pub source: ErrorSource,
    /// The quantile q of the check's share of the family rate (set by [`judge`]).
    pub quantile: f64,
    /// The largest |value| that passes: allowance + q σ (set by [`judge`]).
    pub bound: f64,
    /// The outcome (set by [`judge`]).
    pub verdict: Verdict,
}

impl Check {
    /// A check to be judged.
    pub fn new(
        label: impl Into<String>,
        value: f64,
        stderr: f64,
        allowance: f64,
        resolve: f64,
        source: ErrorSource,
    ) -> Check {
        Check {
            label: label.into(),
            value,
            stderr,
            allowance,
            resolve,
            source,
            quantile: f64::NAN,
            bound: f64::NAN,
            verdict: Verdict::Unresolved,
        }
    }
}

/// Two-sided quantile at rate `alpha` (the probability that a correct |d|/σ exceeds it).
pub fn quantile(alpha: f64, source: ErrorSource) -> f64 {
    let p = 1.0 - 0.5 * alpha;
    let student = |nu: f64| {
        StudentsT::new(0.0, 1.0, nu)
            .map(|t| t.inverse_cdf(p))
            .unwrap_or(f64::INFINITY)
    };
    match source {
        ErrorSource::Series | ErrorSource::Correlated(f64::INFINITY) => Normal::new(0.0, 1.0)
            .map(|n| n.inverse_cdf(p))
            .unwrap_or(f64::INFINITY),
        ErrorSource::Replicas(r) if r >= 2 => student((r - 1) as f64),
        ErrorSource::Correlated(nu) if nu > 0.0 => student(nu),
        ErrorSource::Replicas(_) | ErrorSource::Correlated(_) => f64::INFINITY,
    }
}

/// Judge groups of checks: the family rate [`FAMILY_ALPHA`] split evenly over the non-empty
/// groups, and each group's share over its checks. Returns the validation's verdict (the worst).
pub fn judge(groups: &mut [&mut [Check]]) -> Verdict {
    let g = groups.iter().filter(|c| !c.is_empty()).count().max(1) as f64;
    let mut all = Verdict::Pass;
    for group in groups.iter_mut() {
        let k = group.len().max(1) as f64;
        for c in group.iter_mut() {
            c.quantile = quantile(FAMILY_ALPHA / g / k, c.source);
            c.bound = c.allowance + c.quantile * c.stderr;
            c.verdict = if c.value.abs() > c.bound {
                Verdict::Fail
            } else if c.bound.is_nan() || c.bound >= c.resolve {
                Verdict::Unresolved
            } else {
                Verdict::Pass
            };
            all = all.and(c.verdict);
        }
    }
    all
}

/// The closing line of a validation's table: the verdict, the family rate, and the checks that
/// failed or were not resolved.
pub fn summary(verdict: Verdict, groups: &[&[Check]]) -> String {
    let n: usize = groups.iter().map(|g| g.len()).sum();
    // The labels of the checks with verdict `v`, a repeated label (the bins of one profile) once
    // with its count.
    let list = |v: Verdict| {
        let mut out: Vec<(String, usize)> = Vec::new();
        for c in groups
            .iter()
            .flat_map(|g| g.iter())
            .filter(|c| c.verdict == v)
        {
            match out.iter_mut().find(|(l, _)| *l == c.label) {
                Some((_, k)) => *k += 1,
                None => out.push((c.label.clone(), 1)),
            }
        }
        out.into_iter()
            .map(|(l, k)| if k > 1 { format!("{l} (×{k})") } else { l })
            .collect::<Vec<_>>()
    };
    let head = format!(
        "{n} checks, each at its share of a {:.0} % false-failure rate for the whole validation",
        100.0 * FAMILY_ALPHA
    );
    match verdict {
        Verdict::Pass => format!("**Verdict: PASS** ({head})."),
        Verdict::Fail => format!(
            "**Verdict: FAIL** ({head}): {}.",
            list(Verdict::Fail).join("; ")
        ),
        Verdict::Unresolved => {
            let k = groups
                .iter()
                .flat_map(|g| g.iter())
                .filter(|c| c.verdict == Verdict::Unresolved)
                .count();
            format!(
                "**Verdict: PASS where resolved, {k} of {n} checks not resolved** ({head}): {} — their sampling error is too large at this length and replica count to catch the deviation they exist for; run longer, wider or with more replicas to judge them.",
                list(Verdict::Unresolved).join("; ")
            )
        }
    }
}

/// Mean and standard error of per-replica values from their scatter (r − 1 degrees of freedom).
pub fn over_replicas(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, (v / n).sqrt())
}

/// The integrated autocorrelation time (in entries) shared by several series of the same
/// process: their normalised autocorrelation functions ρ(k) averaged (each series about its own
/// mean) and summed by Geyer's initial monotone sequence, τ = −1 + 2 Σ_m Γ_m with
/// Γ_m = ρ(2m) + ρ(2m + 1), summed while positive and made non-increasing. Pooling makes τ
/// usable where one series is too short to give its own. No estimator from one run sees a
/// relaxation as slow as the series is long (a bin's φ² carries the box's slow φ modes): the
/// validations that can compare it with a replica scatter do ([`scaled_to_scatter`]). NaN
/// when no series has 8 entries.
pub fn pooled_tau(series: &[&[f64]]) -> f64 {
    let usable: Vec<&[f64]> = series.iter().copied().filter(|s| s.len() >= 8).collect();
    if usable.is_empty() {
        return f64::NAN;
    }
    let n_min = usable.iter().map(|s| s.len()).min().unwrap_or(0);
    let centred: Vec<(Vec<f64>, f64)> = usable
        .iter()
        .map(|s| {
            let d = mesomix_engine::stats::deviations(s);
            let c0 = d.iter().map(|v| v * v).sum::<f64>() / s.len() as f64;
            (d, c0)
        })
        .collect();
    let rho = |k: usize| {
        centred
            .iter()
            .map(|(d, c0)| {
                if *c0 <= 0.0 {
                    return 0.0;
                }
                mesomix_engine::stats::autocovariance(d, k) / c0
            })
            .sum::<f64>()
            / centred.len() as f64
    };
    // m < n_min/2 keeps 2m + 1 < n_min.
    let sum = mesomix_engine::stats::monotone_pair_sum(n_min / 2, rho);
    (2.0 * sum - 1.0).max(1.0)
}

/// Within-run standard errors `err[b]` of per-replica means `means[b][r]` (bins b, replicas
/// r) scaled up to the replicas' scatter where that is larger: k² = mean over bins of
/// (scatter error² / err²), each bin's error × max(1, k). The scatter of r replicas pooled over
/// n_b bins has n_b (r − 1) degrees of freedom, enough at r = 2 to show a within-run error
/// that misses a slow relaxation. Returns the scaled errors and k.
pub fn scaled_to_scatter(means: &[Vec<f64>], err: &[f64]) -> (Vec<f64>, f64) {
    let ratios: Vec<f64> = means
        .iter()
        .zip(err)
        .filter(|(m, e)| m.len() >= 2 && **e > 0.0)
        .map(|(m, e)| (over_replicas(m).1 / e).powi(2))
        .collect();
    if ratios.is_empty() {
        return (err.to_vec(), f64::NAN);
    }
    let k = (ratios.iter().sum::<f64>() / ratios.len() as f64).sqrt();
    (err.iter().map(|e| e * k.max(1.0)).collect(), k)
}

/// Mean and standard error of a series given its τ_int (in entries).
pub fn mean_and_error(x: &[f64], tau: f64) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let m = x.iter().sum::<f64>() / n;
    let c0 = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    (m, (c0 * tau / n).sqrt())
}

/// `n` standard normal draws from the engine's counter-based generator (stream `seed`), for
/// the tests of the verdicts.
#[cfg(test)]
pub(crate) fn normals(seed: u64, n: usize) -> Vec<f64> {
    use mesomix_engine::noise::{Purpose, Stream, normals4};
    let s = Stream::new(seed, Purpose::Velocity, 0);
    (0..n.div_ceil(4) as u64)
        .flat_map(|k| normals4(s.particle_words(k, 0)))
        .take(n)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_the_tabulated_ones() {
        // Normal: 1.960 at 5 %, 2.576 at 1 %; t(ν = 3): 3.182 at 5 %, t(ν = 1): 12.706 at 5 %.
        for (a, s, q) in [
            (0.05, ErrorSource::Series, 1.960),
            (0.01, ErrorSource::Series, 2.576),
            (0.05, ErrorSource::Replicas(4), 3.182),
            (0.05, ErrorSource::Replicas(2), 12.706),
        ] {
            assert!((quantile(a, s) - q).abs() < 2e-3, "{a} {s:?}");
        }
        assert!(quantile(0.05, ErrorSource::Replicas(1)).is_infinite());
        // t(12) and t(30) at 5 % (tables: 2.179, 2.042); ν = ∞ is the normal; ν unknown refuses.
        assert!((quantile(0.05, ErrorSource::Correlated(12.0)) - 2.179).abs() < 1e-3);
        assert!((quantile(0.05, ErrorSource::Correlated(30.0)) - 2.042).abs() < 1e-3);
        let normal = quantile(0.05, ErrorSource::Series);
        assert_eq!(
            quantile(0.05, ErrorSource::Correlated(f64::INFINITY)),
            normal
        );
        assert!(quantile(0.05, ErrorSource::Correlated(f64::NAN)).is_infinite());
    }

    #[test]
    fn judging_splits_the_rate_and_tells_unresolved_from_fail() {
        let c = |v: f64, s: f64| Check::new("x", v, s, 0.01, 0.02, ErrorSource::Series);
        let mut a = [c(0.0, 0.001), c(0.0, 0.01)];
        let mut b = [c(0.05, 0.001)];
        let v = judge(&mut [&mut a, &mut b]);
        // Two groups, the first of two checks: α/4 = 1.25 % each, q = 2.50.
        assert!((a[0].quantile - 2.498).abs() < 2e-3);
        assert_eq!(a[0].verdict, Verdict::Pass);
        assert_eq!(a[1].verdict, Verdict::Unresolved);
        assert_eq!(b[0].verdict, Verdict::Fail);
        assert_eq!(v, Verdict::Fail);
    }

    /// The family rate holds: 4000 validations of pure noise (each 20 normal checks with known
    /// σ and one of 4-replica scatter); the fraction that fails is Bonferroni's
    /// 1 − (1 − α/2/20)^20 (1 − α/2) = 4.9 %, with a binomial σ of 0.34 % over 4000 trials.
    #[test]
    fn correct_code_fails_at_the_family_rate() {
        let trials = 4000;
        let z = normals(11, trials * 24);
        let mut fails = 0;
        for t in 0..trials {
            let z = &z[24 * t..24 * (t + 1)];
            let mut g: Vec<Check> = z[..20]
                .iter()
                .map(|&v| Check::new("x", v, 1.0, 0.0, 100.0, ErrorSource::Series))
                .collect();
            let (m, e) = over_replicas(&z[20..24]);
            let mut r = [Check::new("r", m, e, 0.0, 1e9, ErrorSource::Replicas(4))];
            if judge(&mut [&mut g, &mut r]) == Verdict::Fail {
                fails += 1;
            }
        }
        let rate = fails as f64 / trials as f64;
        assert!((rate - 0.049).abs() < 3.0 * 0.0034, "rate {rate}");
    }

    #[test]
    fn pooled_tau_of_white_noise_is_one_and_of_an_ar1_series_its_own() {
        let white: Vec<Vec<f64>> = (0..8).map(|k| normals(100 + k, 200)).collect();
        let refs: Vec<&[f64]> = white.iter().map(|s| s.as_slice()).collect();
        let t = pooled_tau(&refs);
        assert!((t - 1.0).abs() < 0.3, "white τ {t}");
        // AR(1) with ρ = 0.8: τ_int = (1 + ρ)/(1 − ρ) = 9; 8 series of 2000 (~1800 τ in all:
        // the estimate's relative error is about √(2(2M + 1)/1800) ≈ 0.11 with M = 54).
        let ar: Vec<Vec<f64>> = (0..8)
            .map(|k| {
                let mut x = 0.0;
                normals(200 + k, 2000)
                    .into_iter()
                    .map(|e| {
                        x = 0.8 * x + e;
                        x
                    })
                    .collect()
            })
            .collect();
        let refs: Vec<&[f64]> = ar.iter().map(|s| s.as_slice()).collect();
        let t = pooled_tau(&refs);
        assert!((t - 9.0).abs() < 3.0 * 0.11 * 9.0, "AR(1) τ {t}");
    }

    /// Replica means that scatter as their errors say leave the errors alone (k ≈ 1 over 200
    /// bins of 2 replicas: its relative error is about 1/√200 = 7 %); means that scatter twice
    /// as much get errors twice as large.
    #[test]
    fn errors_scale_up_to_the_replica_scatter_and_never_down() {
        let z = normals(400, 400);
        let err = vec![0.01; 200];
        let honest: Vec<Vec<f64>> = (0..200)
            .map(|b| {
                vec![
                    0.01 * 2f64.sqrt() * z[2 * b],
                    0.01 * 2f64.sqrt() * z[2 * b + 1],
                ]
            })
            .collect();
        let (e, k) = scaled_to_scatter(&honest, &err);
        assert!((k - 1.0).abs() < 3.0 * 0.07, "k {k}");
        assert!(e.iter().all(|&x| x >= 0.01));
        let wide: Vec<Vec<f64>> = honest
            .iter()
            .map(|m| m.iter().map(|x| 2.0 * x).collect())
            .collect();
        let (e, k2) = scaled_to_scatter(&wide, &err);
        assert!((k2 / k - 2.0).abs() < 1e-12);
        assert!((e[0] - 0.01 * k2).abs() < 1e-15);
    }

    #[test]
    fn short_correlated_series_judged_at_their_dof_fail_at_the_promised_rate() {
        // AR(1) x_t = a x_{t−1} + u_t with a = exp(−1/68): τ_int = (1 + a)/(1 − a) = 135.5
        // entries, n = 5000 — the shape of a quick Fig. 1 row's series (ν = n/(2M + 1) ≈ 12).
        // The true mean is 0, so over R = 1000 independent series |x̄| > t_ν(0.975) σ̂ should
        // happen 5 % of the time: 50 ± 6.9 (binomial); the band is ±3 of those. The normal
        // quantile fails these series 8.0 % of the time with the corrected σ̂ (80 of 1000: outside
        // the band) and 7.7 % with the uncorrected one (measured on 4000 others).
        let a = (-1.0f64 / 68.0).exp();
        let (n, runs) = (5000, 1000);
        let white = normals(2026, runs * (n + 400));
        let (mut fails, mut ratio) = (0, 0.0);
        // Var(x̄) of the stationary process: σ_x²/n [τ_int − 2a(1 − aⁿ)/(n(1 − a)²)].
        let sx2 = 1.0 / (1.0 - a * a);
        let nf = n as f64;
        let truth = sx2 / nf
            * ((1.0 + a) / (1.0 - a)
                - 2.0 * a * (1.0 - a.powi(n as i32)) / (nf * (1.0 - a).powi(2)));
        for r in 0..runs {
            let mut x = 0.0;
            let series: Vec<f64> = white[r * (n + 400)..(r + 1) * (n + 400)]
                .iter()
                .map(|u| {
                    x = a * x + u;
                    x
                })
                .skip(400)
                .collect();
            let e = mesomix_engine::stats::monotone_sequence_error(&series);
            let mean = series.iter().sum::<f64>() / nf;
            let q = quantile(0.05, ErrorSource::Correlated(e.dof));
            fails += usize::from(mean.abs() > q * e.stderr);
            ratio += e.stderr.powi(2) / truth / runs as f64;
        }
        assert!(
            (29..=71).contains(&fails),
            "{fails} of {runs} beyond t_ν at 5 %"
        );
        // The corrected variance of the mean within 10 % of the truth (its mean over the runs
        // scatters ±1.3 %; Wolff's correction measured +7 % on this shape, the raw sum −5 %).
        assert!(
            (0.9..1.15).contains(&ratio),
            "var(x̄) estimate / truth = {ratio}"
        );
    }
}
