//! A simulation: state plus the ordered passes of one time step.
//!
//! **Fixed particles** (paper Sec. IV case 1), per step:
//! 1. (once, at set-up) neighbour list, mass and number densities, solute pair constants;
//! 2. solute: pair noise → pair fluxes (drift + noise) → reduce onto particles → Euler–Maruyama
//!    update, refined by Brownian-bridge sub-steps where it would leave [0, 1].
//!
//! **Moving particles** (Sec. III, IV case 2), Groot–Warren velocity-Verlet (MODEL §7), per step:
//! 1. r ← r + Δt v + ½Δt² a;  ṽ = v + λΔt a;  φ̃ = φ + λΔt R;
//! 2. neighbour list: rebuilt (positions wrapped, optionally re-sorted) when some particle has
//!    moved more than skin/2 since the last build;
//! 3. densities ρ, pressures p(ρ), pair forces (pressure, viscous with ṽ, random) → a′, solute
//!    fluxes with φ̃ → R′ (noise included as increment/Δt);
//! 4. v ← v + ½Δt (a + a′), φ ← φ + ½Δt (R + R′); keep a′, R′;
//!    checks: non-finite values, φ outside [0, 1], too large a displacement, insane density;
//! 5. with `solute_integrator = Split` (default) φ is not touched in 1–4; instead one
//!    Euler–Maruyama step (with Brownian-bridge sub-steps) at the new positions and densities.
//!
//! Observation (statistics, outputs) is done by the caller between steps; it only reads the state.

use crate::comm::{Comm, Halo, SingleProcess};
use crate::density::{DensityScratch, compute_densities, compute_densities_with};
use crate::diffusion::{Increments, SolutePairs, chemical_potentials, pair_fluxes};
use crate::eos::{pressure, pressures};
use crate::geometry::V3;
use crate::integrate::groot_warren::GrootWarren;
use crate::integrate::{SoluteEulerMaruyama, SoluteStep, SoluteStepReport, StepError};
use crate::momentum::{ForceInputs, ForceScratch, MomentumParams, pair_forces};
use crate::multiscale;
use crate::neighbour::{BuildScratch, NeighbourError, PairList, build_pairs_of_owned_into};
use crate::noise::{Purpose, Stream};
use crate::particles::{Kind, Particles, PermuteScratch};
use crate::setup::particles_from_lattices_where;
use crate::spec::{Action, Integrator, Motion, Scheme, SimSpec, SoluteIntegrator, WallGuard};
use crate::sweep::{PARTICLE_CHUNK, net_flux, reduce_antisymmetric};
use crate::walls::{PairBoundary, Walls, crossings, reflect, repulsion};
use rayon::prelude::*;

/// Problems found when building a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// Neighbour search failed (box too small for the kernel support, bad smoothing length).
    #[error(transparent)]
    Neighbour(#[from] NeighbourError),
    /// A feature that this version of the engine does not implement.
    #[error("{0} is not implemented yet")]
    Unsupported(&'static str),
    /// There are no particles.
    #[error("the lattices define no particles")]
    Empty,
    /// A saved state that does not fit the specification it is restored with.
    #[error("the saved state does not fit this run: {0}")]
    Restore(String),
}

/// Why a state could not be set between steps ([`Simulation::set_fluid_phi`],
/// [`Simulation::set_fluid_velocities`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetStateError {
    /// Not one value per particle.
    #[error("{values} values for {particles} particles: give one per particle, in tag order")]
    Length {
        /// Values given.
        values: usize,
        /// Particles.
        particles: usize,
    },
    /// A value out of its range.
    #[error("value {index} (particle tag {tag}): {what} = {value} is not {expected}")]
    Value {
        /// Its position in the values (tag order).
        index: usize,
        /// The particle's tag.
        tag: u64,
        /// The quantity.
        what: &'static str,
        /// The value.
        value: f64,
        /// What it should be.
        expected: &'static str,
    },
    /// A decomposed run's state is set on its ranks, not here.
    #[error("the state of a decomposed run cannot be set between steps")]
    Decomposed,
}

/// Counters accumulated over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    /// Steps taken.
    pub steps: u64,
    /// Particle updates whose plain Euler–Maruyama value left [0, 1] (then refined).
    pub phi_out_of_bounds: u64,
    /// Brownian-bridge bisections.
    pub bridge_refinements: u64,
    /// Neighbour-list builds.
    pub list_builds: u64,
    /// Fluid particles found across a wall plane (and reflected back, or the run stopped).
    pub wall_crossings: u64,
    /// Coarse particles split (Eq. (32)).
    pub splits: u64,
    /// Merges (Eq. (33)).
    pub merges: u64,
    /// Splits whose daughters' normal displacements were shortened (MODEL §8).
    pub split_clips: u64,
    /// Merge candidates that waited for partners.
    pub merge_waits: u64,
    /// Σ ΔU over the splits: the conservative energy Σ m e(ρ) their daughters put in (MODEL §8).
    pub split_energy: f64,
    /// Σ ΔU over the merges: the energy Σ m e(ρ) their placements put in (MODEL §8).
    pub merge_energy: f64,
}

mod passes;
pub use passes::{EVALUATE, MOVING_STEP, Pass};

/// Densities outside [ρ_0/4, 4ρ_0] stop a moving run (a particle has collapsed or escaped).
pub const DENSITY_SANITY: f64 = 4.0;

/// State of moving particles between steps.
#[derive(Debug, Default)]
struct Flow {
    params: MomentumParams,
    /// The velocity-Verlet integrator of the moving particles (MODEL §7).
    integrator: GrootWarren,
    /// The accelerations of the evaluation before (scratch of the velocity correction; those of
    /// the last evaluation are the store's `acc`).
    acc_old: Vec<[f64; 3]>,
    /// The solute rates of the evaluation before (scratch; the last are the store's `rate`).
    rate_old: Vec<f64>,
    /// Rate of solute entering the fluid through the walls at the last evaluation.
    wall_rate: f64,
    /// That of the evaluation before (scratch of the solute balance).
    wall_rate_old: f64,
    /// Pressures p(ρ).
    pressure: Vec<f64>,
    /// Positions at the last list build.
    ref_pos: Vec<[f64; 3]>,
    /// Smoothing lengths at the last list build.
    ref_h: Vec<f64>,
    pair_force: Vec<V3>,
    force: Vec<V3>,
    flux: Vec<f64>,
    mu: Vec<f64>,
    /// List builds since the last spatial sort.
    builds_since_sort: u64,
}

