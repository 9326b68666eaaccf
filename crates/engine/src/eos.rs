//! Equations of state p(ρ) (MODEL §3).

use crate::spec::{Eos, EosKind};

/// Pressure at mass density ρ (MODEL §3):
/// - `linear`: p = c²(ρ − ρ_0) + p_b;
/// - `tait`: p = (ρ_0 c²/γ)[(ρ/ρ_0)^γ − 1] + p_b.
#[inline]
pub fn pressure(eos: &Eos, rho: f64) -> f64 {
    let c2 = eos.sound_speed * eos.sound_speed;
    match eos.kind {
        EosKind::Linear => c2 * (rho - eos.density) + eos.background_pressure,
        EosKind::Tait => {
            eos.density * c2 / eos.exponent * ((rho / eos.density).powf(eos.exponent) - 1.0)
                + eos.background_pressure
        }
    }
}

/// p(ρ_i) for every density of `rho`, in order.
pub fn pressures(eos: &Eos, rho: &[f64]) -> Vec<f64> {
    rho.iter().map(|&r| pressure(eos, r)).collect()
}

/// Specific internal energy e(ρ) of the equation of state, de/dρ = p/ρ² (up to a constant), so
/// that U = Σ_i m_i e(ρ_i) is the potential of the pressure forces of Eq. (23) at fixed h
/// (MODEL §8: the energy a split or merge puts in):
/// - `linear`: e = c² ln ρ + (c²ρ_0 − p_b)/ρ;
/// - `tait`: e = B (ρ/ρ_0)^γ / ((γ − 1) ρ) + (B − p_b)/ρ, B = ρ_0 c²/γ.
#[inline]
pub fn specific_energy(eos: &Eos, rho: f64) -> f64 {
    let c2 = eos.sound_speed * eos.sound_speed;
    let pb = eos.background_pressure;
    match eos.kind {
        EosKind::Linear => c2 * rho.ln() + (c2 * eos.density - pb) / rho,
        EosKind::Tait => {
            let b = eos.density * c2 / eos.exponent;
            b * (rho / eos.density).powf(eos.exponent) / ((eos.exponent - 1.0) * rho)
                + (b - pb) / rho
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_specific_energy_is_the_integral_of_p_over_rho_squared() {
        for kind in [EosKind::Linear, EosKind::Tait] {
            for pb in [0.0, 20.0] {
                let eos = Eos {
                    kind,
                    background_pressure: pb,
                    ..Eos::default()
                };
                for rho in [0.5, 0.8, 1.1] {
                    let d = 1e-5;
                    let de = (specific_energy(&eos, rho + d) - specific_energy(&eos, rho - d))
                        / (2.0 * d);
                    let want = pressure(&eos, rho) / (rho * rho);
                    assert!(
                        (de - want).abs() < 1e-6 * want.abs().max(1.0),
                        "{kind:?} {rho}"
                    );
                }
            }
        }
    }

    #[test]
    fn both_forms_have_sound_speed_c_at_the_reference_density() {
        for kind in [EosKind::Linear, EosKind::Tait] {
            let eos = Eos {
                kind,
                ..Eos::default()
            };
            let e = 1e-6;
            let dp = (pressure(&eos, 0.8 + e) - pressure(&eos, 0.8 - e)) / (2.0 * e);
            assert!((dp - 25.0).abs() < 1e-6, "{kind:?}: dp/dρ = {dp}");
            assert!((pressure(&eos, 0.8) - eos.background_pressure).abs() < 1e-12);
        }
        // Morris's p = c²ρ is the linear form with p_b = c²ρ_0.
        assert!((pressure(&Eos::default(), 1.0) - 25.0).abs() < 1e-12);
    }
}
