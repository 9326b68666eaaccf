//! The validated run specification the engine consumes.
//!
//! These are plain, already-checked values: every cross-check and derived quantity has been done by
//! the configuration layer (`mesomix-config`), so the engine never sees raw user input. None of these
//! types is serialised directly (invariant 4 in ARCHITECTURE.md).

use crate::geometry::SimBox;
use crate::kernel::KernelKind;

/// How the solute mass fraction evolves (MODEL §4.3).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr, strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum Scheme {
    /// Exact GENERIC drift (chemical-potential differences plus the Itô term); stationary law ∝ exp(S).
    Generic,
    /// The paper's Eq. (21) with g_ij = 0: linear SPH diffusion drift plus the pair noise.
    Paper,
}

/// Entropy of mixing per particle (MODEL §4.2).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr, strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum Entropy {
    /// Exact binomial counting: μ = ψ(Nφ+1) − ψ(N(1−φ)+1).
    Binomial,
    /// Stirling form of the paper, Eq. (6): μ = ln(φ/(1−φ)).
    Stirling,
}

/// Pair mobility Ψ_ij (MODEL §4.2).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr, strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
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
    /// Flip the sign of every solute noise increment (ξ_ij → −ξ_ij): the antithetic partner of
    /// the same run without it (`concentration.antithetic`). Each run alone samples the same law.
    pub antithetic: bool,
}

impl SoluteParams {
    /// The sign of the solute pair noise: −1 for an antithetic run, else +1 (exactly, so a run
    /// without it keeps its bits).
    pub fn noise_sign(&self) -> f64 {
        if self.antithetic { -1.0 } else { 1.0 }
    }
}

/// Equation of state p(ρ) (MODEL §3).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum EosKind {
    /// p = c²(ρ − ρ_0) + p_b.
    #[default]
    Linear,
    /// p = (ρ_0 c²/γ)[(ρ/ρ_0)^γ − 1] + p_b.
    Tait,
}

/// Equation of state parameters (MODEL §3). Every form has dp/dρ = c² at ρ = ρ_0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eos {
    /// Which form.
    pub kind: EosKind,
    /// Sound speed c at ρ_0.
    pub sound_speed: f64,
    /// Reference density ρ_0.
    pub density: f64,
    /// Background pressure p_b.
    pub background_pressure: f64,
    /// Tait exponent γ (Tait only).
    pub exponent: f64,
}

impl Default for Eos {
    /// The paper's cases: linear, c = 5, ρ_0 = 0.8, p_b = c²ρ_0 (Morris's p = c²ρ).
    fn default() -> Self {
        Self {
            kind: EosKind::Linear,
            sound_speed: 5.0,
            density: 0.8,
            background_pressure: 20.0,
            exponent: 7.0,
        }
    }
}

/// Initial velocities of a lattice.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum InitialVelocity {
    /// All zero.
    #[default]
    Zero,
    /// Maxwell distribution at the fluid temperature (per-tag counter streams), then the total
    /// momentum of all fluid particles is removed.
    Thermal,
}

/// The integrator for moving particles (MODEL §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// Groot–Warren modified velocity-Verlet with parameter λ (0.5 default, 0.65 option).
    GrootWarren {
        /// λ.
        lambda: f64,
    },
}

impl Default for Integrator {
    fn default() -> Self {
        Self::GrootWarren { lambda: 0.5 }
    }
}

/// Neighbour-list policy for moving particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourParams {
    /// Verlet skin added to the largest support; the list is rebuilt when some particle has moved
    /// more than skin/2 since the last build.
    pub skin: f64,
    /// Re-sort particles in space (cell order) every this many rebuilds (0: never).
    pub sort_every: u64,
}

impl Default for NeighbourParams {
    /// Skin 0.2: the optimum for the reference fluid of MODEL §10 (support 12, Δt = 0.01, T = 1,
    /// m = 100), measured in instructions per step with the list builds included
    /// (docs/performance.md): a list of ~60 neighbours per particle against ~80 with skin 1.0,
    /// for a build every ~25 steps instead of every ~150.
    fn default() -> Self {
        Self {
            skin: 0.2,
            sort_every: 20,
        }
    }
}

/// Whether particles move.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr, strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum Motion {
    /// Positions frozen on their lattice (paper Sec. IV case 1); Euler–Maruyama for φ.
    Fixed,
    /// SDPD with flow: positions, velocities and φ advance together (MODEL §5, §7).
    Moving,
}

/// How the particles of a lattice sit in its cells.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum Arrangement {
    /// One particle at the centre of each cell: a simple-cubic lattice.
    #[default]
    SimpleCubic,
    /// Two particles per cell, at a/4 and 3a/4 along each axis of the cell: a body-centred
    /// cubic lattice (with cubic cells). At the same number density its SPH pressure energy
    /// Σ m e(ρ) is lower than the simple-cubic one's, and with a large background pressure it
    /// is stable where a simple-cubic start melts and releases heat (docs/equilibration.md).
    Bcc,
}

