//! Pair mobility Ψ_ij and its derivatives (MODEL §4.2–4.3).

use crate::spec::Mobility;

/// Ψ_ij with ∂Ψ/∂φ_i and ∂Ψ/∂φ_j (MODEL §4.2; derivatives for the Itô drift of §4.3).
///
/// - `Harmonic`: Ψ = 2 a_i a_j/(a_i + a_j), a = φ(1−φ); ∂Ψ/∂φ_i = 2a_j²(1−2φ_i)/(a_i+a_j)².
///   Vanishes (with a finite derivative) when either φ reaches 0 or 1; at a_i = a_j = 0 all three
///   are set to 0.
/// - `Arithmetic`: Ψ = φ̄(1−φ̄), φ̄ = (φ_i+φ_j)/2; ∂Ψ/∂φ_i = ∂Ψ/∂φ_j = (1−2φ̄)/2.
#[inline]
pub fn mobility(kind: Mobility, phi_i: f64, phi_j: f64) -> (f64, f64, f64) {
    match kind {
        Mobility::Harmonic => {
            let ai = phi_i * (1.0 - phi_i);
            let aj = phi_j * (1.0 - phi_j);
            let s = ai + aj;
            if s <= 0.0 {
                return (0.0, 0.0, 0.0);
            }
            let inv = 1.0 / s;
            let psi = 2.0 * ai * aj * inv;
            let inv2 = 2.0 * inv * inv;
            (
                psi,
                inv2 * aj * aj * (1.0 - 2.0 * phi_i),
                inv2 * ai * ai * (1.0 - 2.0 * phi_j),
            )
        }
        Mobility::Arithmetic => {
            let m = 0.5 * (phi_i + phi_j);
            let d = 0.5 * (1.0 - 2.0 * m);
            (m * (1.0 - m), d, d)
        }
    }
}

/// [`mobility`] of `L` pairs at once, the same bits lane by lane (every piece evaluated, the right
/// one selected, so that the loop vectorises).
#[inline(always)]
pub fn mobility_lanes<const L: usize>(
    kind: Mobility,
    phi_i: &[f64; L],
    phi_j: &[f64; L],
) -> [[f64; L]; 3] {
    let mut out = [[0.0; L]; 3];
    for l in 0..L {
        let (pi, pj) = (phi_i[l], phi_j[l]);
        let r = match kind {
            Mobility::Harmonic => {
                let ai = pi * (1.0 - pi);
                let aj = pj * (1.0 - pj);
                let s = ai + aj;
                let inv = 1.0 / s;
                let psi = 2.0 * ai * aj * inv;
                let inv2 = 2.0 * inv * inv;
                let di = inv2 * aj * aj * (1.0 - 2.0 * pi);
                let dj = inv2 * ai * ai * (1.0 - 2.0 * pj);
                let zero = s <= 0.0;
                [
                    if zero { 0.0 } else { psi },
                    if zero { 0.0 } else { di },
                    if zero { 0.0 } else { dj },
                ]
            }
            Mobility::Arithmetic => {
                let m = 0.5 * (pi + pj);
                let d = 0.5 * (1.0 - 2.0 * m);
                [m * (1.0 - m), d, d]
            }
        };
        for (o, r) in out.iter_mut().zip(r) {
            o[l] = r;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        for kind in [Mobility::Harmonic, Mobility::Arithmetic] {
            for (pi, pj) in [(0.2, 0.3), (0.5, 0.5), (0.9, 0.05), (0.01, 0.7)] {
                let e = 1e-7;
                let (psi, di, dj) = mobility(kind, pi, pj);
                let fi = (mobility(kind, pi + e, pj).0 - mobility(kind, pi - e, pj).0) / (2.0 * e);
                let fj = (mobility(kind, pi, pj + e).0 - mobility(kind, pi, pj - e).0) / (2.0 * e);
                assert!(
                    (di - fi).abs() < 1e-6 && (dj - fj).abs() < 1e-6,
                    "{kind:?} {pi} {pj}"
                );
                assert!(psi > 0.0);
            }
            let (psi, _, _) = mobility(kind, 0.3, 0.3);
            assert!((psi - 0.21).abs() < 1e-15, "Ψ(φ, φ) = φ(1−φ)");
        }
        assert_eq!(mobility(Mobility::Harmonic, 0.0, 0.4).0, 0.0);
        // The lane form gives the same bits, the degenerate lanes included.
        let pi = [0.2, 0.5, 0.9, 0.01, 0.0, 0.0, 1.0, 0.3];
        let pj = [0.3, 0.5, 0.05, 0.7, 0.4, 1.0, 1.0, 0.0];
        for kind in [Mobility::Harmonic, Mobility::Arithmetic] {
            let lanes = mobility_lanes(kind, &pi, &pj);
            for l in 0..pi.len() {
                let (a, b, c) = mobility(kind, pi[l], pj[l]);
                let got = [lanes[0][l], lanes[1][l], lanes[2][l]];
                assert_eq!(got.map(f64::to_bits), [a, b, c].map(f64::to_bits));
            }
        }
        assert_eq!(mobility(Mobility::Harmonic, 0.0, 1.0), (0.0, 0.0, 0.0));
    }
}