impl Flow {
    /// Empty integrator state with the momentum parameters and λ of `spec`.
    fn for_spec(spec: &SimSpec) -> Self {
        let Integrator::GrootWarren { lambda } = spec.run.integrator;
        Flow {
            params: MomentumParams::new(
                spec.fluid.shear_viscosity,
                spec.fluid.bulk_viscosity,
                spec.fluid.temperature,
            ),
            integrator: GrootWarren {
                dt: spec.run.dt,
                lambda,
            },
            ..Flow::default()
        }
    }
}

/// Wrap positions, re-sort particles if due (moving runs), and build the pair list with cutoff
/// support + skin (skin only when moving).
#[allow(clippy::too_many_arguments)]
fn rebuild(
    particles: &mut Particles,
    pairs: &mut PairList,
    spec: &SimSpec,
    flow: Option<&mut Flow>,
    counters: &mut Counters,
    scratch: &mut Scratch,
    comm: &dyn Comm,
) -> Result<(), NeighbourError> {
    let b = spec.sim_box;
    particles.pos.par_iter_mut().for_each(|r| *r = b.wrap(*r));
    let moving = flow.is_some();
    if let Some(flow) = flow {
        let every = spec.neighbour.sort_every;
        if every > 0 && flow.builds_since_sort.is_multiple_of(every) {
            // The largest h of the whole system: the same cells on every rank. Only the owned
            // particles are sorted (the ghosts are dropped and made again just below).
            let h_max = comm.max(particles.h.iter().cloned().fold(0.0, f64::max));
            let owned = comm.owned().unwrap_or(particles.len());
            spatial_order(
                particles,
                owned,
                spec.kernel.support(h_max),
                &b,
                &mut scratch.order,
            );
            particles.permute_with(&scratch.order, &mut scratch.permute);
        }
        flow.builds_since_sort += 1;
        // A decomposed run: migration and fresh ghosts (owned particles first), after the sort
        // (the ghost lists name storage slots); the drift's predictions travel in the store.
        comm.redistribute(particles);
        flow.ref_pos.clone_from(&particles.pos);
        flow.ref_h.clone_from(&particles.h);
    } else {
        comm.redistribute(particles);
    }
    // The list's arrays are rebuilt in place (the per-pair arrays of the passes keep theirs too:
    // the memory estimate counts them all at once).
    let owned = comm.owned().unwrap_or(particles.len());
    if let Some(width) = comm.ghost_width() {
        let skin = if moving { spec.neighbour.skin } else { 0.0 };
        let h_max = particles.h[..owned].iter().copied().fold(0.0, f64::max);
        let cutoff = comm.max(spec.kernel.support(h_max) + skin);
        if cutoff > width {
            return Err(NeighbourError::GhostWidth { cutoff, width });
        }
    }
    pair_list_into(
        pairs,
        scratch,
        &particles.pos,
        &particles.h,
        spec,
        moving,
        owned,
    )?;
    pairs.order_by_partner(&particles.tag);
    counters.list_builds += 1;
    Ok(())
}

/// The pair list of positions `pos` with smoothing lengths `h`: cutoff support(h) + skin (skin
/// only for moving particles). A pure function of its inputs, so a restored run rebuilds the list
/// of the checkpointed step exactly.
fn pair_list(
    pos: &[[f64; 3]],
    h: &[f64],
    spec: &SimSpec,
    moving: bool,
) -> Result<PairList, NeighbourError> {
    let mut list = PairList::default();
    pair_list_into(
        &mut list,
        &mut Scratch::default(),
        pos,
        h,
        spec,
        moving,
        pos.len(),
    )?;
    Ok(list)
}

/// The pair list of the last list build of a restored state, ordered by partner tag: from the
/// reference positions and h of that build for moving particles, from the (never changing)
/// positions for fixed ones; only pairs with an endpoint among the first `owned` particles.
fn last_build_pairs(
    particles: &Particles,
    flow: Option<&Flow>,
    spec: &SimSpec,
    owned: usize,
) -> Result<PairList, NeighbourError> {
    let pos = flow.map_or(&particles.pos, |f| &f.ref_pos);
    let h = flow.map_or(&particles.h, |f| &f.ref_h);
    let mut pairs = PairList::default();
    pair_list_into(
        &mut pairs,
        &mut Scratch::default(),
        pos,
        h,
        spec,
        flow.is_some(),
        owned,
    )?;
    pairs.order_by_partner(&particles.tag);
    Ok(pairs)
}

/// [`pair_list`] into `list` with the buffers of `scratch`, only the pairs with an endpoint among
/// the first `owned` particles (a rank's own; all of them in one process).
fn pair_list_into(
    list: &mut PairList,
    scratch: &mut Scratch,
    pos: &[[f64; 3]],
    h: &[f64],
    spec: &SimSpec,
    moving: bool,
    owned: usize,
) -> Result<(), NeighbourError> {
    let skin = if moving { spec.neighbour.skin } else { 0.0 };
    scratch.cut.clear();
    scratch
        .cut
        .extend(h.iter().map(|&h| spec.kernel.support(h) + skin));
    build_pairs_of_owned_into(
        list,
        &mut scratch.build,
        pos,
        &scratch.cut,
        &spec.sim_box,
        owned,
    )
}

/// Everything a simulation needs to continue bit for bit from between two steps (the engine's
/// part of a checkpoint). Derived quantities (pair list, densities' pair constants, wall factors,
/// pressures) are not stored: [`Simulation::restore`] recomputes them from these fields exactly
/// as the uninterrupted run computed them.
#[derive(Debug, Clone, PartialEq)]
pub struct SimState {
    /// The particles (all fields, storage order included).
    pub particles: Particles,
    /// Run counters (the step count keys the noise).
    pub counters: Counters,
    /// Solute that entered through the walls so far.
    pub solute_through_walls: f64,
    /// The integrator's memory for moving particles (`None` for fixed ones).
    pub flow: Option<FlowState>,
}

impl SimState {
    /// The same state, borrowed ([`SimStateRef`]).
    pub fn as_ref(&self) -> SimStateRef<'_> {
        SimStateRef {
            particles: &self.particles,
            counters: self.counters,
            solute_through_walls: self.solute_through_walls,
            flow: self.flow.as_ref().map(FlowState::as_ref),
        }
    }
}

