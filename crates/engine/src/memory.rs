//! The engine's peak memory for a specification, estimated before anything is allocated (so that
//! a run that cannot fit is refused instead of being killed by the kernel half-way).
//!
//! The estimate counts the arrays the engine keeps, per particle and per pair of the half pair
//! list, and the largest short-lived buffers:
//!
//! | what | bytes | when |
//! |---|---|---|
//! | particle store (tag, kind, pos, vel, mass, φ, h, ρ, ν, group, a, R, ṽ, φ̃) + incidence offsets | 169 / particle | always; ×2 with interfaces (the arrays grow by doubling when splits add particles) |
//! | integrator state (p, reference positions and h, a and R of the evaluation before, forces, μ) | 104 / particle | moving |
//! | grad-h (Λ, ∂ν/∂h) | 24 / particle | variable h with grad-h |
//! | pair list (i, j, image) + incidence entries | 19 / pair | always |
//! | solute pair constants (coefficient, orientation, noise counter) + the noise increments | 40 / pair | solute |
//! | fixed particles' pair weights | 8 / pair | fixed |
//! | pair forces and solute fluxes | 24 / pair | moving |
//! | the density pass's kernel values | 8 / pair (one h), 24 (several) | moving, up to `density::MAX_BUFFERED_PAIRS` pairs |
//! | grad-h's per-pair kernel terms | 24 / pair | variable h with grad-h, up to `MAX_BUFFERED_PAIRS` pairs |
//! | wall factors (wall end, β for velocity and φ) | 20 / pair | walls |
//!
//! The pair count is that of a uniform fluid at each lattice's number density n within its cutoff
//! r_c (support + skin for moving particles), with a 10 % margin for the fluid's pair structure
//! ([`PAIR_EXCESS`]): 1.1 × ½ N n (4π/3) r_c³ per lattice, with h = h₀ n^(−1/3)
//! where h varies. Checked against the measured peak resident memory (docs/performance.md,
//! "Memory"): the estimate (with `mesomix_run::memory`'s buffers) is 0–19 % above the measured peak for
//! N = 10³ to 10⁶, fixed, moving and multiscale.

use crate::density::MAX_BUFFERED_PAIRS;
use crate::spec::{Motion, SimSpec};

/// Bytes per particle of the particle store and its incidence offsets.
const STORE: f64 = 169.0;
/// Bytes per particle of the moving integrator's state and scratch.
const FLOW: f64 = 104.0;
/// Bytes per particle of the grad-h force's per-particle sums.
const GRAD_H: f64 = 24.0;
/// Bytes per pair of the list and its incidence entries.
const LIST: f64 = 19.0;
/// Bytes per pair of the solute pair constants and noise increments.
const SOLUTE: f64 = 40.0;
/// Bytes per pair of the fixed particles' precomputed pair weights.
const FIXED_WEIGHTS: f64 = 8.0;
/// Bytes per pair of the pair forces and solute fluxes of moving particles.
const FORCES: f64 = 24.0;
/// Bytes per pair of the density pass's buffered kernel values (moving particles, lists up to
/// [`MAX_BUFFERED_PAIRS`]; longer lists evaluate the kernel from both ends instead).
const DENSITY_WEIGHTS: f64 = 8.0;
/// The same where the smoothing lengths differ (three kernel values per pair).
const DENSITY_WEIGHTS_MIXED: f64 = 24.0;
/// Bytes per pair of grad-h's buffered kernel terms (lists up to [`MAX_BUFFERED_PAIRS`]).
const GRAD_H_TERMS: f64 = 24.0;
/// Bytes per pair of the wall factors.
const WALL_FACTORS: f64 = 20.0;

/// The pairs of a running fluid over those of a uniform one at the same number density: the
/// first shells of the pair structure (g(r) > 1) and a lattice start hold more partners within
/// the cutoff (the reference fluid lists 64 neighbours per particle against the uniform 60.8; a
/// lattice start at N = 97 336 held 3.89 M pairs against 3.75 M), and the estimate must not fall
/// below the peak.
const PAIR_EXCESS: f64 = 1.1;

/// The engine's resident memory for a specification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Particles at the start (walls included).
    pub particles: u64,
    /// Estimated pairs of the half pair list.
    pub pairs: u64,
    /// Bytes per particle of the per-particle arrays.
    pub bytes_per_particle: f64,
    /// Bytes per pair of the per-pair arrays.
    pub bytes_per_pair: f64,
}

impl Footprint {
    /// Bytes of the per-particle arrays.
    pub fn particle_bytes(&self) -> u64 {
        (self.particles as f64 * self.bytes_per_particle).ceil() as u64
    }

    /// Bytes of the per-pair arrays.
    pub fn pair_bytes(&self) -> u64 {
        (self.pairs as f64 * self.bytes_per_pair).ceil() as u64
    }

    /// Both together.
    pub fn bytes(&self) -> u64 {
        self.particle_bytes() + self.pair_bytes()
    }
}

/// The estimate for `spec` (see the module docs). Pure arithmetic on the specification: it
/// allocates nothing that grows with the particle count, so it answers at once for any size.
pub fn footprint(spec: &SimSpec) -> Footprint {
    let moving = spec.run.motion == Motion::Moving;
    let skin = if moving { spec.neighbour.skin } else { 0.0 };
    let mut particles = 0u64;
    let mut pairs = 0.0f64;
    for l in &spec.lattices {
        let n = l.count() as f64;
        particles += l.count() as u64;
        let volume: f64 = (0..3).map(|k| (l.hi[k] - l.lo[k]).abs()).product();
        if n == 0.0 || volume <= 0.0 {
            continue;
        }
        let density = n / volume;
        let h = if spec.smoothing.variable {
            spec.smoothing.h0 * density.powf(-1.0 / 3.0)
        } else {
            l.smoothing_length
        };
        let rc = spec.kernel.support(h) + skin;
        pairs += PAIR_EXCESS * 0.5 * n * density * 4.0 / 3.0 * std::f64::consts::PI * rc.powi(3);
    }
    let interfaces = !spec.interfaces.is_empty();
    let grad_h = spec.smoothing.variable && spec.smoothing.grad_h && moving;
    let walls = spec.lattices.iter().any(|l| l.wall.is_some());
    let buffered = pairs <= MAX_BUFFERED_PAIRS as f64;
    let one_h = !spec.smoothing.variable
        && spec
            .lattices
            .windows(2)
            .all(|w| w[0].smoothing_length == w[1].smoothing_length);
    let bytes_per_particle = STORE * if interfaces { 2.0 } else { 1.0 }
        + if moving { FLOW } else { 0.0 }
        + if grad_h { GRAD_H } else { 0.0 };
    let bytes_per_pair = LIST
        + if spec.solute.is_some() { SOLUTE } else { 0.0 }
        + if moving { FORCES } else { FIXED_WEIGHTS }
        + match (moving, buffered) {
            (true, true) if one_h => DENSITY_WEIGHTS,
            (true, true) => DENSITY_WEIGHTS_MIXED,
            _ => 0.0,
        }
        + if grad_h && buffered {
            GRAD_H_TERMS
        } else {
            0.0
        }
        + if walls { WALL_FACTORS } else { 0.0 };
    Footprint {
        particles,
        pairs: pairs.ceil() as u64,
        bytes_per_particle,
        bytes_per_pair,
    }
}
