//! The communication seam of a distributed run (issue #18): the points of a step where a pass
//! needs values of particles that another rank owns (a halo exchange onto the ghosts) or a
//! decision that every rank must share (a global reduction). The passes call a [`Comm`] there;
//! a single process is one rank that owns every particle, and [`SingleProcess`] does nothing and
//! hands back its inputs, so the calls cost a virtual call per step.
//!
//! Reductions that decide (rebuild or not, stop or not) use only maxima and "any": both are exact
//! and independent of the order in which ranks combine, so a decomposition cannot change them.

use crate::particles::Particles;

/// The values a halo exchange refreshes on the ghosts, named after the point of the step
/// (ARCHITECTURE.md, the pass table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halo {
    /// After the drift and the wall guard: r, h and the predictions ṽ, φ̃ (the ghosts of the
    /// coming force evaluation).
    Drifted,
    /// After the density and pressure passes: ρ, ν and p (the pair forces and grad-h read them).
    Densities,
    /// Before the operator-split solute step: φ (with ρ from [`Halo::Densities`]).
    Solute,
}

/// What a pass asks of the other ranks.
pub trait Comm: Send + Sync + std::fmt::Debug {
    /// This rank's number (0-based).
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn ranks(&self) -> usize;
    /// The largest `x` over all ranks.
    fn max(&self, x: f64) -> f64;
    /// Whether any rank has `x` set.
    fn any(&self, x: bool) -> bool;
    /// Refresh the ghosts' `halo` values from their owners (the owned particles unchanged).
    fn halo(&self, halo: Halo, particles: &mut Particles);
}

/// One process owning every particle: no ghosts, reductions are the identity.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SingleProcess;

impl Comm for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn max(&self, x: f64) -> f64 {
        x
    }
    fn any(&self, x: bool) -> bool {
        x
    }
    fn halo(&self, _: Halo, _: &mut Particles) {}
}
