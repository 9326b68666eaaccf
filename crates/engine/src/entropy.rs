//! Entropy of mixing per particle and its chemical potential (MODEL §4.2, Eqs. (5)–(7)).
//!
//! With N = m/m_0 molecules in a particle of solute mass fraction φ, the entropy S(N, φ) and
//! μ ≡ −(1/N) ∂S/∂φ are:
//! - `Stirling` (paper, Eq. (6)): S = −N[φ ln φ + (1−φ) ln(1−φ)], μ = ln(φ/(1−φ));
//! - `Binomial` (exact counting): S = ln Γ(N+1) − ln Γ(Nφ+1) − ln Γ(N(1−φ)+1),
//!   μ = ψ(Nφ+1) − ψ(N(1−φ)+1).

use crate::spec::Entropy;
use statrs::function::gamma::{digamma, ln_gamma};

/// μ(N, φ) = −(1/N) ∂S/∂φ (MODEL §4.2). Infinite at φ ∈ {0, 1} for `Stirling`.
#[inline]
pub fn chemical_potential(kind: Entropy, n: f64, phi: f64) -> f64 {
    match kind {
        Entropy::Stirling => (phi / (1.0 - phi)).ln(),
        Entropy::Binomial => digamma(n * phi + 1.0) - digamma(n * (1.0 - phi) + 1.0),
    }
}

/// Entropy S(N, φ) of one particle, Eq. (6) or its exact binomial form (MODEL §4.2).
pub fn entropy(kind: Entropy, n: f64, phi: f64) -> f64 {
    match kind {
        Entropy::Stirling => {
            let xlnx = |x: f64| if x > 0.0 { x * x.ln() } else { 0.0 };
            -n * (xlnx(phi) + xlnx(1.0 - phi))
        }
        Entropy::Binomial => {
            ln_gamma(n + 1.0) - ln_gamma(n * phi + 1.0) - ln_gamma(n * (1.0 - phi) + 1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mu_is_minus_derivative_of_s_over_n() {
        for kind in [Entropy::Stirling, Entropy::Binomial] {
            for n in [25.0, 100.0, 200.0] {
                for phi in [0.1, 0.25, 0.5, 0.75, 0.9] {
                    let e = 1e-6;
                    let ds = (entropy(kind, n, phi + e) - entropy(kind, n, phi - e)) / (2.0 * e);
                    let mu = chemical_potential(kind, n, phi);
                    assert!(
                        (mu + ds / n).abs() < 1e-6,
                        "{kind:?} n={n} φ={phi}: {mu} vs {}",
                        -ds / n
                    );
                }
            }
        }
    }

    #[test]
    fn binomial_tends_to_stirling_for_large_n() {
        let (n, phi) = (1e6, 0.3);
        let d = chemical_potential(Entropy::Binomial, n, phi)
            - chemical_potential(Entropy::Stirling, n, phi);
        assert!(d.abs() < 1e-5, "difference {d}");
        assert!(chemical_potential(Entropy::Binomial, 10.0, 0.5).abs() < 1e-14);
    }
}