/// A [`SimState`] borrowed from a running simulation ([`Simulation::state_ref`]) or from a saved
/// one: what a checkpoint writer reads, without the copy of the particle store that
/// [`Simulation::state`] makes.
#[derive(Debug, Clone, Copy)]
pub struct SimStateRef<'a> {
    /// The particles (all fields, storage order included).
    pub particles: &'a Particles,
    /// Run counters (the step count keys the noise).
    pub counters: Counters,
    /// Solute that entered through the walls so far.
    pub solute_through_walls: f64,
    /// The integrator's memory for moving particles (`None` for fixed ones).
    pub flow: Option<FlowStateRef<'a>>,
}

/// A [`FlowState`], borrowed.
#[derive(Debug, Clone, Copy)]
pub struct FlowStateRef<'a> {
    /// Rate of solute entering through the walls at the last evaluation.
    pub wall_rate: f64,
    /// Positions at the last list build.
    pub ref_pos: &'a [[f64; 3]],
    /// Smoothing lengths at the last list build.
    pub ref_h: &'a [f64],
    /// List builds since the last spatial sort.
    pub builds_since_sort: u64,
}

impl FlowState {
    /// The same memory, borrowed.
    pub fn as_ref(&self) -> FlowStateRef<'_> {
        FlowStateRef {
            wall_rate: self.wall_rate,
            ref_pos: &self.ref_pos,
            ref_h: &self.ref_h,
            builds_since_sort: self.builds_since_sort,
        }
    }
}

/// The velocity-Verlet memory of a moving run (MODEL §7) beyond the particle store (which holds
/// each particle's a and R) and the neighbour-list bookkeeping.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowState {
    /// Rate of solute entering through the walls at the last evaluation.
    pub wall_rate: f64,
    /// Positions at the last list build (the list is rebuilt from them on restore).
    pub ref_pos: Vec<[f64; 3]>,
    /// Smoothing lengths at the last list build.
    pub ref_h: Vec<f64>,
    /// List builds since the last spatial sort.
    pub builds_since_sort: u64,
}

impl Default for MomentumParams {
    fn default() -> Self {
        MomentumParams::new(0.0, 0.0, 1.0)
    }
}

/// A running simulation.
#[derive(Debug)]
pub struct Simulation {
    spec: SimSpec,
    particles: Particles,
    pairs: PairList,
    solute_pairs: SolutePairs,
    solute_stepper: SoluteEulerMaruyama,
    flow: Option<Flow>,
    counters: Counters,
    solute_through_walls: f64,
    walls: Walls,
    /// Wall factors of the current pairs (`None` without walls).
    boundary: Option<PairBoundary>,
    /// Buffers the passes reuse from step to step.
    scratch: Scratch,
    /// This rank's largest relative change max |h_0 ν_i^(−1/3) − h_i| / h_i over its fluid
    /// particles at the last [`Pass::SmoothingLengths`]: how far that evaluation's h was from
    /// MODEL §2's fixed point (0 with a fixed h).
    smoothing_residual: f64,
    /// What events change (the spec keeps the values the run started with).
    controls: Controls,
    /// The other ranks of a distributed run (halo exchanges and reductions; `SingleProcess`
    /// here).
    comm: std::sync::Arc<dyn Comm>,
}

/// The run-time controls: the values an event may change during a run (MODEL §6, a wall's
/// sliding velocity; MODEL §7, the body force). They start at the spec's values; the spec itself
/// is never changed. A restored run gets them back from the events that had fired (the runner
/// re-applies those, which sets the same values), so they need no place in the checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Controls {
    /// Acceleration g on every fluid particle.
    pub body_force: [f64; 3],
    /// Per lattice (group), the velocity of its wall particles (`None` for fluid lattices).
    pub wall_velocity: Vec<Option<[f64; 3]>>,
}

impl Controls {
    /// The values `spec` starts a run with.
    pub fn from_spec(spec: &SimSpec) -> Self {
        Self {
            body_force: spec.fluid.body_force,
            wall_velocity: spec
                .lattices
                .iter()
                .map(|l| l.wall.map(|w| w.velocity))
                .collect(),
        }
    }
}

/// The buffers of the passes, sized at the first step and reused (a step does not allocate).
#[derive(Debug, Default)]
struct Scratch {
    density: DensityScratch,
    force: ForceScratch,
    grad_h: crate::grad_h::GradHScratch,
    build: BuildScratch,
    /// Cutoffs of the list build.
    cut: Vec<f64>,
    /// The spatial sort's order and spare arrays.
    order: Vec<usize>,
    permute: PermuteScratch,
}

impl Simulation {
    /// Build the initial state and everything the first step needs.
    pub fn new(spec: SimSpec) -> Result<Self, SetupError> {
        Self::new_with(spec, |_| {})
    }

    /// As [`Simulation::new`], with `init` applied to the particles made from the lattices before
    /// anything is computed from them (e.g. an initial velocity field for a validation).
    pub fn new_with(spec: SimSpec, init: impl FnOnce(&mut Particles)) -> Result<Self, SetupError> {
        Self::build(spec, init, std::sync::Arc::new(SingleProcess))
    }

    /// One rank of a decomposed run (issue #18): as [`Simulation::new`], with `comm` (an
    /// [`crate::exchange::Decomposed`]) for the exchanges and reductions. Every rank makes the
    /// lattice sites it owns (with the tags and velocities of the whole system) and takes ghosts;
    /// from there each step gives every owned particle the bits the one-process run gives it.
    ///
    pub fn new_decomposed(
        spec: SimSpec,
        comm: std::sync::Arc<dyn Comm>,
    ) -> Result<Self, SetupError> {
        Self::build(spec, |_| {}, comm)
    }