impl Arrangement {
    /// The particles' positions in a cell, as fractions of the cell along each axis.
    pub fn basis(self) -> &'static [f64] {
        match self {
            Self::SimpleCubic => &[0.5],
            Self::Bcc => &[0.25, 0.75],
        }
    }
}

/// A cell-centred lattice of identical particles filling `[lo, hi)` (simple cubic, or body-centred
/// cubic with two particles per cell).
#[derive(Debug, Clone, PartialEq)]
pub struct LatticeSpec {
    /// Lower corner.
    pub lo: [f64; 3],
    /// Upper corner (exclusive).
    pub hi: [f64; 3],
    /// Number of cells along each axis (one particle per cell, or two with `Bcc`).
    pub cells: [usize; 3],
    /// The particles' places in each cell.
    pub arrangement: Arrangement,
    /// Mass of each particle.
    pub mass: f64,
    /// Initial solute mass fraction of each particle.
    pub phi: f64,
    /// Initial velocities.
    pub velocity: InitialVelocity,
    /// Smoothing length h of each particle (kernel support is 2h).
    pub smoothing_length: f64,
    /// If set, particles of cells with odd ix+iy+iz get this mass instead (a checkerboard of two
    /// masses; both particles of a `Bcc` cell share it).
    pub alternate_mass: Option<f64>,
    /// `Some`: the lattice is a wall of frozen particles (MODEL §6); `phi` is then its Dirichlet
    /// value.
    pub wall: Option<WallSpec>,
}

/// A wall: a lattice of frozen particles with a plane where the boundary conditions hold
/// (MODEL §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSpec {
    /// Axis normal to the wall plane (0, 1, 2 for x, y, z); never periodic.
    pub axis: usize,
    /// Position of the wall plane along `axis`.
    pub plane: f64,
    /// +1 if the fluid lies at larger coordinates than the plane, −1 if at smaller ones.
    pub fluid_side: f64,
    /// Velocity of the wall (no-slip value; Couette flow), also the wall particles' velocity.
    pub velocity: [f64; 3],
}

impl WallSpec {
    /// Signed distance of `x` (a position along `axis`) from the plane, positive on the fluid
    /// side.
    #[inline]
    pub fn fluid_distance(&self, x: f64) -> f64 {
        self.fluid_side * (x - self.plane)
    }
}

/// What to do when a fluid particle crosses a wall plane.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum WallGuard {
    /// Mirror the particle back across the plane and reverse its normal velocity relative to
    /// the wall (counted as a wall crossing).
    #[default]
    Reflect,
    /// Stop the run with a diagnosis.
    Stop,
}

/// Parameters of the Morris wall treatment (MODEL §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallParams {
    /// β_max of the velocity condition (Morris: 1.5).
    pub beta_max_velocity: f64,
    /// β_max of the φ (Dirichlet) condition (MODEL §6: 3).
    pub beta_max_phi: f64,
    /// Crossing policy.
    pub guard: WallGuard,
    /// Range δ of the soft repulsion of each wall plane on fluid particles (0: none).
    pub repulsion_range: f64,
    /// Height ε of the repulsion at the plane: U(d) = ε (1 − d/δ)² for d < δ.
    pub repulsion_energy: f64,
}

impl Default for WallParams {
    fn default() -> Self {
        Self {
            beta_max_velocity: 10.0,
            beta_max_phi: 3.0,
            guard: WallGuard::Reflect,
            repulsion_range: 0.0,
            repulsion_energy: 0.0,
        }
    }
}

/// Smoothing-length policy (MODEL §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothingParams {
    /// If true, h_i = h_0 ν_i^(−1/3) every step (moving fluid particles; walls keep their h).
    pub variable: bool,
    /// h_0 (MODEL §2: 1.2).
    pub h0: f64,
    /// With `variable`: add the grad-h pressure force ([`crate::grad_h`]) that makes the
    /// conservative dynamics keep their energy (beyond MODEL §5; ignored with a fixed h; input
    /// files turn it on with `variable` unless `smoothing.grad_h = false`).
    pub grad_h: bool,
    /// With `variable`: extra rounds per force evaluation of h_i = h_0 ν_i^(−1/3) followed by
    /// the density sums at the new h (MODEL §2's fixed point, iterated; 0 sets h once per step
    /// from the previous evaluation's ν). A round that would carry a support outside the
    /// neighbour list's margin is not taken (the list is rebuilt at the next step's check).
    pub fixed_point_iterations: u32,
}

impl Default for SmoothingParams {
    fn default() -> Self {
        Self {
            variable: false,
            h0: 1.2,
            grad_h: false,
            fixed_point_iterations: 0,
        }
    }
}

