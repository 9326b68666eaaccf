//! The largest time steps an explicit SPH step stays stable at, for a warning before a run
//! starts (the run itself stops with a diagnosis when it goes unstable).
//!
//! These are the usual rules of thumb of explicit SPH, with h the smallest smoothing length of
//! the lattices (support 2h, as for the cubic spline here):
//! - acoustic (Courant–Friedrichs–Lewy): Δt ≤ 0.25 h / c (Monaghan, Annu. Rev. Astron.
//!   Astrophys. 30, 543 (1992); Morris, Fox & Zhu, J. Comput. Phys. 136, 214 (1997), Eq. (22));
//! - viscous: Δt ≤ 0.125 h² / ν with ν = η/ρ₀ (Morris, Fox & Zhu, Eq. (23));
//! - body force: Δt ≤ 0.25 √(h / |g|) (Morris, Fox & Zhu, Eq. (24));
//! - solute diffusion (MODEL §4.1, Eqs. (1)–(2): ρ Dφ/Dt = ∇·(D∇φ), an SPH Laplacian of φ with
//!   coefficient D/ρ₀): Δt ≤ 0.125 h² ρ₀ / D, the viscous rule with D/ρ₀ in place of ν.
//!
//! The first three hold for moving particles only; the last for every run with solute. They are
//! guides with a margin of about two, not sharp bounds: a run above one is likely, not certain,
//! to blow up.

use crate::spec::{Motion, SimSpec};

/// One time-step limit: what it comes from, its value, and the formula with its numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// Which rule (`acoustic`, `viscous`, `body force`, `solute diffusion`).
    pub rule: &'static str,
    /// The largest time step the rule allows.
    pub dt: f64,
    /// The formula with the numbers put in, e.g. `0.25 h/c = 0.25 × 6 / 5`.
    pub formula: String,
}

/// The time-step limits of `spec` (module doc), for the smallest smoothing length of its
/// lattices; empty without lattices. Limits that do not apply (no flow, no viscosity, no body
/// force, no solute) are left out.
pub fn limits(spec: &SimSpec) -> Vec<Limit> {
    let Some(h) = spec
        .lattices
        .iter()
        .map(|l| l.smoothing_length)
        .reduce(f64::min)
    else {
        return Vec::new();
    };
    let f = &spec.fluid;
    let rho = f.eos.density;
    let mut out = Vec::new();
    if spec.run.motion == Motion::Moving {
        let c = f.eos.sound_speed;
        if c > 0.0 {
            out.push(Limit {
                rule: "acoustic",
                dt: 0.25 * h / c,
                formula: format!("0.25 h/c = 0.25 × {h} / {c}"),
            });
        }
        if f.shear_viscosity > 0.0 {
            out.push(Limit {
                rule: "viscous",
                dt: 0.125 * h * h * rho / f.shear_viscosity,
                formula: format!(
                    "0.125 h² ρ₀/η = 0.125 × {h}² × {rho} / {}",
                    f.shear_viscosity
                ),
            });
        }
        let g = f.body_force.iter().map(|x| x * x).sum::<f64>().sqrt();
        if g > 0.0 {
            out.push(Limit {
                rule: "body force",
                dt: 0.25 * (h / g).sqrt(),
                formula: format!("0.25 √(h/|g|) = 0.25 √({h} / {g})"),
            });
        }
    }
    if spec.solute.is_some() && f.diffusivity > 0.0 {
        out.push(Limit {
            rule: "solute diffusion",
            dt: 0.125 * h * h * rho / f.diffusivity,
            formula: format!("0.125 h² ρ₀/D = 0.125 × {h}² × {rho} / {}", f.diffusivity),
        });
    }
    out
}

/// The limits of `spec` that its time step exceeds.
pub fn exceeded(spec: &SimSpec) -> Vec<Limit> {
    limits(spec)
        .into_iter()
        .filter(|l| spec.run.dt > l.dt)
        .collect()
}