    fn build(
        spec: SimSpec,
        init: impl FnOnce(&mut Particles),
        comm: std::sync::Arc<dyn Comm>,
    ) -> Result<Self, SetupError> {
        // Each rank makes only the sites it owns (all of them in one process).
        let mut particles = particles_from_lattices_where(
            &spec.lattices,
            spec.fluid.temperature,
            spec.run.seed,
            |r| comm.owns(r),
        );
        init(&mut particles);
        // (A rank may own none; the system may not be empty.)
        if comm.sum_u64(particles.len() as u64) == 0 {
            return Err(SetupError::Empty);
        }
        let flow = match spec.run.motion {
            Motion::Fixed => None,
            Motion::Moving => Some(Flow::for_spec(&spec)),
        };
        for i in 0..particles.len() {
            particles.pos[i] = spec.sim_box.wrap(particles.pos[i]);
        }
        comm.start(&mut particles);
        let mut sim = Self::assemble(
            spec,
            particles,
            PairList::default(),
            flow,
            (Counters::default(), 0.0),
            comm,
        );
        let mut flow = sim.flow.take();
        rebuild(
            &mut sim.particles,
            &mut sim.pairs,
            &sim.spec,
            flow.as_mut(),
            &mut sim.counters,
            &mut sim.scratch,
            &*sim.comm,
        )?;
        sim.flow = flow;
        compute_densities(
            &mut sim.particles,
            &sim.pairs,
            &sim.spec.sim_box,
            sim.spec.kernel,
        );
        // The ghosts' densities from their owners (the fixed pair constants read them).
        sim.comm.halo(Halo::Densities, &mut sim.particles);
        if sim.flow.is_some() {
            let mut flow = sim.flow.take().expect("moving");
            // The first evaluation's "predictions" are the initial values (a = 0, R = 0).
            sim.particles.vel_pred.clone_from(&sim.particles.vel);
            sim.particles.phi_pred.clone_from(&sim.particles.phi);
            sim.evaluate(&mut flow, 0);
            sim.flow = Some(flow);
        } else {
            sim.fixed_pair_constants();
        }
        Ok(sim)
    }