/// A planar resolution interface (MODEL §8): zones fine bulk | refining | overlap | coarsening |
/// coarse bulk along `axis`, the overlap centred on `center`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterfaceSpec {
    /// Normal axis (0, 1, 2).
    pub axis: usize,
    /// Centre of the overlap zone.
    pub center: f64,
    /// Widths of the refining, overlap and coarsening zones.
    pub widths: [f64; 3],
    /// True if the fine side is at coordinates below `center`.
    pub fine_below: bool,
    /// Mass of fine particles m_1.
    pub fine_mass: f64,
    /// Split factor n: coarse particles have mass n m_1 and split into n fine ones.
    pub split: u32,
    /// How a split places its daughters and sets their velocities, and where a merge puts the
    /// merged particle (MODEL §8).
    pub placement: SplitPlacement,
    /// Candidate displacement sets per split (and spots per merge) for
    /// [`SplitPlacement::Boltzmann`].
    pub candidates: u32,
}

/// Where a split puts its daughters and how fast they move (MODEL §8, Eq. (32)), and where a
/// merge puts the merged particle (Eq. (33)).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum SplitPlacement {
    /// K draws of Eq. (32) in the ball of radius h/2
    /// ([`BOLTZMANN_BALL`](crate::multiscale::BOLTZMANN_BALL)); one of them taken with probability
    /// ∝ exp(−ΔU_k/k_BT), ΔU_k the change of the conservative energy it would make; the daughters'
    /// relative velocities from the Maxwell distribution (momentum kept). A merged particle goes
    /// to one of K spots chosen the same way: the centre of mass and K − 1 draws in the ball of
    /// radius h/4 around it ([`MERGE_BALL`](crate::multiscale::MERGE_BALL); momentum kept).
    #[default]
    Boltzmann,
    /// The paper's Eq. (32): one draw of the displacements, uniform in the ball of radius h; the
    /// daughters move with the parent's velocity. Merged particles at the centre of mass (33).
    Paper,
}

impl InterfaceSpec {
    /// The paper's interface (Eq. (32) placement) along `axis` at `center`, zones 3 + 3 + 3, split
    /// factor 2.
    pub fn paper(axis: usize, center: f64, fine_below: bool, fine_mass: f64) -> Self {
        Self {
            axis,
            center,
            widths: [3.0; 3],
            fine_below,
            fine_mass,
            split: 2,
            placement: SplitPlacement::Paper,
            candidates: 1,
        }
    }

    /// This interface with the Boltzmann placement among `candidates` draws (MODEL §8), the
    /// default of input files.
    pub fn boltzmann(self, candidates: u32) -> Self {
        Self {
            placement: SplitPlacement::Boltzmann,
            candidates,
            ..self
        }
    }

    /// Mass of coarse particles, n m_1.
    pub fn coarse_mass(&self) -> f64 {
        f64::from(self.split) * self.fine_mass
    }
}

/// A change made during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Set the Dirichlet φ of wall lattice `lattice` (index in input order).
    WallPhi {
        /// Lattice index.
        lattice: usize,
        /// New value.
        phi: f64,
    },
    /// Set the velocity of wall lattice `lattice`.
    WallVelocity {
        /// Lattice index.
        lattice: usize,
        /// New wall velocity.
        velocity: [f64; 3],
    },
    /// Set the body force (acceleration) on fluid particles.
    BodyForce([f64; 3]),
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

    /// The mean distance between neighbouring particles, n^(−1/3) for the number density n (the
    /// cell size for a simple-cubic lattice), along each axis.
    pub fn mean_spacing(&self) -> [f64; 3] {
        let per_cell = self.arrangement.basis().len() as f64;
        self.spacing().map(|a| a / per_cell.cbrt())
    }

    /// Number of particles the lattice creates.
    pub fn count(&self) -> usize {
        self.cells.iter().product::<usize>() * self.arrangement.basis().len()
    }
}

/// Time stepping (the run's length, sampling and events are the runner's: `mesomix_config::RunPlan`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunParams {
    /// Fixed or moving particles.
    pub motion: Motion,
    /// Time step Δt.
    pub dt: f64,
    /// Seed of every noise stream.
    pub seed: u64,
    /// Integrator for moving particles.
    pub integrator: Integrator,
    /// How φ is advanced when particles move.
    pub solute_integrator: SoluteIntegrator,
}

/// How the solute mass fraction is advanced when particles move.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum SoluteIntegrator {
    /// Operator splitting: after each momentum step, one Euler–Maruyama step of φ at the new
    /// positions and densities, with Brownian-bridge sub-steps (MODEL §4.5) — φ never leaves
    /// [0, 1].
    #[default]
    Split,
    /// φ at the velocity points of the Groot–Warren scheme (MODEL §7).
    GrootWarren,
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
    /// Shear viscosity η.
    pub shear_viscosity: f64,
    /// Bulk viscosity ζ.
    pub bulk_viscosity: f64,
    /// Equation of state.
    pub eos: Eos,
    /// Body force per unit mass g on every fluid particle (Poiseuille flow); zero by default.
    pub body_force: [f64; 3],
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
    /// Neighbour-list policy (moving particles).
    pub neighbour: NeighbourParams,
    /// Wall treatment (used when some lattice is a wall).
    pub walls: WallParams,
    /// Smoothing-length policy.
    pub smoothing: SmoothingParams,
    /// Resolution interfaces (split/merge), empty for single-resolution runs.
    pub interfaces: Vec<InterfaceSpec>,
}
