//! The validated run specification the engine consumes.
//!
//! These are plain, already-checked values: every cross-check and derived quantity has been done by
//! the configuration layer (`mesomix-io`), so the engine never sees raw user input. None of these
//! types is serialised directly (invariant 4 in ARCHITECTURE.md).

use crate::geometry::SimBox;
use crate::kernel::KernelKind;

/// How the solute mass fraction evolves (MODEL §4.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// Exact GENERIC drift (chemical-potential differences plus the Itô term); stationary law ∝ exp(S).
    Generic,
    /// The paper's Eq. (21) with g_ij = 0: linear SPH diffusion drift plus the pair noise.
    Paper,
}

/// Entropy of mixing per particle (MODEL §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entropy {
    /// Stirling form of the paper, Eq. (6): μ = ln(φ/(1−φ)).
    Stirling,
    /// Exact binomial counting: μ = ψ(Nφ+1) − ψ(N(1−φ)+1).
    Binomial,
}

/// Pair mobility Ψ_ij (MODEL §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mobility {
    /// Ψ = 2 a_i a_j / (a_i + a_j), a = φ(1−φ) (paper).
    Harmonic,
    /// Ψ = φ̄(1−φ̄), φ̄ = (φ_i+φ_j)/2.
    Arithmetic,
}

/// What to do when an Euler–Maruyama step would take some φ outside [0, 1] (MODEL §4.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundsPolicy {
    /// Redo the step with Brownian-bridge sub-steps of the same noise, halving up to `max_depth`
    /// times; stop with a diagnosis if that is not enough.
    Substep {
        /// Maximum number of halvings (2^max_depth sub-steps at most).
        max_depth: u32,
    },
    /// Stop at the first excursion with a diagnosis.
    Stop,
}

/// Parameters of the solute model (MODEL §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoluteParams {
    /// Drift scheme.
    pub scheme: Scheme,
    /// Entropy of mixing.
    pub entropy: Entropy,
    /// Pair mobility.
    pub mobility: Mobility,
    /// Diffusion coefficient D (units M L⁻¹ t⁻¹; the Fickian diffusivity is D/ρ).
    pub diffusivity: f64,
    /// Molecular mass m_0 (N_i = m_i/m_0 molecules per particle).
    pub molecule_mass: f64,
    /// Bounds policy.
    pub bounds: BoundsPolicy,
}

/// Whether particles move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Positions frozen on their lattice (paper Sec. IV case 1); Euler–Maruyama for φ.
    Fixed,
    /// SDPD with flow (not yet implemented in the engine).
    Moving,
}

/// A cell-centred simple-cubic lattice of identical particles filling `[lo, hi)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LatticeSpec {
    /// Lower corner.
    pub lo: [f64; 3],
    /// Upper corner (exclusive).
    pub hi: [f64; 3],
    /// Number of cells (particles) along each axis.
    pub cells: [usize; 3],
    /// Mass of each particle.
    pub mass: f64,
    /// Initial solute mass fraction of each particle.
    pub phi: f64,
    /// Smoothing length h of each particle (kernel support is 2h).
    pub smoothing_length: f64,
    /// If set, particles with odd ix+iy+iz get this mass instead (a checkerboard of two masses).
    pub alternate_mass: Option<f64>,
}

impl LatticeSpec {
    /// Lattice spacing along each axis, (hi − lo)/cells.
    pub fn spacing(&self) -> [f64; 3] {
        std::array::from_fn(|k| (self.hi[k] - self.lo[k]) / self.cells[k] as f64)
    }

    /// Mass of the particle at lattice cell (ix, iy, iz).
    pub fn mass_at(&self, cell: [usize; 3]) -> f64 {
        match self.alternate_mass {
            Some(m) if (cell[0] + cell[1] + cell[2]) % 2 == 1 => m,
            _ => self.mass,
        }
    }

    /// Number of particles the lattice creates.
    pub fn count(&self) -> usize {
        self.cells.iter().product()
    }
}

/// Time stepping and sampling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunParams {
    /// Fixed or moving particles.
    pub motion: Motion,
    /// Time step Δt.
    pub dt: f64,
    /// Steps run before sampling starts.
    pub equilibration_steps: u64,
    /// Production steps (sampled).
    pub steps: u64,
    /// Sample every this many production steps.
    pub sample_every: u64,
    /// Seed of every noise stream.
    pub seed: u64,
}

/// Thermodynamic state and transport coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidParams {
    /// Temperature T (k_B = 1).
    pub temperature: f64,
    /// Molecular mass m_0.
    pub molecule_mass: f64,
    /// Diffusion coefficient D.
    pub diffusivity: f64,
}

/// Everything the engine needs to build and advance a simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSpec {
    /// Simulation box.
    pub sim_box: SimBox,
    /// Smoothing kernel.
    pub kernel: KernelKind,
    /// Fluid state.
    pub fluid: FluidParams,
    /// Solute model; `None` switches the solute off.
    pub solute: Option<SoluteParams>,
    /// Particle lattices, in input order (tags are assigned in this order).
    pub lattices: Vec<LatticeSpec>,
    /// Time stepping.
    pub run: RunParams,
}