    /// [`Simulation::state`] borrowed: the same values, nothing copied (one process; a
    /// decomposed run's state is [`Simulation::gather_state`]).
    pub fn state_ref(&self) -> SimStateRef<'_> {
        SimStateRef {
            particles: &self.particles,
            counters: self.counters,
            solute_through_walls: self.solute_through_walls,
            flow: self.flow.as_ref().map(|f| FlowStateRef {
                wall_rate: f.wall_rate,
                ref_pos: &f.ref_pos,
                ref_h: &f.ref_h,
                builds_since_sort: f.builds_since_sort,
            }),
        }
    }

    /// The state to save for a bit-identical continuation (see [`SimState`]).
    pub fn state(&self) -> SimState {
        SimState {
            particles: self.particles.clone(),
            counters: self.counters,
            solute_through_walls: self.solute_through_walls,
            flow: self.flow.as_ref().map(|f| FlowState {
                wall_rate: f.wall_rate,
                ref_pos: f.ref_pos.clone(),
                ref_h: f.ref_h.clone(),
                builds_since_sort: f.builds_since_sort,
            }),
        }
    }

    /// Continue from a saved `state` with the specification `spec` it was saved from (events
    /// already fired are the caller's to re-apply with [`Simulation::apply`]). The next
    /// [`step`](Self::step) gives bit for bit what the saved simulation's next step gave.
    pub fn restore(spec: SimSpec, state: SimState) -> Result<Self, SetupError> {
        let SimState {
            particles,
            counters,
            solute_through_walls,
            flow: saved,
        } = state;
        let moving = spec.run.motion == Motion::Moving;
        check_saved_lengths_of(&particles, saved.as_ref(), moving)?;
        let flow = match (moving, saved) {
            (false, None) => None,
            (true, Some(f)) => Some(Flow {
                wall_rate: f.wall_rate,
                ref_pos: f.ref_pos,
                ref_h: f.ref_h,
                builds_since_sort: f.builds_since_sort,
                ..Flow::for_spec(&spec)
            }),
            _ => unreachable!("check_saved_lengths_of refuses a motion mismatch"),
        };
        let pairs = last_build_pairs(&particles, flow.as_ref(), &spec, particles.len())?;
        let mut sim = Self::assemble(
            spec,
            particles,
            pairs,
            flow,
            (counters, solute_through_walls),
            std::sync::Arc::new(SingleProcess),
        );
        match sim.flow.as_mut() {
            Some(f) => {
                // ρ was saved; p(ρ) as the last evaluation (or split/merge) computed it.
                f.pressure = pressures(&sim.spec.fluid.eos, &sim.particles.rho);
            }
            None => {
                compute_densities(
                    &mut sim.particles,
                    &sim.pairs,
                    &sim.spec.sim_box,
                    sim.spec.kernel,
                );
                sim.fixed_pair_constants();
            }
        }
        Ok(sim)
    }

    /// A simulation from its parts (the pass buffers empty, the controls the spec's — a restored
    /// run's caller re-applies its fired events).
    fn assemble(
        spec: SimSpec,
        particles: Particles,
        pairs: PairList,
        flow: Option<Flow>,
        (counters, solute_through_walls): (Counters, f64),
        comm: std::sync::Arc<dyn Comm>,
    ) -> Self {
        Self {
            pairs,
            solute_pairs: SolutePairs::default(),
            solute_stepper: SoluteEulerMaruyama::default(),
            counters,
            solute_through_walls,
            walls: Walls::from_lattices(&spec.lattices, spec.walls),
            boundary: None,
            scratch: Scratch::default(),
            smoothing_residual: 0.0,
            controls: Controls::from_spec(&spec),
            comm,
            particles,
            flow,
            spec,
        }
    }

    /// One rank of a decomposed run continued from `state` (saved by a run on any number of
    /// ranks: [`Simulation::state`] of one process, [`Simulation::gather_state`] of several):
    /// every rank is given the whole state, keeps the particles it owns and takes its ghosts as
    /// the list build before the save made them — by the positions and smoothing lengths of that
    /// build — so the next [`step`](Self::step) gives every owned particle the bits the saved
    /// run's next step gave it. Collective.
    pub fn restore_decomposed(
        spec: SimSpec,
        state: SimState,
        comm: std::sync::Arc<dyn Comm>,
    ) -> Result<Self, SetupError> {
        if comm.ranks() == 1 {
            return Self::restore(spec, state);
        }
        check_saved_lengths(&state, spec.run.motion == Motion::Moving)?;
        let SimState {
            particles: saved,
            counters,
            solute_through_walls,
            flow: saved_flow,
        } = state;
        // Ownership and ghosts by the positions (and h) of the last list build.
        let mut particles = saved.clone();
        if let Some(f) = &saved_flow {
            particles.pos.clone_from(&f.ref_pos);
            particles.h.clone_from(&f.ref_h);
        }
        comm.start(&mut particles);
        let owned = comm.owned().unwrap_or(particles.len());
        let (ref_pos, ref_h) = (particles.pos.clone(), particles.h.clone());
        // The owned particles' values now, from the saved store (by tag).
        let by_tag = saved.indices_by_tag();
        let slots: Vec<usize> = particles.tag[..owned]
            .iter()
            .map(|t| by_tag[by_tag.partition_point(|&j| saved.tag[j] < *t)])
            .collect();
        let mut buf = Vec::new();
        saved.pack(&slots, &mut buf);
        particles
            .unpack_fields_into(crate::particles::FIELDS, &buf, 0, owned)
            .map_err(|e| SetupError::Restore(e.to_string()))?;
        particles.set_next_tag(saved.next_tag());
        drop(saved);
        // The ghosts' values now from their owners.
        comm.halo(Halo::Drifted, &mut particles);
        comm.halo(Halo::Densities, &mut particles);
        let flow = saved_flow.map(|f| Flow {
            wall_rate: f.wall_rate,
            builds_since_sort: f.builds_since_sort,
            pressure: pressures(&spec.fluid.eos, &particles.rho),
            ref_pos,
            ref_h,
            ..Flow::for_spec(&spec)
        });
        let pairs = last_build_pairs(&particles, flow.as_ref(), &spec, owned)?;
        let mut sim = Self::assemble(
            spec,
            particles,
            pairs,
            flow,
            (counters, solute_through_walls),
            comm,
        );
        if sim.flow.is_none() {
            compute_densities(
                &mut sim.particles,
                &sim.pairs,
                &sim.spec.sim_box,
                sim.spec.kernel,
            );
            sim.comm.halo(Halo::Densities, &mut sim.particles);
            sim.fixed_pair_constants();
        }
        Ok(sim)
    }

    /// The whole system's state on rank 0 (`Some` there, `None` on the other ranks): every rank's
    /// owned particles with their integrator memory, in tag order, the counters (the same on
    /// every rank) — what a decomposed run checkpoints, restorable on any number of ranks
    /// ([`Simulation::restore_decomposed`], or [`Simulation::restore`] in one process). One
    /// process: [`Simulation::state`] in tag order. Collective.
    pub fn gather_state(&self) -> Option<SimState> {
        let owned = self.owned();
        let flow = self.flow.as_ref();
        let mut buf = Vec::new();
        buf.extend_from_slice(&(owned as u64).to_le_bytes());
        buf.extend_from_slice(&self.particles.next_tag().to_le_bytes());
        let all: Vec<usize> = (0..owned).collect();
        self.particles.pack(&all, &mut buf);
        if let Some(f) = flow {
            for i in 0..owned {
                for x in f.ref_pos[i].iter().chain([&f.ref_h[i]]) {
                    buf.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
        let parts = self.comm.gather(buf)?;
        let mut particles = Particles::new();
        let (mut ref_pos, mut ref_h) = (Vec::new(), Vec::new());
        let mut next_tag = 0;
        let word = |b: &[u8]| u64::from_le_bytes(b[..8].try_into().expect("eight bytes"));
        for b in &parts {
            let count = word(b) as usize;
            next_tag = next_tag.max(word(&b[8..]));
            let end = 16 + count * Particles::packed_size();
            particles
                .unpack(&b[16..end], count)
                .expect("records packed by this build unpack");
            if flow.is_some() {
                for r in b[end..].chunks_exact(32) {
                    let x = |k: usize| f64::from_le_bytes(r[8 * k..8 * k + 8].try_into().unwrap());
                    ref_pos.push([x(0), x(1), x(2)]);
                    ref_h.push(x(3));
                }
            }
        }
        particles.set_next_tag(next_tag);
        let order = particles.indices_by_tag();
        particles.permute(&order);
        let flow = flow.map(|f| FlowState {
            wall_rate: f.wall_rate,
            ref_pos: order.iter().map(|&i| ref_pos[i]).collect(),
            ref_h: order.iter().map(|&i| ref_h[i]).collect(),
            builds_since_sort: f.builds_since_sort,
        });
        Some(SimState {
            particles,
            counters: self.counters,
            solute_through_walls: self.solute_through_walls,
            flow,
        })
    }

    /// Every rank's owned particles, all store fields, on rank 0, appended to `into` in rank
    /// order (true there; false on the other ranks, `into` untouched): what observers of a
    /// decomposed run read. One process: a copy of the store. Collective.
    pub fn gather_particles_into(&self, into: &mut Particles) -> bool {
        let owned = self.owned();
        let all: Vec<usize> = (0..owned).collect();
        let mut buf = Vec::with_capacity(owned * Particles::packed_size());
        self.particles.pack(&all, &mut buf);
        let Some(parts) = self.comm.gather(buf) else {
            return false;
        };
        let size = Particles::packed_size();
        for b in &parts {
            into.unpack(b, b.len() / size)
                .expect("records packed by this build unpack");
        }
        true
    }

    /// The other ranks of the run (halo exchanges, reductions, gathers; one process:
    /// [`SingleProcess`]).
    pub fn comm(&self) -> &dyn Comm {
        &*self.comm
    }

    /// Fixed particles: the solute pair constants and wall factors, computed once (positions and
    /// densities never change).
    fn fixed_pair_constants(&mut self) {
        let noise_sign = self.spec.solute.as_ref().map_or(1.0, |s| s.noise_sign());
        self.solute_pairs = SolutePairs::build(
            &self.particles,
            &self.pairs,
            &self.spec.sim_box,
            self.spec.kernel,
            noise_sign,
        );
        self.update_boundary();
    }

    /// Recompute the per-pair wall factors (after the pairs or positions changed).
    fn update_boundary(&mut self) {
        if !self.walls.any() {
            self.boundary = None;
            return;
        }
        let owned = self.owned();
        self.boundary
            .get_or_insert_with(PairBoundary::default)
            .update(&self.particles, &self.pairs, &self.walls, owned);
    }

    /// Advance one time step.
    pub fn step(&mut self) -> Result<SoluteStepReport, StepError> {
        let report = match self.flow.take() {
            None => self.step_fixed()?,
            Some(mut flow) => {
                let r = self.step_moving(&mut flow);
                self.flow = Some(flow);
                r?
            }
        };
        self.counters.steps += 1;
        self.counters.phi_out_of_bounds += report.excursions;
        self.counters.bridge_refinements += report.refinements;
        self.solute_through_walls += report.wall_solute;
        Ok(report)
    }

    fn step_fixed(&mut self) -> Result<SoluteStepReport, StepError> {
        self.comm.halo(Halo::Solute, &mut self.particles);
        self.solute_euler_maruyama(self.counters.steps)
            .unwrap_or(Ok(SoluteStepReport::default()))
    }

    /// One Euler–Maruyama step of φ (MODEL §4, with the Brownian-bridge sub-steps) at the current
    /// positions and densities, noise keyed by `step`; `None` without solute.
    fn solute_euler_maruyama(&mut self, step: u64) -> Option<Result<SoluteStepReport, StepError>> {
        let params = self.spec.solute.as_ref()?;
        let s = SoluteStep {
            params,
            pairs: &self.pairs,
            sp: &self.solute_pairs,
            boundary: self.boundary.as_ref(),
            seed: self.spec.run.seed,
            step,
            comm: &*self.comm,
            owned: self.comm.owned().unwrap_or(self.particles.len()),
        };
        Some(
            self.solute_stepper
                .step(&s, &mut self.particles, self.spec.run.dt),
        )
    }

    /// Add the velocity field `f(position)` to every fluid particle: an impulse between steps, for
    /// validations that watch a perturbation relax (Onsager regression). The forces of the last
    /// evaluation are kept, so the first step after the impulse sees slightly stale viscous forces.
    pub fn add_velocity_field(&mut self, f: impl Fn([f64; 3]) -> [f64; 3]) {
        let ps = &mut self.particles;
        for i in 0..ps.len() {
            if ps.kind[i] == Kind::Fluid {
                let dv = f(ps.pos[i]);
                for (v, d) in ps.vel[i].iter_mut().zip(dv) {
                    *v += d;
                }
            }
        }
    }

    /// Set the φ of the fluid particles between steps: `phi[k]` for the particle of the k-th
    /// smallest tag (the order of `Particles::indices_by_tag`), one value per particle, walls
    /// included (their entries are not used: a wall's φ is its boundary value, changed by an
    /// event). Values are checked first — each must be finite and in [0, 1] — and nothing is
    /// changed unless all are. As for [`Simulation::add_velocity_field`], the rates of the last
    /// evaluation are kept. One process only.
    pub fn set_fluid_phi(&mut self, phi: &[f64]) -> Result<(), SetStateError> {
        let bad = |x: &f64| {
            (!(x.is_finite() && (0.0..=1.0).contains(x))).then_some((
                *x,
                "φ",
                "a finite value in [0, 1]",
            ))
        };
        self.set_fluid(phi, bad, |ps| &mut ps.phi)
    }

    /// Set the velocities of the fluid particles between steps, in tag order as
    /// [`Simulation::set_fluid_phi`] (walls' entries not used: their motion is the wall's).
    /// Every component must be finite; nothing changes unless all are. The forces of the last
    /// evaluation are kept. One process only.
    pub fn set_fluid_velocities(&mut self, vel: &[[f64; 3]]) -> Result<(), SetStateError> {
        let bad = |v: &[f64; 3]| {
            v.iter()
                .find(|x| !x.is_finite())
                .map(|&x| (x, "a velocity component", "a finite value"))
        };
        self.set_fluid(vel, bad, |ps| &mut ps.vel)
    }

    /// Set `field` of the fluid particles from `values` in tag order, after checking every
    /// fluid value with `bad` (the value, the quantity and what it should be, for a bad one).
    fn set_fluid<T: Copy>(
        &mut self,
        values: &[T],
        bad: impl Fn(&T) -> Option<(f64, &'static str, &'static str)>,
        field: impl Fn(&mut Particles) -> &mut Vec<T>,
    ) -> Result<(), SetStateError> {
        let order = self.order_for_set(values.len())?;
        let ps = &self.particles;
        for (k, &i) in order.iter().enumerate() {
            if ps.kind[i] != Kind::Fluid {
                continue;
            }
            if let Some((value, what, expected)) = bad(&values[k]) {
                return Err(SetStateError::Value {
                    index: k,
                    tag: ps.tag[i],
                    what,
                    value,
                    expected,
                });
            }
        }
        let fluid: Vec<bool> = order
            .iter()
            .map(|&i| self.particles.kind[i] == Kind::Fluid)
            .collect();
        let out = field(&mut self.particles);
        for (k, &i) in order.iter().enumerate() {
            if fluid[k] {
                out[i] = values[k];
            }
        }
        Ok(())
    }

    /// The store's indices in tag order, for a set of `values` values (checked: one process, one
    /// value per particle).
    fn order_for_set(&self, values: usize) -> Result<Vec<usize>, SetStateError> {
        if self.comm.ranks() > 1 {
            return Err(SetStateError::Decomposed);
        }
        let n = self.particles.len();
        if values != n {
            return Err(SetStateError::Length {
                values,
                particles: n,
            });
        }
        Ok(self.particles.indices_by_tag())
    }

    /// Rebuild the pair list of a moving run; a failure stops the run at `step`.
    fn rebuild_moving(&mut self, flow: &mut Flow, step: u64, when: &str) -> Result<(), StepError> {
        rebuild(
            &mut self.particles,
            &mut self.pairs,
            &self.spec,
            Some(flow),
            &mut self.counters,
            &mut self.scratch,
            &*self.comm,
        )
        .map_err(|e| StepError::Unstable {
            step,
            tag: 0,
            what: format!("neighbour search{when} failed: {e}"),
        })
    }

    /// Split and merge across the interfaces (MODEL §8) between steps; when the particle set
    /// changes, rebuild the pair list and refresh densities and pressures (so observers see a
    /// consistent state). Accelerations and rates are carried: daughters inherit them, merged
    /// particles take mass-weighted averages (MODEL §7).
    ///
    /// A decomposed run plans the same pass on every rank over the particles within
    /// [`multiscale::influence_radius`] of the candidates of all ranks, gathered in tag order
    /// (ARCHITECTURE.md, "Split and merge across subdomains"): the pass reads nothing farther, so
    /// it decides what the one-process pass decides, new tags included; each rank then keeps the
    /// outcome's particles in its subdomain.
    fn split_merge(&mut self, flow: &mut Flow) -> Result<(), StepError> {
        if self.spec.interfaces.is_empty() {
            return Ok(());
        }
        let step = self.counters.steps;
        let owned = self.owned();
        let (hi, lo) = multiscale::h_extent_of(&self.particles.h[..owned]);
        let (h_widest, h_min) = (self.comm.max(hi), -self.comm.max(-lo));
        let decomposed = self.comm.ranks() > 1;
        let gathered = if decomposed {
            match self.gather_candidates_neighbourhood(h_widest) {
                Some(g) => Some(g),
                None => return Ok(()),
            }
        } else {
            None
        };
        let (ps, fresh_pairs) = match &gathered {
            Some(g) => {
                // Every pair within support + skin now (the pass keeps partners within the
                // support by distance, so any list that holds those proposes the same).
                let wrapped: Vec<[f64; 3]> =
                    g.pos.iter().map(|&r| self.spec.sim_box.wrap(r)).collect();
                let mut list = pair_list(&wrapped, &g.h, &self.spec, true).map_err(|e| {
                    StepError::Unstable {
                        step,
                        tag: 0,
                        what: format!("neighbour search for split/merge failed: {e}"),
                    }
                })?;
                list.order_by_partner(&g.tag);
                (g, Some(list))
            }
            None => (&self.particles, None),
        };
        let (changes, report) = multiscale::plan(
            ps,
            &multiscale::PlanContext {
                pairs: fresh_pairs.as_ref().unwrap_or(&self.pairs),
                interfaces: &self.spec.interfaces,
                sim_box: &self.spec.sim_box,
                kernel: self.spec.kernel,
                eos: &self.spec.fluid.eos,
                temperature: self.spec.fluid.temperature,
                variable_h0: self
                    .spec
                    .smoothing
                    .variable
                    .then_some(self.spec.smoothing.h0),
                seed: self.spec.run.seed,
                step,
                h_widest,
                h_min,
            },
        );
        // (The same report on every rank: it is the whole system's.)
        self.counters.splits += report.splits;
        self.counters.merges += report.merges;
        self.counters.split_clips += report.clipped;
        self.counters.merge_waits += report.waiting;
        self.counters.split_energy += report.energy;
        self.counters.merge_energy += report.merge_energy;
        if changes.is_empty() {
            return Ok(());
        }
        match gathered {
            Some(mut g) => {
                let was = g.tag.clone();
                multiscale::apply_changes(&mut g, &changes);
                // Drop this rank's particles the pass saw, keep the outcome's in its subdomain.
                let ps = &mut self.particles;
                ps.truncate(owned);
                let keep: Vec<bool> = ps
                    .tag
                    .iter()
                    .map(|t| was.binary_search(t).is_err())
                    .collect();
                ps.retain_mask(&keep);
                let mine: Vec<usize> = (0..g.len()).filter(|&i| self.comm.owns(g.pos[i])).collect();
                let mut buf = Vec::new();
                g.pack(&mine, &mut buf);
                ps.unpack(&buf, mine.len())
                    .expect("records packed by this build unpack");
                ps.set_next_tag(g.next_tag());
                self.comm.replaced(ps);
            }
            None => {
                self.apply_changes_checked(&changes);
                // (A decomposed run on one rank: its ghost layer counts the new store.)
                self.comm.replaced(&self.particles);
            }
        }
        self.rebuild_moving(flow, step, " after split/merge")?;
        compute_densities(
            &mut self.particles,
            &self.pairs,
            &self.spec.sim_box,
            self.spec.kernel,
        );
        self.comm.halo(Halo::Densities, &mut self.particles);
        flow.pressure = pressures(&self.spec.fluid.eos, &self.particles.rho);
        Ok(())
    }

    /// A decomposed run's split/merge: every rank's owned particles within
    /// [`multiscale::influence_radius`] of a candidate of any rank, on every rank, in tag order,
    /// with the whole system's next tag (`None` when no rank has a candidate). Collective.
    fn gather_candidates_neighbourhood(&self, h_widest: f64) -> Option<Particles> {
        let (ps, b) = (&self.particles, &self.spec.sim_box);
        let owned = self.owned();
        let ifaces = &self.spec.interfaces;
        let mine: Vec<usize> = (0..owned)
            .filter(|&i| multiscale::candidate(ps, i, ifaces, b).is_some())
            .collect();
        if !self.comm.any(!mine.is_empty()) {
            return None;
        }
        let mut buf = Vec::new();
        for &i in &mine {
            for x in ps.pos[i] {
                buf.extend_from_slice(&x.to_le_bytes());
            }
        }
        let centres: Vec<[f64; 3]> = self
            .comm
            .all_gather(buf)
            .iter()
            .flat_map(|b| {
                b.chunks_exact(24)
                    .map(|r| {
                        std::array::from_fn(|k| {
                            f64::from_le_bytes(r[8 * k..8 * k + 8].try_into().expect("eight"))
                        })
                    })
                    .collect::<Vec<[f64; 3]>>()
            })
            .collect();
        let d2 = multiscale::influence_radius(h_widest, self.spec.kernel).powi(2);
        let near: Vec<usize> = (0..owned)
            .filter(|&i| {
                centres.iter().any(|&c| {
                    let d = b.min_image(ps.pos[i], c);
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < d2
                })
            })
            .collect();
        let mut buf = Vec::with_capacity(near.len() * Particles::packed_size());
        ps.pack(&near, &mut buf);
        let next = u64::MAX - self.comm.min_u64(u64::MAX - ps.next_tag());
        let mut g = Particles::new();
        let size = Particles::packed_size();
        for b in self.comm.all_gather(buf) {
            g.unpack(&b, b.len() / size)
                .expect("records packed by this build unpack");
        }
        let order = g.indices_by_tag();
        g.permute(&order);
        g.set_next_tag(next);
        Some(g)
    }

    /// One process: apply the pass's `changes` to the store (checking, in debug builds, that
    /// mass, momentum and solute are kept).
    fn apply_changes_checked(&mut self, changes: &multiscale::Changes) {
        #[cfg(debug_assertions)]
        let before = (
            self.particles.fluid_mass(),
            self.particles.momentum(),
            self.particles.solute(),
        );
        multiscale::apply_changes(&mut self.particles, changes);
        #[cfg(debug_assertions)]
        {
            let ps = &self.particles;
            let tol = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-10 * scale.max(1e-300);
            debug_assert!(
                tol(ps.fluid_mass(), before.0, before.0),
                "split/merge: mass"
            );
            debug_assert!(tol(ps.solute(), before.2, before.0), "split/merge: solute");
            let pscale = before.0 * 1e3;
            for k in 0..3 {
                debug_assert!(
                    tol(ps.momentum()[k], before.1[k], pscale),
                    "split/merge: momentum"
                );
            }
        }
    }

    /// Apply a scheduled change (an action of one of the run plan's events) between steps.
    pub fn apply(&mut self, action: &Action) {
        match *action {
            Action::WallPhi { lattice, phi } => {
                let ps = &mut self.particles;
                for i in 0..ps.len() {
                    if ps.kind[i] == Kind::Wall && ps.group[i] as usize == lattice {
                        ps.phi[i] = phi;
                    }
                }
            }
            Action::WallVelocity { lattice, velocity } => {
                if let Some(v) = self.controls.wall_velocity.get_mut(lattice) {
                    *v = Some(velocity);
                }
                // The reflection of a crossing particle uses the wall's velocity too.
                if let Some(Some(w)) = self.walls.by_group.get_mut(lattice) {
                    w.spec.velocity = velocity;
                }
                let ps = &mut self.particles;
                for i in 0..ps.len() {
                    if ps.kind[i] == Kind::Wall && ps.group[i] as usize == lattice {
                        ps.vel[i] = velocity;
                    }
                }
            }
            Action::BodyForce(g) => self.controls.body_force = g,
        }
    }

    /// Solute that has entered the fluid through the walls since the start (Σ over fluid–wall
    /// pair fluxes); Σ m φ(t) − Σ m φ(0) equals it to round-off.
    pub fn solute_through_walls(&self) -> f64 {
        self.solute_through_walls
    }

    /// The particle state (read-only: observers never change it). In a decomposed run, this
    /// rank's store: its [`owned`](Self::owned) particles first, then its ghosts.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// How far the last force evaluation's smoothing lengths were from MODEL §2's fixed point
    /// h_i = h_0 ν_i(h)^(−1/3): the largest relative change max |h_0 ν_i^(−1/3) − h_i| / h_i
    /// that setting h from that evaluation's ν made, over the fluid particles of every rank
    /// (collective in a decomposed run); 0 with a fixed h. It is what
    /// `smoothing.fixed_point_iterations` drives down.
    pub fn smoothing_residual(&self) -> f64 {
        self.comm.max(self.smoothing_residual)
    }

    /// How many of [`particles`](Self::particles) this rank owns (all of them in one process).
    pub fn owned(&self) -> usize {
        self.comm.owned().unwrap_or(self.particles.len())
    }

    /// Pressures p(ρ) of the last force evaluation (moving runs; empty for fixed ones).
    pub fn pressures(&self) -> &[f64] {
        self.flow.as_ref().map_or(&[], |f| &f.pressure)
    }

    /// The specification the simulation was built from (never changed by a run; what events
    /// change is in [`Simulation::controls`]).
    pub fn spec(&self) -> &SimSpec {
        &self.spec
    }

    /// The run-time controls now (body force, wall velocities).
    pub fn controls(&self) -> &Controls {
        &self.controls
    }

    /// The current pair list.
    pub fn pairs(&self) -> &PairList {
        &self.pairs
    }

    /// Run counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Simulated time.
    pub fn time(&self) -> f64 {
        self.counters.steps as f64 * self.spec.run.dt
    }
}

/// A saved state's arrays all of one length, not empty, and its integrator memory present
/// exactly when the particles move.
fn check_saved_lengths(state: &SimState, moving: bool) -> Result<(), SetupError> {
    check_saved_lengths_of(&state.particles, state.flow.as_ref(), moving)
}

/// [`check_saved_lengths`] of the parts of a state.
fn check_saved_lengths_of(
    particles: &Particles,
    saved: Option<&FlowState>,
    moving: bool,
) -> Result<(), SetupError> {
    let n = particles.len();
    if n == 0 {
        return Err(SetupError::Empty);
    }
    let fields = [
        particles.kind.len(),
        particles.pos.len(),
        particles.vel.len(),
        particles.mass.len(),
        particles.phi.len(),
        particles.h.len(),
        particles.rho.len(),
        particles.nu.len(),
        particles.group.len(),
        particles.acc.len(),
        particles.rate.len(),
    ];
    if fields.iter().any(|&l| l != n) {
        return Err(SetupError::Restore(format!(
            "particle fields of unequal length ({n} tags, {fields:?})"
        )));
    }
    match (moving, saved) {
        (false, None) => Ok(()),
        (true, Some(f)) => {
            let lens = [f.ref_pos.len(), f.ref_h.len()];
            if lens.iter().any(|&l| l != n) {
                return Err(SetupError::Restore(format!(
                    "integrator arrays of length {lens:?} for {n} particles"
                )));
            }
            Ok(())
        }
        (true, None) => Err(SetupError::Restore(
            "saved with fixed particles, restored with run.motion = \"moving\"".into(),
        )),
        (false, Some(_)) => Err(SetupError::Restore(
            "saved with moving particles, restored with run.motion = \"fixed\"".into(),
        )),
    }
}

/// Storage order for locality: the first `owned` particles by cell of side `cell` (z, y, x), then
/// by tag, the rest (a rank's ghosts) where they are (into `order`).
fn spatial_order(
    ps: &Particles,
    owned: usize,
    cell: f64,
    b: &crate::geometry::SimBox,
    order: &mut Vec<usize>,
) {
    let n: [usize; 3] = std::array::from_fn(|k| ((b.lengths[k] / cell).floor() as usize).max(1));
    let key = |i: usize| {
        let c: [usize; 3] = std::array::from_fn(|k| {
            ((ps.pos[i][k] / b.lengths[k] * n[k] as f64).floor().max(0.0) as usize).min(n[k] - 1)
        });
        ((c[2] * n[1] + c[1]) * n[0] + c[0], ps.tag[i])
    };
    order.clear();
    order.extend(0..ps.len());
    order[..owned].sort_unstable_by_key(|&i| key(i));
}
