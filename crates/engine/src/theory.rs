//! Analytic results the simulations are compared with (MODEL §4.4).
//!
//! - Eq. (31): ⟨(φ_i − φ̄)²⟩ = φ̄(1−φ̄) m_0/m_i.
//! - The exact stationary law of the `generic` scheme, p(φ) ∝ exp(S_i(φ) + λ N_i φ) per particle,
//!   with one λ shared by every particle (fixed by the total solute), by quadrature.
//! - The finite-system factor: with Σ m_k φ_k fixed, a particle's variance is reduced to
//!   σ_i² (1 − m_i² σ_i² / Σ_k m_k² σ_k²) (Gaussian conditioning; ≈ 1 − 1/N for equal masses).

use crate::entropy::entropy;
use crate::spec::Entropy;

/// Eq. (31): the binomial variance φ̄(1−φ̄) m_0/m.
pub fn eq31_variance(phi_bar: f64, mass: f64, molecule_mass: f64) -> f64 {
    phi_bar * (1.0 - phi_bar) * molecule_mass / mass
}

/// Quadrature intervals on [0, 1] (even, for Simpson). The narrowest law of interest (m = 200,
/// φ̄ = 0.25: σ ≈ 0.03) gets ≈ 500 points per σ.
const INTERVALS: usize = 16_000;

/// The single-particle stationary law p(φ) ∝ exp(S(N, φ) + λ N φ) on [0, 1] (MODEL §4.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactLaw {
    /// Entropy form.
    pub entropy: Entropy,
    /// Molecules per particle N = m/m_0.
    pub n: f64,
}

/// Mean and variance of a distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// Mean.
    pub mean: f64,
    /// Variance.
    pub variance: f64,
}

impl ExactLaw {
    /// Unnormalised log density at φ for multiplier λ.
    pub fn log_weight(&self, phi: f64, lambda: f64) -> f64 {
        entropy(self.entropy, self.n, phi) + lambda * self.n * phi
    }

    /// Simpson quadrature of ∫ g(φ) p(φ) dφ for g = 1, φ, φ²; returns (ln Z, moments).
    fn integrate(&self, lambda: f64) -> (f64, Moments) {
        let h = 1.0 / INTERVALS as f64;
        let lw: Vec<f64> = (0..=INTERVALS)
            .map(|k| self.log_weight(k as f64 * h, lambda))
            .collect();
        let peak = lw.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let (mut z, mut s1, mut s2) = (0.0, 0.0, 0.0);
        for (k, &l) in lw.iter().enumerate() {
            let wgt = if k == 0 || k == INTERVALS {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let phi = k as f64 * h;
            let p = wgt * (l - peak).exp();
            z += p;
            s1 += p * phi;
            s2 += p * phi * phi;
        }
        let mean = s1 / z;
        let log_z = peak + (z * h / 3.0).ln();
        (
            log_z,
            Moments {
                mean,
                variance: s2 / z - mean * mean,
            },
        )
    }

    /// Mean and variance for multiplier λ.
    pub fn moments(&self, lambda: f64) -> Moments {
        self.integrate(lambda).1
    }

    /// Normalised density p(φ) for multiplier λ, at each of `phis`.
    pub fn density(&self, lambda: f64, phis: &[f64]) -> Vec<f64> {
        let (log_z, _) = self.integrate(lambda);
        phis.iter()
            .map(|&phi| (self.log_weight(phi, lambda) - log_z).exp())
            .collect()
    }
}

/// A set of identical particles: mass and count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupSize {
    /// Particle mass.
    pub mass: f64,
    /// Number of particles.
    pub count: usize,
}

/// The stationary statistics predicted for one group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupPrediction {
    /// The group.
    pub group: GroupSize,
    /// The law of one particle of the group.
    pub law: ExactLaw,
    /// The common multiplier λ.
    pub lambda: f64,
    /// Mean and variance of the single-particle law (infinite system).
    pub moments: Moments,
    /// Variance with the finite-system factor for fixed total solute.
    pub variance_finite: f64,
}

