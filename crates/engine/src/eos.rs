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

#[cfg(test)]
mod tests {
    use super::*;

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