/// Exact stationary statistics of every group for a total solute Σ m_i φ_i = `total_solute`
/// (MODEL §4.4): λ is found by bisection so that Σ_g count_g m_g ⟨φ⟩_g = total_solute.
pub fn stationary_groups(
    entropy: Entropy,
    molecule_mass: f64,
    groups: &[GroupSize],
    total_solute: f64,
) -> Vec<GroupPrediction> {
    let laws: Vec<ExactLaw> = groups
        .iter()
        .map(|g| ExactLaw {
            entropy,
            n: g.mass / molecule_mass,
        })
        .collect();
    let solute = |lambda: f64| -> f64 {
        groups
            .iter()
            .zip(&laws)
            .map(|(g, law)| g.count as f64 * g.mass * law.moments(lambda).mean)
            .sum()
    };
    // The mean is increasing in λ; |λ| ≤ 40 covers φ̄ from ~e⁻⁴⁰ to 1 − e⁻⁴⁰ for N ≥ 1.
    let (mut lo, mut hi) = (-40.0, 40.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if solute(mid) < total_solute {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let lambda = 0.5 * (lo + hi);
    let moments: Vec<Moments> = laws.iter().map(|l| l.moments(lambda)).collect();
    let sum_m2s2: f64 = groups
        .iter()
        .zip(&moments)
        .map(|(g, m)| g.count as f64 * g.mass * g.mass * m.variance)
        .sum();
    groups
        .iter()
        .zip(laws)
        .zip(moments)
        .map(|((&group, law), moments)| GroupPrediction {
            group,
            law,
            lambda,
            moments,
            variance_finite: moments.variance
                * (1.0 - group.mass * group.mass * moments.variance / sum_m2s2),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deviation(entropy: Entropy, m: f64, phi: f64) -> f64 {
        let g = [GroupSize {
            mass: m,
            count: 1_000_000,
        }];
        let p = stationary_groups(entropy, 1.0, &g, 1e6 * m * phi)[0];
        assert!((p.moments.mean - phi).abs() < 1e-9);
        p.moments.variance / eq31_variance(phi, m, 1.0) - 1.0
    }

    #[test]
    fn exact_law_reproduces_the_model_table() {
        // MODEL §4.4 table, "stirling: exp(S) vs (31)" and "binomial" columns.
        let cases = [
            (25.0, 0.25, -0.070),
            (25.0, 0.5, -0.0406),
            (100.0, 0.25, -0.0168),
            (100.0, 0.5, -0.0100),
            (200.0, 0.25, -0.0084),
            (200.0, 0.5, -0.0050),
        ];
        for (m, phi, expect) in cases {
            let d = deviation(Entropy::Stirling, m, phi);
            assert!((d - expect).abs() < 0.0006, "stirling m={m} φ={phi}: {d}");
            let db = deviation(Entropy::Binomial, m, phi);
            assert!(db.abs() < 0.0025, "binomial m={m} φ={phi}: {db}");
        }
        // Symmetry φ ↔ 1−φ.
        let a = deviation(Entropy::Stirling, 25.0, 0.25);
        let b = deviation(Entropy::Stirling, 25.0, 0.75);
        assert!((a - b).abs() < 1e-9);
    }

    #[test]
    fn mixed_lattice_stirling_means_split_as_the_model_says() {
        // MODEL §4.4: φ̄ = 0.25, m = 100 and 200 on a checkerboard: theory 0.25084 / 0.24958.
        let g = [
            GroupSize {
                mass: 100.0,
                count: 500,
            },
            GroupSize {
                mass: 200.0,
                count: 500,
            },
        ];
        let total = 500.0 * 0.25 * 300.0;
        let p = stationary_groups(Entropy::Stirling, 1.0, &g, total);
        assert!(
            (p[0].moments.mean - 0.25084).abs() < 2e-5,
            "{}",
            p[0].moments.mean
        );
        assert!(
            (p[1].moments.mean - 0.24958).abs() < 2e-5,
            "{}",
            p[1].moments.mean
        );
        let pb = stationary_groups(Entropy::Binomial, 1.0, &g, total);
        assert!((pb[0].moments.mean - pb[1].moments.mean).abs() < 2e-5);
    }

    #[test]
    fn finite_system_factor_is_one_minus_one_over_n_for_equal_masses() {
        let g = [GroupSize {
            mass: 100.0,
            count: 1000,
        }];
        let p = stationary_groups(Entropy::Binomial, 1.0, &g, 1000.0 * 100.0 * 0.5)[0];
        assert!((p.variance_finite / p.moments.variance - (1.0 - 1e-3)).abs() < 1e-12);
    }

    #[test]
    fn density_is_normalised() {
        let law = ExactLaw {
            entropy: Entropy::Binomial,
            n: 25.0,
        };
        let xs: Vec<f64> = (0..=4000).map(|k| k as f64 / 4000.0).collect();
        let d = law.density(-1.0, &xs);
        let integral: f64 = d.windows(2).map(|w| 0.5 * (w[0] + w[1]) / 4000.0).sum();
        assert!((integral - 1.0).abs() < 1e-6, "{integral}");
    }
}
